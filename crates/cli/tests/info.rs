//! `mdwt info` and the top-level command line, run as a user would.

use crate::program::Run;
use crate::util::{setup, write_named_raw, write_text};
use mdwt_core::ScalarType;
use mdwt_test_support::fixtures::{raw_bytes_f32, raw_bytes_u8};

const DIMS: [u32; 3] = [6, 5, 4];
const VOXELS: usize = 6 * 5 * 4;

/// Writes a uint8 channel holding 3..=122 and a float32 channel holding −1.5 + i/4
/// with voxel 7 NaN; returns both file names.
fn write_two_channels(dir: &std::path::Path) -> (String, String) {
    let bytes: Vec<u8> = (0..VOXELS).map(|i| 3 + i as u8).collect();
    let u8s = write_named_raw(dir, "label", DIMS, ScalarType::U8, &raw_bytes_u8(&bytes));
    let mut floats: Vec<f32> = (0..VOXELS).map(|i| -1.5 + i as f32 / 4.0).collect();
    floats[7] = f32::NAN;
    let f32s = write_named_raw(dir, "field", DIMS, ScalarType::F32, &raw_bytes_f32(&floats));
    (u8s, f32s)
}

/// The whitespace-separated fields of the channel row of `name`.
fn channel_row<'a>(run: &'a Run, name: &str) -> Vec<&'a str> {
    run.stdout
        .lines()
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .find(|f| f.len() == 6 && f[1] == name)
        .unwrap_or_else(|| panic!("no channel row for {name}:\n{}", run.describe()))
}

fn assert_lists(run: &Run, needles: &[&str]) {
    for n in needles {
        assert!(
            run.stdout.contains(n),
            "stdout should contain `{n}`:\n{}",
            run.describe()
        );
    }
}

#[test]
fn info_on_raw_files_lists_channels_ranges_grids_and_memory() {
    let (dir, mdwt) = setup();
    let (u8s, f32s) = write_two_channels(dir.path());
    // No --tf: `info` uses the default colour maps, as `render` does.
    let run = mdwt.run(["info", "--raw", &u8s, "--raw", &f32s, "--macrocell", "2"]);
    run.assert_success();
    assert_lists(
        &run,
        &[
            &u8s,
            &f32s,
            "6 x 5 x 4 voxels",
            "2 channel(s)",
            // ceil(6/2) x ceil(5/2) x ceil(4/2) macrocells of 2 voxels.
            "2 voxels per edge, grid 3 x 3 x 2 = 18 cells",
            "memory (MiB)",
            "multiple (2 x 3 x 3 x 2)",
            "cumulative (1 x 3 x 3 x 2)",
        ],
    );
    assert_eq!(
        channel_row(&run, "label"),
        ["0", "label", "uint8", "3", "122", "0"]
    );
    // The NaN voxel is counted and left out of the range.
    let max = -1.5 + (VOXELS - 1) as f64 / 4.0;
    let row = channel_row(&run, "field");
    assert_eq!(row[..3], ["1", "field", "float32"]);
    assert_eq!(row[3].parse::<f64>().unwrap(), -1.5, "{row:?}");
    assert_eq!(row[4].parse::<f64>().unwrap(), max, "{row:?}");
    assert_eq!(row[5], "1", "one non-finite voxel: {row:?}");
    // The memory rows hold numbers; the base data is 120 + 480 bytes.
    for label in ["multiple", "cumulative"] {
        let line = run
            .stdout
            .lines()
            .find(|l| l.trim_start().starts_with(label))
            .unwrap();
        let numbers: Vec<f64> = line
            .split_whitespace()
            .rev()
            .take(4)
            .map(|s| s.parse().unwrap_or_else(|_| panic!("`{s}` in `{line}`")))
            .collect();
        assert!(numbers.iter().all(|&n| n >= 0.0), "{line}");
    }
    assert_lists(&run, &["base 600"]);
    // And nothing on stderr.
    assert_eq!(run.stderr, "", "{}", run.describe());
}

#[test]
fn info_takes_tfs_and_overrides() {
    let (dir, mdwt) = setup();
    let (u8s, _) = write_two_channels(dir.path());
    let tf = write_text(
        dir.path(),
        "zero.json",
        r#"{ "color": [[0, 1, 1, 1]], "opacity": [[0, 0]] }"#,
    );
    // A TF that is transparent everywhere empties every macrocell.
    let run = mdwt.run(["info", "--raw", &u8s, "--tf", &tf]);
    run.assert_success();
    assert_lists(&run, &["(100.0%)", "grid 1 x 1 x 1 = 1 cells"]);
    // --dims and --type override the name: the same 120 bytes as 10x3x2 int16.
    let run = mdwt.run(["info", "--raw", &u8s, "--dims", "10,3,2", "--type", "int16"]);
    run.assert_success();
    assert_lists(&run, &["10 x 3 x 2 voxels"]);
    assert_eq!(channel_row(&run, "label")[2], "int16");
}

#[test]
fn info_on_a_volume_directory() {
    let (dir, mdwt) = setup();
    let (u8s, f32s) = write_two_channels(dir.path());
    write_text(
        dir.path(),
        "vol/volume.json",
        &format!(
            r#"{{ "spacing": [0.5, 1, 2], "macrocell_size": 3, "channels": [
                {{ "uri": "../{u8s}" }}, {{ "uri": "../{f32s}", "transfer_function": "viridis.json" }} ] }}"#
        ),
    );
    write_text(
        dir.path(),
        "vol/viridis.json",
        r#"{ "domain": [-1, 20], "color": [[0, 0, 0, 1], [1, 1, 1, 0]], "opacity": [[0, 0], [1, 0.5]] }"#,
    );
    let run = mdwt.run(["info", "vol"]);
    run.assert_success();
    assert_lists(
        &run,
        &[
            "vol",
            "6 x 5 x 4 voxels, spacing 0.5 x 1 x 2, 2 channel(s)",
            // The manifest's macrocell size: ceil(6/3) x ceil(5/3) x ceil(4/3).
            "3 voxels per edge, grid 2 x 2 x 2 = 8 cells",
            "multiple (2 x 2 x 2 x 2)",
        ],
    );
    assert_eq!(channel_row(&run, "label")[2..], ["uint8", "3", "122", "0"]);
    assert_eq!(channel_row(&run, "field")[5], "1");
    // A manifest file named directly works too.
    mdwt.run(["info", "vol/volume.json"]).assert_success();
}

#[test]
fn info_on_the_demo() {
    let (_dir, mdwt) = setup();
    let run = mdwt.run(["info"]);
    run.assert_success();
    assert_lists(&run, &["demo", "channel(s)", "macrocells", "memory (MiB)"]);
}

#[test]
fn help_and_version_exit_zero() {
    let (_dir, mdwt) = setup();
    for args in [
        &["--help"][..],
        &["-h"],
        &["render", "--help"],
        &["info", "--help"],
        &["help"],
    ] {
        let run = mdwt.run(args);
        run.assert_success();
        assert!(run.stdout.contains("Usage"), "{}", run.describe());
    }
    let run = mdwt.run(["render", "--help"]);
    for flag in [
        "--raw", "--tf", "--dims", "--method", "--camera", "--stats", "--seed",
    ] {
        assert!(run.stdout.contains(flag), "render --help lists {flag}");
    }
    let run = mdwt.run(["--version"]);
    run.assert_success();
    assert!(run.stdout.starts_with("mdwt "), "{}", run.describe());
}

#[test]
fn no_arguments_is_bad_usage() {
    let (_dir, mdwt) = setup();
    let run = mdwt.run::<[&str; 0], &str>([]);
    // One `error:` line that names what is missing, like every other usage error.
    run.assert_usage_error(&["missing command", "render"]);
}
