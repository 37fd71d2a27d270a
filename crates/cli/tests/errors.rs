//! Bad input to the real `mdwt` program (SPEC sections 1, 2 and 7): every case must
//! exit with status 2 and one `error:` line on stderr that names the file or flag and
//! says what is wrong, and nothing may panic.

use crate::util::{setup, smooth_values, write_named_raw, write_text};
use mdwt_core::ScalarType;
use mdwt_test_support::fixtures::{raw_bytes_f32, raw_bytes_u8, write_raw_file};

/// A good 4x4x4 float32 channel named by its layout; returns its file name.
fn good_raw(dir: &std::path::Path) -> String {
    write_named_raw(
        dir,
        "a",
        [4, 4, 4],
        ScalarType::F32,
        &raw_bytes_f32(&smooth_values([4, 4, 4])),
    )
}

/// The flags of a quick render into `o.png`.
const QUICK: [&str; 8] = ["-o", "o.png", "--width", "8", "--height", "8", "--spp", "1"];

/// `mdwt render` with `args` and the quick settings.
fn render(mdwt: &crate::program::Mdwt, args: &[&str]) -> crate::program::Run {
    let mut all = vec!["render"];
    all.extend(args);
    all.extend(QUICK);
    mdwt.run(all)
}

#[test]
fn truncated_raw_file_names_the_file_and_both_sizes() {
    let (dir, mdwt) = setup();
    let name = write_named_raw(dir.path(), "short", [4, 4, 4], ScalarType::F32, &[0; 255]);
    render(&mdwt, &["--raw", &name]).assert_usage_error(&[&name, "255", "256"]);
    // `info` loads the same way.
    mdwt.run(["info", "--raw", &name])
        .assert_usage_error(&[&name, "255", "256"]);
}

#[test]
fn oversized_raw_file_names_the_file_and_both_sizes() {
    let (dir, mdwt) = setup();
    let name = write_named_raw(dir.path(), "long", [4, 4, 4], ScalarType::F32, &[0; 257]);
    render(&mdwt, &["--raw", &name]).assert_usage_error(&[&name, "257", "256"]);
}

#[test]
fn wrong_dims_override_is_a_size_error() {
    let (dir, mdwt) = setup();
    let name = good_raw(dir.path());
    let line = render(&mdwt, &["--raw", &name, "--dims", "4,4,5"])
        .assert_usage_error(&[&name, "256", "320"])
        .to_string();
    assert!(
        line.contains("4x4x5"),
        "the message shows the override: {line}"
    );
}

#[test]
fn malformed_dims_and_spacing_name_the_flag() {
    let (dir, mdwt) = setup();
    let name = good_raw(dir.path());
    render(&mdwt, &["--raw", &name, "--dims", "4,4"]).assert_usage_error(&["--dims", "3"]);
    render(&mdwt, &["--raw", &name, "--dims", "4,x,4"]).assert_usage_error(&["--dims", "`x`"]);
    render(&mdwt, &["--raw", &name, "--spacing", "0,1,1"]).assert_usage_error(&["--spacing"]);
}

#[test]
fn unknown_type_lists_the_accepted_ones() {
    let (dir, mdwt) = setup();
    let name = good_raw(dir.path());
    render(&mdwt, &["--raw", &name, "--type", "float16"])
        .assert_usage_error(&["--type", "float16", "float32", "uint8"]);
    // A misspelt type in the file name names the file.
    let typo = "v_4x4x4_flaot32.raw";
    write_raw_file(dir.path(), typo, &[0; 256]);
    render(&mdwt, &["--raw", typo]).assert_usage_error(&[typo, "flaot32", "float32"]);
}

#[test]
fn name_without_layout_asks_for_dims_and_type() {
    let (dir, mdwt) = setup();
    write_raw_file(dir.path(), "plain.raw", &[0; 64]);
    render(&mdwt, &["--raw", "plain.raw"]).assert_usage_error(&["plain.raw", "--dims", "--type"]);
    render(&mdwt, &["--raw", "plain.raw", "--dims", "4,4,4"]).assert_usage_error(&[
        "plain.raw",
        "voxel type",
        "--type",
    ]);
    // With both, it loads.
    render(
        &mdwt,
        &[
            "--raw",
            "plain.raw",
            "--dims",
            "4,4,4",
            "--type",
            "uint8",
            "--quiet",
        ],
    )
    .assert_success();
}

#[test]
fn malformed_tf_json_names_the_file() {
    let (dir, mdwt) = setup();
    let raw = good_raw(dir.path());
    let tf = write_text(
        dir.path(),
        "unclosed.json",
        r#"{ "color": [[0, 1, 0, 0]], "opacity": [[0, 0], [1, 1]]"#,
    );
    render(&mdwt, &["--raw", &raw, "--tf", &tf]).assert_usage_error(&[&tf, "JSON", "line 1"]);
    // Well-formed JSON of the wrong shape.
    let tf = write_text(dir.path(), "shape.json", r#"{ "colour": [] }"#);
    render(&mdwt, &["--raw", &raw, "--tf", &tf]).assert_usage_error(&[&tf, "transfer function"]);
}

#[test]
fn tf_values_outside_the_unit_interval_are_errors() {
    let (dir, mdwt) = setup();
    let raw = good_raw(dir.path());
    let cases = [
        (
            "colour.json",
            r#"{ "color": [[0, 1.5, 0, 0]], "opacity": [[0, 0], [1, 1]] }"#,
            "1.5",
        ),
        (
            "opacity.json",
            r#"{ "color": [[0, 1, 0, 0]], "opacity": [[0, 0], [1, 2]] }"#,
            "2",
        ),
        (
            "x.json",
            r#"{ "color": [[0, 1, 0, 0]], "opacity": [[0, 0], [1.25, 1]] }"#,
            "1.25",
        ),
        (
            "negative.json",
            r#"{ "color": [[0, -0.5, 0, 0]], "opacity": [[0, 0], [1, 1]] }"#,
            "-0.5",
        ),
    ];
    for (name, text, value) in cases {
        let tf = write_text(dir.path(), name, text);
        render(&mdwt, &["--raw", &raw, "--tf", &tf]).assert_usage_error(&[&tf, value, "[0, 1]"]);
    }
}

#[test]
fn unsorted_tf_is_an_error() {
    let (dir, mdwt) = setup();
    let raw = good_raw(dir.path());
    let tf = write_text(
        dir.path(),
        "unsorted.json",
        r#"{ "color": [[0, 1, 0, 0]], "opacity": [[0.75, 0], [0.25, 1]] }"#,
    );
    render(&mdwt, &["--raw", &raw, "--tf", &tf]).assert_usage_error(&[&tf, "sorted"]);
}

#[test]
fn missing_raw_file_names_it() {
    let (_dir, mdwt) = setup();
    let name = "gone_4x4x4_float32.raw";
    let line = render(&mdwt, &["--raw", name])
        .assert_usage_error(&[name])
        .to_string();
    if cfg!(unix) {
        assert!(line.contains("No such file"), "{line}");
    }
    mdwt.run(["info", "--raw", name])
        .assert_usage_error(&[name]);
}

#[test]
fn raw_path_that_is_a_directory_is_an_error() {
    let (dir, mdwt) = setup();
    let name = "d_4x4x4_uint8.raw";
    std::fs::create_dir(dir.path().join(name)).unwrap();
    render(&mdwt, &["--raw", name]).assert_usage_error(&[name]);
}

#[test]
fn missing_tf_that_is_not_a_colour_map_says_both() {
    let (dir, mdwt) = setup();
    let raw = good_raw(dir.path());
    render(&mdwt, &["--raw", &raw, "--tf", "nosuch.json"]).assert_usage_error(&[
        "nosuch.json",
        "colour map",
        "viridis",
    ]);
    // A directory is not a TF file either.
    std::fs::create_dir(dir.path().join("tfdir")).unwrap();
    render(&mdwt, &["--raw", &raw, "--tf", "tfdir"]).assert_usage_error(&["tfdir"]);
}

#[test]
fn dims_whose_product_overflows_are_refused() {
    let (dir, mdwt) = setup();
    write_raw_file(dir.path(), "small.raw", &[0; 16]);
    let m = "4294967295,4294967295,4294967295";
    render(
        &mdwt,
        &["--raw", "small.raw", "--dims", m, "--type", "uint8"],
    )
    .assert_usage_error(&["small.raw", "overflow"]);
    // A name carrying such dims fails the same way.
    let huge = "huge_4294967295x4294967295x4294967295_uint8.raw";
    write_raw_file(dir.path(), huge, &[0; 16]);
    render(&mdwt, &["--raw", huge]).assert_usage_error(&[huge, "overflow"]);
    // Zero is no dimension.
    render(
        &mdwt,
        &["--raw", "small.raw", "--dims", "0,4,4", "--type", "uint8"],
    )
    .assert_usage_error(&["small.raw"]);
}

#[test]
fn dims_beyond_memory_fail_on_size_quickly_without_allocating() {
    let (dir, mdwt) = setup();
    write_raw_file(dir.path(), "small.raw", &[0; 16]);
    // 8e15 bytes: an attempt to allocate them would abort (a signal, not status 2).
    let run = render(
        &mdwt,
        &[
            "--raw",
            "small.raw",
            "--dims",
            "100000,100000,100000",
            "--type",
            "float64",
        ],
    );
    run.assert_usage_error(&["small.raw", "16", "8000000000000000"]);
    assert!(
        run.elapsed.as_secs_f64() < 10.0,
        "refusing took {:?}",
        run.elapsed
    );
    // The same through `info`.
    mdwt.run([
        "info",
        "--raw",
        "small.raw",
        "--dims",
        "100000,100000,100000",
        "--type",
        "float64",
    ])
    .assert_usage_error(&["small.raw", "8000000000000000"]);
}

#[test]
fn channels_of_different_dims_name_both_files() {
    let (dir, mdwt) = setup();
    let a = good_raw(dir.path());
    let b = write_named_raw(
        dir.path(),
        "b",
        [4, 4, 5],
        ScalarType::U8,
        &raw_bytes_u8(&[1; 80]),
    );
    render(&mdwt, &["--raw", &a, "--raw", &b]).assert_usage_error(&[&a, &b, "4x4x4", "4x4x5"]);
}

#[test]
fn more_tfs_than_raw_files() {
    let (dir, mdwt) = setup();
    let raw = good_raw(dir.path());
    render(&mdwt, &["--raw", &raw, "--tf", "viridis", "--tf", "magma"])
        .assert_usage_error(&["magma", "--tf", "--raw"]);
    // A TF without any volume.
    render(&mdwt, &["--tf", "viridis"]).assert_usage_error(&["--tf"]);
}

#[test]
fn unknown_method_lists_the_accepted_ones() {
    let (_dir, mdwt) = setup();
    render(&mdwt, &["--method", "woodcock"])
        .assert_usage_error(&["--method", "woodcock", "1dda", "ndda"]);
}

#[test]
fn bad_cameras_name_the_flag() {
    let (_dir, mdwt) = setup();
    render(&mdwt, &["--camera", "1,2,3"]).assert_usage_error(&["--camera", "10", "3"]);
    render(&mdwt, &["--camera", "0,0,5,0,0,0,0,1,0,x"]).assert_usage_error(&["--camera", "`x`"]);
    // Eye == target: no view direction.
    render(&mdwt, &["--camera", "1,1,1,1,1,1,0,1,0,40"])
        .assert_usage_error(&["--camera", "eye and target"]);
    // Up along the view direction.
    render(&mdwt, &["--camera", "0,0,5,0,0,0,0,0,1,40"]).assert_usage_error(&["--camera", "up"]);
    // Field of view out of (0, 180).
    render(&mdwt, &["--camera", "0,0,5,0,0,0,0,1,0,180"])
        .assert_usage_error(&["--camera", "field of view"]);
}

#[test]
fn bad_outputs_are_refused_before_rendering() {
    let (_dir, mdwt) = setup();
    let run = mdwt.run([
        "render",
        "-o",
        "picture.bmp",
        "--width",
        "8",
        "--height",
        "8",
    ]);
    run.assert_usage_error(&["picture.bmp", ".png", ".exr"]);
    let run = mdwt.run([
        "render",
        "-o",
        "nodir/o.png",
        "--width",
        "8",
        "--height",
        "8",
    ]);
    run.assert_usage_error(&["nodir/o.png", "does not exist"]);
}

#[test]
fn bad_numbers_name_their_flag() {
    let (_dir, mdwt) = setup();
    render(&mdwt, &["--unit-distance", "0"]).assert_usage_error(&["--unit-distance"]);
    render(&mdwt, &["--unit-distance", "-1"]).assert_usage_error(&["--unit-distance", "-1"]);
    render(&mdwt, &["--time-limit", "0"]).assert_usage_error(&["--time-limit"]);
    render(&mdwt, &["--time-limit", "-2"]).assert_usage_error(&["--time-limit", "-2"]);
    render(&mdwt, &["--threads", "0"]).assert_usage_error(&["--threads"]);
    render(&mdwt, &["--background", "1,nan,0"]).assert_usage_error(&["--background"]);
    mdwt.run(["render", "-o", "o.png", "--width", "0"])
        .assert_usage_error(&["--width"]);
    mdwt.run(["render", "-o", "o.png", "--spp", "many"])
        .assert_usage_error(&["--spp"]);
}

#[test]
fn unknown_flag_is_named() {
    let (_dir, mdwt) = setup();
    render(&mdwt, &["--frobnicate"]).assert_usage_error(&["--frobnicate"]);
    mdwt.run(["info", "--frobnicate"])
        .assert_usage_error(&["--frobnicate"]);
    mdwt.run(["paint"]).assert_usage_error(&["paint"]);
}

#[test]
fn scene_and_raw_files_together_are_refused() {
    let (dir, mdwt) = setup();
    let raw = good_raw(dir.path());
    write_text(
        dir.path(),
        "vol/volume.json",
        &format!(r#"{{ "channels": [ {{ "uri": "../{raw}" }} ] }}"#),
    );
    render(&mdwt, &["vol", "--raw", &raw]).assert_usage_error(&["--raw"]);
    render(&mdwt, &["vol", "--dims", "4,4,4"]).assert_usage_error(&["vol", "--dims"]);
}

#[test]
fn volume_json_with_zero_channels() {
    let (dir, mdwt) = setup();
    write_text(dir.path(), "empty/volume.json", r#"{ "channels": [] }"#);
    render(&mdwt, &["empty"]).assert_usage_error(&["volume.json", "channel"]);
    mdwt.run(["info", "empty"])
        .assert_usage_error(&["volume.json", "channel"]);
}

#[test]
fn malformed_volume_json() {
    let (dir, mdwt) = setup();
    write_text(
        dir.path(),
        "broken/volume.json",
        "{ \"channels\": [ { \"uri\": \"a_4x4x4_float32.raw\" }\n",
    );
    render(&mdwt, &["broken"]).assert_usage_error(&["volume.json", "line"]);
    // Unknown keys are typos, not silently ignored.
    write_text(
        dir.path(),
        "typo/volume.json",
        r#"{ "chanels": [ { "uri": "a_4x4x4_float32.raw" } ] }"#,
    );
    render(&mdwt, &["typo"]).assert_usage_error(&["volume.json", "chanels"]);
    // A manifest whose channel file is missing names that file.
    write_text(
        dir.path(),
        "nofile/volume.json",
        r#"{ "channels": [ { "uri": "missing_4x4x4_float32.raw" } ] }"#,
    );
    render(&mdwt, &["nofile"]).assert_usage_error(&["missing_4x4x4_float32.raw"]);
    // A scene path that does not exist.
    render(&mdwt, &["nowhere"]).assert_usage_error(&["nowhere"]);
}
