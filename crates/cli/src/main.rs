//! The `mdwt` binary: everything lives in the `mdwt_cli` library so that tests can
//! build the very same program.

fn main() -> std::process::ExitCode {
    mdwt_cli::run(std::env::args_os())
}
