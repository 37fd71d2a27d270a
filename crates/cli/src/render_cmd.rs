//! `mdwt render`.

use crate::CliError;
use crate::args::RenderArgs;
use crate::interrupt::{self, Interrupts};
use crate::progress::{self, Progress};
use crate::setup;
use mdwt_core::image::Layer;
use mdwt_integrator::Renderer;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Renders and writes the outputs; exit status 0, or `128 + signal` when SIGINT or
/// SIGTERM stopped the render early (what was rendered is still written).
pub fn run(a: RenderArgs) -> Result<ExitCode, CliError> {
    if a.distribute.is_some() || crate::distribute::launched_by_mpi() {
        return crate::distribute::run(a);
    }
    let checked = check(&a)?;
    let mut settings = setup::settings(&a.volume, &a.view, checked.method)?;
    settings.aovs = mdwt_setup::parse_aovs(&a.aov, mdwt_setup::Naming::Flags)?;
    let input = setup::scene(&a.volume, &a.view)?;
    (settings.width, settings.height) = setup::image_size(&a.view, &input.scene);
    if !a.quiet {
        for w in &input.warnings {
            eprintln!("warning: {w}");
        }
    }
    let mut renderer = Renderer::new(&input.scene, settings)
        .map_err(|e| CliError(format!("{}: {e}", input.label)))?;

    let interrupts = Interrupts::install()
        .map_err(|e| CliError(format!("cannot handle interrupt signals: {e}")))?;
    let start = Instant::now();
    let spp = a.view.spp;
    let mut progress = Progress::new(spp, checked.progress);
    {
        let _watcher = interrupts.watch(renderer.abort_handle());
        let mut per_sample = None;
        while renderer.samples_done() < spp && interrupts.received().is_none() {
            let done = renderer.samples_done();
            let n = pass_size(
                spp - done,
                per_sample,
                checked.watched(),
                start.elapsed(),
                checked.limit,
            );
            let before = renderer.stats().render_seconds;
            renderer.render_pass(n);
            let took = renderer.stats().render_seconds - before;
            let added = renderer.samples_done() - done;
            if added > 0 {
                per_sample = Some(took / added as f64);
            }
            progress.update(renderer.samples_done(), start.elapsed());
            if checked.limit.is_some_and(|l| start.elapsed() >= l) {
                break;
            }
        }
    }
    progress.finish();
    let outputs = Outputs {
        background: input.scene.background,
        macrocell: macrocell_sizes(&renderer.stats().macrocell_sizes),
        load_seconds: input.load_seconds,
        extra: serde_json::Map::new(),
    };
    write_outputs(&a, &renderer, &outputs)?;
    Ok(finish(&a, &renderer, interrupts.received()))
}

/// How long a pass may take when the progress display or the time limit looks in
/// between passes: the display's refresh, and the time limit's overshoot.
const WATCHED_PASS: f64 = 0.25;

/// Samples per pixel of the next pass, `left` still to do, a sample per pixel having
/// taken `per_sample` seconds so far: unwatched, one pass does all (see
/// [`mdwt_integrator::pass_samples`]); watched, passes grow to about [`WATCHED_PASS`]
/// and are cut to what fits before the limit.
fn pass_size(
    left: u32,
    per_sample: Option<f64>,
    watched: bool,
    elapsed: Duration,
    limit: Option<Duration>,
) -> u32 {
    if !watched {
        return left.max(1);
    }
    let budget = limit.map_or(WATCHED_PASS, |l| {
        WATCHED_PASS.min(l.saturating_sub(elapsed).as_secs_f64())
    });
    mdwt_integrator::pass_samples(left, per_sample, budget)
}

/// The flags of `render` checked before anything is loaded.
pub(crate) struct Checked {
    pub method: mdwt_integrator::Method,
    pub progress: progress::Mode,
    /// `--time-limit` (a limit too large for a `Duration` is none).
    pub limit: Option<Duration>,
}

/// Checks the flags that need no input: method, progress mode, output path, time
/// limit.
pub(crate) fn check(a: &RenderArgs) -> Result<Checked, CliError> {
    let method = setup::method(&a.method)?;
    let mode = progress::Mode::parse(&a.progress).ok_or_else(|| {
        CliError(format!(
            "--progress: unknown mode `{}` (accepted: auto, bar, plain, none)",
            a.progress
        ))
    })?;
    let mode = if a.quiet { progress::Mode::None } else { mode };
    check_output(&a.output)?;
    if let Some(t) = a.time_limit {
        if !(t.is_finite() && t > 0.0) {
            return Err(CliError(format!(
                "--time-limit: {t} must be a positive number of seconds"
            )));
        }
    }
    Ok(Checked {
        method,
        progress: mode,
        limit: a
            .time_limit
            .and_then(|t| Duration::try_from_secs_f64(t).ok()),
    })
}

impl Checked {
    /// Whether something looks in between passes: the progress display or the time
    /// limit.
    fn watched(&self) -> bool {
        self.progress != progress::Mode::None || self.limit.is_some()
    }
}

/// What the outputs need beyond the renderer.
pub(crate) struct Outputs {
    /// The scene's background (under `--background`).
    pub background: Option<glam::Vec3>,
    /// `macrocell` of `--stats`.
    pub macrocell: serde_json::Value,
    /// Seconds spent loading the input.
    pub load_seconds: f64,
    /// More `--stats` fields (a distributed render's ranks).
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// Writes the image, its layers and `--stats` of `renderer`.
pub(crate) fn write_outputs(
    a: &RenderArgs,
    renderer: &Renderer,
    outputs: &Outputs,
) -> Result<(), CliError> {
    let mut image = renderer.image();
    if is_png(&a.output) {
        // PNG has no layers: each goes beside the image as a false-colour picture.
        for layer in std::mem::take(&mut image.layers) {
            let path = layer_path(&a.output, &layer.name);
            mdwt_io::write_png(
                &path,
                &false_colour(&layer, image.width, image.height),
                false,
            )?;
            if !a.quiet {
                eprintln!("wrote {} ({})", path.display(), layer_legend(&layer));
            }
        }
    }
    // SPEC section 6: straight alpha over black; over another background the PNG is the
    // opaque picture over it.
    let background = renderer.settings().background.or(outputs.background);
    let alpha = !a.no_alpha && background.is_none_or(|b| b == glam::Vec3::ZERO);
    mdwt_io::write_image(&a.output, &image, alpha)?;
    let stats = renderer.stats();
    if let Some(path) = &a.stats {
        let mut json = serde_json::json!({
            "method": renderer.settings().method.name(),
            "width": renderer.settings().width,
            "height": renderer.settings().height,
            "spp": stats.spp,
            "threads": stats.threads,
            "seed": a.view.seed,
            "macrocell": outputs.macrocell,
            "load_seconds": outputs.load_seconds,
            "build_seconds": stats.build_seconds,
            "bvh_seconds": stats.bvh_seconds,
            "render_seconds": stats.render_seconds,
            "seconds_per_spp": stats.render_seconds / stats.spp.max(1) as f64,
            "density_samples": stats.density_samples,
            "null_collisions": stats.null_collisions,
            "accel_bytes": stats.accel_bytes,
        });
        if let Some(map) = json.as_object_mut() {
            map.extend(outputs.extra.clone());
        }
        let text = serde_json::to_string_pretty(&json)?;
        std::fs::write(path, text + "\n")
            .map_err(|e| CliError(format!("{}: {e}", path.display())))?;
    }
    Ok(())
}

/// The closing line and the exit status: `128 + signal` after an interrupt.
pub(crate) fn finish(a: &RenderArgs, renderer: &Renderer, signal: Option<i32>) -> ExitCode {
    let stats = renderer.stats();
    if let Some(signal) = signal {
        // Said even with --quiet: the output is not what was asked for.
        eprintln!(
            "interrupted by {}: wrote {} with {} of {} spp",
            interrupt::name(signal),
            a.output.display(),
            stats.spp,
            a.view.spp
        );
        return ExitCode::from((128 + signal) as u8);
    }
    if !a.quiet {
        eprintln!(
            "wrote {} ({}x{}, {} spp, {}, {:.2} s render, {:.2} s build)",
            a.output.display(),
            renderer.settings().width,
            renderer.settings().height,
            stats.spp,
            renderer.settings().method,
            stats.render_seconds,
            stats.build_seconds
        );
    }
    ExitCode::SUCCESS
}

fn is_png(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
}

/// `out.png` → `out.samples.png`.
fn layer_path(output: &Path, layer: &str) -> PathBuf {
    let stem = output.file_stem().and_then(|s| s.to_str()).unwrap_or("out");
    output.with_file_name(format!("{stem}.{layer}.png"))
}

fn layer_legend(layer: &Layer) -> String {
    let (lo, hi) = mdwt_core::image::finite_range(&layer.values);
    format!("{}: {lo:.3} (dark) to {hi:.3} (bright)", layer.name)
}

/// A layer as a viewable picture: the viridis map over its finite range; channel ids
/// get distinct colours.
fn false_colour(layer: &Layer, width: u32, height: u32) -> mdwt_core::Image {
    if layer.name == "channel" {
        mdwt_core::image::categorical(&layer.values, width, height)
    } else {
        mdwt_core::image::heatmap(&layer.values, width, height)
    }
}

/// Rejects an output path we cannot write before spending time on the render.
fn check_output(path: &Path) -> Result<(), CliError> {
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

/// The macrocell edges the render used (one per instance): one number when every
/// instance shares it (the usual case), else one per instance.
pub(crate) fn macrocell_sizes(sizes: &[u32]) -> serde_json::Value {
    match sizes {
        [first, rest @ ..] if rest.iter().all(|s| s == first) => (*first).into(),
        [] => serde_json::Value::Null,
        _ => sizes.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwatched_renders_take_one_pass() {
        assert_eq!(pass_size(16, None, false, Duration::ZERO, None), 16);
        assert_eq!(pass_size(16, Some(0.01), false, Duration::ZERO, None), 16);
    }

    #[test]
    fn watched_passes_grow_to_the_refresh_and_stop_at_the_limit() {
        let zero = Duration::ZERO;
        // The first pass is one sample per pixel: nothing is known of its cost.
        assert_eq!(pass_size(100, None, true, zero, None), 1);
        assert_eq!(pass_size(100, Some(0.01), true, zero, None), 25);
        // Near the limit the pass shrinks to what fits, at least one.
        let limit = Some(Duration::from_secs(1));
        assert_eq!(pass_size(100, Some(0.01), true, zero, limit), 25);
        let late = Duration::from_millis(950);
        assert_eq!(pass_size(100, Some(0.01), true, late, limit), 5);
        let past = Duration::from_secs(2);
        assert_eq!(pass_size(100, Some(0.01), true, past, limit), 1);
    }
}
