//! `mdwt render --distribute samples|bricks` under `mpirun` (SPEC section 9), with the
//! binary built with `--features mpi` (scripts/test_mpi.sh runs these):
//! - `samples` with 2 and 4 ranks gives the single-process image of the same seed, up
//!   to the order of the per-pixel additions (a few ulps at most);
//! - `bricks` with 2 and 4 ranks agrees pixel by pixel with a single-process render
//!   within the per-pixel standard errors (shadows through the bricks included);
//! - each of 4 bricks holds about a quarter of the voxels (measured by the ranks
//!   themselves, in `--stats`), as `mdwt info --distribute bricks` predicts;
//! - a bad input ends every rank with one `error:` line, no hang.

use crate::program::{Mdwt, Run};
use crate::util::{BIN, smooth_values, write_named_raw, write_tf};
use glam::{UVec3, Vec3};
use mdwt_core::{Camera, Light, ScalarType, Scene};
use mdwt_integrator::{Method, RenderSettings, Renderer};
use mdwt_test_support::estimate::{Estimate, compare};
use mdwt_test_support::fixtures::{raw_bytes_f32, temp_dir};
use mdwt_test_support::stats::Tolerance;
use std::path::Path;
use std::sync::Mutex;

/// One `mpirun` at a time: ranks of concurrent jobs would share the two cores.
static MPIRUN: Mutex<()> = Mutex::new(());

const DIMS: [u32; 3] = [40, 36, 44];
const CAMERA: &str = "70,45,95,20,18,22,0,1,0,30";
const LIGHT: &str = "-0.3,-1,-0.4,1.5";
const SIZE: [u32; 2] = [24, 20];

/// The test volume's two channels: a smooth bump and a ramp.
fn channel_values() -> [Vec<f32>; 2] {
    let a = smooth_values(DIMS);
    let b: Vec<f32> = (0..a.len())
        .map(|i| {
            let x = (i as u32 % DIMS[0]) as f32 / DIMS[0] as f32;
            let z = (i as u32 / (DIMS[0] * DIMS[1])) as f32 / DIMS[2] as f32;
            (x * 0.7 + z * 0.3) * a[i].sqrt()
        })
        .collect();
    [a, b]
}

/// Writes the test volume (two float32 channels: a smooth bump and a ramp) and their
/// TFs; returns the `--raw`/`--tf` arguments.
fn inputs(dir: &Path) -> Vec<String> {
    let [a, b] = channel_values();
    let ra = write_named_raw(dir, "bump", DIMS, ScalarType::F32, &raw_bytes_f32(&a));
    let rb = write_named_raw(dir, "ramp", DIMS, ScalarType::F32, &raw_bytes_f32(&b));
    let ta = write_tf(dir, "a.json", [0.0, 1.0], [1.0, 0.6, 0.2], 0.35);
    let tb = write_tf(dir, "b.json", [0.0, 1.0], [0.2, 0.5, 1.0], 0.5);
    vec![
        "--raw".into(),
        ra,
        "--raw".into(),
        rb,
        "--tf".into(),
        ta,
        "--tf".into(),
        tb,
    ]
}

/// `mdwt render` over the test volume with `extra` flags: single-process for
/// `ranks == 0`, else under `mpirun -np ranks`.
fn render(dir: &Path, ranks: usize, spp: u32, seed: u64, extra: &[&str]) -> Run {
    render_of(dir, inputs(dir), ranks, spp, seed, extra)
}

/// [`render`] of the volume arguments `input`.
fn render_of(
    dir: &Path,
    input: Vec<String>,
    ranks: usize,
    spp: u32,
    seed: u64,
    extra: &[&str],
) -> Run {
    let mut args: Vec<String> = Vec::new();
    if ranks > 0 {
        args.extend(
            [
                "--allow-run-as-root",
                "--oversubscribe",
                "--bind-to",
                "none",
                "-np",
                &ranks.to_string(),
                BIN,
            ]
            .map(String::from),
        );
    }
    args.push("render".into());
    args.extend(input);
    let spp = spp.to_string();
    let seed = seed.to_string();
    let (w, h) = (SIZE[0].to_string(), SIZE[1].to_string());
    args.extend(
        [
            "--camera",
            CAMERA,
            "--light",
            LIGHT,
            "--width",
            &w,
            "--height",
            &h,
            "--spp",
            &spp,
            "--seed",
            &seed,
            "--threads",
            "1",
            "--macrocell",
            "4",
            "--quiet",
        ]
        .map(String::from),
    );
    args.extend(extra.iter().map(|s| s.to_string()));
    let bin = if ranks > 0 { "mpirun" } else { BIN };
    let _one = MPIRUN.lock().unwrap_or_else(|e| e.into_inner());
    Mdwt::new(bin, dir).run(&args)
}

fn read(dir: &Path, name: &str) -> mdwt_core::Image {
    let p = dir.join(name);
    mdwt_io::read_exr_rgba(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn stats(dir: &Path, name: &str) -> serde_json::Value {
    let p = dir.join(name);
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap()
}

/// The single-process render the command line makes of the test volume, in this
/// process, for its per-pixel standard errors.
fn reference(dir: &Path, spp: u32, seed: u64) -> (Renderer, Estimate) {
    let files: Vec<_> = ["bump", "ramp"]
        .iter()
        .map(|s| {
            dir.join(mdwt_test_support::fixtures::raw_name(
                s,
                UVec3::from_array(DIMS),
                ScalarType::F32,
            ))
        })
        .collect();
    let volume =
        mdwt_io::load_raw_volume(&files, &Default::default(), Vec3::ONE).expect("test volume");
    reference_of(dir, volume, glam::Affine3A::IDENTITY, spp, seed)
}

/// The single-process render of `volume` placed by `transform`, with the test's TFs,
/// camera and light.
fn reference_of(
    dir: &Path,
    volume: mdwt_core::Volume,
    transform: glam::Affine3A,
    spp: u32,
    seed: u64,
) -> (Renderer, Estimate) {
    let tfs = ["a.json", "b.json"]
        .iter()
        .map(|t| mdwt_io::load_tf(&dir.join(t)).unwrap().tf)
        .collect();
    let mut scene = Scene::from_volume(std::sync::Arc::new(volume), tfs);
    scene.instances[0].macrocell_size = Some(4);
    scene.instances[0].transform = transform;
    let c: Vec<f32> = CAMERA.split(',').map(|x| x.parse().unwrap()).collect();
    scene.camera = Some(Camera::look_at(
        Vec3::new(c[0], c[1], c[2]),
        Vec3::new(c[3], c[4], c[5]),
        Vec3::new(c[6], c[7], c[8]),
        c[9],
    ));
    let l: Vec<f32> = LIGHT.split(',').map(|x| x.parse().unwrap()).collect();
    scene.lights = vec![Light::directional(
        Vec3::new(l[0], l[1], l[2]),
        Vec3::splat(l[3]),
    )];
    let settings = RenderSettings {
        width: SIZE[0],
        height: SIZE[1],
        spp,
        seed,
        method: Method::OneDda,
        macrocell_size: Some(4),
        threads: Some(1),
        ..RenderSettings::default()
    };
    let mut r = Renderer::new(&scene, settings).unwrap();
    r.render();
    let (mut means, mut ses) = (Vec::new(), Vec::new());
    for y in 0..SIZE[1] {
        for x in 0..SIZE[0] {
            let (m, s) = r.pixel_statistics(x, y);
            means.extend(m);
            ses.extend(s);
        }
    }
    (
        r,
        Estimate {
            width: SIZE[0],
            means,
            ses,
        },
    )
}

fn values(im: &mdwt_core::Image) -> Vec<f64> {
    im.pixels.iter().flatten().map(|&v| v as f64).collect()
}

#[test]
fn samples_mode_gives_the_single_process_image() {
    let dir = temp_dir();
    let d = dir.path();
    let spp = 24;
    render(d, 0, spp, 5, &["-o", "one.exr"]).assert_success();
    let one = read(d, "one.exr");
    // The in-process reference is the same render (so that the bricks test below
    // compares with the right image).
    let (r, _) = reference(d, spp, 5);
    assert_eq!(
        r.image()
            .pixels
            .iter()
            .flatten()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>(),
        one.pixels
            .iter()
            .flatten()
            .map(|v| v.to_bits())
            .collect::<Vec<_>>(),
        "the in-process reference is not the command line's render"
    );
    for ranks in [2, 4] {
        let out = format!("samples{ranks}.exr");
        let st = format!("samples{ranks}.json");
        render(
            d,
            ranks,
            spp,
            5,
            &["--distribute", "samples", "-o", &out, "--stats", &st],
        )
        .assert_success();
        let got = read(d, &out);
        let (mut differ, mut worst) = (0, 0u32);
        for (a, b) in got.pixels.iter().flatten().zip(one.pixels.iter().flatten()) {
            let ulps = a.to_bits().abs_diff(b.to_bits());
            differ += (ulps > 0) as u32;
            worst = worst.max(ulps);
        }
        eprintln!(
            "samples, {ranks} ranks: {differ} of {} values differ from one process, by at most {worst} ulp",
            4 * got.pixels.len()
        );
        assert!(worst <= 2, "{ranks} ranks: a value {worst} ulps off");
        let s = stats(d, &st);
        assert_eq!(s["ranks"], ranks);
        assert_eq!(s["spp"], spp);
        assert_eq!(s["per_rank"].as_array().unwrap().len(), ranks);
        let taken: u64 = s["per_rank"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["samples_per_pixel"].as_u64().unwrap())
            .sum();
        assert_eq!(taken, spp as u64, "the ranks' shares add up to the samples");
    }
}

#[test]
fn bricks_mode_agrees_with_one_process_and_splits_the_voxels() {
    let dir = temp_dir();
    let d = dir.path();
    let spp = 512;
    // `inputs` writes the files the reference reads.
    render(d, 0, 1, 0, &["-o", "warmup.exr"]).assert_success();
    // A reference of 8× the samples: its standard errors, scaled to `spp`, estimate
    // the bricks render's own (whose first collisions have the single-process
    // distribution) from enough hits even where they are rare. Where the reference
    // saw little spread (nearly every sample hit), two samples' worth (`2/spp`) stands
    // in for the rare misses: per-pixel z-scores of Poisson-rare events have heavy
    // tails (a 256-spp version of this test failed on one alpha value, 7 misses where
    // 2.9 were expected, while the 4096-spp images agree there to 0.0008).
    let (_, single) = reference(d, 8 * spp, 11);
    let bricks_se: Vec<f64> = single
        .ses
        .iter()
        .map(|s| (8f64.sqrt() * s).max(2.0 / spp as f64))
        .collect();
    for ranks in [2, 4] {
        let out = format!("bricks{ranks}.exr");
        let st = format!("bricks{ranks}.json");
        let run = render(
            d,
            ranks,
            spp,
            20 + ranks as u64,
            &["--distribute", "bricks", "-o", &out, "--stats", &st],
        );
        run.assert_success();
        let got = values(&read(d, &out));
        compare(
            &format!("bricks, {ranks} ranks vs one process"),
            &single,
            &got,
            &bricks_se,
            &Tolerance::default(),
        );
        let s = stats(d, &st);
        let voxels = s["volume_voxels"].as_u64().unwrap();
        assert_eq!(voxels, DIMS.iter().map(|&d| d as u64).product::<u64>());
        assert_eq!(s["read_by_offset"], true);
        let info = Mdwt::new(BIN, d).run(
            [
                "info",
                "--distribute",
                "bricks",
                "--ranks",
                &ranks.to_string(),
                "--macrocell",
                "4",
                "--json",
            ]
            .iter()
            .map(|s| s.to_string())
            .chain(inputs(d)),
        );
        info.assert_success();
        let layout: serde_json::Value = serde_json::from_str(&info.stdout).unwrap();
        let planned = &layout["distribute"]["instances"][0]["bricks"];
        for (k, rank) in s["per_rank"].as_array().unwrap().iter().enumerate() {
            let held = rank["voxels_held"].as_u64().unwrap();
            let share = held as f64 / voxels as f64;
            eprintln!(
                "bricks, {ranks} ranks: rank {k} holds {held} voxels with apron ({:.1}%), peak {} MiB",
                100.0 * share,
                rank["peak_rss_bytes"].as_u64().unwrap() >> 20
            );
            assert_eq!(
                held,
                planned[k]["held_voxels"].as_u64().unwrap(),
                "rank {k} holds what `mdwt info` predicts"
            );
            // Whole macrocells, a one-voxel apron and the balance by occupied cells
            // cost something over 1/P, but not much.
            let p = ranks as f64;
            assert!(
                share > 0.7 / p && share < 1.45 / p,
                "rank {k} of {ranks} holds {:.1}% of the voxels",
                100.0 * share
            );
        }
    }
}

/// A NIfTI input in `bricks` mode is read by offset (each rank reads its brick, the
/// header's byte order, scaling and placement applied as the whole-file load applies
/// them) and agrees with the single-process render of the same file.
#[test]
fn bricks_mode_reads_a_nifti_by_offset_and_agrees_with_one_process() {
    use mdwt_test_support::formats::{Elem, Nifti};
    let dir = temp_dir();
    let d = dir.path();
    inputs(d);
    // Two volumes of a 4-D big-endian int16 file, scaled back to the values.
    let [a, b] = channel_values();
    let slope = 1.0 / 32000.0;
    let stored: Vec<u8> = a
        .iter()
        .chain(&b)
        .flat_map(|v| ((v / slope).round() as i16).to_be_bytes())
        .collect();
    let mut h = Nifti::new(
        &[DIMS[0] as i64, DIMS[1] as i64, DIMS[2] as i64, 2],
        Elem::I16,
    );
    h.big = true;
    h.scale = (slope as f64, 0.0);
    h.pixdim = [1.0, 1.0, 1.0];
    let nii = h.write(d, "two.nii", &stored);
    let input: Vec<String> = [nii.to_str().unwrap(), "--tf", "a.json", "--tf", "b.json"]
        .map(String::from)
        .to_vec();
    let file = mdwt_io::load_volume_file(&nii, &Default::default()).unwrap();
    let chosen = [(&file, file.channels.iter().collect::<Vec<_>>())];
    let placed = mdwt_io::volume_file::volume_from_files(&chosen, None).unwrap();
    let spp = 512;
    let (_, single) = reference_of(d, placed.volume, placed.transform, 8 * spp, 13);
    let bricks_se: Vec<f64> = single
        .ses
        .iter()
        .map(|s| (8f64.sqrt() * s).max(2.0 / spp as f64))
        .collect();
    let run = render_of(
        d,
        input,
        2,
        spp,
        31,
        &[
            "--distribute",
            "bricks",
            "-o",
            "nii.exr",
            "--stats",
            "nii.json",
        ],
    );
    run.assert_success();
    let got = values(&read(d, "nii.exr"));
    compare(
        "bricks of a NIfTI, 2 ranks vs one process",
        &single,
        &got,
        &bricks_se,
        &Tolerance::default(),
    );
    let s = stats(d, "nii.json");
    assert_eq!(s["read_by_offset"], true, "{s}");
    let voxels = s["volume_voxels"].as_u64().unwrap();
    for rank in s["per_rank"].as_array().unwrap() {
        let share = rank["voxels_held"].as_u64().unwrap() as f64 / voxels as f64;
        assert!(
            share < 0.75,
            "a rank holds {:.1}% of the voxels",
            100.0 * share
        );
    }
    // The same file gzipped cannot be read by offset: every rank loads it whole, and
    // the note says which input and why.
    let gz = d.join("two.nii.gz");
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut enc, &std::fs::read(&nii).unwrap()).unwrap();
    std::fs::write(&gz, enc.finish().unwrap()).unwrap();
    let _one = MPIRUN.lock().unwrap_or_else(|e| e.into_inner());
    let run = Mdwt::new("mpirun", d).run([
        "--allow-run-as-root",
        "--oversubscribe",
        "-np",
        "2",
        BIN,
        "render",
        gz.to_str().unwrap(),
        "--distribute",
        "bricks",
        "--spp",
        "1",
        "--width",
        "8",
        "--height",
        "8",
        "--stats",
        "gz.json",
        "-o",
        "gz.png",
    ]);
    run.assert_success();
    let notes: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| l.starts_with("note:"))
        .collect();
    assert_eq!(notes.len(), 1, "{}", run.describe());
    assert!(
        notes[0].contains("two.nii.gz") && notes[0].contains("gzip"),
        "{notes:?}"
    );
    assert_eq!(stats(d, "gz.json")["read_by_offset"], false);
}

#[test]
fn a_bad_input_ends_every_rank_with_one_error() {
    let dir = temp_dir();
    let d = dir.path();
    for mode in ["samples", "bricks"] {
        let _one = MPIRUN.lock().unwrap_or_else(|e| e.into_inner());
        let run = Mdwt::new("mpirun", d).run([
            "--allow-run-as-root",
            "--oversubscribe",
            "-np",
            "2",
            BIN,
            "render",
            "--raw",
            "missing_8x8x8_float32.raw",
            "--distribute",
            mode,
            "-o",
            "x.png",
        ]);
        run.assert_no_panic();
        assert_ne!(run.code, Some(0), "{}", run.describe());
        let errors: Vec<&str> = run
            .stderr
            .lines()
            .filter(|l| l.starts_with("error:"))
            .collect();
        assert_eq!(errors.len(), 1, "{}", run.describe());
        assert!(
            errors[0].contains("missing_8x8x8_float32.raw"),
            "{errors:?}"
        );
    }
    // Bricks are tracked: a ray marcher is refused, once.
    let mut args: Vec<String> = [
        "--allow-run-as-root",
        "--oversubscribe",
        "-np",
        "2",
        BIN,
        "render",
        "--distribute",
        "bricks",
        "--method",
        "rm-density",
        "-o",
        "x.png",
    ]
    .map(String::from)
    .to_vec();
    args.extend(inputs(d));
    let _one = MPIRUN.lock().unwrap_or_else(|e| e.into_inner());
    let run = Mdwt::new("mpirun", d).run(&args);
    let errors: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| l.starts_with("error:"))
        .collect();
    assert_eq!(errors.len(), 1, "{}", run.describe());
    assert!(errors[0].contains("ray marcher"), "{errors:?}");
}
