//! The free-flight loop every tracker is composed of.
//!
//! Three things are kept apart, as in pbrt-v4's `SampleT_maj`:
//! 1. *segment generation*: the medium hands out majorant segments `(t0, t1,
//!    majorant)` in ray order ([`crate::medium::MediumRay::segments`]);
//! 2. *the free-flight loop* (this module): an exponential clock holds the residual
//!    optical depth `τ ~ Exp(1)` left until the next tentative collision; crossing a
//!    segment of majorant `m` and length `ℓ` consumes `m·ℓ` of it. Carrying the residual
//!    across segments instead of drawing a fresh exponential in each is equivalent by
//!    memorylessness and costs no random number per segment crossed;
//! 3. *the event callback*: at each tentative collision the caller decides what it
//!    means (null or real collision, a ratio-tracking weight, a channel choice).
//!
//! **Why push-style (callbacks).** The loop owns the clock and the segment walk, the
//! caller owns the meaning of a collision. A pull-style iterator of tentative
//! collisions would have to suspend in the middle of a segment and carry the clock and
//! the segment state between calls; with a callback the whole walk is one loop that the
//! compiler inlines and monomorphises per tracker, with no state object and no dynamic
//! dispatch in the hot path.
//!
//! **What [`Event::Stop`] means.** It ends the walk at the collision just reported:
//! for delta tracking (the camera trackers, delta shadow rays) a real collision, for
//! ratio tracking a walk whose running transmittance Russian roulette has terminated
//! (the estimate is then 0; a surviving ratio walk never stops early and runs to the end
//! of its last segment).

use crate::medium::MajorantSegment;
use mdwt_core::Rng;

/// Counters of the work a tracker did, summed into the render statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Counters {
    /// Density evaluations (volume fetch + TF lookup of one channel).
    pub density_samples: u64,
    /// Tentative collisions rejected as null.
    pub null_collisions: u64,
}

/// What a collision callback decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Event {
    /// A null collision: keep tracking.
    Null,
    /// Stop here (a real collision, or a ratio-tracking walk ended by roulette).
    Stop,
}

/// Advances a clock with residual optical depth `tau` through `[t0, t1)` under
/// majorant `m`, calling `collide(t, next)` at each tentative collision, where `next`
/// is where the following one will be if this one is null (the free path is drawn
/// before the test, so a caller can prefetch the voxels there while it evaluates
/// `t`; past `t1` it is only a guess). Returns the `t` at
/// which `collide` said [`Event::Stop`], or `None` once the clock passes `t1` (with
/// `tau` holding what is left for the next segment). A zero majorant leaves `tau`
/// untouched: nothing can collide there.
#[inline(always)]
pub(crate) fn track_segment(
    tau: &mut f32,
    t0: f32,
    t1: f32,
    m: f32,
    rng: &mut Rng,
    mut collide: impl FnMut(f32, f32, &mut Rng) -> Event,
) -> Option<f32> {
    if m <= 0.0 {
        return None;
    }
    // Crossing the segment consumes `(t1 − t0)·m` of the clock, a depth known before
    // the clock is: a segment crossed without a collision (most of them) costs the
    // clock one comparison and one subtraction, and no division.
    let depth = (t1 - t0) * m;
    if *tau >= depth {
        *tau -= depth;
        return None;
    }
    let inv_m = 1.0 / m;
    let mut t = t0;
    let mut stalled = 0u32;
    loop {
        let tc = t + *tau * inv_m;
        if tc >= t1 {
            // Rounding (first pass) or the last free path: what is left carries on.
            *tau = ((tc - t1.max(t)) * m).max(0.0);
            return None;
        }
        // A free path below half an ulp of `t` leaves `t` where it is. Now and then that
        // is just a short draw, and the next one moves on; but in a dense medium far
        // from the ray origin every draw is that short, and null collisions at one `t`
        // would go on forever. After a run of them, step to the next float instead: it
        // shortens no path by more than an ulp, and never happens in ordinary scenes
        // (whose images stay bit for bit what they were).
        if tc > t {
            t = tc;
            stalled = 0;
        } else if stalled < MAX_STALLS {
            stalled += 1;
        } else {
            t = next_up(t);
            stalled = 0;
        }
        *tau = rng.exponential();
        if collide(t, t + *tau * inv_m, rng) == Event::Stop {
            return Some(t);
        }
    }
}

/// A segment's majorant as [`sample_t_maj`] reads it: the value that sets the rate of
/// tentative collisions, and whatever else the walk hands the collision test with it.
pub(crate) trait SegmentMajorant: Copy {
    /// The majorant.
    fn value(self) -> f32;
}

impl SegmentMajorant for f32 {
    #[inline(always)]
    fn value(self) -> f32 {
        self
    }
}

/// Delta tracking of one medium over a sequence of majorant segments, the shape of
/// pbrt-v4's `SampleT_maj`: `collide` receives `(t, next, majorant, rng)` at each
/// tentative collision, `next` the following one's position as [`track_segment`]
/// gives it and `majorant` the segment's (its [`SegmentMajorant::value`] sets the
/// rate; a kind such as the medium's `InCell` also names the segment's macrocell).
/// Returns where it stopped, or `None` if the walk left the last segment.
#[inline(always)]
pub(crate) fn sample_t_maj<M: SegmentMajorant>(
    segments: impl Iterator<Item = MajorantSegment<M>>,
    rng: &mut Rng,
    mut collide: impl FnMut(f32, f32, M, &mut Rng) -> Event,
) -> Option<f32> {
    let mut tau = rng.exponential();
    for seg in segments {
        let m = seg.majorant;
        if let Some(t) = track_segment(&mut tau, seg.t0, seg.t1, m.value(), rng, |t, next, rng| {
            collide(t, next, m, rng)
        }) {
            return Some(t);
        }
    }
    None
}

/// Tentative collisions in a row at one `t` before the loop forces `t` forward: far
/// more than chance produces in an ordinary scene (each needs an optical depth drawn
/// below `m·t·2⁻²⁴`), few enough to cost nothing where every draw stalls.
const MAX_STALLS: u32 = 16;

/// The smallest float above `t ≥ 0`.
#[inline]
fn next_up(t: f32) -> f32 {
    if t == 0.0 {
        f32::from_bits(1)
    } else {
        f32::from_bits(t.to_bits() + 1)
    }
}

/// The null-collision test: a tentative collision under majorant `m` with extinction
/// `sigma` is real with probability `sigma / m`, that is when `sigma` exceeds the
/// threshold `ξ·m`. The trackers write it out with the threshold drawn first, so that
/// the medium can settle most null collisions from a fine majorant without evaluating
/// `sigma` (the same random number, the same decision); the tests use this form.
#[cfg(test)]
#[inline(always)]
pub(crate) fn is_real(sigma: f32, m: f32, rng: &mut Rng, counters: &mut Counters) -> Event {
    if rng.next_f32() * m < sigma {
        Event::Stop
    } else {
        counters.null_collisions += 1;
        Event::Null
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A segment far from the origin under a majorant whose free paths are far below
    /// an ulp of `t`, with no real collision: the loop must still leave the segment.
    #[test]
    fn a_clock_that_cannot_advance_t_still_crosses_its_segment() {
        let (t0, t1) = (1.0e6f32, 1.0e6 + 4.0);
        let mut tau = 1.0;
        let mut rng = Rng::new(3, 4);
        let mut calls = 0u32;
        let stopped = track_segment(&mut tau, t0, t1, 1.0e9, &mut rng, |_, _, _| {
            calls += 1;
            Event::Null
        });
        assert_eq!(stopped, None);
        // 4 units at an ulp of 0.0625 are 64 forced steps, each after a run of stalls.
        assert!(
            calls <= 64 * (MAX_STALLS + 1),
            "{calls} tentative collisions"
        );
        assert_eq!(next_up(0.0), f32::from_bits(1));
        assert!(next_up(1.0) > 1.0);
    }

    /// Homogeneous medium split into many segments of varying majorant ≥ σ: the first
    /// real collision must be Exp(σ) distributed whatever the segmentation.
    #[test]
    fn free_path_is_exponential_across_segments() {
        let sigma = 0.7f32;
        let segs: Vec<MajorantSegment<f32>> = (0..200)
            .map(|i| MajorantSegment {
                t0: i as f32 * 0.1,
                t1: (i + 1) as f32 * 0.1,
                majorant: if i % 3 == 0 {
                    0.7
                } else {
                    2.0 + (i % 5) as f32
                },
            })
            .collect();
        let n = 100_000;
        let (mut sum, mut inside) = (0.0f64, 0u32);
        let mut counters = Counters::default();
        for s in 0..n {
            let mut rng = Rng::for_sample(9, 0, s);
            if let Some(t) = sample_t_maj(segs.iter().copied(), &mut rng, |_, _, m, rng| {
                is_real(sigma, m, rng, &mut counters)
            }) {
                sum += t as f64;
                inside += 1;
            }
        }
        // P(t < 20) = 1 − e^{−14} ≈ 1; mean of Exp(0.7) truncated at 20 ≈ 1/0.7.
        assert!(inside as f64 > n as f64 * 0.9999);
        let mean = sum / inside as f64;
        let se = (1.0 / 0.7) / (inside as f64).sqrt();
        assert!((mean - 1.0 / 0.7).abs() < 4.0 * se, "{mean}");
    }
}
