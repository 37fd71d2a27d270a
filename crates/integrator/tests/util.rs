//! What the integrator's tests share: rendering a scene into an [`Estimate`], the
//! converged quadrature reference and the fixture sanity checks.

use mdwt_core::{Camera, Scene};
use mdwt_integrator::{RenderSettings, Renderer};
use mdwt_test_support::estimate::{Estimate, RGBA, flatten};
use mdwt_test_support::{ReferenceSettings, reference_image};
use std::ops::RangeInclusive;

/// The estimate accumulated by `renderer` so far: per-pixel means and standard errors,
/// RGBA flattened row by row.
pub fn estimate(renderer: &Renderer) -> Estimate {
    let (w, h) = (renderer.settings().width, renderer.settings().height);
    let (mut means, mut ses) = (Vec::new(), Vec::new());
    for y in 0..h {
        for x in 0..w {
            let (m, s) = renderer.pixel_statistics(x, y);
            means.extend(m);
            ses.extend(s);
        }
    }
    Estimate {
        width: w,
        means,
        ses,
    }
}

/// Renders `scene` to completion and returns the renderer and its estimate; every
/// pixel of the image and every mean of the estimate must be finite.
pub fn render(scene: &Scene, settings: RenderSettings) -> (Renderer, Estimate) {
    let mut r = Renderer::new(scene, settings.clone())
        .unwrap_or_else(|e| panic!("renderer for {settings:?}: {e}"));
    r.render();
    let name = settings.method;
    let im = r.image();
    for (i, p) in im.pixels.iter().enumerate() {
        assert!(
            p.iter().all(|v| v.is_finite()),
            "{name}: pixel ({}, {}) is not finite: {p:?}",
            i as u32 % im.width,
            i as u32 / im.width
        );
    }
    let e = estimate(&r);
    assert!(
        e.means.iter().all(|v| v.is_finite()),
        "{name}: a pixel's mean is not finite"
    );
    (r, e)
}

/// Renders a one-pixel image of `scene` to completion and returns that pixel's RGBA
/// mean and standard error.
pub fn render_pixel(scene: &Scene, settings: RenderSettings) -> ([f64; 4], [f64; 4]) {
    let mut r = Renderer::new(scene, settings).unwrap();
    r.render();
    r.pixel_statistics(0, 0)
}

/// The camera a fixture scene was given.
pub fn camera(scene: &Scene) -> Camera {
    scene.camera.expect("the tests set the camera")
}

/// The quadrature image of `scene` seen by `camera` (flattened RGBA), after checking
/// that it has converged far below the Monte Carlo noise: per value, the image changes
/// by less than a fifth of that value's standard error `ses[i]` (plus 1e-5) when the
/// sub-pixel grid is coarsened to half as many positions per axis plus when the step
/// is halved. The change from the coarser grid over-estimates the error of the grid in
/// use by about 3× (second order); the change from halving the step is about the
/// error itself (second order) or half of it (first order, at colour or medium jumps).
/// Either way the reference is within about a tenth of a standard error of the exact
/// image.
pub fn converged_reference(
    name: &str,
    scene: &Scene,
    camera: &Camera,
    (w, h): (u32, u32),
    s: &ReferenceSettings,
    ses: &[f64],
) -> Vec<f64> {
    let image = |s: &ReferenceSettings| flatten(&reference_image(scene, camera, w, h, s));
    let reference = image(s);
    let diff = |a: &[f64], b: &[f64]| -> Vec<f64> {
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).collect()
    };
    let (pixel_change, base) = if s.jitter_samples > 1 {
        let coarse = ReferenceSettings {
            jitter_samples: s.jitter_samples / 2,
            ..*s
        };
        let coarse_image = image(&coarse);
        (diff(&reference, &coarse_image), (coarse, coarse_image))
    } else {
        (vec![0.0; reference.len()], (*s, reference.clone()))
    };
    let finer = ReferenceSettings {
        steps_per_unit: 2.0 * base.0.steps_per_unit,
        ..base.0
    };
    let step_change = diff(&base.1, &image(&finer));
    let ratio = |i: usize| (pixel_change[i] + step_change[i]) / ses[i];
    let worst = (0..reference.len())
        .max_by(|&a, &b| ratio(a).total_cmp(&ratio(b)))
        .expect("an image");
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "{name}: quadrature changes at most {:.2e} (sub-pixel grid) + {:.2e} (step); \
         worst {:.3} se at pixel ({}, {}) {}",
        max(&pixel_change),
        max(&step_change),
        ratio(worst),
        (worst / 4) as u32 % w,
        (worst / 4) as u32 / w,
        RGBA[worst % 4]
    );
    for i in 0..reference.len() {
        let change = pixel_change[i] + step_change[i];
        assert!(
            change <= 0.2 * ses[i] + 1e-5,
            "{name}: the reference has not converged at pixel ({}, {}) {}: halving the \
             sub-pixel grid changes it by {:.3e} and halving the step by {:.3e}, not far \
             below its standard error {:.3e}",
            (i / 4) as u32 % w,
            (i / 4) as u32 / w,
            RGBA[i % 4],
            pixel_change[i],
            step_change[i],
            ses[i]
        );
    }
    reference
}

/// Expected alpha of the fixtures' pixels: well inside (0, 1), so that each pixel's
/// samples both hit and miss the medium and its estimated standard error means
/// something (a pixel whose thousands of samples all agree by chance would have
/// standard error 0).
pub const PARTLY_TRANSPARENT: RangeInclusive<f64> = 0.05..=0.97;

/// Fixture sanity: the alpha of every pixel of `rgba` (flattened, `width` pixels a
/// row) lies in `alphas` ([`PARTLY_TRANSPARENT`] unless a test says otherwise).
pub fn assert_partly_transparent(
    name: &str,
    width: u32,
    rgba: &[f64],
    alphas: RangeInclusive<f64>,
) {
    for (i, a) in rgba.iter().skip(3).step_by(4).enumerate() {
        assert!(
            alphas.contains(a),
            "{name}: fixture pixel ({}, {}) has alpha {a:.4}, outside {alphas:?}; the test \
             needs every pixel partly transparent",
            i as u32 % width,
            i as u32 / width
        );
    }
}
