//! The renderer: a scene prepared once ([`setup`]), samples traced one at a time
//! ([`sample`]) and accumulated progressively in parallel bands ([`accumulate`]).
//!
//! A [`Renderer`] is meant to live as long as its scene: the camera, lights, method,
//! shadows, image size and transfer functions change in place, each rebuilding only
//! what depends on it (a TF change recomputes that instance's majorants from the cached
//! macrocell ranges; nothing else rebuilds anything) and restarting the accumulation.

mod accumulate;
mod distributed;
mod footprint;
mod passes;
mod preview;
mod sample;
mod setup;

pub use accumulate::{PixelSums, SampleSet, SumsError, SumsMerge, SumsPart, SumsPartMut};
pub use distributed::{BrickMedium, BrickRenderer, Collectives, DistributedError};
pub use passes::pass_samples;

use crate::error::RenderError;
use crate::march::MarchParams;
use crate::medium::VolumeMedium;
use crate::settings::{Method, RenderSettings, SettingsError, ShadowEstimator, Technique};
use crate::shade::Shader;
use crate::trackers::Hit;
use crate::tracking::Counters;
use crate::world::World;
use accumulate::{Accum, PacketFn};
use glam::Vec3;
use mdwt_accel::dda::packet::LANES;
use mdwt_core::camera::CameraRays;
use mdwt_core::{Aabb, Camera, Exposure, Image, Light, Scene, TransferFunction};
use rayon::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Measurements of a render, as `--stats` writes them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RenderStats {
    /// Samples per pixel accumulated so far.
    pub spp: u32,
    /// Render threads.
    pub threads: usize,
    /// Seconds spent building macrocell ranges and majorants.
    pub build_seconds: f64,
    /// Seconds spent tracing samples.
    pub render_seconds: f64,
    /// Density evaluations (one channel's fetch and TF lookup each), shadow rays included.
    pub density_samples: u64,
    /// Tentative collisions rejected as null.
    pub null_collisions: u64,
    /// Bytes of macrocell ranges and majorants over all instances (shared grids once).
    pub accel_bytes: usize,
    /// Seconds spent building the instance and triangle BVHs (part of `build_seconds`).
    pub bvh_seconds: f64,
    /// The macrocell edge (voxels) of each instance: its own, the settings', or the
    /// one chosen for its volume (of each brick, for a distributed brick renderer).
    pub macrocell_sizes: Vec<u32>,
}

/// One camera sample's outcome (the default: transparent black, nothing hit).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampleResult {
    /// RGBA: shaded colour at the collision (or background) and 1 (or 0); for
    /// marchers the composited colour over the background and the accumulated alpha.
    pub rgba: [f32; 4],
    /// The first real collision, if any (Woodcock methods).
    pub hit: Option<Hit>,
    /// Distance to the first collision (marchers: the step of largest weight).
    pub depth: Option<f32>,
    /// Density evaluations this sample took.
    pub density_samples: u64,
}

/// Renders one scene progressively. Create it once per scene; call
/// [`render`](Self::render) for a still or [`render_pass`](Self::render_pass) for
/// progressive display, read [`image`](Self::image) or
/// [`image_into`](Self::image_into), and change the view with the `set_…` methods.
///
/// `Renderer` is `Send` and `Sync`: a host may render on one thread and read pixels or
/// [abort](AbortHandle) from another (reads between passes; `render_pass` takes
/// `&mut self`).
pub struct Renderer {
    world: World,
    shader: Shader,
    rays: CameraRays,
    camera: Camera,
    bounds: Aabb,
    settings: RenderSettings,
    /// The lights as given (before exposure).
    lights: Vec<Light>,
    /// The exposure in force (settings', else the scene's); the shader holds the
    /// exposed lights.
    exposure: Option<Exposure>,
    background: Vec3,
    march: MarchParams,
    accum: Accum,
    stats: RenderStats,
    pool: rayon::ThreadPool,
    abort: Arc<AtomicBool>,
}

/// Cancels the pass a [`Renderer`] is running (or the next one it starts) from any
/// thread. The accumulation stays consistent: the pass stops after the sample round in
/// flight in each band.
#[derive(Clone, Debug)]
pub struct AbortHandle(Arc<AtomicBool>);

impl AbortHandle {
    /// Asks the pass in flight to stop as soon as the rounds of samples each band is on
    /// (at most 16) are done.
    pub fn abort(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// How a pass ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PassOutcome {
    /// Every pixel has the samples asked for.
    Complete,
    /// [`AbortHandle::abort`] stopped it; some bands may have fewer samples.
    Aborted,
}

impl Renderer {
    /// Prepares `scene` for rendering with `settings`: validates them, builds the
    /// macrocell ranges (once per distinct volume and macrocell size) and majorants in
    /// parallel. Channels without a transfer function get a built-in colour map.
    pub fn new(scene: &Scene, settings: RenderSettings) -> Result<Self, RenderError> {
        let p = setup::prepare(scene, &settings)?;
        let slots = p.world.media.iter().map(|m| m.num_channels()).max();
        let accum = Accum::new(
            settings.width as usize,
            settings.height as usize,
            settings.aovs,
            slots.unwrap_or(0),
        )?;
        Ok(Self {
            rays: p.camera.rays(settings.width, settings.height),
            camera: p.camera,
            bounds: p.bounds,
            lights: p.scene_lights,
            exposure: p.exposure,
            world: p.world,
            shader: p.shader,
            background: p.background,
            march: p.march,
            accum,
            stats: p.stats,
            pool: p.pool,
            abort: Arc::new(AtomicBool::new(false)),
            settings,
        })
    }

    /// The settings in force (as changed by the `set_…` methods).
    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    /// The camera in use (the scene's, the default framing, or the last set).
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// World bounds of the scene's volumes and surfaces (the unit box when empty).
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// The lights as given (before exposure).
    pub fn lights(&self) -> &[Light] {
        &self.lights
    }

    /// The lights as they shine: scaled by the exposure.
    pub fn exposed_lights(&self) -> &[Light] {
        &self.shader.lights
    }

    /// The exposure in force (`None`: 0 EV).
    pub fn exposure(&self) -> Option<Exposure> {
        self.exposure
    }

    /// The prepared volume instances.
    pub fn media(&self) -> &[VolumeMedium] {
        &self.world.media
    }

    /// The ray-marching step in world units (the setting, or the Nyquist default).
    pub fn march_step(&self) -> f32 {
        self.march.step
    }

    /// Statistics so far.
    pub fn stats(&self) -> &RenderStats {
        &self.stats
    }

    /// Samples per pixel accumulated so far (every pixel has at least this many).
    pub fn samples_done(&self) -> u32 {
        self.stats.spp
    }

    /// A handle that cancels passes from another thread.
    pub fn abort_handle(&self) -> AbortHandle {
        AbortHandle(self.abort.clone())
    }

    /// Looks through `camera` from now on. Rebuilds nothing; restarts accumulation.
    pub fn set_camera(&mut self, camera: Camera) -> Result<(), RenderError> {
        camera.validate()?;
        self.camera = camera;
        self.rays = camera.rays(self.settings.width, self.settings.height);
        self.reset();
        Ok(())
    }

    /// Lights the scene with `lights` (none: unshaded emission), under the exposure
    /// in force (`Auto` is recomputed for them). Restarts accumulation.
    pub fn set_lights(&mut self, lights: Vec<Light>) -> Result<(), RenderError> {
        self.shader.lights = setup::exposed_lights(&lights, self.exposure, &self.bounds)?;
        self.lights = lights;
        self.reset();
        Ok(())
    }

    /// Sets the exposure of the lights (SPEC section 3; `None`: 0 EV). Restarts
    /// accumulation.
    pub fn set_exposure(&mut self, exposure: Option<Exposure>) -> Result<(), RenderError> {
        if let Some(e) = exposure {
            e.validate().map_err(SettingsError::from)?;
        }
        self.shader.lights = setup::exposed_lights(&self.lights, exposure, &self.bounds)?;
        self.exposure = exposure;
        self.settings.exposure = exposure;
        self.reset();
        Ok(())
    }

    /// Sets the ambient term of the shading with lights. Restarts accumulation.
    pub fn set_ambient(&mut self, ambient: f32) -> Result<(), RenderError> {
        if !(ambient.is_finite() && ambient >= 0.0) {
            return Err(SettingsError::Ambient(ambient).into());
        }
        self.shader.ambient = ambient;
        self.settings.ambient = Some(ambient);
        self.reset();
        Ok(())
    }

    /// Sets the background colour. Restarts accumulation.
    pub fn set_background(&mut self, background: Vec3) -> Result<(), RenderError> {
        if !background.is_finite() {
            return Err(SettingsError::Background.into());
        }
        self.background = background;
        self.settings.background = Some(background);
        self.reset();
        Ok(())
    }

    /// Switches the method. Rebuilds nothing (every majorant kind is kept); restarts
    /// accumulation. A ray marcher whose step would take unbounded time across the
    /// scene is an error.
    pub fn set_method(&mut self, method: Method) -> Result<(), RenderError> {
        setup::check_march_step(method, self.march.step, &self.bounds)?;
        self.settings.method = method;
        self.march.blend = method.blend();
        self.reset();
        Ok(())
    }

    /// Turns shadow rays on or off. Restarts accumulation.
    pub fn set_shadows(&mut self, shadows: bool) {
        self.settings.shadows = shadows;
        self.shader.shadows = shadows;
        self.reset();
    }

    /// Chooses the shadow-ray estimator. Restarts accumulation.
    pub fn set_shadow_estimator(&mut self, estimator: ShadowEstimator) {
        self.settings.shadow_estimator = estimator;
        self.reset();
    }

    /// Turns gradient (Blinn–Phong) shading on or off. Restarts accumulation.
    pub fn set_gradient_shading(&mut self, on: bool) {
        self.settings.gradient_shading = on;
        self.shader.gradient = on;
        self.reset();
    }

    /// Renders `width × height` pixels from now on (the camera's vertical field of view
    /// stays; the horizontal one follows the aspect). Restarts accumulation.
    pub fn resize(&mut self, width: u32, height: u32) -> Result<(), RenderError> {
        let settings = RenderSettings {
            width,
            height,
            ..self.settings.clone()
        };
        settings.validate()?;
        let slots = self.world.media.iter().map(|m| m.num_channels()).max();
        // Free the old sums before allocating the new ones.
        self.accum = Accum::default();
        self.accum = Accum::new(
            width as usize,
            height as usize,
            settings.aovs,
            slots.unwrap_or(0),
        )?;
        self.settings = settings;
        self.rays = self.camera.rays(width, height);
        self.reset();
        Ok(())
    }

    /// The transfer functions of instance `instance`, one per channel (as given, with
    /// defaults filled in).
    pub fn transfer_functions(&self, instance: usize) -> Option<&[TransferFunction]> {
        self.world
            .media
            .get(instance)
            .map(|m| m.transfer_function_sources())
    }

    /// Replaces the transfer functions of instance `instance` (channels past the end of
    /// `tfs` get the built-in colour map of their index), recomputing its majorants
    /// from the cached macrocell ranges, and restarts accumulation.
    pub fn set_transfer_functions(
        &mut self,
        instance: usize,
        tfs: &[TransferFunction],
    ) -> Result<(), RenderError> {
        let count = self.world.media.len();
        let medium = self
            .world
            .media
            .get_mut(instance)
            .ok_or(RenderError::NoInstance { instance, count })?;
        let tfs = setup::complete_tfs(instance, medium.num_channels(), tfs)?;
        self.pool
            .install(|| medium.set_transfer_functions(&tfs))
            .map_err(|source| RenderError::Medium { instance, source })?;
        self.reset();
        Ok(())
    }

    /// Replaces the transfer function of one channel of instance `instance`, keeping
    /// the others, and restarts accumulation.
    pub fn set_transfer_function(
        &mut self,
        instance: usize,
        channel: usize,
        tf: TransferFunction,
    ) -> Result<(), RenderError> {
        let count = self.world.media.len();
        let medium = self
            .world
            .media
            .get(instance)
            .ok_or(RenderError::NoInstance { instance, count })?;
        let mut tfs = medium.transfer_function_sources().to_vec();
        let channels = tfs.len();
        *tfs.get_mut(channel).ok_or(RenderError::NoChannel {
            instance,
            channel,
            channels,
        })? = tf;
        self.set_transfer_functions(instance, &tfs)
    }

    /// Discards the accumulated samples and the counters that describe them. Costs
    /// nothing per pixel: each band's next sample overwrites its sums.
    pub fn reset(&mut self) {
        self.accum.restart();
        self.stats.spp = 0;
        self.stats.render_seconds = 0.0;
        self.stats.density_samples = 0;
        self.stats.null_collisions = 0;
    }

    /// Accumulates samples until `settings.spp` per pixel are done.
    pub fn render(&mut self) -> PassOutcome {
        let missing = self.settings.spp.saturating_sub(self.stats.spp);
        self.render_pass(missing)
    }

    /// Adds `samples` samples to every pixel (more to bands an aborted pass left
    /// behind). Sample `s` of a pixel always uses the same random numbers, so any split
    /// into passes gives the same image.
    pub fn render_pass(&mut self, samples: u32) -> PassOutcome {
        self.render_pass_of(SampleSet::ALL, samples)
    }

    /// [`render_pass`](Self::render_pass) taking only the samples of `set`: the `k`-th
    /// sample a pixel accumulates is sample `set.index(k)` of a single-process render
    /// (same random stream), so renderers taking [`SampleSet::strided`] shares
    /// accumulate, between them, exactly the samples of one (see [`PixelSums`]).
    /// [`samples_done`](Self::samples_done) counts the samples of the set.
    pub fn render_pass_of(&mut self, set: SampleSet, samples: u32) -> PassOutcome {
        let start = Instant::now();
        let target = self.stats.spp.saturating_add(samples);
        let mut accum = std::mem::take(&mut self.accum);
        let this = &*self;
        // Samples whose rays cannot reach a volume are the background, untraced (the
        // trackers' misses draw nothing after the jitter: the same image).
        let footprint = match self.settings.method.technique() {
            Technique::Track(_) => footprint::Footprint::new(
                &self.world,
                &self.rays,
                self.settings.width,
                self.settings.height,
            ),
            Technique::March => None,
        };
        let miss = this.background_sample();
        let covers = |px, py| footprint.as_ref().is_none_or(|f| f.covers(px, py));
        let packet = |lanes: &[[u32; 3]; LANES],
                      out: &mut [SampleResult; LANES],
                      counters: &mut Counters| {
            if lanes.iter().all(|&[px, py, _]| covers(px, py)) {
                this.sample_packet(lanes, out, counters)
            } else {
                // At the footprint's edge: the lanes one by one, as `sample` would.
                for (r, &[px, py, s]) in out.iter_mut().zip(lanes) {
                    *r = if covers(px, py) {
                        this.sample(px, py, s, counters)
                    } else {
                        miss
                    };
                }
            }
        };
        let packet: Option<&PacketFn<'_>> = this.packets_apply().then_some(&packet);
        let counters = this.pool.install(|| match &footprint {
            Some(f) => accum.add_samples(
                target,
                set,
                &this.abort,
                |px, py, s, counters| {
                    if f.covers(px, py) {
                        this.sample(px, py, s, counters)
                    } else {
                        miss
                    }
                },
                packet,
            ),
            None => accum.add_samples(
                target,
                set,
                &this.abort,
                |px, py, s, counters| this.sample(px, py, s, counters),
                packet,
            ),
        });
        self.accum = accum;
        self.stats.spp = self.accum.spp();
        self.stats.density_samples += counters.density_samples;
        self.stats.null_collisions += counters.null_collisions;
        self.stats.render_seconds += start.elapsed().as_secs_f64();
        let aborted = self.abort.swap(false, Ordering::Relaxed);
        if aborted && self.stats.spp < target {
            PassOutcome::Aborted
        } else {
            PassOutcome::Complete
        }
    }

    /// The image so far: each pixel the mean of its samples, with the extra layers
    /// the settings ask for (`depth`: mean distance to the first collision over the
    /// samples that had one, ∞ where none did; `channel`: the channel most samples
    /// collided with, −1 where none did; `samples`: density evaluations per sample).
    pub fn image(&self) -> Image {
        self.pool
            .install(|| self.accum.image(self.settings.width, self.settings.height))
    }

    /// Writes the image's RGBA means into `out`, `4 × width × height` floats, row 0 at
    /// the top, premultiplied as [`image`](Self::image): no allocation, for hosts that
    /// display every pass.
    pub fn image_into(&self, out: &mut [f32]) -> Result<(), RenderError> {
        let expected = self.pixel_count() * 4;
        if out.len() != expected {
            return Err(RenderError::BufferSize {
                expected,
                got: out.len(),
            });
        }
        self.pool.install(|| self.accum.means_into(out));
        Ok(())
    }

    /// Writes the picture as `0x00RRGGBB` words (the layout of window framebuffers such
    /// as softbuffer's), one per pixel, row 0 at the top: the RGB estimate clamped to
    /// `[0, 1]` and rounded to 8 bits as PNG output is (SPEC section 6), over the
    /// background colour. `scratch` must hold `4 × width × height` floats; nothing is
    /// allocated.
    pub fn display_into(&self, out: &mut [u32], scratch: &mut [f32]) -> Result<(), RenderError> {
        let expected = self.pixel_count();
        if out.len() != expected {
            return Err(RenderError::BufferSize {
                expected,
                got: out.len(),
            });
        }
        self.image_into(scratch)?;
        let q = |v: f32| mdwt_core::image::quantise(v) as u32;
        // Pixels per task: enough that a task costs more than its scheduling.
        const CHUNK: usize = 1 << 14;
        self.pool.install(|| {
            out.par_chunks_mut(CHUNK)
                .zip(scratch.par_chunks(4 * CHUNK))
                .for_each(|(out, rgba)| {
                    for (o, p) in out.iter_mut().zip(rgba.chunks_exact(4)) {
                        *o = (q(p[0]) << 16) | (q(p[1]) << 8) | q(p[2]);
                    }
                });
        });
        Ok(())
    }

    fn pixel_count(&self) -> usize {
        self.settings.width as usize * self.settings.height as usize
    }

    /// Per-pixel mean and standard error of the mean of each RGBA component.
    pub fn pixel_statistics(&self, x: u32, y: u32) -> ([f64; 4], [f64; 4]) {
        let pixel = y as usize * self.settings.width as usize + x as usize;
        self.accum.pixel_statistics(pixel)
    }

    /// What a sample whose ray meets nothing is: the background, transparent.
    fn background_sample(&self) -> SampleResult {
        let b = self.background;
        SampleResult {
            rgba: [b.x, b.y, b.z, 0.0],
            hit: None,
            depth: None,
            density_samples: 0,
        }
    }

    /// Traces sample `s` of pixel `(px, py)`: a pure function of scene, settings, seed
    /// and these three numbers.
    pub fn trace_sample(&self, px: u32, py: u32, s: u32) -> SampleResult {
        self.sample(px, py, s, &mut Counters::default())
    }
}
