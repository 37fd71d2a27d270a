//! The `mdwt` binary: the command line itself lives in the `mdwt_cli` library
//! ([`mdwt_cli::run`]); the end-to-end tests in `tests/` run this binary.

fn main() -> std::process::ExitCode {
    mdwt_cli::run(std::env::args_os())
}
