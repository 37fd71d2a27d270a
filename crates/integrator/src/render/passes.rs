//! How many samples per pixel a front end asks of each pass when it looks at something
//! between passes (a progress display, a time limit, other threads reading the
//! picture).
//!
//! Passes are not free: each ends with an idle tail (a thread waits for the other's
//! last band) and the pool's threads sleep and wake between passes. On the Mitsuba
//! workload, 16 passes of 1 spp against one of 16 cost 8 % of the whole process
//! (BENCHMARKS.md). The image is the same however the samples are split, and an abort
//! stops a pass within a few rounds of samples (at most 16) whatever its size; so passes should be as
//! long as whoever looks between them allows.

/// Samples per pixel for the next pass of a series that should each last about
/// `budget` seconds: `left` still to take, one sample per pixel having cost
/// `per_sample` seconds so far (`None` before the first pass, which takes 1 to find
/// out). At least 1 and at most `left` (1 when `left` is 0); absurd timings (NaN,
/// infinite, negative or zero) count as unknown.
pub fn pass_samples(left: u32, per_sample: Option<f64>, budget: f64) -> u32 {
    let Some(per_sample) = per_sample.filter(|&t| t > 0.0 && t.is_finite()) else {
        return 1;
    };
    // `as` saturates: a huge quotient is u32::MAX, a NaN or negative one 0.
    ((budget / per_sample) as u32).clamp(1, left.max(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_grow_to_the_budget_and_stay_within_what_is_left() {
        assert_eq!(pass_samples(100, None, 0.25), 1);
        assert_eq!(pass_samples(100, Some(0.01), 0.25), 25);
        assert_eq!(pass_samples(10, Some(0.01), 0.25), 10);
        assert_eq!(pass_samples(0, Some(0.01), 0.25), 1);
        assert_eq!(pass_samples(100, Some(0.01), 0.05), 5);
        // A budget already spent still takes one sample.
        assert_eq!(pass_samples(100, Some(0.01), 0.0), 1);
        assert_eq!(pass_samples(100, Some(0.01), -3.0), 1);
        for t in [
            1.0,
            f64::NAN,
            f64::INFINITY,
            0.0,
            -1.0,
            1e-30,
            f64::MIN_POSITIVE,
        ] {
            let n = pass_samples(100, Some(t), 0.25);
            assert!((1..=100).contains(&n), "{t}: {n}");
        }
        assert_eq!(pass_samples(100, Some(0.01), f64::NAN), 1);
    }
}
