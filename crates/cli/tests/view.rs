//! `mdwt view` where no window can open (SPEC sections 7 and 8): bad flags and a
//! missing display are one `error:` line and exit status 2, before any input is
//! loaded. The window itself is tested under Xvfb by scripts/test_viewer.sh.

use std::process::Command;

use crate::util::BIN;

/// Runs `mdwt view args` with no display; returns the exit code and stderr.
fn view_without_display(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(BIN)
        .arg("view")
        .args(args)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("cannot run mdwt");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_one_error(code: Option<i32>, stderr: &str, words: &[&str]) {
    assert_eq!(code, Some(2), "{stderr}");
    let lines: Vec<_> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one line: {stderr}");
    assert!(lines[0].starts_with("error: "), "{stderr}");
    for w in words {
        assert!(lines[0].contains(w), "`{w}` in {stderr}");
    }
}

#[test]
fn no_display_is_an_error_before_the_input_is_read() {
    // The input does not exist: the display is checked first, so that a big volume is
    // not loaded for nothing.
    let (code, err) = view_without_display(&["no-such-volume.raw"]);
    assert_one_error(code, &err, &["cannot open a window", "DISPLAY"]);
}

#[test]
fn bad_flags_are_errors_before_the_display() {
    let (code, err) = view_without_display(&["--method", "fast"]);
    assert_one_error(code, &err, &["--method", "fast"]);
    let (code, err) = view_without_display(&["--pass-ms", "0"]);
    assert_one_error(code, &err, &["--pass-ms"]);
    let (code, err) = view_without_display(&["--shadow-estimator", "guess"]);
    assert_one_error(code, &err, &["--shadow-estimator"]);
}

#[test]
fn help_describes_the_viewer() {
    let out = Command::new(BIN)
        .args(["view", "--help"])
        .output()
        .expect("cannot run mdwt");
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("refinement pauses"), "{text}");
    assert!(text.contains("--pass-ms"), "{text}");
}
