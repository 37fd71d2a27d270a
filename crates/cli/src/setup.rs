//! From command-line arguments to a loaded scene and render settings, shared by
//! `render` and `bench`.

use crate::CliError;
use crate::args::{ViewArgs, VolumeArgs};
use crate::input::{self, Input};
use glam::Vec3;
use mdwt_core::{Camera, Light, Scene};
use mdwt_integrator::{Method, RenderSettings, ShadowEstimator};

/// Parses a `--method` name.
pub fn method(name: &str) -> Result<Method, CliError> {
    Method::parse(name).ok_or_else(|| {
        let names: Vec<_> = Method::ALL.iter().map(|m| m.name()).collect();
        CliError(format!(
            "--method: unknown method `{name}` (accepted: {})",
            names.join(", ")
        ))
    })
}

fn positive(flag: &str, v: Option<f32>, what: &str) -> Result<(), CliError> {
    match v {
        Some(d) if !(d.is_finite() && d > 0.0) => {
            Err(CliError(format!("{flag}: {d} must be a positive {what}")))
        }
        _ => Ok(()),
    }
}

/// Loads the scene of `volume` and applies the view flags to it: camera and lights
/// replace the scene's when given (and lights given so are not auto-exposed).
pub fn scene(volume: &VolumeArgs, view: &ViewArgs) -> Result<Input, CliError> {
    // The flags are checked before anything is loaded.
    apply_view(&mut Scene::default(), view)?;
    let mut input = input::load(volume, &view.tf)?;
    apply_view(&mut input.scene, view)?;
    Ok(input)
}

/// Checks the view flags and applies them to `scene`: `--camera` and `--light`
/// replace the scene's (lights given so are not auto-exposed).
pub fn apply_view(scene: &mut Scene, view: &ViewArgs) -> Result<(), CliError> {
    positive(
        "--unit-distance",
        view.unit_distance,
        "number of world units",
    )?;
    positive("--step", view.step, "step in world units")?;
    if let Some(a) = view.ambient.filter(|a| !(a.is_finite() && *a >= 0.0)) {
        return Err(CliError(format!(
            "--ambient: {a} must be finite and non-negative"
        )));
    }
    let mut lights = Vec::with_capacity(view.lights.len());
    for l in &view.lights {
        let light = Light::directional(Vec3::new(l[0], l[1], l[2]), Vec3::splat(l[3]));
        light
            .validate()
            .map_err(|e| CliError(format!("--light: {e}")))?;
        lights.push(light);
    }
    if let Some(c) = view.camera {
        let camera = Camera::look_at(
            Vec3::new(c[0], c[1], c[2]),
            Vec3::new(c[3], c[4], c[5]),
            Vec3::new(c[6], c[7], c[8]),
            c[9],
        );
        // Checked here so that the message names the flag, not the scene.
        camera
            .validate()
            .map_err(|e| CliError(format!("--camera: {e}")))?;
        scene.camera = Some(camera);
    }
    if !lights.is_empty() {
        scene.lights = lights;
        // SPEC section 3: lights from `--light` are used as given (unless `--exposure`).
        scene.exposure = None;
    }
    Ok(())
}

/// The image size: `--width`/`--height`, completed from the aspect ratio of the
/// scene's camera (SPEC section 3; a `--camera` or a framed view has none: square).
pub fn image_size(view: &ViewArgs, scene: &Scene) -> (u32, u32) {
    let aspect = scene.camera.and_then(|c| c.aspect_ratio);
    mdwt_core::camera::image_size(aspect, view.width, view.height)
}

/// The render settings the flags ask for.
pub fn settings(
    volume: &VolumeArgs,
    view: &ViewArgs,
    method: Method,
) -> Result<RenderSettings, CliError> {
    let shadow_estimator = match &view.shadow_estimator {
        None => ShadowEstimator::DEFAULT,
        Some(name) => ShadowEstimator::parse(name).ok_or_else(|| {
            CliError(format!(
                "--shadow-estimator: unknown estimator `{name}` (accepted: delta, ratio)"
            ))
        })?,
    };
    // Without a scene at hand, no camera aspect: `image_size` completes this.
    let (width, height) = mdwt_core::camera::image_size(None, view.width, view.height);
    Ok(RenderSettings {
        width,
        height,
        spp: view.spp,
        method,
        seed: view.seed,
        macrocell_size: volume.macrocell.unwrap_or(crate::args::DEFAULT_MACROCELL),
        background: view.background.map(Vec3::from_array),
        unit_distance: view.unit_distance,
        threads: view.threads.map(|t| t as usize),
        step: view.step,
        shadows: !view.no_shadows,
        shadow_estimator,
        gradient_shading: view.gradient_shading,
        ambient: view.ambient,
        exposure: view.exposure,
        ..RenderSettings::default()
    })
}
