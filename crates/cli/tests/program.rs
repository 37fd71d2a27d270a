//! Running the `mdwt` program for end-to-end tests, and the checks SPEC section 7 puts
//! on what it prints.

use std::ffi::OsStr;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How long one run may take before it is killed and the test fails: every run of the
/// suite takes well under a second, so this only turns a hang into a failure.
pub const RUN_TIMEOUT: Duration = Duration::from_secs(60);

/// The program, run in a working directory (usually a test's temporary directory), so
/// that relative paths and default outputs land there.
#[derive(Clone, Debug)]
pub struct Mdwt {
    bin: PathBuf,
    dir: PathBuf,
}

/// What one run did.
#[derive(Clone, Debug)]
pub struct Run {
    /// The command line, for messages.
    pub args: Vec<String>,
    /// Exit status; `None` when the process was killed by a signal (an abort).
    pub code: Option<i32>,
    /// Everything written to stdout.
    pub stdout: String,
    /// Everything written to stderr.
    pub stderr: String,
    /// Wall-clock time of the run.
    pub elapsed: Duration,
}

impl Mdwt {
    /// The program at `bin`, run in `dir`.
    pub fn new(bin: impl Into<PathBuf>, dir: &Path) -> Self {
        Self {
            bin: bin.into(),
            dir: dir.to_path_buf(),
        }
    }

    /// The working directory of the runs.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Runs the program with `args` (without the program name), stdin closed. Panics
    /// when it cannot start or does not finish within [`RUN_TIMEOUT`].
    pub fn run<I, S>(&self, args: I) -> Run
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        let args: Vec<std::ffi::OsString> =
            args.into_iter().map(|a| a.as_ref().to_owned()).collect();
        let shown: Vec<String> = args
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        let start = Instant::now();
        let mut child = Command::new(&self.bin)
            .args(&args)
            .current_dir(&self.dir)
            .env("NO_COLOR", "1")
            .env("RUST_BACKTRACE", "0")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", self.bin.display()));
        // Drain both pipes on threads so that a chatty child never blocks on a full
        // pipe while we wait for it.
        let out = drain(child.stdout.take());
        let err = drain(child.stderr.take());
        let status = loop {
            match child.try_wait() {
                Ok(Some(status)) => break status,
                Ok(None) if start.elapsed() > RUN_TIMEOUT => {
                    let _ = child.kill();
                    let _ = child.wait();
                    panic!(
                        "mdwt {} did not finish within {RUN_TIMEOUT:?}",
                        shown.join(" ")
                    );
                }
                Ok(None) => std::thread::sleep(Duration::from_millis(2)),
                Err(e) => panic!("waiting for mdwt {}: {e}", shown.join(" ")),
            }
        };
        let elapsed = start.elapsed();
        Run {
            args: shown,
            code: status.code(),
            stdout: out.join().unwrap_or_default(),
            stderr: err.join().unwrap_or_default(),
            elapsed,
        }
    }
}

fn drain<R: Read + Send + 'static>(pipe: Option<R>) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut bytes = Vec::new();
        if let Some(mut p) = pipe {
            let _ = p.read_to_end(&mut bytes);
        }
        String::from_utf8_lossy(&bytes).into_owned()
    })
}

impl Run {
    /// The command line and both outputs, for assertion messages.
    pub fn describe(&self) -> String {
        format!(
            "mdwt {}\nexit: {:?}\n--- stdout ---\n{}\n--- stderr ---\n{}",
            self.args.join(" "),
            self.code,
            self.stdout,
            self.stderr
        )
    }

    /// Asserts that nothing panicked: a panic is a bug whatever the input (SPEC 7).
    pub fn assert_no_panic(&self) -> &Self {
        assert!(
            !self.stderr.contains("panicked") && !self.stdout.contains("panicked"),
            "the program panicked:\n{}",
            self.describe()
        );
        self
    }

    /// Asserts exit status 0 and no panic.
    pub fn assert_success(&self) -> &Self {
        self.assert_no_panic();
        assert_eq!(self.code, Some(0), "expected success:\n{}", self.describe());
        self
    }

    /// Asserts the SPEC section 7 failure: exit status 2, and stderr exactly one line
    /// that starts with `error:` and contains every one of `needles` (the file or flag,
    /// and words saying what is wrong). Returns that line.
    pub fn assert_usage_error(&self, needles: &[&str]) -> &str {
        self.assert_no_panic();
        assert_eq!(
            self.code,
            Some(2),
            "expected exit status 2:\n{}",
            self.describe()
        );
        let lines: Vec<&str> = self.stderr.lines().collect();
        assert_eq!(
            lines.len(),
            1,
            "expected exactly one line on stderr:\n{}",
            self.describe()
        );
        let line = lines[0];
        assert!(
            line.starts_with("error: "),
            "the line must start with `error: `:\n{}",
            self.describe()
        );
        for needle in needles {
            assert!(
                line.contains(needle),
                "the message should mention `{needle}`:\n{}",
                self.describe()
            );
        }
        line
    }
}
