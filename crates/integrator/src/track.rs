//! The one traversal abstraction every tracker is composed of.
//!
//! A tracker walks majorant segments (from the DDA) and, in each, advances one or more
//! *exponential clocks*. A clock holds the residual optical depth `τ ~ Exp(1)` left
//! until its medium's next tentative collision; crossing a segment of majorant `m` and
//! length `ℓ` consumes `m·ℓ` of it. Carrying the residual across segments instead of
//! drawing a fresh exponential in each (as pbrt-v4's `SampleT_maj` does) is
//! equivalent by memorylessness and costs no random number per cell crossed.

use mdwt_accel::Segment;
use mdwt_core::Rng;

/// Counters of the work a tracker did, summed into the render statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Density evaluations (volume fetch + TF lookup of one channel).
    pub density_samples: u64,
    /// Tentative collisions rejected as null.
    pub null_collisions: u64,
}

/// What a collision callback decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// A null collision: keep tracking.
    Null,
    /// Stop here (a real collision, or a terminated ratio-tracking walk).
    Stop,
}

/// Advances a clock with residual optical depth `tau` through `[t0, t1)` under
/// majorant `m`, calling `collide(t)` at each tentative collision. Returns the `t` at
/// which `collide` said [`Event::Stop`], or `None` once the clock passes `t1` (with
/// `tau` holding what is left for the next segment). A zero majorant leaves `tau`
/// untouched: nothing can collide there.
#[inline(always)]
pub fn track_segment(
    tau: &mut f32,
    t0: f32,
    t1: f32,
    m: f32,
    rng: &mut Rng,
    mut collide: impl FnMut(f32, &mut Rng) -> Event,
) -> Option<f32> {
    if m <= 0.0 {
        return None;
    }
    let inv_m = 1.0 / m;
    let mut t = t0;
    loop {
        let tc = t + *tau * inv_m;
        if tc >= t1 {
            *tau = ((tc - t1.max(t)) * m).max(0.0);
            return None;
        }
        t = tc;
        *tau = rng.exponential();
        if collide(t, rng) == Event::Stop {
            return Some(t);
        }
    }
}

/// Delta tracking of one medium over a sequence of segments, with the majorant of each
/// segment given by `majorant(cell)`: the shape of pbrt-v4's `SampleT_maj`. `collide`
/// receives `(t, cell, majorant, rng)`. Returns where it stopped, or `None` if the
/// walk left the last segment.
#[inline(always)]
pub fn sample_segments(
    segments: impl Iterator<Item = Segment>,
    mut majorant: impl FnMut(u32) -> f32,
    rng: &mut Rng,
    mut collide: impl FnMut(f32, u32, f32, &mut Rng) -> Event,
) -> Option<f32> {
    let mut tau = rng.exponential();
    for seg in segments {
        let m = majorant(seg.cell);
        if let Some(t) = track_segment(&mut tau, seg.t0, seg.t1, m, rng, |t, rng| {
            collide(t, seg.cell, m, rng)
        }) {
            return Some(t);
        }
    }
    None
}

/// The null-collision test: a tentative collision under majorant `m` with extinction
/// `sigma` is real with probability `sigma / m`.
#[inline(always)]
pub fn is_real(sigma: f32, m: f32, rng: &mut Rng, counters: &mut Counters) -> Event {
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

    /// Homogeneous medium split into many segments of varying majorant ≥ σ: the first
    /// real collision must be Exp(σ) distributed whatever the segmentation.
    #[test]
    fn free_path_is_exponential_across_segments() {
        let sigma = 0.7f32;
        let segs: Vec<Segment> = (0..200)
            .map(|i| Segment {
                cell: i,
                t0: i as f32 * 0.1,
                t1: (i + 1) as f32 * 0.1,
            })
            .collect();
        let maj = |c: u32| {
            if c % 3 == 0 {
                0.7
            } else {
                2.0 + (c % 5) as f32
            }
        };
        let n = 100_000;
        let (mut sum, mut inside) = (0.0f64, 0u32);
        let mut counters = Counters::default();
        for s in 0..n {
            let mut rng = Rng::for_sample(9, 0, s);
            if let Some(t) = sample_segments(segs.iter().copied(), maj, &mut rng, |_, _, m, rng| {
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
