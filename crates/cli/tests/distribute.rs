//! `--distribute` without MPI: `mdwt info --distribute bricks --ranks P` prints the
//! layout a `bricks` render would use, and a binary built without the `mpi` feature
//! refuses `render --distribute` with one `error:` line.

use crate::util::{setup, smooth_values, write_named_raw};
use mdwt_core::ScalarType;
use mdwt_test_support::fixtures::raw_bytes_f32;

#[test]
fn info_prints_the_brick_layout_and_memory_per_rank() {
    let (dir, mdwt) = setup();
    let dims = [48, 40, 64];
    let raw = write_named_raw(
        dir.path(),
        "bump",
        dims,
        ScalarType::F32,
        &raw_bytes_f32(&smooth_values(dims)),
    );
    let run = mdwt.run(["info", &raw, "--distribute", "bricks", "--ranks", "4"]);
    run.assert_success();
    let out = &run.stdout;
    assert!(out.contains("bricks of instance 0 over 4 ranks"), "{out}");
    for r in 0..4 {
        assert!(out.contains(&format!("rank {r}: voxels [")), "{out}");
    }
    assert!(out.contains("memory per rank"), "{out}");
    let run = mdwt.run([
        "info",
        &raw,
        "--distribute",
        "bricks",
        "--ranks",
        "4",
        "--json",
    ]);
    run.assert_success();
    let doc: serde_json::Value = serde_json::from_str(&run.stdout).unwrap();
    let bricks = doc["distribute"]["instances"][0]["bricks"]
        .as_array()
        .unwrap();
    assert_eq!(bricks.len(), 4);
    let total: u64 = bricks.iter().map(|b| b["voxels"].as_u64().unwrap()).sum();
    assert_eq!(total, 48 * 40 * 64, "the bricks tile the volume");
    for b in bricks {
        let share = b["voxels"].as_u64().unwrap() as f64 / total as f64;
        assert!((0.125..0.4).contains(&share), "{b}");
        let held = b["held_voxels"].as_u64().unwrap();
        assert!(
            held > b["voxels"].as_u64().unwrap(),
            "the apron is held too"
        );
    }
    // Without --ranks the layout has no size.
    mdwt.run(["info", &raw, "--distribute", "bricks"])
        .assert_usage_error(&["--ranks"]);
    mdwt.run(["info", &raw, "--distribute", "tiles", "--ranks", "2"])
        .assert_usage_error(&["--distribute", "tiles"]);
}

#[cfg(not(feature = "mpi"))]
#[test]
fn render_distribute_needs_an_mpi_build() {
    let (_dir, mdwt) = setup();
    mdwt.run(["render", "--distribute", "samples", "--spp", "1"])
        .assert_usage_error(&["--distribute", "without MPI", "--features mpi"]);
    mdwt.run(["render", "--distribute", "pixels", "--spp", "1"])
        .assert_usage_error(&["--distribute", "pixels"]);
}
