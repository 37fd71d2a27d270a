//! A render's per-pixel estimate, flattened for the statistical checks.
//!
//! The renderer's tests fill an [`Estimate`] from its per-pixel statistics; this crate
//! never sees the renderer itself.

use crate::stats::{Summary, Tolerance, check_many};

/// Names of the four components, for failure messages.
pub const RGBA: [&str; 4] = ["R", "G", "B", "A"];

/// Per-pixel means and standard errors of a render, RGBA flattened row by row.
#[derive(Clone, Debug)]
pub struct Estimate {
    /// Image width (to turn a flat index back into a pixel).
    pub width: u32,
    /// Means, four per pixel.
    pub means: Vec<f64>,
    /// Standard errors of the means, four per pixel.
    pub ses: Vec<f64>,
}

impl Estimate {
    /// The pixel and component of flat index `i`, for messages.
    pub fn locate(&self, i: usize) -> (u32, u32, &'static str) {
        let p = (i / 4) as u32;
        (p % self.width, p / self.width, RGBA[i % 4])
    }
}

/// Compares `est` with `expected` (whose own standard errors are `expected_se`, zero
/// for a deterministic reference): every value within `tol.k_sigma` combined standard
/// errors plus slack, with a message naming the pixel, component, both values and the
/// standard error; then the χ² bound of [`check_many`]. Prints and returns the summary.
pub fn compare(
    name: &str,
    est: &Estimate,
    expected: &[f64],
    expected_se: &[f64],
    tol: &Tolerance,
) -> Summary {
    assert_eq!(est.means.len(), expected.len(), "{name}: sizes differ");
    let se: Vec<f64> = est
        .ses
        .iter()
        .zip(expected_se)
        .map(|(a, b)| a.hypot(*b))
        .collect();
    for (i, ((&m, &r), &s)) in est.means.iter().zip(expected).zip(&se).enumerate() {
        let err = (m - r).abs();
        let (x, y, c) = est.locate(i);
        assert!(
            err <= tol.k_sigma * s + tol.abs_slack,
            "{name}: pixel ({x}, {y}) {c}: mean {m:.6} vs expected {r:.6}: error {err:.3e} = \
             {:.2} se (se {s:.3e}) exceeds {} se + {:.1e}",
            err / s,
            tol.k_sigma,
            tol.abs_slack
        );
    }
    let s = check_many(name, &est.means, &se, expected, tol);
    eprintln!(
        "{name}: {} values, max |z| {:.2}, mean chi2 {:.3}, mean error {:+.2e}",
        s.n, s.max_z, s.mean_chi2, s.mean_error
    );
    s
}

/// RGBA pixels (e.g. a reference image) flattened into one list of values, the
/// layout of [`Estimate`] and [`check_many`].
pub fn flatten(image: &[[f64; 4]]) -> Vec<f64> {
    image.iter().flatten().copied().collect()
}

/// The smallest standard error of each value over several estimates of one image.
pub fn min_ses<'a>(runs: impl IntoIterator<Item = &'a Estimate>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for e in runs {
        if out.is_empty() {
            out = e.ses.clone();
        } else {
            out.iter_mut().zip(&e.ses).for_each(|(o, s)| *o = o.min(*s));
        }
    }
    out
}
