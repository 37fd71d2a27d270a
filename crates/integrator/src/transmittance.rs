//! Unbiased estimates of the transmittance through one instance (the `V_l` of SPEC
//! section 4), over the majorant of the blended medium the method estimates.

use crate::medium::MediumRay;
use crate::settings::{Blend, ShadowEstimator};
use crate::tracking::{Counters, Event, sample_t_maj};
use mdwt_core::Rng;

/// Below this running transmittance, ratio tracking plays Russian roulette.
const ROULETTE_BELOW: f32 = 0.1;

/// The running transmittance estimate after `ray`, continuing the estimate `before` of
/// the instances already crossed (so that Russian roulette sees the whole product).
#[inline]
pub(crate) fn through(
    estimator: ShadowEstimator,
    ray: &MediumRay<'_>,
    blend: Blend,
    before: f32,
    rng: &mut Rng,
    counters: &mut Counters,
) -> f32 {
    match estimator {
        ShadowEstimator::Delta => before * delta(ray, blend, rng, counters),
        ShadowEstimator::Ratio => ratio(ray, blend, before, rng, counters),
    }
}

/// Delta tracking: 1 when the walk leaves the interval, 0 at a real collision.
fn delta(ray: &MediumRay<'_>, blend: Blend, rng: &mut Rng, counters: &mut Counters) -> f32 {
    let hit = sample_t_maj(
        ray.segments(ray.blend_of(blend), ray.t1),
        rng,
        |t, next, m, rng| {
            // The null-collision test, the threshold `ξ·m` drawn first (see `is_real`).
            let threshold = rng.next_f32() * m;
            ray.prefetch_all(next);
            if ray.blended_sigma_exceeds(blend, t, threshold, counters) {
                Event::Stop
            } else {
                counters.null_collisions += 1;
                Event::Null
            }
        },
    );
    if hit.is_some() { 0.0 } else { 1.0 }
}

/// Ratio tracking: the running product of `1 − σ/m` over the tentative collisions,
/// with Russian roulette once it is small; [`Event::Stop`] is roulette's termination.
fn ratio(
    ray: &MediumRay<'_>,
    blend: Blend,
    before: f32,
    rng: &mut Rng,
    counters: &mut Counters,
) -> f32 {
    let mut tr = before;
    let stopped = sample_t_maj(
        ray.segments(ray.blend_of(blend), ray.t1),
        rng,
        |t, next, m, rng| {
            ray.prefetch_all(next);
            // Where the fine majorant is 0 the weight is exactly 1, without a fetch.
            let s = ray.blended_sigma_unless_empty(blend, t, counters);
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
