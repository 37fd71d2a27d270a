//! `mdwt view` (SPEC section 8): a window that refines the picture progressively, the
//! first real host of the live [`Renderer`](mdwt_integrator::Renderer) API.
//!
//! - [`camera_control`]: the maths of orbit, dolly, pan and light drags;
//! - [`controls`]: input events to actions (the key and mouse bindings);
//! - [`pacing`]: how many samples each pass takes, from measured pass times;
//! - [`render_thread`]: the thread that owns the renderer and publishes frames;
//! - [`window`]: the winit window, presenting frames through softbuffer.
//!
//! Flags, the display and the existence of the input files are checked before any
//! window opens (a mistake there is the usual one `error:` line and exit status 2,
//! with no window); the input is loaded and the acceleration structures are built on
//! the render thread while the window is already up, so that a big volume shows a
//! window at once. An input that fails to load closes the window and is reported
//! the same way.

mod camera_control;
mod controls;
mod pacing;
mod render_thread;
mod window;

use crate::CliError;
use crate::args::{ViewerArgs, VolumeArgs};
use crate::setup;
use mdwt_integrator::Renderer;
use std::time::Duration;

/// Runs the viewer until its window is closed.
pub fn run(a: ViewerArgs) -> Result<(), CliError> {
    // Flags first, then the display, then the input (which may take seconds to load
    // for a big volume).
    let method = setup::method(&a.method)?;
    let mut settings = setup::settings(&a.volume, &a.view, method)?;
    #[cfg(all(unix, not(target_vendor = "apple")))]
    if ["DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"]
        .iter()
        .all(|v| std::env::var_os(v).is_none_or(|s| s.is_empty()))
    {
        return Err(CliError(
            "cannot open a window: no display (neither DISPLAY nor WAYLAND_DISPLAY is set)".into(),
        ));
    }
    let volume = &a.volume;
    for path in volume
        .scene
        .iter()
        .chain(&volume.more)
        .chain(&volume.volumes)
    {
        std::fs::metadata(path).map_err(|e| CliError(format!("{}: {e}", path.display())))?;
    }
    let label = label(&a.volume);
    let size = (settings.width, settings.height);
    let options = render_thread::LoopOptions {
        max_spp: a.view.spp,
        pass_target: Duration::from_millis(a.pass_ms.into()),
        shot_dir: std::path::PathBuf::from("."),
    };
    let prepare: render_thread::Prepare = Box::new(move || {
        let input = setup::scene(&a.volume, &a.view).map_err(|e| e.0)?;
        for w in &input.warnings {
            eprintln!("warning: {w}");
        }
        (settings.width, settings.height) = setup::image_size(&a.view, &input.scene);
        settings.validate().map_err(|e| e.to_string())?;
        let names = input
            .scene
            .instances
            .iter()
            .map(|i| {
                i.volume
                    .channels()
                    .iter()
                    .map(|c| c.name().to_string())
                    .collect()
            })
            .collect();
        let renderer =
            Renderer::new(&input.scene, settings).map_err(|e| format!("{}: {e}", input.label))?;
        Ok((renderer, names))
    });
    window::run(label, size, method, prepare, options)
}

/// What the title calls the input, as `mdwt render`'s messages do: the volume files,
/// else the scene or manifest.
fn label(volume: &VolumeArgs) -> String {
    let files = crate::input::volume_files(volume);
    match &volume.scene {
        _ if !files.is_empty() => files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        Some(p) => p.display().to_string(),
        None => "built-in demo scene".into(),
    }
}

#[cfg(test)]
mod tests {
    use crate::args::{Command, parse};

    #[test]
    fn view_takes_the_render_flags_and_refines_further_by_default() {
        let cli = parse([
            "mdwt",
            "view",
            "examples/brain",
            "--width",
            "64",
            "--method",
            "ndda",
            "--light",
            "0,-1,0",
            "--tf",
            "viridis",
        ])
        .unwrap();
        let Command::View(v) = cli.command else {
            panic!("not view")
        };
        assert_eq!(v.view.spp, 1024);
        assert_eq!(v.pass_ms, 30);
        assert_eq!(v.view.width, Some(64));
        assert_eq!(v.method, "ndda");
        // `render` keeps its own default.
        let Command::Render(r) = parse(["mdwt", "render"]).unwrap().command else {
            panic!("not render")
        };
        assert_eq!(r.view.spp, 16);
        assert!(parse(["mdwt", "view", "--pass-ms", "0"]).is_err());
        assert!(parse(["mdwt", "view", "--spp", "0"]).is_err());
    }
}
