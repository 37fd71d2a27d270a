//! From command-line arguments to a loaded scene and render settings, shared by
//! `render` and `bench`: argv → [`mdwt_setup::Options`], which composes them as every
//! front end does.

use crate::CliError;
use crate::args::{ViewArgs, VolumeArgs};
use crate::input::{self, Input};
use glam::Vec3;
use mdwt_core::{Camera, Light, Scene};
use mdwt_integrator::{Method, RenderSettings};
use mdwt_setup::{Naming, Options};

/// Parses a `--method` name.
pub fn method(name: &str) -> Result<Method, CliError> {
    Ok(mdwt_setup::parse_method(name, Naming::Flags)?)
}

/// The options the volume and view flags give (`method` aside).
pub fn options(volume: &VolumeArgs, view: &ViewArgs) -> Result<Options, CliError> {
    let mut o = input::volume_options(volume, &view.tf)?;
    if let Some(name) = &view.shadow_estimator {
        o.shadow_estimator = mdwt_setup::parse_shadow_estimator(name, Naming::Flags)?;
    }
    o.camera = view.camera.map(|c| {
        Camera::look_at(
            Vec3::new(c[0], c[1], c[2]),
            Vec3::new(c[3], c[4], c[5]),
            Vec3::new(c[6], c[7], c[8]),
            c[9],
        )
    });
    o.lights = view
        .lights
        .iter()
        .map(|l| Light::directional(Vec3::new(l[0], l[1], l[2]), Vec3::splat(l[3])))
        .collect();
    o.width = view.width;
    o.height = view.height;
    o.spp = view.spp;
    o.seed = view.seed;
    o.background = view.background.map(Vec3::from_array);
    o.unit_distance = view.unit_distance;
    o.step = view.step;
    o.exposure = view.exposure;
    o.ambient = view.ambient;
    o.shadows = !view.no_shadows;
    o.gradient_shading = view.gradient_shading;
    o.threads = view.threads.map(|t| t as usize);
    Ok(o)
}

/// Loads the scene of `volume` and applies the view flags to it: camera and lights
/// replace the scene's when given (and lights given so are not auto-exposed).
pub fn scene(volume: &VolumeArgs, view: &ViewArgs) -> Result<Input, CliError> {
    let options = options(volume, view)?;
    // The view flags are checked before the source is looked at.
    mdwt_setup::check_view(&options)?;
    let source = input::source(volume)?;
    Ok(mdwt_setup::load(&source, &options)?)
}

/// The image size: `--width`/`--height`, completed from the aspect ratio of the
/// scene's camera (SPEC section 3; a `--camera` or a framed view has none: square).
pub fn image_size(view: &ViewArgs, scene: &Scene) -> (u32, u32) {
    let options = Options {
        width: view.width,
        height: view.height,
        ..Options::default()
    };
    mdwt_setup::image_size(&options, scene)
}

/// The render settings the flags ask for (the image size without a scene at hand:
/// [`image_size`] completes it).
pub fn settings(
    volume: &VolumeArgs,
    view: &ViewArgs,
    method: Method,
) -> Result<RenderSettings, CliError> {
    let mut options = options(volume, view)?;
    options.method = method;
    Ok(mdwt_setup::settings(&options))
}
