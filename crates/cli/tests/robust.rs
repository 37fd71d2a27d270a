//! The command line under interrupts, in batch jobs and with numbers that used to break
//! it: Ctrl-C keeps the work done, progress reaches a job log, `info` speaks JSON,
//! `--macrocell` wins over the scene, absurd spacings and grids are one `error:` line.

use crate::util::{BIN, setup};
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn brain() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/brain")
        .display()
        .to_string()
}

/// Starts a long render of the brain in `dir`, waits until it reports progress (so the
/// signal handlers are installed and passes are running), sends `signal` (once or
/// twice), and returns the exit code and stderr.
#[cfg(unix)]
fn interrupted_render(dir: &Path, signal: &str, twice: bool) -> (Option<i32>, String) {
    let mut child = Command::new(BIN)
        .args([
            "render",
            &brain(),
            "--width",
            "256",
            "--height",
            "256",
            "--spp",
            "100000",
            "--progress",
            "plain",
            "--stats",
            "stats.json",
            "-o",
            "out.exr",
        ])
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start mdwt");
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut text = String::new();
    let start = Instant::now();
    loop {
        let mut line = String::new();
        if stderr.read_line(&mut line).unwrap_or(0) == 0 {
            break;
        }
        text += &line;
        if line.starts_with("progress:") {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no progress: {text}"
        );
    }
    let kill = |sig: &str| {
        Command::new("kill")
            .args([&format!("-{sig}"), &child.id().to_string()])
            .status()
            .expect("kill")
    };
    kill(signal);
    if twice {
        std::thread::sleep(Duration::from_millis(5));
        kill(signal);
    }
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    let status = child.wait().unwrap();
    (status.code(), text + &rest)
}

#[cfg(unix)]
#[test]
fn an_interrupt_keeps_the_work_done_and_exits_130_or_143() {
    for (signal, code) in [("INT", 130), ("TERM", 143)] {
        let (dir, _mdwt) = setup();
        let (status, stderr) = interrupted_render(dir.path(), signal, false);
        assert_eq!(status, Some(code), "SIG{signal}: {stderr}");
        assert!(
            stderr.contains(&format!("interrupted by SIG{signal}: wrote out.exr with")),
            "{stderr}"
        );
        assert_eq!(stderr.matches("error:").count(), 0, "{stderr}");
        let image = mdwt_io::read_exr_rgba(&dir.path().join("out.exr")).expect("the image");
        assert!(
            image.pixels.iter().any(|p| p[3] > 0.0),
            "something was rendered"
        );
        let stats: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("stats.json")).unwrap())
                .unwrap();
        let spp = stats["spp"].as_u64().unwrap();
        assert!((1..100_000).contains(&spp), "real spp count {spp}");
        assert!(
            stderr.contains(&format!("with {spp} of 100000 spp")),
            "{stderr}"
        );
    }
}

#[cfg(unix)]
#[test]
fn a_second_interrupt_exits_at_once() {
    let (dir, _mdwt) = setup();
    let (status, stderr) = interrupted_render(dir.path(), "INT", true);
    // Either the second signal landed while the first was handled (130 at once) or the
    // render had already stopped and written its image (130 too): never a hang or a
    // kill by the signal itself.
    assert_eq!(status, Some(130), "{stderr}");
}

#[test]
fn plain_progress_reaches_a_job_log() {
    let (_dir, mdwt) = setup();
    let run = mdwt.run([
        "render",
        &brain(),
        "--width",
        "256",
        "--height",
        "256",
        "--spp",
        "256",
        "--light",
        "-0.2,0.4,-1,1.6",
        "--threads",
        "1",
        "--progress",
        "plain",
        "-o",
        "out.png",
    ]);
    run.assert_success();
    let lines: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| l.starts_with("progress: "))
        .collect();
    assert!(!lines.is_empty(), "no progress line: {}", run.describe());
    assert!(
        lines[0].contains("/256 spp (") && lines[0].contains("spp/s") && lines[0].contains("eta"),
        "{}",
        lines[0]
    );
    // (Shown once a render is expected to take more than 0.8 s: 256 lit spp of 256² on
    // one thread take about 2.8 s here (December 2026), so a machine three times faster
    // still shows one; unlit on all threads, as this test first did, and then 64 spp
    // became too fast as the renderer did.)
    // `none` and --quiet print none.
    let brain = brain();
    for quiet in [&["--progress", "none"][..], &["--quiet"][..]] {
        let mut args = vec!["render", &brain, "--spp", "40", "-o", "q.png"];
        args.extend_from_slice(quiet);
        let run = mdwt.run(&args);
        run.assert_success();
        assert!(!run.stderr.contains("progress:"), "{}", run.describe());
    }
    mdwt.run(["render", "--progress", "loud", "-o", "x.png"])
        .assert_usage_error(&["--progress", "loud"]);
}

#[test]
fn info_speaks_json() {
    let (_dir, mdwt) = setup();
    let run = mdwt.run(["info", &brain(), "--json"]);
    run.assert_success();
    let doc: Value = serde_json::from_str(&run.stdout).expect("one JSON document");
    let inst = &doc["instances"][0];
    assert_eq!(inst["dims"], serde_json::json!([99, 117, 95]));
    assert_eq!(inst["channels"].as_array().unwrap().len(), 3);
    assert_eq!(inst["channels"][0]["type"], "uint8");
    // Nobody sets a macrocell size: the renderer's choice for the brain's dense
    // channels is the smallest candidate, the fine cells themselves (no finer level).
    assert_eq!(inst["macrocell"], 2);
    assert_eq!(inst["macrocell_chosen"], true);
    assert_eq!(inst["macrocells"], 50 * 59 * 48);
    assert_eq!(inst["fine_level"], Value::Null);
    assert_eq!(inst["bytes"]["voxels"], 3 * 99 * 117 * 95);
    assert_eq!(doc["scene"]["instances"], 1);
    // A size given is the size used.
    let run = mdwt.run(["info", &brain(), "--json", "--macrocell", "8"]);
    run.assert_success();
    let doc: Value = serde_json::from_str(&run.stdout).expect("one JSON document");
    let inst = &doc["instances"][0];
    assert_eq!(inst["macrocell"], 8);
    assert_eq!(inst["macrocell_chosen"], false);
    assert_eq!(inst["macrocells"], 2340);
    assert_eq!(inst["fine_level"]["size"], 2);
    assert_eq!(inst["fine_level"]["grid"], serde_json::json!([50, 59, 48]));
    // Macrocells of the fine cells' size have no fine level.
    let run = mdwt.run(["info", &brain(), "--json", "--macrocell", "2"]);
    let doc: Value = serde_json::from_str(&run.stdout).expect("one JSON document");
    assert_eq!(doc["instances"][0]["fine_level"], Value::Null);
}

#[test]
fn macrocell_on_the_command_line_wins_over_the_scene() {
    let (dir, mdwt) = setup();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenes/instances.gltf");
    let scene = scene.display().to_string();
    let size = |extra: &[&str]| {
        let mut args = vec![
            "render", &scene, "--width", "16", "--height", "12", "--spp", "1", "--stats", "s.json",
            "-o", "o.png", "--quiet",
        ];
        args.extend_from_slice(extra);
        mdwt.run(&args).assert_success();
        let s: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("s.json")).unwrap())
                .unwrap();
        s["macrocell"].clone()
    };
    let own = size(&[]);
    assert_eq!(
        size(&["--macrocell", "3"]),
        serde_json::json!(3),
        "the flag wins"
    );
    assert_ne!(
        own,
        serde_json::json!(3),
        "the scene's own size is used without it"
    );
    let info = mdwt.run(["info", &scene, "--macrocell", "5", "--json"]);
    info.assert_success();
    let doc: Value = serde_json::from_str(&info.stdout).unwrap();
    assert!(
        doc["instances"]
            .as_array()
            .unwrap()
            .iter()
            .all(|i| i["macrocell"] == 5)
    );
}

#[test]
fn absurd_spacings_and_grids_are_one_error_line() {
    let (dir, mdwt) = setup();
    std::fs::write(
        dir.path().join("v_32x32x32_uint8.raw"),
        vec![7u8; 32 * 32 * 32],
    )
    .unwrap();
    for spacing in ["1e-20,1e-20,1e-20", "1e20,1e20,1e20"] {
        let run = mdwt.run([
            "render",
            "--raw",
            "v_32x32x32_uint8.raw",
            "--spacing",
            spacing,
            "-o",
            "x.png",
        ]);
        run.assert_usage_error(&["v_32x32x32_uint8.raw", "cannot place the volume"]);
    }
    let run = mdwt.run([
        "render",
        "--raw",
        "v_32x32x32_uint8.raw",
        "--method",
        "rm-density",
        "--step",
        "1e-9",
        "-o",
        "x.png",
    ]);
    run.assert_usage_error(&["ray-marching step"]);
}
