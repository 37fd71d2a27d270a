//! Unbiased estimates of the transmittance through one instance (the `V_l` of SPEC
//! section 4).
//!
//! Delta tracking of the density blend goes channel by channel: `σ = Σ_k σ_k`, so the
//! ray is blocked when any channel has a real collision. Each channel is tracked over
//! its own majorants (one walk over the per-channel segments, as method #2 walks
//! them) and a tentative collision fetches only its own channel; tracking the summed
//! majorant meets as many tentative collisions (`Σ_k m_k` per unit length either way)
//! but fetches every channel at each. The estimate (0 or 1) has the same distribution
//! either way.
//!
//! Ratio tracking stays on the blend's own majorant. Per channel it would be as cheap
//! as delta tracking, but its variance is never lower and usually higher: the second
//! moment of a ratio-tracking estimate is `exp(−∫ 2σ − σ²/m)`, and by Cauchy–Schwarz
//! `(Σ_k σ_k)² / Σ_k m_k ≤ Σ_k σ_k² / m_k` (measured with `mdwt bench shadows`, 256²:
//! the brain's variance 0.0175 → 0.0282, the demo's 0.0299 → 0.0337).

use crate::medium::{MAX_CHANNELS, MediumRay};
use crate::settings::{Blend, ShadowEstimator};
use crate::trackers::test_channel;
use crate::tracking::{Counters, Event, sample_t_maj, track_segment};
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
    match (estimator, blend) {
        (ShadowEstimator::Delta, Blend::Density) => before * delta_per_channel(ray, rng, counters),
        (ShadowEstimator::Delta, _) => before * delta(ray, blend, rng, counters),
        (ShadowEstimator::Ratio, _) => ratio(ray, blend, before, rng, counters),
    }
}

/// Delta tracking of the density blend, channel by channel: 1 when no channel has a
/// real collision in the interval, 0 at the first one found.
fn delta_per_channel(ray: &MediumRay<'_>, rng: &mut Rng, counters: &mut Counters) -> f32 {
    let n = ray.num_channels();
    let mut tau = [0.0f32; MAX_CHANNELS];
    for t in &mut tau[..n] {
        *t = rng.exponential();
    }
    for seg in ray.segments(ray.per_channel(), ray.t1) {
        for (k, tau) in tau[..n].iter_mut().enumerate() {
            let m = seg.majorant.get(k);
            let hit = track_segment(tau, seg.t0, seg.t1, m, rng, |t, next, rng| {
                ray.prefetch(k, next);
                test_channel(ray, k, t, m, rng, counters)
            });
            if hit.is_some() {
                return 0.0;
            }
        }
    }
    1.0
}

/// One ratio-tracking factor `1 − σ/m` (`ratio` = `σ/m`) applied to the running
/// transmittance `tr`, with Russian roulette below [`ROULETTE_BELOW`];
/// [`Event::Stop`] when roulette ends the walk (the estimate is then 0).
#[inline(always)]
fn ratio_step(tr: &mut f32, ratio: f32, rng: &mut Rng, counters: &mut Counters) -> Event {
    *tr *= (1.0 - ratio).max(0.0);
    if *tr < ROULETTE_BELOW {
        // Survive with probability tr / ROULETTE_BELOW, carrying ROULETTE_BELOW: the
        // expectation stays tr.
        if *tr <= 0.0 || rng.next_f32() * ROULETTE_BELOW >= *tr {
            *tr = 0.0;
            return Event::Stop;
        }
        *tr = ROULETTE_BELOW;
    }
    counters.null_collisions += 1;
    Event::Null
}

/// Delta tracking: 1 when the walk leaves the interval, 0 at a real collision.
fn delta(ray: &MediumRay<'_>, blend: Blend, rng: &mut Rng, counters: &mut Counters) -> f32 {
    let hit = sample_t_maj(
        ray.segments(ray.blend_in_cell(blend), ray.t1),
        rng,
        |t, next, m, rng| {
            // The null-collision test, the threshold `ξ·m` drawn first (see `is_real`).
            let threshold = rng.next_f32() * m.m;
            ray.prefetch_in(next, m.cell);
            if ray.blended_sigma_exceeds_in(blend, t, m.cell, threshold, counters) {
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
        ray.segments(ray.blend_in_cell(blend), ray.t1),
        rng,
        |t, next, m, rng| {
            // A guess of the next point's cell (it is often in the same one): only a
            // hint for the prefetch.
            ray.prefetch_in(next, m.cell);
            // Channels whose majorant is 0 here are not fetched; where all are, the
            // weight is exactly 1 without a fetch.
            let s = ray.blended_sigma_in(blend, t, m.cell, counters);
            ratio_step(&mut tr, s / m.m, rng, counters)
        },
    );
    if stopped.is_some() { 0.0 } else { tr }
}
