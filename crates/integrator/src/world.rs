//! Everything a ray can meet in a scene: the prepared volume instances (with a BVH over
//! their world bounds) and the opaque surfaces (with a BVH over their triangles), and
//! the queries light transport asks of them: the nearest surface, the first real
//! collision in the volumes, and the transmittance along a ray.

use crate::medium::VolumeMedium;
use crate::methods::{Hit, Walk, track};
use crate::settings::{Blend, Method, ShadowEstimator};
use crate::track::{Counters, Event, is_real, sample_segments};
use mdwt_accel::bvh::{InstanceBvh, SurfaceHit, TriangleBvh};
use mdwt_core::{Mesh, Ray, Rng};
use std::cell::RefCell;

/// Below this running transmittance, ratio tracking plays Russian roulette.
const ROULETTE_BELOW: f32 = 0.1;

thread_local! {
    /// Per-thread list of the instances a ray overlaps, reused so that tracing
    /// allocates nothing once warmed up.
    static OVERLAPS: RefCell<Vec<(f32, f32, u32)>> = const { RefCell::new(Vec::new()) };
}

/// The media and surfaces of a scene, in world space.
#[derive(Debug)]
pub struct World {
    /// The prepared instances.
    pub media: Vec<VolumeMedium>,
    /// The opaque surfaces.
    pub meshes: Vec<Mesh>,
    volumes: InstanceBvh,
    surfaces: TriangleBvh,
    /// Seconds spent building the two BVHs.
    pub bvh_seconds: f64,
}

impl World {
    /// A world of `media` and `meshes`, building both BVHs (in parallel, on the
    /// calling thread pool).
    pub fn new(media: Vec<VolumeMedium>, meshes: Vec<Mesh>) -> Self {
        let start = std::time::Instant::now();
        let bounds: Vec<_> = media.iter().map(|m| m.world_bounds()).collect();
        let volumes = InstanceBvh::build(&bounds);
        let surfaces = TriangleBvh::build(&meshes);
        Self {
            media,
            meshes,
            volumes,
            surfaces,
            bvh_seconds: start.elapsed().as_secs_f64(),
        }
    }

    /// The nearest surface along a world ray within `(0, t_max)`.
    #[inline]
    pub fn nearest_surface(&self, ray: &Ray, t_max: f32) -> Option<SurfaceHit> {
        if self.surfaces.is_empty() {
            return None;
        }
        self.surfaces.intersect(ray, 0.0, t_max)
    }

    /// Whether a surface blocks a world ray within `(0, t_max)`.
    #[inline]
    pub fn surface_blocks(&self, ray: &Ray, t_max: f32) -> bool {
        !self.surfaces.is_empty() && self.surfaces.occluded(ray, 0.0, t_max)
    }

    /// The first real collision along a world ray in `[0, t_max)` over all instances.
    /// Instances are visited nearest entry first; each runs `method` on its own
    /// interval clipped to the best collision so far, and the walk stops once an entry
    /// lies past it. The result is the nearest of the per-instance first collisions,
    /// which is the first collision in the union of all (instance, channel) densities.
    pub fn first_collision(
        &self,
        method: Method,
        ray: &Ray,
        t_max: f32,
        rng: &mut Rng,
        counters: &mut Counters,
    ) -> Option<Hit> {
        if let [medium] = self.media.as_slice() {
            // One instance (the common case) needs no BVH.
            return self.track_instance(0, medium, method, ray, t_max, rng, counters);
        }
        OVERLAPS.with_borrow_mut(|overlaps| {
            self.volumes.overlaps(ray, 0.0, t_max, overlaps);
            let mut best: Option<Hit> = None;
            let mut t_best = t_max;
            for &(t_enter, _, i) in overlaps.iter() {
                if t_enter >= t_best {
                    break;
                }
                let medium = &self.media[i as usize];
                if let Some(h) =
                    self.track_instance(i as usize, medium, method, ray, t_best, rng, counters)
                {
                    t_best = h.t;
                    best = Some(h);
                }
            }
            best
        })
    }

    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn track_instance(
        &self,
        i: usize,
        medium: &VolumeMedium,
        method: Method,
        ray: &Ray,
        t_max: f32,
        rng: &mut Rng,
        counters: &mut Counters,
    ) -> Option<Hit> {
        let g = medium.grid_ray(ray);
        let (t0, t1) = medium.interval(&g, 0.0, t_max)?;
        let walk = Walk {
            ray: &g,
            t0,
            t1,
            rng,
            counters,
        };
        track(method, medium, walk).map(|h| Hit { instance: i, ..h })
    }

    /// An unbiased estimate of the transmittance `T(0, t_max)` along a world ray (SPEC
    /// section 4's `V_l`): 0 when a surface blocks the ray, else the product over
    /// instances of per-instance estimates of the blended medium, by delta tracking (0
    /// or 1) or ratio tracking (a fraction, with Russian roulette once it is small).
    pub fn transmittance(
        &self,
        blend: Blend,
        estimator: ShadowEstimator,
        ray: &Ray,
        t_max: f32,
        rng: &mut Rng,
        counters: &mut Counters,
    ) -> f32 {
        if self.surface_blocks(ray, t_max) {
            return 0.0;
        }
        let mut tr = 1.0f32;
        let mut through = |medium: &VolumeMedium, tr: f32| -> f32 {
            let g = medium.grid_ray(ray);
            let Some((t0, t1)) = medium.interval(&g, 0.0, t_max) else {
                return tr;
            };
            let walk = Walk {
                ray: &g,
                t0,
                t1,
                rng: &mut *rng,
                counters: &mut *counters,
            };
            match estimator {
                ShadowEstimator::Delta => tr * delta_transmittance(medium, blend, walk),
                ShadowEstimator::Ratio => ratio_transmittance(medium, blend, walk, tr),
            }
        };
        if let [medium] = self.media.as_slice() {
            return through(medium, tr);
        }
        // Several instances: only those the BVH says the ray overlaps, in any order
        // (the estimate is a product).
        OVERLAPS.with_borrow_mut(|overlaps| {
            self.volumes.overlaps(ray, 0.0, t_max, overlaps);
            for &(_, _, i) in overlaps.iter() {
                tr = through(&self.media[i as usize], tr);
                if tr == 0.0 {
                    break;
                }
            }
        });
        tr
    }
}

/// The blended extinction at grid point `q`: the sum over channels for the density
/// blend, the max for the max and mix blends.
#[inline(always)]
pub(crate) fn blended_sigma(
    medium: &VolumeMedium,
    blend: Blend,
    q: glam::Vec3,
    counters: &mut Counters,
) -> f32 {
    let n = medium.num_channels();
    counters.density_samples += n as u64;
    match blend {
        Blend::Density => (0..n).map(|k| medium.sigma(k, q)).sum(),
        Blend::Max | Blend::Mix => (0..n).map(|k| medium.sigma(k, q)).fold(0.0, f32::max),
    }
}

/// The majorant of the blended extinction in `cell`.
#[inline(always)]
pub(crate) fn blended_majorant(medium: &VolumeMedium, blend: Blend, cell: u32) -> f32 {
    match blend {
        Blend::Density => medium.majorants().sum(cell),
        Blend::Max | Blend::Mix => medium.majorants().max(cell),
    }
}

fn delta_transmittance(medium: &VolumeMedium, blend: Blend, w: Walk<'_>) -> f32 {
    let Walk {
        ray,
        t0,
        t1,
        rng,
        counters,
    } = w;
    let hit = sample_segments(
        medium.dda(ray, t0, t1),
        |cell| blended_majorant(medium, blend, cell),
        rng,
        |t, _, m, rng| {
            let s = blended_sigma(medium, blend, ray.at(t), counters);
            is_real(s, m, rng, counters)
        },
    );
    if hit.is_some() { 0.0 } else { 1.0 }
}

/// Ratio tracking, continuing the running estimate `before` of earlier instances (so
/// Russian roulette sees the whole product); returns the new running estimate.
fn ratio_transmittance(medium: &VolumeMedium, blend: Blend, w: Walk<'_>, before: f32) -> f32 {
    let Walk {
        ray,
        t0,
        t1,
        rng,
        counters,
    } = w;
    let mut tr = before;
    let stopped = sample_segments(
        medium.dda(ray, t0, t1),
        |cell| blended_majorant(medium, blend, cell),
        rng,
        |t, _, m, rng| {
            let s = blended_sigma(medium, blend, ray.at(t), counters);
            tr *= (1.0 - s / m).max(0.0);
            if tr < ROULETTE_BELOW {
                // Survive with probability tr / ROULETTE_BELOW, carrying ROULETTE_BELOW:
                // the expectation stays tr.
                if tr <= 0.0 || rng.next_f32() * ROULETTE_BELOW >= tr {
                    tr = 0.0;
                    return Event::Stop;
                }
                tr = ROULETTE_BELOW;
            }
            counters.null_collisions += 1;
            Event::Null
        },
    );
    if stopped.is_some() { 0.0 } else { tr }
}
