//! From the options to render settings, the image size completed from the camera.

use crate::options::Options;
use mdwt_core::Scene;
use mdwt_integrator::RenderSettings;

/// The render settings the options ask for, before a scene is at hand: without a
/// camera aspect, the image is square unless both sides are given
/// ([`settings_for`] completes it from the scene).
pub fn settings(options: &Options) -> RenderSettings {
    let (width, height) = mdwt_core::camera::image_size(None, options.width, options.height);
    RenderSettings {
        width,
        height,
        spp: options.spp,
        method: options.method,
        seed: options.seed,
        macrocell_size: options.macrocell,
        background: options.background,
        unit_distance: options.unit_distance,
        threads: options.threads,
        step: options.step,
        shadows: options.shadows,
        shadow_estimator: options.shadow_estimator,
        gradient_shading: options.gradient_shading,
        ambient: options.ambient,
        exposure: options.exposure,
        aovs: options.aovs,
        ..RenderSettings::default()
    }
}

/// The image size: the options' width and height, completed from the aspect ratio of
/// the scene's camera (SPEC section 3; a camera from the options has none: square).
pub fn image_size(options: &Options, scene: &Scene) -> (u32, u32) {
    let aspect = scene.camera.and_then(|c| c.aspect_ratio);
    mdwt_core::camera::image_size(aspect, options.width, options.height)
}

/// The render settings for `scene` (a scene [`load`](crate::load)ed with these
/// options): [`settings`] with the image size of [`image_size`].
pub fn settings_for(options: &Options, scene: &Scene) -> RenderSettings {
    let mut s = settings(options);
    (s.width, s.height) = image_size(options, scene);
    s
}
