//! `mdwt render` run as a user would (SPEC sections 5, 6 and 7): the demo, raw volumes
//! with TF files, every method, both image formats, statistics, determinism across
//! thread counts, time limits and `--quiet`.

use crate::program::Mdwt;
use crate::util::{read_png, setup, smooth_values, write_named_raw, write_tf};
use mdwt_core::{Image, ScalarType};
use mdwt_test_support::fixtures::{raw_bytes_f32, raw_bytes_u8};
use serde_json::Value;
use std::path::Path;

/// Bytes 25 of a PNG file is the IHDR colour type: 2 = RGB, 6 = RGBA.
fn png_colour_type(path: &Path) -> u8 {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is a PNG",
        path.display()
    );
    assert_eq!(&bytes[12..16], b"IHDR");
    bytes[25]
}

/// Asserts that `image` is `w`x`h` and shows both medium (alpha > 0) and background
/// (alpha 0).
fn assert_medium_and_background(image: &Image, w: u32, h: u32, what: &str) {
    assert_eq!((image.width, image.height), (w, h), "{what}: size");
    assert!(
        image.pixels.iter().any(|p| p[3] > 0.0),
        "{what}: no pixel shows the volume"
    );
    assert!(
        image.pixels.iter().any(|p| p[3] == 0.0),
        "{what}: no pixel shows the background"
    );
}

fn read_stats(path: &Path) -> serde_json::Map<String, Value> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    match serde_json::from_str(&text) {
        Ok(Value::Object(map)) => map,
        other => panic!("{}: not a JSON object: {other:?}\n{text}", path.display()),
    }
}

/// Writes a small two-channel raw volume with TF files whose render at the default
/// camera shows medium and background, and returns the `--raw`/`--tf` flags for it.
/// Building the demo takes most of a second, this a millisecond: tests that are not
/// about the demo use it.
fn small_scene(dir: &Path) -> Vec<String> {
    let dims = [12, 10, 8];
    let values = smooth_values(dims);
    let density = write_named_raw(
        dir,
        "density",
        dims,
        ScalarType::F32,
        &raw_bytes_f32(&values),
    );
    let bytes: Vec<u8> = values.iter().rev().map(|v| (v * 255.0) as u8).collect();
    let temp = write_named_raw(
        dir,
        "temperature",
        dims,
        ScalarType::U8,
        &raw_bytes_u8(&bytes),
    );
    let tf0 = write_tf(dir, "density.json", [0.0, 1.0], [0.9, 0.3, 0.1], 0.8);
    let tf1 = write_tf(dir, "temperature.json", [0.0, 255.0], [0.1, 0.4, 0.9], 0.6);
    [
        "--raw", &density, "--raw", &temp, "--tf", &tf0, "--tf", &tf1,
    ]
    .map(String::from)
    .to_vec()
}

/// Renders the small scene of [`small_scene`] with `extra` flags into `name`.
fn small(mdwt: &Mdwt, name: &str, extra: &[&str]) {
    let mut args: Vec<String> = small_scene(mdwt.dir());
    args.splice(
        0..0,
        [
            "render", "-o", name, "--width", "24", "--height", "16", "--spp", "2",
        ]
        .map(String::from),
    );
    args.extend(extra.iter().map(|s| s.to_string()));
    mdwt.run(args).assert_success();
}

/// Renders the demo with `extra` flags into `name` at a tiny size.
fn demo(mdwt: &Mdwt, name: &str, extra: &[&str]) {
    let mut args = vec![
        "render", "-o", name, "--width", "24", "--height", "16", "--spp", "2",
    ];
    args.extend(extra);
    mdwt.run(args).assert_success();
}

#[test]
fn the_demo_renders_to_png() {
    let (dir, mdwt) = setup();
    let run = mdwt.run([
        "render", "-o", "demo.png", "--width", "64", "--height", "48", "--spp", "2",
    ]);
    run.assert_success();
    // Without --quiet the program says what it wrote, on stderr.
    assert!(run.stderr.contains("demo.png"), "{}", run.describe());
    assert!(run.stdout.is_empty(), "{}", run.describe());
    let path = dir.path().join("demo.png");
    assert_eq!(png_colour_type(&path), 6, "RGBA by default");
    assert_medium_and_background(&read_png(&path), 64, 48, "demo.png");
}

#[test]
fn the_demo_renders_to_exr() {
    let (dir, mdwt) = setup();
    demo(&mdwt, "demo.exr", &[]);
    let image =
        mdwt_io::read_exr_rgba(&dir.path().join("demo.exr")).unwrap_or_else(|e| panic!("{e}"));
    assert_medium_and_background(&image, 24, 16, "demo.exr");
    assert!(
        image.pixels.iter().flatten().all(|v| v.is_finite()),
        "EXR values are finite"
    );
    // Upper-case extensions are the same formats.
    small(&mdwt, "DEMO.PNG", &[]);
    small(&mdwt, "DEMO.EXR", &[]);
    assert_eq!(
        mdwt_io::read_exr_rgba(&dir.path().join("DEMO.EXR"))
            .unwrap()
            .width,
        24
    );
    assert_eq!(png_colour_type(&dir.path().join("DEMO.PNG")), 6);
}

#[test]
fn no_alpha_writes_rgb() {
    let (dir, mdwt) = setup();
    small(&mdwt, "rgb.png", &["--no-alpha"]);
    let path = dir.path().join("rgb.png");
    assert_eq!(png_colour_type(&path), 2, "RGB without alpha");
    let image = read_png(&path);
    assert_eq!((image.width, image.height), (24, 16));
    // read_png gives alpha 1 where the file has none.
    assert!(image.pixels.iter().all(|p| p[3] == 1.0));
    // The colours are those of the RGBA render (straight alpha, SPEC section 6)
    // composited over the black background, up to 8-bit rounding.
    small(&mdwt, "rgba.png", &[]);
    let rgba = read_png(&dir.path().join("rgba.png"));
    for (a, b) in image.pixels.iter().zip(&rgba.pixels) {
        for c in 0..3 {
            assert!((a[c] - b[c] * b[3]).abs() <= 1.5 / 255.0, "{a:?} vs {b:?}");
        }
    }
}

#[test]
fn a_two_channel_raw_volume_with_tf_files_renders() {
    let (dir, mdwt) = setup();
    let flags = small_scene(dir.path());
    let (density, temp) = (&flags[1], &flags[3]);
    for method in ["1dda", "ndda"] {
        let out = format!("two-{method}.png");
        let mut args = vec!["render", "-o", &out, "--width", "32", "--height", "24"];
        args.extend(["--spp", "2", "--method", method, "--quiet"]);
        args.extend(flags.iter().map(String::as_str));
        mdwt.run(args).assert_success();
        assert_medium_and_background(&read_png(&dir.path().join(&out)), 32, 24, &out);
    }
    // A built-in colour map name serves as a TF too, and a channel may go without one.
    mdwt.run([
        "render",
        "--raw",
        density,
        "--raw",
        temp,
        "--tf",
        "magma",
        "-o",
        "maps.png",
        "--width",
        "16",
        "--height",
        "12",
        "--spp",
        "1",
        "--spacing",
        "1,1,2",
        "--macrocell",
        "4",
        "--camera",
        "-20,6,-30,6,5,8,0,1,0,35",
    ])
    .assert_success();
    assert_eq!(read_png(&dir.path().join("maps.png")).width, 16);
}

#[test]
fn every_method_renders_the_demo() {
    let (dir, mdwt) = setup();
    let mut methods: Vec<String> = [
        "ndda",
        "1dda",
        "1dda-clocks",
        "cumulative",
        "blend-max",
        "blend-mix",
    ]
    .map(String::from)
    .to_vec();
    // And whatever else the renderer offers.
    for m in mdwt_integrator::Method::ALL {
        let name = m.name().to_string();
        if !methods.contains(&name) {
            methods.push(name);
        }
    }
    for method in &methods {
        let out = format!("{method}.png");
        mdwt.run([
            "render", "-o", &out, "--width", "16", "--height", "12", "--spp", "1", "--method",
            method, "--quiet",
        ])
        .assert_success();
        assert_medium_and_background(&read_png(&dir.path().join(&out)), 16, 12, method);
    }
}

#[test]
fn stats_json_has_the_spec_keys() {
    let (dir, mdwt) = setup();
    demo(
        &mdwt,
        "s.png",
        &["--stats", "s.json", "--method", "ndda", "--threads", "2"],
    );
    let stats = read_stats(&dir.path().join("s.json"));
    assert_eq!(stats["method"], "ndda");
    for (key, expected) in [("width", 24), ("height", 16), ("spp", 2), ("threads", 2)] {
        assert_eq!(stats[key].as_u64(), Some(expected), "{key}: {stats:?}");
    }
    for key in ["load_seconds", "build_seconds", "render_seconds"] {
        let v = stats[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} is a number: {stats:?}"));
        assert!(v >= 0.0 && v.is_finite(), "{key} = {v}");
    }
    for key in ["density_samples", "null_collisions", "accel_bytes"] {
        assert!(stats[key].is_u64(), "{key} is a whole number: {stats:?}");
    }
    assert!(stats["density_samples"].as_u64().unwrap() > 0, "{stats:?}");
    assert!(stats["accel_bytes"].as_u64().unwrap() > 0, "{stats:?}");
}

#[test]
fn same_seed_same_bytes_whatever_the_thread_count() {
    let (dir, mdwt) = setup();
    let read = |name: &str| std::fs::read(dir.path().join(name)).unwrap();
    demo(&mdwt, "t1.png", &["--seed", "5", "--threads", "1"]);
    demo(&mdwt, "t2.png", &["--seed", "5", "--threads", "2"]);
    demo(&mdwt, "s6.png", &["--seed", "6", "--threads", "2"]);
    assert_eq!(read("t1.png"), read("t2.png"), "threads change the image");
    assert_ne!(read("t1.png"), read("s6.png"), "the seed changes nothing");
    // The same for another method, more threads than cores, and EXR output.
    for method in ["ndda", "cumulative", "blend-mix"] {
        let (a, b, c) = (
            format!("{method}-1.exr"),
            format!("{method}-3.exr"),
            format!("{method}-s.exr"),
        );
        small(
            &mdwt,
            &a,
            &["--method", method, "--seed", "5", "--threads", "1"],
        );
        small(
            &mdwt,
            &b,
            &["--method", method, "--seed", "5", "--threads", "3"],
        );
        small(
            &mdwt,
            &c,
            &["--method", method, "--seed", "9", "--threads", "3"],
        );
        assert_eq!(read(&a), read(&b), "{method}: threads change the image");
        assert_ne!(read(&a), read(&c), "{method}: the seed changes nothing");
    }
    let (a, b) = (
        mdwt_io::read_exr_rgba(&dir.path().join("ndda-1.exr")).unwrap(),
        mdwt_io::read_exr_rgba(&dir.path().join("ndda-3.exr")).unwrap(),
    );
    assert_eq!(a.pixels, b.pixels);
}

#[test]
fn a_small_time_limit_still_writes_an_image() {
    let (dir, mdwt) = setup();
    mdwt.run([
        "render",
        "-o",
        "t.png",
        "--width",
        "32",
        "--height",
        "24",
        "--spp",
        "100000",
        "--time-limit",
        "0.001",
        "--stats",
        "t.json",
        "--quiet",
    ])
    .assert_success();
    let stats = read_stats(&dir.path().join("t.json"));
    let spp = stats["spp"].as_u64().unwrap();
    assert!((1..100000).contains(&spp), "spp {spp}");
    assert_medium_and_background(&read_png(&dir.path().join("t.png")), 32, 24, "t.png");
    // A limit too large for any clock is no limit, not a crash.
    small(&mdwt, "u.png", &["--time-limit", "1e300", "--quiet"]);
}

#[test]
fn quiet_prints_nothing() {
    let (dir, mdwt) = setup();
    let run = mdwt.run([
        "render", "-o", "q.png", "--width", "16", "--height", "12", "--spp", "1", "--quiet",
    ]);
    run.assert_success();
    assert_eq!(run.stderr, "", "{}", run.describe());
    assert_eq!(run.stdout, "", "{}", run.describe());
    assert!(dir.path().join("q.png").is_file());
    // Even the warning of a NaN volume.
    let name = write_named_raw(
        dir.path(),
        "nan",
        [3, 3, 3],
        ScalarType::F32,
        &raw_bytes_f32(&[f32::NAN; 27]),
    );
    let run = mdwt.run([
        "render", "--raw", &name, "-o", "n.png", "--width", "8", "--height", "8", "--spp", "1",
        "-q",
    ]);
    run.assert_success();
    assert_eq!(run.stderr, "", "{}", run.describe());
}

#[test]
fn a_nan_filled_volume_renders_with_a_warning() {
    let (dir, mdwt) = setup();
    let name = write_named_raw(
        dir.path(),
        "nan",
        [4, 4, 4],
        ScalarType::F32,
        &raw_bytes_f32(&[f32::NAN; 64]),
    );
    for method in ["1dda", "ndda", "cumulative", "blend-max"] {
        let out = format!("nan-{method}.png");
        let run = mdwt.run([
            "render", "--raw", &name, "-o", &out, "--width", "12", "--height", "8", "--spp", "2",
            "--method", method,
        ]);
        run.assert_success();
        let mut warned = false;
        for line in run.stderr.lines() {
            assert!(
                line.starts_with("warning: ") || line.starts_with("wrote "),
                "unexpected stderr line `{line}`:\n{}",
                run.describe()
            );
            warned |= line.starts_with("warning: ") && line.contains("non-finite");
        }
        assert!(
            warned,
            "a warning about non-finite voxels:\n{}",
            run.describe()
        );
        // NaN voxels carry no medium: the image is all background.
        let image = read_png(&dir.path().join(&out));
        assert_eq!((image.width, image.height), (12, 8));
        assert!(
            image.pixels.iter().all(|p| p[3] == 0.0),
            "{method}: NaN drew something"
        );
    }
}

#[test]
fn negative_numbers_are_values_not_flags() {
    let (dir, mdwt) = setup();
    // An eye at negative x: `-3,…` must not be taken for a flag.
    small(
        &mdwt,
        "neg.png",
        &[
            "--camera",
            "-30,-4,20,6,5,4,0,1,0,30",
            "--background",
            "0,0,0.2",
        ],
    );
    assert_eq!(read_png(&dir.path().join("neg.png")).width, 24);
}

#[test]
fn the_default_output_lands_in_the_working_directory() {
    let (dir, mdwt) = setup();
    let mut args: Vec<String> = [
        "render", "-q", "--width", "8", "--height", "8", "--spp", "1",
    ]
    .map(String::from)
    .to_vec();
    args.extend(small_scene(dir.path()));
    mdwt.run(args).assert_success();
    assert!(dir.path().join("out.png").is_file());
}

#[test]
fn a_volume_directory_renders() {
    let (dir, mdwt) = setup();
    let dims = [8, 8, 8];
    let a = write_named_raw(
        dir.path(),
        "a",
        dims,
        ScalarType::F32,
        &raw_bytes_f32(&smooth_values(dims)),
    );
    std::fs::create_dir(dir.path().join("vol")).unwrap();
    std::fs::rename(dir.path().join(&a), dir.path().join("vol").join(&a)).unwrap();
    write_tf(
        &dir.path().join("vol"),
        "a.json",
        [0.0, 1.0],
        [1.0, 0.5, 0.0],
        1.0,
    );
    crate::util::write_text(
        dir.path(),
        "vol/volume.json",
        &format!(
            r#"{{ "spacing": [1, 1, 2], "macrocell_size": 4, "channels": [
                {{ "uri": "{a}", "transfer_function": "a.json" }},
                {{ "uri": "{a}", "transfer_function": {{ "color": [[0, 0, 0, 1]], "opacity": [[0, 0], [1, 0.5]] }} }} ] }}"#
        ),
    );
    mdwt.run([
        "render", "vol", "-o", "vol.png", "--width", "20", "--height", "20", "--spp", "2",
        "--quiet",
    ])
    .assert_success();
    assert_medium_and_background(&read_png(&dir.path().join("vol.png")), 20, 20, "vol.png");
    // --tf overrides a channel's TF of the manifest.
    mdwt.run([
        "render", "vol", "--tf", "viridis", "-o", "vol2.png", "--width", "8", "--height", "8",
        "--spp", "1", "-q",
    ])
    .assert_success();
}
