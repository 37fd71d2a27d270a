//! Adaptive passes: how many samples per pixel the next pass should take so that it
//! lasts about a target time. Small images then refine many samples per displayed
//! frame; large ones show every sample and stay responsive.
//!
//! A pass of `n` samples costs about `a + b·n` (a fixed cost per pass, `b` per
//! sample). The pacer keeps a smoothed estimate of the time per sample, the last
//! pass's time over its samples, and asks for `target / estimate`. With the fixed cost
//! folded into the estimate this converges to the `n` whose pass lasts the target
//! (the fixed point of `n ↦ target·n / (a + b·n)` is `(target − a) / b`), and the
//! count at most doubles from one pass to the next, so one lucky measurement cannot
//! make a pass that blocks the picture for long. The first pass of a new view, which
//! input does not abort, aims at a quarter of the target.

use std::time::Duration;

/// The most samples one pass takes, however cheap they are.
pub const MAX_PASS_SPP: u32 = 4096;

/// The share of the target the first pass of a view aims at.
pub const FIRST_PASS_SHARE: f64 = 0.25;

/// Weight of the newest measurement in the smoothed time per sample.
const SMOOTHING: f64 = 0.35;

/// Chooses the samples per pixel of each pass from the time the previous ones took.
#[derive(Clone, Debug)]
pub struct Pacer {
    target: f64,
    /// Smoothed seconds per sample per pixel of the last passes (`None`: none yet).
    per_spp: Option<f64>,
    /// Samples of the last measured pass.
    last: u32,
}

impl Pacer {
    /// A pacer aiming at passes of `target`.
    pub fn new(target: Duration) -> Self {
        Self {
            target: target.as_secs_f64(),
            per_spp: None,
            last: 0,
        }
    }

    /// Samples per pixel for the next pass, at most `remaining` (at least 1): one
    /// until a pass has been measured.
    pub fn next(&self, remaining: u32) -> u32 {
        self.next_within(self.target, remaining)
    }

    /// Samples per pixel for the first pass of a new view, which input does not
    /// abort: it aims at a quarter of the target, so that a command arriving during
    /// it waits less.
    pub fn next_first(&self, remaining: u32) -> u32 {
        self.next_within(self.target * FIRST_PASS_SHARE, remaining)
    }

    fn next_within(&self, target: f64, remaining: u32) -> u32 {
        let n = match self.per_spp {
            None => 1,
            Some(t) if t > 0.0 => {
                let wanted = (target / t).floor().min(MAX_PASS_SPP as f64) as u32;
                wanted.min(self.last.saturating_mul(2)).max(1)
            }
            Some(_) => self.last.saturating_mul(2).clamp(1, MAX_PASS_SPP),
        };
        n.min(remaining).max(1)
    }

    /// Records that a pass of `samples` samples per pixel took `elapsed`. Passes
    /// that were cut short (aborted) should not be recorded: their time says nothing
    /// of a whole pass.
    pub fn record(&mut self, samples: u32, elapsed: Duration) {
        if samples == 0 {
            return;
        }
        let t = elapsed.as_secs_f64() / samples as f64;
        if !t.is_finite() {
            return;
        }
        self.per_spp = Some(match self.per_spp {
            None => t,
            Some(p) => p + SMOOTHING * (t - p),
        });
        self.last = samples;
    }

    /// The smoothed time per sample per pixel, if any pass was measured.
    pub fn seconds_per_spp(&self) -> Option<f64> {
        self.per_spp
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs the pacer against a pass-time model `a + b·n` (seconds) for `passes`
    /// passes; returns the sample counts chosen.
    fn simulate(target_ms: u64, a: f64, b: f64, passes: usize) -> Vec<u32> {
        let mut p = Pacer::new(Duration::from_millis(target_ms));
        let mut chosen = Vec::new();
        for _ in 0..passes {
            let n = p.next(u32::MAX);
            chosen.push(n);
            p.record(n, Duration::from_secs_f64(a + b * n as f64));
        }
        chosen
    }

    fn pass_ms(a: f64, b: f64, n: u32) -> f64 {
        (a + b * n as f64) * 1e3
    }

    #[test]
    fn small_images_take_many_samples_per_pass_and_settle_at_the_target() {
        // 0.2 ms per sample, 1 ms fixed: the 30 ms pass holds about 145 samples.
        let (a, b) = (1e-3, 2e-4);
        let n = simulate(30, a, b, 40);
        assert_eq!(n[0], 1, "the first pass is a single sample");
        // It grows by at most a doubling per pass.
        for w in n.windows(2) {
            assert!(w[1] <= 2 * w[0], "{n:?}");
        }
        let last = *n.last().unwrap();
        let t = pass_ms(a, b, last);
        assert!(
            (27.0..=30.5).contains(&t),
            "settles near 30 ms: {t} ms ({n:?})"
        );
    }

    #[test]
    fn large_images_take_one_sample_per_pass() {
        // 60 ms per sample (the brain at 512² on two cores): every pass is one.
        let n = simulate(30, 2e-3, 60e-3, 20);
        assert!(n.iter().all(|&k| k == 1), "{n:?}");
    }

    #[test]
    fn the_count_follows_a_change_in_cost() {
        let mut p = Pacer::new(Duration::from_millis(30));
        for _ in 0..30 {
            let n = p.next(u32::MAX);
            p.record(n, Duration::from_secs_f64(1e-4 * n as f64));
        }
        let cheap = p.next(u32::MAX);
        assert!((250..=300).contains(&cheap), "{cheap}");
        // The view zooms into the volume: samples cost 20× more. Within a few passes
        // the count has come down and passes last about the target again.
        let mut n = cheap;
        for _ in 0..12 {
            p.record(n, Duration::from_secs_f64(2e-3 * n as f64));
            n = p.next(u32::MAX);
        }
        let t = 2e-3 * n as f64 * 1e3;
        assert!((20.0..=32.0).contains(&t), "{n} samples, {t} ms");
    }

    #[test]
    fn the_first_pass_of_a_view_aims_at_a_quarter_of_the_target() {
        let mut p = Pacer::new(Duration::from_millis(40));
        for _ in 0..30 {
            let n = p.next(u32::MAX);
            p.record(n, Duration::from_secs_f64(1e-4 * n as f64));
        }
        assert!(
            (380..=400).contains(&p.next(u32::MAX)),
            "{}",
            p.next(u32::MAX)
        );
        assert!(
            (95..=100).contains(&p.next_first(u32::MAX)),
            "{}",
            p.next_first(u32::MAX)
        );
        // Slow samples: one, as for any pass.
        let mut p = Pacer::new(Duration::from_millis(40));
        p.record(1, Duration::from_millis(60));
        assert_eq!(p.next_first(u32::MAX), 1);
    }

    #[test]
    fn never_zero_never_past_the_end_or_the_cap() {
        let mut p = Pacer::new(Duration::from_millis(30));
        assert_eq!(p.next(0), 1, "at least one");
        for _ in 0..40 {
            let n = p.next(u32::MAX);
            p.record(n, Duration::ZERO);
        }
        let n = p.next(u32::MAX);
        assert!(n <= MAX_PASS_SPP && n > 1000, "{n}");
        assert_eq!(p.next(7), 7, "no more than remain");
        // Unmeasured or empty passes change nothing.
        let before = p.seconds_per_spp();
        p.record(0, Duration::from_secs(5));
        assert_eq!(p.seconds_per_spp(), before);
    }
}
