//! The measurements behind BENCHMARKS.md, as library calls: timing every method on a
//! scene, sweeping samples per pixel and marching steps against a reference, and the
//! efficiency of the shadow-ray estimators. The reports of this crate
//! ([`methods`](crate::methods()), [`shadows`](crate::shadows()),
//! [`quality`](crate::quality())) tabulate and plot what these return.

use mdwt_core::{Image, Scene};
use mdwt_integrator::{Method, RenderError, RenderSettings, Renderer, ShadowEstimator};

/// One method's speed on one scene.
#[derive(Clone, Debug)]
pub struct MethodTiming {
    /// The method.
    pub method: Method,
    /// Samples per pixel timed.
    pub spp: u32,
    /// Fastest of the repetitions, seconds for all `spp`.
    pub seconds: f64,
    /// Density evaluations per sample (camera and shadow rays).
    pub density_per_sample: f64,
    /// Null collisions per camera sample (its shadow rays included), not a fraction:
    /// [`RenderStats::null_collisions`](mdwt_integrator::RenderStats::null_collisions)
    /// over the camera samples rendered.
    pub null_per_sample: f64,
    /// Bytes of macrocell ranges and majorants.
    pub accel_bytes: usize,
    /// The macrocell edge of each instance, as given or chosen.
    pub macrocell_sizes: Vec<u32>,
}

/// Renders `scene` with each method at `settings.spp`, after one warm-up pass, and
/// keeps the fastest of `repeat` timed renders.
pub fn time_methods(
    scene: &Scene,
    settings: &RenderSettings,
    methods: &[Method],
    repeat: u32,
) -> Result<Vec<MethodTiming>, RenderError> {
    let mut out = Vec::new();
    for &method in methods {
        let mut r = Renderer::new(
            scene,
            RenderSettings {
                method,
                ..settings.clone()
            },
        )?;
        r.render_pass(1);
        let mut best = f64::INFINITY;
        for _ in 0..repeat.max(1) {
            r.reset();
            r.render();
            best = best.min(r.stats().render_seconds);
        }
        let s = r.stats();
        let samples = s.spp as f64 * settings.width as f64 * settings.height as f64;
        out.push(MethodTiming {
            method,
            spp: s.spp,
            seconds: best,
            density_per_sample: s.density_samples as f64 / samples,
            null_per_sample: s.null_collisions as f64 / samples,
            accel_bytes: s.accel_bytes,
            macrocell_sizes: s.macrocell_sizes.clone(),
        });
    }
    Ok(out)
}

/// A rendered configuration of a sweep.
#[derive(Clone, Debug)]
pub struct Rendered {
    /// The method.
    pub method: Method,
    /// Samples per pixel.
    pub spp: u32,
    /// Marching step in world units (marchers only).
    pub step: Option<f32>,
    /// Render seconds (fastest of the repetitions).
    pub seconds: f64,
    /// The image.
    pub image: Image,
}

/// Renders one configuration, keeping the fastest of `repeat` timings.
pub fn render_timed(
    scene: &Scene,
    settings: &RenderSettings,
    repeat: u32,
) -> Result<Rendered, RenderError> {
    let mut r = Renderer::new(scene, settings.clone())?;
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        r.reset();
        r.render();
        best = best.min(r.stats().render_seconds);
    }
    let step = settings.method.is_marcher().then(|| r.march_step());
    Ok(Rendered {
        method: settings.method,
        spp: settings.spp,
        step,
        seconds: best,
        image: r.image(),
    })
}

/// The Nyquist step of a scene (half the smallest voxel spacing in world units).
pub fn nyquist_step(scene: &Scene, settings: &RenderSettings) -> Result<f32, RenderError> {
    let probe = RenderSettings {
        width: 1,
        height: 1,
        method: Method::RmDensity,
        step: None,
        ..settings.clone()
    };
    Ok(Renderer::new(scene, probe)?.march_step())
}

/// One shadow-ray estimator's cost and noise on a lit scene.
#[derive(Clone, Debug)]
pub struct ShadowEfficiency {
    /// The estimator.
    pub estimator: ShadowEstimator,
    /// Render seconds for all samples.
    pub seconds: f64,
    /// Mean over pixels and RGB of the per-sample variance.
    pub variance: f64,
    /// `1 / (variance × seconds per spp)`: higher is better.
    pub efficiency: f64,
}

/// Measures each estimator at equal spp: variance from the per-pixel sample variance,
/// time from the render.
pub fn shadow_efficiency(
    scene: &Scene,
    settings: &RenderSettings,
    repeat: u32,
) -> Result<Vec<ShadowEfficiency>, RenderError> {
    let mut out = Vec::new();
    for estimator in [ShadowEstimator::Delta, ShadowEstimator::Ratio] {
        let mut r = Renderer::new(
            scene,
            RenderSettings {
                shadow_estimator: estimator,
                ..settings.clone()
            },
        )?;
        let mut best = f64::INFINITY;
        for _ in 0..repeat.max(1) {
            r.reset();
            r.render();
            best = best.min(r.stats().render_seconds);
        }
        let n = r.stats().spp as f64;
        let mut var = 0.0;
        for y in 0..settings.height {
            for x in 0..settings.width {
                let (_, se) = r.pixel_statistics(x, y);
                var += (0..3).map(|c| se[c] * se[c] * n).sum::<f64>() / 3.0;
            }
        }
        let variance = var / (settings.width as f64 * settings.height as f64);
        let per_spp = best / n;
        out.push(ShadowEfficiency {
            estimator,
            seconds: best,
            variance,
            efficiency: 1.0 / (variance * per_spp),
        });
    }
    Ok(out)
}
