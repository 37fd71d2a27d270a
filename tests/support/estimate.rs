//! A render's per-pixel estimate, flattened for the statistical checks.

use mdwt_integrator::Renderer;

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
    /// The estimate accumulated by `renderer` so far.
    pub fn of(renderer: &Renderer) -> Self {
        let (w, h) = (renderer.settings().width, renderer.settings().height);
        let (mut means, mut ses) = (Vec::new(), Vec::new());
        for y in 0..h {
            for x in 0..w {
                let (m, s) = renderer.pixel_statistics(x, y);
                means.extend(m);
                ses.extend(s);
            }
        }
        Self {
            width: w,
            means,
            ses,
        }
    }

    /// The pixel and component of flat index `i`, for messages.
    pub fn locate(&self, i: usize) -> (u32, u32, &'static str) {
        let p = (i / 4) as u32;
        (p % self.width, p / self.width, RGBA[i % 4])
    }
}
