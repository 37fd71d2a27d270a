//! `mdwt render`.

use crate::CliError;
use crate::args::RenderArgs;
use crate::input;
use crate::progress::Progress;
use glam::Vec3;
use mdwt_core::Camera;
use mdwt_integrator::{Method, RenderSettings, Renderer};
use std::time::{Duration, Instant};

pub fn run(a: RenderArgs) -> Result<(), CliError> {
    let method = Method::parse(&a.method).ok_or_else(|| {
        let names: Vec<_> = Method::ALL.iter().map(|m| m.name()).collect();
        CliError(format!(
            "--method: unknown method `{}` (accepted: {})",
            a.method,
            names.join(", ")
        ))
    })?;
    check_output(&a.output)?;
    if let Some(t) = a.time_limit {
        if !(t.is_finite() && t > 0.0) {
            return Err(CliError(format!(
                "--time-limit: {t} must be a positive number of seconds"
            )));
        }
    }
    if let Some(d) = a.unit_distance {
        if !(d.is_finite() && d > 0.0) {
            return Err(CliError(format!(
                "--unit-distance: {d} must be a positive number of world units"
            )));
        }
    }
    let mut input = input::load(&a.volume, &a.tf)?;
    if !a.quiet {
        for w in &input.warnings {
            eprintln!("warning: {w}");
        }
    }
    if let Some(c) = a.camera {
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
        input.scene.camera = Some(camera);
    }
    let settings = RenderSettings {
        width: a.width,
        height: a.height,
        spp: a.spp,
        method,
        seed: a.seed,
        macrocell_size: a.volume.macrocell,
        background: a.background.map(Vec3::from_array),
        unit_distance: a.unit_distance,
        threads: a.threads.map(|t| t as usize),
        ..RenderSettings::default()
    };
    let mut renderer = Renderer::new(&input.scene, settings)
        .map_err(|e| CliError(format!("{}: {e}", input.label)))?;

    let start = Instant::now();
    // Checked positive above; a limit too large for a `Duration` is no limit.
    let limit = a
        .time_limit
        .and_then(|t| Duration::try_from_secs_f64(t).ok());
    let mut progress = Progress::new(a.spp, a.quiet);
    while renderer.samples_done() < a.spp {
        renderer.render_pass(1);
        progress.update(renderer.samples_done(), start.elapsed());
        if limit.is_some_and(|l| start.elapsed() >= l) {
            break;
        }
    }
    progress.finish();

    let image = renderer.image();
    mdwt_io::write_image(&a.output, &image, !a.no_alpha)?;
    let stats = renderer.stats();
    if let Some(path) = &a.stats {
        let json = serde_json::json!({
            "method": method.name(),
            "width": a.width,
            "height": a.height,
            "spp": stats.spp,
            "threads": stats.threads,
            "seed": a.seed,
            "macrocell": a.volume.macrocell,
            "load_seconds": input.load_seconds,
            "build_seconds": stats.build_seconds,
            "render_seconds": stats.render_seconds,
            "seconds_per_spp": stats.render_seconds / stats.spp.max(1) as f64,
            "density_samples": stats.density_samples,
            "null_collisions": stats.null_collisions,
            "accel_bytes": stats.accel_bytes,
        });
        let text = serde_json::to_string_pretty(&json)?;
        std::fs::write(path, text + "\n")
            .map_err(|e| CliError(format!("{}: {e}", path.display())))?;
    }
    if !a.quiet {
        eprintln!(
            "wrote {} ({}x{}, {} spp, {}, {:.2} s render, {:.2} s build)",
            a.output.display(),
            a.width,
            a.height,
            stats.spp,
            method,
            stats.render_seconds,
            stats.build_seconds
        );
    }
    Ok(())
}

/// Rejects an output path we cannot write before spending time on the render.
fn check_output(path: &std::path::Path) -> Result<(), CliError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    if !matches!(ext.as_deref(), Some("png") | Some("exr")) {
        return Err(CliError(format!(
            "{}: output must end in .png or .exr",
            path.display()
        )));
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            return Err(CliError(format!(
                "{}: directory {} does not exist",
                path.display(),
                dir.display()
            )));
        }
    }
    Ok(())
}
