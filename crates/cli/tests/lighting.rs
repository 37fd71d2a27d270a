//! `mdwt render` with lights, shadow estimators, gradient shading, marchers' `--step`
//! and extra layers; `mdwt bench` argument errors.

use crate::util::{read_png, setup};
use mdwt_core::Image;

fn mean_rgb(im: &Image) -> f64 {
    im.pixels
        .iter()
        .map(|p| (p[0] + p[1] + p[2]) as f64)
        .sum::<f64>()
        / im.pixels.len() as f64
}

const SMALL: [&str; 6] = ["--width", "32", "--height", "24", "--spp", "4"];

#[test]
fn lights_shadows_estimators_and_gradient_shading_render() {
    let (dir, mdwt) = setup();
    let render = |name: &str, extra: &[&str]| {
        let mut args = vec!["render", "-o", name];
        args.extend(SMALL);
        args.extend(extra);
        mdwt.run(args).assert_success();
        read_png(&dir.path().join(name))
    };
    let unlit = render("unlit.png", &[]);
    let lit = render("lit.png", &["--light", "-1,-1,-1,2"]);
    let no_shadows = render("noshadow.png", &["--light", "-1,-1,-1,2", "--no-shadows"]);
    let delta = render(
        "delta.png",
        &["--light", "-1,-1,-1,2", "--shadow-estimator", "delta"],
    );
    let ratio = render(
        "ratio.png",
        &[
            "--light",
            "-1,-1,-1,2",
            "--shadow-estimator",
            "ratio",
            "--ambient",
            "0.3",
        ],
    );
    let gradient = render(
        "gradient.png",
        &[
            "--light",
            "0,0,-1",
            "--light",
            "1,0,0,0.5",
            "--gradient-shading",
        ],
    );
    // Shadows only ever take light away.
    assert!(
        mean_rgb(&lit) < mean_rgb(&no_shadows),
        "{} vs {}",
        mean_rgb(&lit),
        mean_rgb(&no_shadows)
    );
    for (name, im) in [
        ("lit", &lit),
        ("delta", &delta),
        ("ratio", &ratio),
        ("gradient", &gradient),
    ] {
        assert!(
            im.pixels != unlit.pixels,
            "{name} differs from the unlit image"
        );
        assert!(
            im.pixels.iter().flatten().all(|v| v.is_finite()),
            "{name} is finite"
        );
    }
}

#[test]
fn marchers_take_a_step_and_light() {
    let (dir, mdwt) = setup();
    for (name, step) in [("fine.png", "0.5"), ("coarse.png", "4")] {
        let mut args = vec![
            "render", "-o", name, "--method", "rm-mix", "--step", step, "--light", "0,-1,0",
        ];
        args.extend(SMALL);
        mdwt.run(args).assert_success();
    }
    assert!(
        read_png(&dir.path().join("fine.png")).pixels
            != read_png(&dir.path().join("coarse.png")).pixels
    );
}

#[test]
fn aovs_become_exr_layers_or_false_colour_pngs() {
    let (dir, mdwt) = setup();
    let mut args = vec![
        "render", "-o", "out.exr", "--aov", "depth", "--aov", "channel", "--aov", "samples",
    ];
    args.extend(SMALL);
    mdwt.run(args).assert_success();
    let bytes = std::fs::read(dir.path().join("out.exr")).unwrap();
    for name in ["depth", "channel", "samples"] {
        assert!(
            bytes.windows(name.len()).any(|w| w == name.as_bytes()),
            "EXR header names {name}"
        );
    }
    let mut args = vec!["render", "-o", "out.png", "--aov", "samples"];
    args.extend(SMALL);
    let run = mdwt.run(args);
    run.assert_success();
    let heat = read_png(&dir.path().join("out.samples.png"));
    assert_eq!((heat.width, heat.height), (32, 24));
    assert!(run.stderr.contains("out.samples.png"), "{}", run.describe());
}

#[test]
fn bad_lighting_flags_are_one_line_errors() {
    let (_dir, mdwt) = setup();
    let cases: [(&[&str], &[&str]); 7] = [
        (&["--light", "0,0,0"], &["--light"]),
        (&["--light", "1,2"], &["--light"]),
        (&["--light", "0,0,-1,-2"], &["--light"]),
        (
            &["--shadow-estimator", "exact"],
            &["--shadow-estimator", "exact"],
        ),
        (&["--ambient", "-1"], &["--ambient"]),
        (&["--step", "0"], &["--step"]),
        (&["--aov", "normals"], &["--aov", "normals"]),
    ];
    for (extra, needles) in cases {
        let mut args = vec!["render", "-o", "x.png"];
        args.extend(SMALL);
        args.extend(extra);
        mdwt.run(args).assert_usage_error(needles);
    }
    mdwt.run(["bench", "speed"])
        .assert_usage_error(&["speed", "methods"]);
}
