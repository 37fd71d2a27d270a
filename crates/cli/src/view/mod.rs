//! `mdwt view` (SPEC section 8): a window that refines the picture progressively, the
//! first real host of the live [`Renderer`](mdwt_integrator::Renderer) API.
//!
//! - [`camera_control`]: the maths of orbit, dolly, pan and light drags;
//! - [`controls`]: input events to actions (the key and mouse bindings);
//! - [`pacing`]: how many samples each pass takes, from measured pass times;
//! - [`render_thread`]: the thread that owns the renderer and publishes frames;
//! - [`window`]: the winit window, presenting frames through softbuffer.
//!
//! The scene is loaded before any window opens, so that bad input gives the usual
//! one `error:` line and exit status 2; the acceleration structures are built on the
//! render thread while the window is already up.

mod camera_control;
mod controls;
mod pacing;
mod render_thread;
mod window;

use crate::CliError;
use crate::args::ViewerArgs;
use crate::setup;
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
    let input = setup::scene(&a.volume, &a.view)?;
    (settings.width, settings.height) = setup::image_size(&a.view, &input.scene);
    settings.validate()?;
    for w in &input.warnings {
        eprintln!("warning: {w}");
    }
    let options = render_thread::LoopOptions {
        max_spp: a.view.spp,
        pass_target: Duration::from_millis(a.pass_ms.into()),
        shot_dir: std::path::PathBuf::from("."),
    };
    window::run(input, settings, options)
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
