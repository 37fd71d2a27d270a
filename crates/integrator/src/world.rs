//! All prepared volume instances of a scene, and the two queries light transport asks
//! of them: the first real collision along a ray, and the transmittance along a ray.

use crate::medium::VolumeMedium;
use crate::methods::{Hit, Walk, track};
use crate::settings::{Blend, Method, ShadowEstimator};
use crate::track::{Counters, Event, is_real, sample_segments};
use mdwt_core::{Ray, Rng};

/// Below this running transmittance, ratio tracking plays Russian roulette.
const ROULETTE_BELOW: f32 = 0.1;

/// The media of a scene, in world space.
#[derive(Clone, Debug, Default)]
pub struct World {
    /// The prepared instances.
    pub media: Vec<VolumeMedium>,
}

impl World {
    /// The first real collision along a world ray in `[0, t_max)` over all instances.
    /// Each instance runs `method` on its own interval, clipped to the best collision
    /// so far, so the result is the nearest of the per-instance first collisions: the
    /// first collision in the union of all (instance, channel) densities.
    pub fn first_collision(
        &self,
        method: Method,
        ray: &Ray,
        t_max: f32,
        rng: &mut Rng,
        counters: &mut Counters,
    ) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut t_best = t_max;
        for (i, medium) in self.media.iter().enumerate() {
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
            if let Some(h) = track(method, medium, walk) {
                t_best = h.t;
                best = Some(Hit { instance: i, ..h });
            }
        }
        best
    }

    /// An unbiased estimate of the transmittance `T(0, t_max)` of the blended medium
    /// along a world ray (SPEC section 4's `V_l` through volumes): the product over
    /// instances of per-instance estimates, by delta tracking (0 or 1) or ratio
    /// tracking (a fraction, with Russian roulette once it is small).
    pub fn transmittance(
        &self,
        blend: Blend,
        estimator: ShadowEstimator,
        ray: &Ray,
        t_max: f32,
        rng: &mut Rng,
        counters: &mut Counters,
    ) -> f32 {
        let mut tr = 1.0f32;
        for medium in &self.media {
            let g = medium.grid_ray(ray);
            let Some((t0, t1)) = medium.interval(&g, 0.0, t_max) else {
                continue;
            };
            let walk = Walk {
                ray: &g,
                t0,
                t1,
                rng: &mut *rng,
                counters: &mut *counters,
            };
            tr = match estimator {
                ShadowEstimator::Delta => tr * delta_transmittance(medium, blend, walk),
                ShadowEstimator::Ratio => ratio_transmittance(medium, blend, walk, tr),
            };
            if tr == 0.0 {
                break;
            }
        }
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
