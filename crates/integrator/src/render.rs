//! The renderer: scene preparation, progressive accumulation, parallel tiles.

use crate::error::RenderError;
use crate::medium::{MAX_CHANNELS, VolumeMedium};
use crate::methods::{Hit, Walk, track};
use crate::settings::RenderSettings;
use crate::track::Counters;
use glam::Vec3;
use mdwt_accel::MacrocellGrid;
use mdwt_core::camera::CameraRays;
use mdwt_core::{Camera, Image, Ray, Rng, Scene, TransferFunction, colormap};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// Rows of pixels one parallel task renders: small enough to balance two cores on a
/// small image, large enough that task overhead vanishes.
const BAND_ROWS: usize = 4;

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
    /// Density evaluations (one channel's fetch and TF lookup each).
    pub density_samples: u64,
    /// Tentative collisions rejected as null.
    pub null_collisions: u64,
    /// Bytes of macrocell ranges and majorants over all instances (shared grids once).
    pub accel_bytes: usize,
}

/// One camera sample's outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleResult {
    /// RGBA: shaded colour at the collision (or background) and 1 (or 0).
    pub rgba: [f32; 4],
    /// The first real collision, if any.
    pub hit: Option<Hit>,
}

/// Renders one scene progressively. Create it once per scene and settings; call
/// [`render`](Self::render) for a still or [`render_pass`](Self::render_pass) for
/// progressive display, then read [`image`](Self::image).
pub struct Renderer {
    media: Vec<VolumeMedium>,
    rays: CameraRays,
    camera: Camera,
    settings: RenderSettings,
    background: Vec3,
    unit_distance: f32,
    /// Per pixel: sums of RGBA and of RGBA², in f64 so thousands of samples lose nothing.
    accum: Vec<[f64; 8]>,
    stats: RenderStats,
    pool: rayon::ThreadPool,
}

impl Renderer {
    /// Prepares `scene` for rendering with `settings`: validates them, builds the
    /// macrocell ranges (once per distinct volume and macrocell size) and majorants in
    /// parallel. Channels without a transfer function get a built-in colour map.
    pub fn new(scene: &Scene, settings: RenderSettings) -> Result<Self, RenderError> {
        settings.validate().map_err(RenderError::Settings)?;
        let threads = settings.threads.unwrap_or_else(rayon::current_num_threads);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| RenderError::Threads {
                threads,
                message: e.to_string(),
            })?;
        let unit_distance = settings
            .unit_distance
            .or(scene.unit_distance)
            .unwrap_or(1.0);
        let background = settings
            .background
            .or(scene.background)
            .unwrap_or(Vec3::ZERO);
        let aspect = settings.width as f32 / settings.height as f32;
        let camera = scene
            .camera
            .unwrap_or_else(|| Camera::frame(&scene.bounds(), aspect));
        camera.validate()?;

        let start = Instant::now();
        let mut shared: HashMap<(usize, u32), Arc<MacrocellGrid>> = HashMap::new();
        let mut media = Vec::with_capacity(scene.instances.len());
        let mut accel_bytes = 0;
        for (i, inst) in scene.instances.iter().enumerate() {
            let channels = inst.volume.num_channels();
            if channels > MAX_CHANNELS {
                return Err(RenderError::TooManyChannels {
                    instance: i,
                    channels,
                    max: MAX_CHANNELS,
                });
            }
            let tfs = complete_tfs(i, channels, &inst.transfer_functions)?;
            let size = inst
                .macrocell_size
                .unwrap_or(settings.macrocell_size)
                .max(1);
            let key = (Arc::as_ptr(&inst.volume) as usize, size);
            let cells = match shared.get(&key) {
                Some(c) => c.clone(),
                None => {
                    let c = Arc::new(pool.install(|| MacrocellGrid::build(&inst.volume, size)));
                    accel_bytes += c.bytes();
                    shared.insert(key, c.clone());
                    c
                }
            };
            let medium = pool.install(|| {
                VolumeMedium::with_cells(
                    inst.volume.clone(),
                    inst.transform,
                    &tfs,
                    unit_distance,
                    cells,
                )
            });
            accel_bytes += medium.majorants().bytes();
            media.push(medium);
        }
        let stats = RenderStats {
            threads,
            build_seconds: start.elapsed().as_secs_f64(),
            accel_bytes,
            ..Default::default()
        };
        let pixels = settings.width as usize * settings.height as usize;
        Ok(Self {
            rays: camera.rays(settings.width, settings.height),
            camera,
            media,
            background,
            unit_distance,
            accum: vec![[0.0; 8]; pixels],
            stats,
            pool,
            settings,
        })
    }

    /// The settings in force.
    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    /// The camera in use (the scene's, or the default framing).
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The prepared volume instances.
    pub fn media(&self) -> &[VolumeMedium] {
        &self.media
    }

    /// Statistics so far.
    pub fn stats(&self) -> &RenderStats {
        &self.stats
    }

    /// Samples per pixel accumulated so far.
    pub fn samples_done(&self) -> u32 {
        self.stats.spp
    }

    /// Replaces the transfer functions of instance `instance`, recomputing its
    /// majorants from the cached macrocell ranges, and restarts accumulation.
    pub fn set_transfer_functions(
        &mut self,
        instance: usize,
        tfs: &[TransferFunction],
    ) -> Result<(), RenderError> {
        let medium = &mut self.media[instance];
        let tfs = complete_tfs(instance, medium.num_channels(), tfs)?;
        let unit = self.unit_distance;
        self.pool
            .install(|| medium.set_transfer_functions(&tfs, unit));
        self.reset();
        Ok(())
    }

    /// Discards the accumulated samples and the counters that describe them.
    pub fn reset(&mut self) {
        self.accum.iter_mut().for_each(|a| *a = [0.0; 8]);
        self.stats.spp = 0;
        self.stats.render_seconds = 0.0;
        self.stats.density_samples = 0;
        self.stats.null_collisions = 0;
    }

    /// Accumulates samples until `settings.spp` per pixel are done.
    pub fn render(&mut self) {
        let missing = self.settings.spp.saturating_sub(self.stats.spp);
        self.render_pass(missing);
    }

    /// Adds `samples` samples to every pixel. Sample `s` of a pixel always uses the
    /// same random numbers, so any split into passes gives the same image.
    pub fn render_pass(&mut self, samples: u32) {
        if samples == 0 {
            return;
        }
        let start = Instant::now();
        let (s0, s1) = (self.stats.spp, self.stats.spp + samples);
        let width = self.settings.width as usize;
        let mut accum = std::mem::take(&mut self.accum);
        let (density, nulls) = (AtomicU64::new(0), AtomicU64::new(0));
        let this = &*self;
        this.pool.install(|| {
            accum
                .par_chunks_mut(width * BAND_ROWS)
                .enumerate()
                .for_each(|(band, rows)| {
                    let mut counters = Counters::default();
                    for (i, acc) in rows.iter_mut().enumerate() {
                        let pixel = band * width * BAND_ROWS + i;
                        let (px, py) = ((pixel % width) as u32, (pixel / width) as u32);
                        for s in s0..s1 {
                            let rgba = this.sample(px, py, s, &mut counters).rgba;
                            for c in 0..4 {
                                let v = rgba[c] as f64;
                                acc[c] += v;
                                acc[4 + c] += v * v;
                            }
                        }
                    }
                    density.fetch_add(counters.density_samples, Ordering::Relaxed);
                    nulls.fetch_add(counters.null_collisions, Ordering::Relaxed);
                });
        });
        self.accum = accum;
        self.stats.spp = s1;
        self.stats.density_samples += density.into_inner();
        self.stats.null_collisions += nulls.into_inner();
        self.stats.render_seconds += start.elapsed().as_secs_f64();
    }

    /// The image so far: each pixel the mean of its samples.
    pub fn image(&self) -> Image {
        let mut im = Image::new(self.settings.width, self.settings.height);
        let inv = 1.0 / self.stats.spp.max(1) as f64;
        for (p, a) in im.pixels.iter_mut().zip(&self.accum) {
            *p = std::array::from_fn(|c| (a[c] * inv) as f32);
        }
        im
    }

    /// Per-pixel mean and standard error of the mean of each RGBA component.
    pub fn pixel_statistics(&self, x: u32, y: u32) -> ([f64; 4], [f64; 4]) {
        let a = &self.accum[(y * self.settings.width + x) as usize];
        let n = self.stats.spp.max(1) as f64;
        let mean: [f64; 4] = std::array::from_fn(|c| a[c] / n);
        let se = std::array::from_fn(|c| {
            let var = (a[4 + c] / n - mean[c] * mean[c]).max(0.0) * n / (n - 1.0).max(1.0);
            (var / n).sqrt()
        });
        (mean, se)
    }

    /// Traces sample `s` of pixel `(px, py)`: a pure function of scene, settings, seed
    /// and these three numbers.
    pub fn trace_sample(&self, px: u32, py: u32, s: u32) -> SampleResult {
        self.sample(px, py, s, &mut Counters::default())
    }

    #[inline]
    fn sample(&self, px: u32, py: u32, s: u32, counters: &mut Counters) -> SampleResult {
        let pixel = py as u64 * self.settings.width as u64 + px as u64;
        let mut rng = Rng::for_sample(self.settings.seed, pixel, s as u64);
        let (jx, jy) = if self.settings.jitter {
            (rng.next_f32(), rng.next_f32())
        } else {
            (0.5, 0.5)
        };
        let ray = self.rays.ray(px as f32 + jx, py as f32 + jy);
        let hit = self.first_collision(&ray, &mut rng, counters);
        let rgba = match hit {
            Some(h) => [h.color.x, h.color.y, h.color.z, 1.0],
            None => [self.background.x, self.background.y, self.background.z, 0.0],
        };
        SampleResult { rgba, hit }
    }

    /// The first real collision along a world ray over all instances: each instance
    /// runs the method on its own interval, clipped to the best collision so far, so
    /// the result is the nearest of the per-instance first collisions.
    fn first_collision(&self, ray: &Ray, rng: &mut Rng, counters: &mut Counters) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut t_best = f32::INFINITY;
        for medium in &self.media {
            let g = medium.grid_ray(ray);
            let Some((t0, t1)) = medium.interval(&g, 0.0, t_best) else {
                continue;
            };
            let walk = Walk {
                ray: &g,
                t0,
                t1,
                rng: &mut *rng,
                counters: &mut *counters,
            };
            if let Some(h) = track(self.settings.method, medium, walk) {
                t_best = h.t;
                best = Some(h);
            }
        }
        best
    }
}

/// Checks the given TFs and fills channels without one with distinct colour maps.
fn complete_tfs(
    instance: usize,
    channels: usize,
    given: &[TransferFunction],
) -> Result<Vec<TransferFunction>, RenderError> {
    if given.len() > channels {
        return Err(RenderError::TooManyTfs {
            instance,
            tfs: given.len(),
            channels,
        });
    }
    for (channel, tf) in given.iter().enumerate() {
        tf.validate()
            .map_err(|source| RenderError::TransferFunction {
                instance,
                channel,
                source,
            })?;
    }
    Ok((0..channels)
        .map(|c| {
            given
                .get(c)
                .cloned()
                .unwrap_or_else(|| colormap::default_for_channel(c))
        })
        .collect())
}
