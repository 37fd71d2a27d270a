//! Statistical assertions for Monte Carlo estimates.
//!
//! A Monte Carlo pixel is a sample mean: it misses the reference by an error whose
//! size is the standard error `se = s / √n`. Comparing against a fixed tolerance is
//! either flaky (too tight for the noisy pixels) or blind (too loose for the quiet
//! ones), so tests compare in units of the estimate's own standard error, plus a small
//! absolute slack for what is not noise (`f32` arithmetic, baked TF tables).
//!
//! One pixel within `k` standard errors says little about bias, though: a renderer
//! whose every pixel sits one standard error too bright passes every per-pixel check.
//! [`check_many`] therefore also averages the squared normalised errors `z² =
//! ((mean − ref) / se)²` over all values: without bias that average is about 1 (it is
//! a χ² with n degrees of freedom, divided by n), with a bias `b` it grows to about
//! `1 + (b / se)²`, so a bias of a fraction of the noise is caught once enough pixels
//! are compared, even though no single pixel is out of line.

/// Running mean and variance by Welford's update, in `f64`: numerically stable for
/// millions of samples.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Welford {
    n: u64,
    mean: f64,
    m2: f64,
}

impl Welford {
    /// No samples yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one sample.
    pub fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    /// Sample mean (0 without samples).
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Unbiased sample variance (0 with fewer than two samples).
    pub fn variance(&self) -> f64 {
        if self.n < 2 {
            0.0
        } else {
            self.m2 / (self.n - 1) as f64
        }
    }

    /// Standard error of the mean, `√(variance / n)` (infinite without samples).
    pub fn standard_error(&self) -> f64 {
        if self.n == 0 {
            f64::INFINITY
        } else {
            (self.variance() / self.n as f64).sqrt()
        }
    }
}

impl Extend<f64> for Welford {
    fn extend<I: IntoIterator<Item = f64>>(&mut self, iter: I) {
        for x in iter {
            self.push(x);
        }
    }
}

impl FromIterator<f64> for Welford {
    fn from_iter<I: IntoIterator<Item = f64>>(iter: I) -> Self {
        let mut w = Welford::new();
        w.extend(iter);
        w
    }
}

/// Whether `x` fails to be `≤ bound`: a NaN on either side fails, so a broken
/// estimate can never pass.
fn exceeds(x: f64, bound: f64) -> bool {
    !matches!(
        x.partial_cmp(&bound),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    )
}

/// Tolerances of [`check_many`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Each value must lie within `k_sigma` standard errors (plus slack) of its
    /// reference. With hundreds of values, 5 keeps false failures below one in a
    /// thousand runs even with estimated standard errors.
    pub k_sigma: f64,
    /// Absolute error allowed on top, for deterministic differences (`f32` rounding,
    /// baked tables). It is also deducted before the χ² statistic, so it should be
    /// small beside typical standard errors or the bias test loses power.
    pub abs_slack: f64,
    /// Upper bound of `Σ z² / n`; `None` uses [`mean_chi2_bound`]`(n)`.
    pub mean_chi2_bound: Option<f64>,
}

impl Default for Tolerance {
    fn default() -> Self {
        Self {
            k_sigma: 5.0,
            abs_slack: 1e-4,
            mean_chi2_bound: None,
        }
    }
}

/// A default bound of the mean squared normalised error over `n` values: the larger of
/// 2 and six standard deviations (`√(2/n)` each) above its mean of 1, so that it is
/// loose for few values and 2 for a hundred or more. Estimated standard errors fatten
/// the tails beyond χ² (a Student-t rather than a normal), hence the margin.
pub fn mean_chi2_bound(n: usize) -> f64 {
    (1.0 + 6.0 * (2.0 / n.max(1) as f64).sqrt()).max(2.0)
}

/// What [`check_many`] measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// Number of values compared.
    pub n: usize,
    /// `Σ z² / n`, with `z = max(|mean − ref| − slack, 0) / se`.
    pub mean_chi2: f64,
    /// The largest `|z|`.
    pub max_z: f64,
    /// Index of the value with the largest `|z|`.
    pub worst: usize,
    /// Mean of `mean − ref` (signed): the average bias, for messages.
    pub mean_error: f64,
}

/// Checks many estimates at once: every value within `k_sigma` standard errors plus
/// slack of its reference, and the mean squared normalised error below the bound, so
/// that a bias shared by many values fails even when each value alone passes (see the
/// module documentation). `means`, `standard_errors` and `references` are parallel
/// slices (e.g. RGBA of every pixel, flattened). Panics with the name, the failing
/// index and the numbers; returns the measurements otherwise.
///
/// A value with standard error 0 (all samples equal) must match within the slack
/// alone; it then adds nothing to the χ² sum.
pub fn check_many(
    name: &str,
    means: &[f64],
    standard_errors: &[f64],
    references: &[f64],
    tol: &Tolerance,
) -> Summary {
    let n = means.len();
    assert!(
        standard_errors.len() == n && references.len() == n,
        "{name}: {n} means, {} standard errors, {} references",
        standard_errors.len(),
        references.len()
    );
    assert!(n > 0, "{name}: nothing to compare");
    let (mut chi2, mut max_z, mut worst, mut sum_err) = (0.0, 0.0f64, 0, 0.0);
    for i in 0..n {
        let (m, se, r) = (means[i], standard_errors[i], references[i]);
        let err = (m - r).abs();
        if exceeds(err, tol.k_sigma * se + tol.abs_slack) {
            panic!(
                "{name}: value {i} (pixel {}, component {} if RGBA): estimate {m:.6e} vs reference \
                 {r:.6e}: error {err:.3e} = {:.2} se (se {se:.3e}) exceeds {} se + slack \
                 {:.1e}",
                i / 4,
                i % 4,
                err / se,
                tol.k_sigma,
                tol.abs_slack
            );
        }
        let excess = (err - tol.abs_slack).max(0.0);
        let z = if excess == 0.0 { 0.0 } else { excess / se };
        chi2 += z * z;
        if z > max_z {
            max_z = z;
            worst = i;
        }
        sum_err += m - r;
    }
    let summary = Summary {
        n,
        mean_chi2: chi2 / n as f64,
        max_z,
        worst,
        mean_error: sum_err / n as f64,
    };
    let bound = tol.mean_chi2_bound.unwrap_or_else(|| mean_chi2_bound(n));
    if exceeds(summary.mean_chi2, bound) {
        panic!(
            "{name}: mean squared normalised error {:.3} over {n} values exceeds {bound:.3}: \
             a systematic bias (mean signed error {:.3e}; worst value {} at {:.2} se)",
            summary.mean_chi2, summary.mean_error, summary.worst, summary.max_z
        );
    }
    summary
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdwt_core::Rng;

    #[test]
    fn welford_matches_the_two_pass_formulas() {
        let xs: Vec<f64> = (0..1000)
            .map(|i| ((i * 37) % 101) as f64 * 0.1 + 1e6)
            .collect();
        let w: Welford = xs.iter().copied().collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
        assert!((w.mean() - mean).abs() < 1e-9);
        assert!((w.variance() - var).abs() < 1e-9 * var);
        let se = (var / xs.len() as f64).sqrt();
        assert!((w.standard_error() - se).abs() < 1e-9 * se);
        assert_eq!(Welford::new().standard_error(), f64::INFINITY);
    }

    /// Simulated estimates: unbiased ones pass; a shared bias of 1.2 se fails the
    /// χ² bound (its mean is about 1 + 1.2²) although every value is within 5 se.
    #[test]
    fn many_values_catch_shared_bias() {
        let n = 2000;
        let mut rng = Rng::new(5, 0);
        let se = vec![0.01; n];
        let refs: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let noise: Vec<f64> = (0..n)
            .map(|_| {
                // Sum of 12 uniforms minus 6: a unit-variance near-normal deviate.
                (0..12).map(|_| rng.next_f64()).sum::<f64>() - 6.0
            })
            .collect();
        let tol = Tolerance {
            abs_slack: 0.0,
            ..Tolerance::default()
        };
        let good: Vec<f64> = (0..n).map(|i| refs[i] + 0.01 * noise[i]).collect();
        let s = check_many("unbiased", &good, &se, &refs, &tol);
        assert!((s.mean_chi2 - 1.0).abs() < 0.15, "{s:?}");
        let biased: Vec<f64> = (0..n)
            .map(|i| refs[i] + 0.01 * (noise[i].clamp(-3.0, 3.0) + 1.2))
            .collect();
        let r = std::panic::catch_unwind(|| check_many("biased", &biased, &se, &refs, &tol));
        let msg = *r.unwrap_err().downcast::<String>().unwrap();
        assert!(msg.contains("systematic bias"), "{msg}");
    }
}
