//! `mdwt-cli` is the top of mdwt's layers: the `mdwt` command. It parses arguments,
//! loads inputs through `mdwt-io`, hands a scene and settings to `mdwt-integrator`'s
//! [`Renderer`](mdwt_integrator::Renderer), shows progress and writes the result;
//! `mdwt bench` hands the scenes and settings to `mdwt-bench` instead, and `mdwt view`
//! drives a live `Renderer` from a window (winit, softbuffer). It holds no rendering
//! or measuring logic of its own.

mod args;
mod bench_cmd;
mod distribute;
mod info_cmd;
mod input;
mod interrupt;
mod progress;
mod render_cmd;
mod setup;
mod view;

/// The parsers of flag values, public for the fuzz targets in `fuzz/`; not a stable
/// API.
#[doc(hidden)]
pub mod value_parsers {
    pub use crate::args::{parse_camera, parse_dims, parse_exposure, parse_light, parse_vec3};
}

use std::ffi::OsString;
use std::process::ExitCode;

/// A failure reported to the user as one `error:` line, exit status 2 (SPEC section 7).
#[derive(Debug)]
pub struct CliError(pub String);

impl<E: std::fmt::Display> From<E> for CliError {
    fn from(e: E) -> Self {
        CliError(e.to_string())
    }
}

/// Writes a report to stdout. A closed pipe (`mdwt info ... | head`) is the reader's
/// choice, not an error, so write failures end the output quietly instead of panicking
/// as `print!` would.
pub(crate) fn print_stdout(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes()).and_then(|()| out.flush());
}

/// Runs the command line `args` (program name first) and returns the exit status.
pub fn run<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match args::parse(args) {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    let result = match cli.command {
        args::Command::Render(a) => render_cmd::run(a),
        args::Command::Info(a) => info_cmd::run(a).map(|()| ExitCode::SUCCESS),
        args::Command::Bench(a) => bench_cmd::run(a).map(|()| ExitCode::SUCCESS),
        args::Command::View(a) => view::run(a).map(|()| ExitCode::SUCCESS),
    };
    match result {
        Ok(code) => code,
        Err(CliError(msg)) => {
            // One line, whatever the underlying error put in it.
            eprintln!("error: {}", msg.replace('\n', " "));
            ExitCode::from(2)
        }
    }
}
