//! Everything a ray can meet in a scene: the prepared volume instances (with a BVH over
//! their world bounds) and the opaque surfaces (with a BVH over their triangles), and
//! the queries light transport asks of them: the nearest surface, the first real
//! collision in the volumes, and the transmittance along a ray.

use crate::medium::VolumeMedium;
use crate::settings::{Blend, ShadowEstimator};
use crate::trackers::{Hit, Tracker};
use crate::tracking::Counters;
use crate::transmittance;
use mdwt_accel::bvh::{InstanceBvh, SurfaceHit, TriangleBvh};
use mdwt_core::{Mesh, Ray, Rng};
use std::cell::RefCell;

thread_local! {
    /// Per-thread list of the instances a ray overlaps, reused so that tracing
    /// allocates nothing once warmed up.
    static OVERLAPS: RefCell<Vec<(f32, f32, u32)>> = const { RefCell::new(Vec::new()) };
}

/// The media and surfaces of a scene, in world space.
#[derive(Debug)]
pub(crate) struct World {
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
        tracker: Tracker,
        ray: &Ray,
        t_max: f32,
        rng: &mut Rng,
        counters: &mut Counters,
    ) -> Option<Hit> {
        if let [medium] = self.media.as_slice() {
            // One instance (the common case) needs no BVH.
            let r = medium.ray(ray, 0.0, t_max)?;
            return tracker.first_collision(&r, 0, rng, counters);
        }
        OVERLAPS.with_borrow_mut(|overlaps| {
            self.volumes.overlaps(ray, 0.0, t_max, overlaps);
            let mut best: Option<Hit> = None;
            let mut t_best = t_max;
            for &(t_enter, _, i) in overlaps.iter() {
                if t_enter >= t_best {
                    break;
                }
                let Some(r) = self.media[i as usize].ray(ray, 0.0, t_best) else {
                    continue;
                };
                if let Some(h) = tracker.first_collision(&r, i as usize, rng, counters) {
                    t_best = h.t;
                    best = Some(h);
                }
            }
            best
        })
    }

    /// An unbiased estimate of the transmittance `T(0, t_max)` of the media along a
    /// world ray (SPEC section 4's `V_l`, surfaces aside): the product over instances of
    /// per-instance estimates of the blended medium, by delta tracking (0 or 1) or
    /// ratio tracking (a fraction, with Russian roulette once it is small).
    pub fn medium_transmittance(
        &self,
        blend: Blend,
        estimator: ShadowEstimator,
        ray: &Ray,
        t_max: f32,
        rng: &mut Rng,
        counters: &mut Counters,
    ) -> f32 {
        let mut tr = 1.0f32;
        let mut through = |medium: &VolumeMedium, tr: f32| -> f32 {
            match medium.ray(ray, 0.0, t_max) {
                Some(r) => transmittance::through(estimator, &r, blend, tr, rng, counters),
                None => tr,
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
