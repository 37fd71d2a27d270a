//! One image from several processes (SPEC section 9), whatever carries the messages:
//! the integrator defines what is exchanged, the host (the `mdwt` command, over MPI)
//! carries it through [`Collectives`].
//!
//! **Samples.** Every process holds the whole scene and renders a
//! [`SampleSet::strided`] share of every pixel's samples
//! ([`Renderer::render_pass_of`]); [`Renderer::sums`] are then reduced element-wise
//! and installed in one process with [`Renderer::set_sums`]. Sample `s` of a pixel
//! uses the same random stream in every process layout, so the image is the
//! single-process image up to the order of the per-pixel additions.
//!
//! **Bricks.** Every process holds one [`brick`](crate::brick) of each volume and the
//! replicated surfaces, lights and camera ([`BrickRenderer`]). One pass is one sample
//! of every pixel, in three phases over chunks of rows:
//! 1. every process traces every camera ray (same jitter stream everywhere) to the
//!    nearest surface and tracks it through its bricks, each brick with its own random
//!    stream, keeping its nearest real collision; the key `(t, rank)` of it (`t`'s bits
//!    above the rank, so integer order is `t` order) is min-reduced over processes
//!    ([`Collectives::all_min`]): the winner is the first collision of the summed
//!    density;
//! 2. from the chosen point (the collision, else the surface hit) every process
//!    estimates each light's transmittance through its bricks, again with streams of
//!    its own, and the estimates are multiplied over processes
//!    ([`Collectives::all_product`]);
//! 3. the process that won the sample (process 0 for surfaces and background) shades
//!    it exactly as one process would and accumulates it; the others accumulate an
//!    empty share (zero colour, their own density evaluations). The sums of all
//!    processes then merge as [`SumsMerge::Shares`].
//!
//! **Why this is unbiased.** The bricks tile the volume without overlap and each
//! samples exactly as the volume does inside its core, so `σ(t) = Σ_b σ_b(t)`. With
//! independent streams, brick `b`'s first real collision is a free flight of the
//! density `σ_b` alone; the minimum of independent first-arrival times of point
//! processes of rates `σ_b` is the first arrival of the superposed process of rate
//! `Σ_b σ_b = σ`, and it comes from brick `b` with probability `σ_b(t)/σ(t)`: exactly
//! the distribution of the first collision (and, within the brick, of its channel) in
//! the whole volume. This is the N-DDA argument of SPEC section 4 (channels tracked
//! independently, nearest wins) applied across space instead of across channels. For
//! shadow rays, `T = Π_b T_b` and the product of independent unbiased estimates is an
//! unbiased estimate of the product. Only the random numbers differ from a single
//! process, not what they estimate.

use super::accumulate::Accum;
use super::{PixelSums, Renderer, SampleResult, SumsError, setup};
use crate::brick::brick_seed;
use crate::error::RenderError;
use crate::medium::VolumeMedium;
use crate::settings::{RenderSettings, Technique};
use crate::shade::ShadowRay;
use crate::trackers::{Hit, Tracker};
use crate::tracking::Counters;
use crate::transmittance;
use crate::world::World;
use glam::Vec3;
use mdwt_core::{Aabb, Camera, Ray, Rng, Scene};
use rayon::prelude::*;
use std::time::Instant;

/// Collective operations over the processes of one render, as a transport provides
/// them (MPI's `MPI_Allreduce` with `MPI_MIN` and `MPI_PROD`, say). Every process calls
/// them in the same order with slices of the same length; each returns when every
/// process has contributed, with the result in place on every process.
pub trait Collectives {
    /// This process's index, `0..ranks()`.
    fn rank(&self) -> usize;
    /// Number of processes.
    fn ranks(&self) -> usize;
    /// Element-wise minimum over all processes, in place.
    fn all_min(&self, values: &mut [u64]);
    /// Element-wise product over all processes, in place.
    fn all_product(&self, values: &mut [f32]);
}

/// Why a render split across processes cannot go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DistributedError {
    /// Bricks are tracked, not marched.
    #[error(
        "--distribute bricks renders the Woodcock methods; {0} is a ray marcher, whose front-to-back compositing needs every brick's steps in order (use --distribute samples)"
    )]
    Marcher(&'static str),
    /// The sums of another process do not fit.
    #[error(transparent)]
    Sums(#[from] SumsError),
    /// Process indices that do not make sense.
    #[error("process {rank} of {ranks}")]
    Rank {
        /// This process.
        rank: usize,
        /// All of them.
        ranks: usize,
    },
}

impl Renderer {
    /// The per-pixel sums accumulated so far (to reduce with other processes').
    pub fn sums(&self) -> &PixelSums {
        &self.accum
    }

    /// Replaces the accumulation with `sums` (of this renderer's image: same size,
    /// layers and channel slots), e.g. the sums of every process merged, so that
    /// [`image`](Self::image), [`pixel_statistics`](Self::pixel_statistics) and
    /// [`samples_done`](Self::samples_done) describe them.
    pub fn set_sums(&mut self, sums: PixelSums) -> Result<(), RenderError> {
        self.accum
            .same_shape(&sums)
            .map_err(DistributedError::from)?;
        self.accum = sums;
        self.stats.spp = self.accum.spp();
        Ok(())
    }
}

/// One brick of one volume instance as a process holds it.
#[derive(Debug)]
pub struct BrickMedium {
    /// The instance of the whole scene it is a brick of.
    pub instance: usize,
    /// Its index among all bricks of the scene (instance `i`'s brick of process `r`
    /// of `P` is `i·P + r`): its random streams are seeded from it.
    pub id: u64,
    /// The medium (from [`brick_medium`](crate::brick::brick_medium)).
    pub medium: VolumeMedium,
}

/// Samples traced per round of reductions: bounds the per-sample arrays (keys,
/// collisions, transmittances) at a few tens of MiB whatever the image size.
const CHUNK_SAMPLES: usize = 1 << 18;

/// One process's part of a `bricks` render: a [`Renderer`] whose media are this
/// process's bricks, whose surfaces, lights and camera are the whole scene's.
pub struct BrickRenderer {
    renderer: Renderer,
    /// `(instance, brick id)` of each medium of the renderer's world.
    bricks: Vec<(usize, u64)>,
    rank: usize,
}

impl BrickRenderer {
    /// Prepares process `rank`'s part: `scene` gives the surfaces, lights, camera and
    /// render settings (its volume instances are ignored: `bricks` replace them),
    /// `volume_bounds` the world bounds of the whole volumes (for the default framing
    /// and automatic exposure, which must be the whole scene's on every process), and
    /// `channel_slots` the most channels of any whole instance (the channel layer's
    /// shape, the same everywhere). Ray marchers are refused.
    pub fn new(
        scene: &Scene,
        volume_bounds: Aabb,
        bricks: Vec<BrickMedium>,
        channel_slots: usize,
        settings: RenderSettings,
        rank: usize,
    ) -> Result<Self, RenderError> {
        if settings.method.technique() == Technique::March {
            return Err(DistributedError::Marcher(settings.method.name()).into());
        }
        let mut scene = scene.clone();
        scene.instances.clear();
        let bounds = scene
            .meshes
            .iter()
            .flat_map(|m| &m.positions)
            .fold(volume_bounds, |b, &p| b.grow(p));
        let bounds = Some(bounds)
            .filter(|b| !b.is_empty())
            .unwrap_or(Aabb::new(Vec3::ZERO, Vec3::ONE));
        let aspect = settings.width as f32 / settings.height as f32;
        scene
            .camera
            .get_or_insert_with(|| Camera::frame(&bounds, aspect));
        let (width, height, aovs) = (
            settings.width as usize,
            settings.height as usize,
            settings.aovs,
        );
        let mut renderer = Renderer::new(&scene, settings)?;
        let start = Instant::now();
        let meshes = std::mem::take(&mut renderer.world.meshes);
        let ids = bricks.iter().map(|b| (b.instance, b.id)).collect();
        let media: Vec<VolumeMedium> = bricks.into_iter().map(|b| b.medium).collect();
        renderer.stats.accel_bytes = media.iter().map(|m| m.accel_bytes()).sum();
        renderer.stats.macrocell_sizes = media.iter().map(|m| m.cells().size()).collect();
        renderer.world = renderer.pool.install(|| World::new(media, meshes));
        renderer.stats.bvh_seconds = renderer.world.bvh_seconds;
        renderer.stats.build_seconds += start.elapsed().as_secs_f64();
        renderer.bounds = bounds;
        renderer.shader.lights =
            setup::exposed_lights(&renderer.lights, renderer.exposure, &bounds)?;
        renderer.accum = Accum::default();
        renderer.accum = Accum::new(width, height, aovs, channel_slots)?;
        Ok(Self {
            renderer,
            bricks: ids,
            rank,
        })
    }

    /// The renderer (settings, stats, sums, image).
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// The renderer, for [`Renderer::set_sums`] and the like. Changing the scene
    /// through it (camera, lights, TFs) must happen on every process alike.
    pub fn renderer_mut(&mut self) -> &mut Renderer {
        &mut self.renderer
    }

    /// The `(instance, brick id)` of each brick this process tracks.
    pub fn bricks(&self) -> &[(usize, u64)] {
        &self.bricks
    }

    /// Adds one sample to every pixel, together with the other processes (each calls
    /// this with its own part; see the module's documentation). A pass is never cut
    /// short: every process must make the same collective calls.
    pub fn render_pass(&mut self, comm: &impl Collectives) -> Result<(), RenderError> {
        let ranks = comm.ranks();
        if comm.rank() != self.rank || self.rank >= ranks || ranks > u32::MAX as usize {
            return Err(DistributedError::Rank {
                rank: comm.rank(),
                ranks,
            }
            .into());
        }
        let start = Instant::now();
        let r = &self.renderer;
        let Technique::Track(tracker) = r.settings.method.technique() else {
            return Err(DistributedError::Marcher(r.settings.method.name()).into());
        };
        let k = r.accum.spp();
        let s = k;
        let width = r.settings.width as usize;
        let height = r.settings.height as usize;
        let band_rows = r.accum.band_rows();
        let rows_per_chunk = (CHUNK_SAMPLES / width.max(1))
            .max(1)
            .next_multiple_of(band_rows);
        let lights = if r.shader.is_unlit() || !r.shader.shadows {
            0
        } else {
            r.shader.lights.len()
        };
        let mut accum = std::mem::take(&mut self.renderer.accum);
        let this = &*self;
        let mut counters = Counters::default();
        let mut row = 0;
        while row < height {
            let rows = row..(row + rows_per_chunk).min(height);
            row = rows.end;
            let bands = accum.bands_of_rows(rows);
            let pixels = accum.pixels_of_bands(&bands);
            let n = pixels.len();
            let mut keys = vec![u64::MAX; n];
            let mut hits: Vec<Option<Hit>> = vec![None; n];
            let mut work = vec![0u64; n];
            let c = this.renderer.pool.install(|| {
                keys.par_iter_mut()
                    .zip(hits.par_iter_mut())
                    .zip(work.par_iter_mut())
                    .enumerate()
                    .map(|(i, ((key, hit), work))| {
                        let mut c = Counters::default();
                        let pixel = pixels.start + i;
                        *hit = this.track(tracker, pixel, s, &mut c);
                        *key = hit.map_or(u64::MAX, |h| key_of(h.t, this.rank));
                        *work = c.density_samples;
                        c
                    })
                    .reduce(Counters::default, add_counters)
            });
            counters = add_counters(counters, c);
            comm.all_min(&mut keys);
            let mut v = vec![1.0f32; n * lights];
            if lights > 0 {
                let c = this.renderer.pool.install(|| {
                    v.par_chunks_mut(lights)
                        .zip(work.par_iter_mut())
                        .enumerate()
                        .map(|(i, (v, work))| {
                            let mut c = Counters::default();
                            this.transmittances(pixels.start + i, s, keys[i], v, &mut c);
                            *work += c.density_samples;
                            c
                        })
                        .reduce(Counters::default, add_counters)
                });
                counters = add_counters(counters, c);
                comm.all_product(&mut v);
            }
            this.renderer.pool.install(|| {
                accum.add_round(bands, k, |pixel| {
                    let i = pixel - pixels.start;
                    this.shade(
                        pixel,
                        s,
                        keys[i],
                        hits[i],
                        &v[i * lights..(i + 1) * lights],
                        work[i],
                    )
                })
            });
        }
        self.renderer.accum = accum;
        let stats = &mut self.renderer.stats;
        stats.spp = self.renderer.accum.spp();
        stats.density_samples += counters.density_samples;
        stats.null_collisions += counters.null_collisions;
        stats.render_seconds += start.elapsed().as_secs_f64();
        Ok(())
    }

    /// The camera ray of sample `s` of `pixel`, as a single process traces it.
    fn camera_ray(&self, pixel: usize, s: u32) -> Ray {
        let r = &self.renderer;
        let width = r.settings.width as usize;
        let (px, py) = ((pixel % width) as f32, (pixel / width) as f32);
        let mut rng = Rng::for_sample(r.settings.seed, pixel as u64, s as u64);
        let (jx, jy) = if r.settings.jitter {
            (rng.next_f32(), rng.next_f32())
        } else {
            (0.5, 0.5)
        };
        r.rays.ray(px + jx, py + jy)
    }

    /// The camera ray of a sample and the nearest surface along it.
    fn camera(&self, pixel: usize, s: u32) -> (Ray, Option<mdwt_accel::SurfaceHit>) {
        let ray = self.camera_ray(pixel, s);
        let surface = self.renderer.world.nearest_surface(&ray, f32::INFINITY);
        (ray, surface)
    }

    /// Phase 1: the nearest real collision in this process's bricks before the nearest
    /// surface, each brick tracked with its own stream.
    fn track(&self, tracker: Tracker, pixel: usize, s: u32, c: &mut Counters) -> Option<Hit> {
        let (ray, surface) = self.camera(pixel, s);
        let mut t_max = surface.map_or(f32::INFINITY, |h| h.t);
        let seed = self.renderer.settings.seed;
        let mut best = None;
        for (i, medium) in self.renderer.world.media.iter().enumerate() {
            let Some(r) = medium.ray(&ray, 0.0, t_max) else {
                continue;
            };
            let id = self.bricks[i].1;
            let mut rng = Rng::for_sample(brick_seed(seed, id, 0), pixel as u64, s as u64);
            if let Some(h) = tracker.first_collision(&r, i, &mut rng, c) {
                t_max = h.t;
                best = Some(h);
            }
        }
        best
    }

    /// The point a sample is shaded at: its collision (`key`), else its surface hit.
    fn shading_point(&self, pixel: usize, s: u32, key: u64) -> Option<Vec3> {
        let (ray, surface) = self.camera(pixel, s);
        match key {
            u64::MAX => surface.map(|h| ray.at(h.t)),
            k => Some(ray.at(f32::from_bits((k >> 32) as u32))),
        }
    }

    /// Phase 2: per light, the transmittance from the shading point through this
    /// process's bricks (surfaces are the sample owner's part), each brick with its own
    /// stream per light.
    fn transmittances(&self, pixel: usize, s: u32, key: u64, v: &mut [f32], c: &mut Counters) {
        let Some(p) = self.shading_point(pixel, s, key) else {
            return;
        };
        let r = &self.renderer;
        let (blend, estimator) = (r.settings.method.blend(), r.settings.shadow_estimator);
        for (l, (light, v)) in r.shader.lights.iter().zip(v.iter_mut()).enumerate() {
            let ls = light.sample(p);
            let shadow = Ray::new(p, ls.to_light);
            let mut tr = 1.0f32;
            for (i, medium) in r.world.media.iter().enumerate() {
                if tr == 0.0 {
                    break;
                }
                let Some(mr) = medium.ray(&shadow, 0.0, ls.distance) else {
                    continue;
                };
                let seed = brick_seed(r.settings.seed, self.bricks[i].1, 1 + l as u64);
                let mut rng = Rng::for_sample(seed, pixel as u64, s as u64);
                tr *= transmittance::through(estimator, &mr, blend, 1.0, &mut rng, c);
            }
            *v = tr;
        }
    }

    /// Phase 3: this process's share of a sample: all of it where it won the sample
    /// (shaded as a single process shades, with the reduced transmittances `v`),
    /// nothing but its own work elsewhere.
    fn shade(
        &self,
        pixel: usize,
        s: u32,
        key: u64,
        hit: Option<Hit>,
        v: &[f32],
        work: u64,
    ) -> SampleResult {
        let owner = match key {
            u64::MAX => 0,
            k => (k & 0xffff_ffff) as usize,
        };
        let empty = SampleResult {
            rgba: [0.0; 4],
            hit: None,
            depth: None,
            density_samples: work,
        };
        if owner != self.rank {
            return empty;
        }
        let r = &self.renderer;
        let (ray, surface) = self.camera(pixel, s);
        let world = &r.world;
        let visibility = |shadow: &ShadowRay| {
            if world.surface_blocks(&shadow.surface, shadow.surface_t_max) {
                0.0
            } else {
                v.get(shadow.light).copied().unwrap_or(1.0)
            }
        };
        let hit = hit.filter(|_| key != u64::MAX);
        let (rgba, depth) = match (hit, surface) {
            (Some(h), _) => {
                let c = h.color * r.shader.at_collision(world, &h, &ray, visibility);
                ([c.x, c.y, c.z, 1.0], Some(h.t))
            }
            (None, Some(sh)) => {
                let c = r.shader.at_surface(world, &sh, &ray, visibility);
                ([c.x, c.y, c.z, 1.0], Some(sh.t))
            }
            (None, None) => {
                let b = r.background;
                ([b.x, b.y, b.z, 0.0], None)
            }
        };
        SampleResult {
            rgba,
            hit,
            depth,
            density_samples: work,
        }
    }
}

/// The min-reduction key of a collision at `t` found by process `rank`: `t`'s bits
/// (ordered as `t` for `t ≥ 0`) above the rank, which breaks ties.
fn key_of(t: f32, rank: usize) -> u64 {
    let bits = if t > 0.0 { t.to_bits() } else { 0 };
    ((bits as u64) << 32) | rank as u64
}

fn add_counters(a: Counters, b: Counters) -> Counters {
    Counters {
        density_samples: a.density_samples + b.density_samples,
        null_collisions: a.null_collisions + b.null_collisions,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_order_as_distances_then_ranks() {
        assert!(key_of(0.5, 3) < key_of(0.75, 0));
        assert!(key_of(2.0, 0) < key_of(2.0, 1));
        assert!(key_of(1e-30, 7) < key_of(1e30, 0));
        assert_eq!(key_of(-0.0, 2), 2);
        assert_eq!(f32::from_bits((key_of(3.25, 5) >> 32) as u32), 3.25);
        assert!(key_of(f32::MAX, 9) < u64::MAX);
    }
}
