//! The ray marchers of SPEC section 4 (`rm-density`, `rm-max`, `rm-mix`): step `Δ` on
//! a lattice with one jittered start per ray, `α = 1 − exp(−σΔ)` per step,
//! front-to-back, early termination at alpha 0.99, empty-space skipping over
//! macrocells whose majorant is zero.
//!
//! A marcher is biased by its step, so these tests never compare it with a bare
//! tolerance: the step error is *measured*, per value, by halving the step. The
//! jittered lattice makes a marched pixel a random variable too (its mean over the
//! jitter `ξ` is what converges), so marched pixels are averaged over many samples
//! and their own standard errors enter every bound.
//!
//! - Woodcock trackers and marchers of the same blend converge to the same image
//!   (tests 1 and 2).
//! - Against the `f64` quadrature of `mdwt_test_support::reference` the marchers converge at
//!   second order in `Δ`, and at a fine step match within their measured step error
//!   (test 3). Only the marchers' mean over `ξ` is compared; see [`smooth_scene`] for
//!   why the fixture's medium vanishes at the box faces.
//! - Skipping empty macrocells never moves the lattice (test 4), and early
//!   termination changes a sample by at most `0.01 ×` its largest colour (test 5).
//! - A closed form: two homogeneous channels in a box, where each blend's marched
//!   sample takes one of two values known exactly (test 0).
//!
//! Cameras sample pixel centres (`jitter: false`) for trackers and marchers alike,
//! except in tests 4 and 5, which compare marchers with themselves.

use crate::util::{assert_partly_transparent, render};
use glam::{Affine3A, UVec3, Vec3};
use mdwt_core::{Camera, Scene, TransferFunction, Volume, VolumeInstance};
use mdwt_integrator::{Blend as RmBlend, Method, RenderSettings, Renderer};
use mdwt_test_support::estimate::{Estimate, RGBA};
use mdwt_test_support::fixtures::{
    constant_tf, f32_values as values, f32_volume as volume, linear_tf, ramp_tf, random_volume,
};
use mdwt_test_support::stats::mean_chi2_bound;
use mdwt_test_support::{Blend, ReferenceSettings, reference_image};
use std::sync::Arc;

const W: u32 = 8;
const H: u32 = 8;
const BG: [f32; 3] = [0.2, 0.25, 0.3];
const UNIT: f32 = 1.0;
/// Early termination off: the marchers composite every step of the ray.
const NO_TERMINATION: f32 = 2.0;
/// Absolute slack for `f32` arithmetic (compositing hundreds of steps in `f32`,
/// baked TF tables) on values of order 1.
const F32_SLACK: f64 = 1e-5;

/// `(x, y, component)` of flattened RGBA value `i` of a `W`-wide image.
fn at(i: usize) -> (u32, u32, &'static str) {
    ((i / 4) as u32 % W, (i / 4) as u32 / W, RGBA[i % 4])
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n.max(1) as f64).sqrt()
}

fn max_abs(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, |m, x| m.max(x.abs()))
}

/// Three random `float32` channels on a 10×10×8 grid whose outermost layer of voxels is
/// 0, with linear opacity ramps (`α(0) = 0`) and colour ramps.
///
/// The zero shell makes `σ` vanish at the box faces, so that along every ray the
/// medium is continuous (trilinear, with kinks at voxel planes only). A jittered
/// lattice then estimates the ray's optical depth with an error of order `Δ²` (a
/// jump of `σ` at the box faces would give order `Δ`, and the marchers' pixels would be
/// as noisy as their bias; measured: 4× more noise at `Δ = ½` with a random-valued
/// shell). The max blend's colour still jumps wherever the densest channel changes,
/// so `rm-max` stays the noisiest marcher.
fn smooth_scene() -> Scene {
    let dims = UVec3::new(10, 10, 8);
    let base = random_volume(dims, 3, 4242);
    let shell = |n: usize| {
        let n = n as u32;
        let (i, j, k) = (n % dims.x, n / dims.x % dims.y, n / (dims.x * dims.y));
        i == 0 || j == 0 || k == 0 || i == dims.x - 1 || j == dims.y - 1 || k == dims.z - 1
    };
    let channels = (0..3)
        .map(|c| {
            let mut v = values(&base, c);
            for (n, x) in v.iter_mut().enumerate() {
                if shell(n) {
                    *x = 0.0;
                }
            }
            v
        })
        .collect();
    let tfs: Vec<TransferFunction> = vec![
        ramp_tf([0.9, 0.3, 0.1], [1.0, 0.9, 0.2], 0.4),
        ramp_tf([0.1, 0.8, 0.3], [0.0, 0.3, 1.0], 0.45),
        ramp_tf([0.6, 0.1, 0.9], [0.9, 0.9, 0.9], 0.35),
    ];
    let mut scene = Scene::from_volume(Arc::new(volume(dims, Vec3::ONE, channels)), tfs);
    scene.camera = Some(Camera::look_at(
        Vec3::new(15.0, 17.0, 22.0),
        Vec3::new(5.0, 5.0, 4.0),
        Vec3::Y,
        17.0,
    ));
    scene
}

/// Pixel-centre settings of the smooth scene, early termination off.
fn settings(method: Method, seed: u64, spp: u32) -> RenderSettings {
    RenderSettings {
        width: W,
        height: H,
        spp,
        method,
        seed,
        macrocell_size: Some(4),
        background: Some(Vec3::from(BG)),
        unit_distance: Some(UNIT),
        jitter: false,
        early_termination: NO_TERMINATION,
        ..RenderSettings::default()
    }
}

fn marcher_settings(method: Method, step: f32, seed: u64, spp: u32) -> RenderSettings {
    RenderSettings {
        step: Some(step),
        ..settings(method, seed, spp)
    }
}

/// A marched image at step `Δ/2` and its step error measured per value: twice the
/// change from step `Δ` to `Δ/2`. The error of a second-order method at `Δ/2` is about a
/// third of that change, of a first-order one about the change itself; twice the
/// change bounds either. Both steps use the same seed (the same jitter per sample), so
/// their difference is mostly the step's effect, not noise; what noise it holds only
/// widens the bound.
struct Marched {
    fine: Estimate,
    step_error: Vec<f64>,
}

fn march_halving(scene: &Scene, method: Method, step: f32, seed: u64, spp: u32) -> Marched {
    let (_, coarse) = render(scene, marcher_settings(method, step, seed, spp));
    let (_, fine) = render(scene, marcher_settings(method, step / 2.0, seed, spp));
    let step_error = coarse
        .means
        .iter()
        .zip(&fine.means)
        .map(|(a, b)| 2.0 * (a - b).abs())
        .collect();
    Marched { fine, step_error }
}

/// Every value of `est` within `k` combined standard errors (of `est` and of
/// `expected`) plus `allowance[i]` plus [`F32_SLACK`] of `expected`; then, as
/// `stats::check_many` does, the mean of `z²` with `z` the error beyond allowance and
/// slack in standard errors must stay below [`mean_chi2_bound`], so that a shared
/// bias smaller than one pixel's noise still fails.
fn compare_with_allowance(
    name: &str,
    est: &Estimate,
    expected: &Estimate,
    allowance: &[f64],
    k: f64,
) {
    let n = est.means.len();
    assert!(expected.means.len() == n && allowance.len() == n);
    let mut chi2 = 0.0;
    let mut worst = (0.0f64, 0usize);
    for (i, &allow) in allowance.iter().enumerate() {
        let (m, r) = (est.means[i], expected.means[i]);
        let se = est.ses[i].hypot(expected.ses[i]);
        let err = (m - r).abs();
        let bound = k * se + allow + F32_SLACK;
        let (x, y, c) = at(i);
        assert!(
            err <= bound,
            "{name}: pixel ({x}, {y}) {c}: {m:.6} vs {r:.6}: error {err:.3e} exceeds \
             {k} se ({se:.3e}) + step allowance {allow:.3e} + {F32_SLACK:.0e}"
        );
        let excess = (err - allow - F32_SLACK).max(0.0);
        let z = if excess == 0.0 { 0.0 } else { excess / se };
        chi2 += z * z;
        if z > worst.0 {
            worst = (z, i);
        }
    }
    let mean_chi2 = chi2 / n as f64;
    let bound = mean_chi2_bound(n);
    assert!(
        mean_chi2 <= bound,
        "{name}: mean squared normalised error beyond the step allowance {mean_chi2:.3} \
         exceeds {bound:.3}: a systematic difference (worst {:?} at {:.2} se)",
        at(worst.1),
        worst.0
    );
    eprintln!(
        "{name}: max |z| beyond allowance {:.2}, mean chi2 {mean_chi2:.3}; allowance \
         max {:.2e} rms {:.2e}; se max {:.2e}",
        worst.0,
        max_abs(allowance.iter().copied()),
        rms(allowance.iter().copied()),
        max_abs(est.ses.iter().zip(&expected.ses).map(|(a, b)| a.hypot(*b)))
    );
}

/// Fixture sanity: every pixel's alpha in this range, so that of thousands of
/// Woodcock samples per pixel over a hundred both hit and miss and their standard
/// errors mean something.
const PARTLY_TRANSPARENT: std::ops::RangeInclusive<f64> = 0.05..=0.99;

/// Woodcock samples per pixel of tests 1 and 2, and marcher samples.
const WC_SPP: u32 = 16384;
const RM_SPP: u32 = 256;
/// Step of tests 1 and 2: the marched image is at `STEP / 2`.
const STEP: f32 = 0.25;

/// Test 1: a Woodcock tracker and the marcher of its blend converge to the same image:
/// per value `|wc − rm(Δ/2)| ≤ 5·se + 2·|rm(Δ) − rm(Δ/2)|`, plus the χ² bound.
fn woodcock_and_marcher_agree(tracker: Method, marcher: Method, seed: u64) {
    assert_eq!(tracker.blend(), marcher.blend());
    let scene = smooth_scene();
    let rm = march_halving(&scene, marcher, STEP, seed, RM_SPP);
    assert_partly_transparent(&format!("{marcher}"), W, &rm.fine.means, PARTLY_TRANSPARENT);
    let (_, wc) = render(&scene, settings(tracker, seed + 1, WC_SPP));
    compare_with_allowance(
        &format!(
            "{tracker} ({WC_SPP} spp) vs {marcher} (step {})",
            STEP / 2.0
        ),
        &wc,
        &rm.fine,
        &rm.step_error,
        5.0,
    );
}

#[test]
fn density_woodcock_and_marcher_agree() {
    woodcock_and_marcher_agree(Method::OneDda, Method::RmDensity, 10);
}

#[test]
fn max_woodcock_and_marcher_agree() {
    woodcock_and_marcher_agree(Method::BlendMax, Method::RmMax, 20);
}

#[test]
fn mix_woodcock_and_marcher_agree() {
    woodcock_and_marcher_agree(Method::BlendMix, Method::RmMix, 30);
}

/// Test 2: `rm-density` agrees with every density method, each rendered with its own
/// seed, at the tolerance of test 1.
#[test]
fn rm_density_agrees_with_every_density_method() {
    let scene = smooth_scene();
    let rm = march_halving(&scene, Method::RmDensity, STEP, 40, RM_SPP);
    for (m, seed) in Method::DENSITY.into_iter().zip(41..) {
        let (_, wc) = render(&scene, settings(m, seed, WC_SPP / 2));
        compare_with_allowance(
            &format!("{m} vs rm-density"),
            &wc,
            &rm.fine,
            &rm.step_error,
            5.0,
        );
    }
}

/// Test 3: the marcher of `blend` against the `f64` quadrature at pixel centres.
///
/// 1. Convergence: the RMS error over the image falls at every halving of the step
///    from `Δ = 2` (four voxels) to `½` (the Nyquist default, also checked to be the
///    default), and from `2` to `½` by more than 8: second order gives 16, first
///    order 4. The RMS error includes the marcher's noise, which only makes the finer
///    errors larger, i.e. the test harder. Measured RMS errors at steps 2, 1, ½, ¼:
///    density 2.8e-3, 6.2e-4, 1.5e-4, 3.9e-5 (ratio 2 → ½: 18); max 2.4e-3, 5.7e-4,
///    2.0e-4, 8.9e-5 (12, its finer steps noise-limited: RMS se 1.9e-4 at ½); mix
///    2.2e-3, 4.9e-4, 1.2e-4, 3.2e-5 (18).
/// 2. Match at the fine step `¼`: per value
///    `|rm(¼) − ref| ≤ 5·se + 2·|rm(½) − rm(¼)| + |ref − ref_coarse|`, the last term
///    the quadrature's own error measured by halving its step, plus the χ² bound over the excess. A method of order `p` errs
///    at `¼` by about `|rm(½) − rm(¼)| / (2^p − 1)`: the factor 2 covers first order
///    (the max blend's colour jumps) twice over and second order six times; per value,
///    halvings are erratic (kinks of the trilinear field fall anywhere relative to the
///    lattice, see `quadrature_converges_on_random_media` in the support code), and
///    `⅔`, the second-order factor with a safety of 2, was measured to fail on one
///    mix value (error 2.7e-5 where the halving changed it by 1.2e-5). Measured largest
///    errors at `¼`: density 1.1e-4, max 6.8e-4, mix 8.2e-5; largest allowances 7.6e-4,
///    3.4e-3, 6.4e-4.
fn marcher_converges_to_quadrature(method: Method, blend: Blend, spp: u32, steps_per_unit: f64) {
    let scene = smooth_scene();
    let cam = scene.camera.expect("camera");
    let rs = ReferenceSettings {
        background: BG.map(f64::from),
        unit_distance: UNIT as f64,
        blend,
        steps_per_unit,
        jitter_samples: 0,
    };
    let image = |s: &ReferenceSettings| -> Vec<f64> {
        reference_image(&scene, &cam, W, H, s)
            .into_iter()
            .flatten()
            .collect()
    };
    let reference = image(&rs);
    let coarse_reference = image(&ReferenceSettings {
        steps_per_unit: steps_per_unit / 2.0,
        ..rs
    });
    let ref_error: Vec<f64> = reference
        .iter()
        .zip(&coarse_reference)
        .map(|(a, b)| (a - b).abs())
        .collect();
    assert_partly_transparent(
        &format!("{blend:?} quadrature"),
        W,
        &reference,
        PARTLY_TRANSPARENT,
    );

    let steps = [2.0f32, 1.0, 0.5, 0.25];
    let runs: Vec<Estimate> = steps
        .iter()
        .map(|&step| {
            let s = if step == 0.5 {
                // The default step: half the smallest voxel spacing (SPEC section 4).
                RenderSettings {
                    step: None,
                    ..settings(method, 50, spp)
                }
            } else {
                marcher_settings(method, step, 50, spp)
            };
            let (r, e) = render(&scene, s);
            assert_eq!(r.march_step(), step, "{method}: the step in force");
            e
        })
        .collect();
    let errors: Vec<f64> = runs
        .iter()
        .map(|e| rms(e.means.iter().zip(&reference).map(|(a, b)| a - b)))
        .collect();
    let noise: Vec<f64> = runs.iter().map(|e| rms(e.ses.iter().copied())).collect();
    for ((step, e), n) in steps.iter().zip(&errors).zip(&noise) {
        let max = max_abs(
            runs[steps.iter().position(|s| s == step).unwrap()]
                .means
                .iter()
                .zip(&reference)
                .map(|(a, b)| a - b),
        );
        eprintln!(
            "{method} vs {blend:?} quadrature, step {step}: RMS error {e:.3e}, max {max:.3e} \
             (RMS se {n:.3e})"
        );
    }
    eprintln!(
        "{blend:?} quadrature at {steps_per_unit} steps per unit: changes by at most \
         {:.2e} from half as many",
        max_abs(ref_error.iter().copied())
    );
    for k in 0..2 {
        assert!(
            errors[k + 1] < errors[k],
            "{method}: RMS error {:.3e} at step {} is not below {:.3e} at step {}",
            errors[k + 1],
            steps[k + 1],
            errors[k],
            steps[k]
        );
    }
    let ratio = errors[0] / errors[2];
    assert!(
        ratio > 8.0,
        "{method}: quartering the step from 2 to ½ divides the RMS error only by \
         {ratio:.2} ({errors:?}); the marcher should converge at second order (16)"
    );

    let allowance: Vec<f64> = runs[2]
        .means
        .iter()
        .zip(&runs[3].means)
        .zip(&ref_error)
        .map(|((a, b), r)| 2.0 * (a - b).abs() + r)
        .collect();
    let exact = Estimate {
        width: runs[3].width,
        means: reference,
        ses: vec![0.0; allowance.len()],
    };
    compare_with_allowance(
        &format!("{method} (step ¼) vs {blend:?} quadrature"),
        &runs[3],
        &exact,
        &allowance,
        5.0,
    );
}

#[test]
fn rm_density_converges_to_the_quadrature() {
    marcher_converges_to_quadrature(Method::RmDensity, Blend::Density, 256, 1024.0);
}

/// The max blend's colour jumps where the densest channel changes: its quadrature is
/// first order there (finer steps) and its marcher noisier (more samples).
#[test]
fn rm_max_converges_to_the_quadrature() {
    marcher_converges_to_quadrature(Method::RmMax, Blend::Max, 1024, 4096.0);
}

#[test]
fn rm_mix_converges_to_the_quadrature() {
    marcher_converges_to_quadrature(Method::RmMix, Blend::Mix, 256, 1024.0);
}

/// Two channels on a 12³ grid, zero except for 2×2×2 blocks of voxels, each block
/// inside one 4-voxel macrocell and at least one voxel away from its faces, so that no
/// trilinear stencil of a neighbouring cell reaches it: channel 0 in cells (1, 1, 1)
/// and (2, 0, 2), channel 1 in cells (0, 2, 1) and (1, 1, 1). With macrocells of 4,
/// 24 of the 27 cells are empty (majorant 0) and the marchers skip them. Opacity ramps
/// with `α(0) = 0`, dense enough that the blocks are well visible.
fn sparse_volume() -> Volume {
    let dims = UVec3::splat(12);
    let base = random_volume(dims, 2, 777);
    let blocks: [&[UVec3]; 2] = [
        &[UVec3::new(1, 1, 1), UVec3::new(2, 0, 2)],
        &[UVec3::new(0, 2, 1), UVec3::new(1, 1, 1)],
    ];
    let channels = (0..2)
        .map(|c| {
            let random = values(&base, c);
            let mut v = vec![0.0f32; random.len()];
            for cell in blocks[c] {
                for k in 1..=2 {
                    for j in 1..=2 {
                        for i in 1..=2 {
                            let p = *cell * 4 + UVec3::new(i, j, k);
                            let n = (p.x + dims.x * (p.y + dims.y * p.z)) as usize;
                            v[n] = 0.5 + 0.5 * random[n];
                        }
                    }
                }
            }
            v
        })
        .collect();
    volume(dims, Vec3::ONE, channels)
}

fn sparse_tfs() -> Vec<TransferFunction> {
    vec![
        linear_tf([1.0, 0.5, 0.1], 1.0).with_opacity_scale(1.5),
        ramp_tf([0.1, 0.4, 1.0], [0.3, 1.0, 0.6], 1.0).with_opacity_scale(1.2),
    ]
}

fn sparse_settings(method: Method, macrocell_size: u32) -> RenderSettings {
    RenderSettings {
        width: W,
        height: H,
        spp: 16,
        method,
        seed: 60,
        macrocell_size: Some(macrocell_size),
        background: Some(Vec3::from(BG)),
        unit_distance: Some(UNIT),
        jitter: true,
        early_termination: NO_TERMINATION,
        ..RenderSettings::default()
    }
}

/// Renders `scene` with macrocells of `sizes` and of `whole` voxels (one cell over the
/// grid: nothing to skip) and checks the images agree to 1e-6 while skipping saves
/// density evaluations.
fn assert_skipping_keeps_the_image(name: &str, scene: &Scene, sizes: &[u32], whole: u32) {
    for m in Method::MARCHERS {
        let (reference, _) = render(scene, sparse_settings(m, whole));
        let want = reference.image();
        let alpha = max_abs(want.pixels.iter().map(|p| p[3] as f64));
        assert!(
            alpha > 0.5,
            "{name}: fixture: the blocks should show ({alpha})"
        );
        for &size in sizes {
            let (r, _) = render(scene, sparse_settings(m, size));
            let got = r.image();
            let mut worst = (0.0f32, 0usize);
            for (i, (a, b)) in got
                .pixels
                .iter()
                .flatten()
                .zip(want.pixels.iter().flatten())
                .enumerate()
            {
                if (a - b).abs() > worst.0 {
                    worst = ((a - b).abs(), i);
                }
            }
            let (x, y, c) = at(worst.1);
            assert!(
                worst.0 <= 1e-6,
                "{name}, {m}: macrocells of {size} (skipping) and {whole} (none) differ by \
                 {:.3e} at pixel ({x}, {y}) {c}: {} vs {}",
                worst.0,
                got.pixels[worst.1 / 4][worst.1 % 4],
                want.pixels[worst.1 / 4][worst.1 % 4]
            );
            let (skip, all) = (r.stats().density_samples, reference.stats().density_samples);
            eprintln!(
                "{name}, {m}: macrocells of {size}: max difference {:.1e}, {skip} density \
                 evaluations vs {all} without skipping",
                worst.0
            );
            // Cells of 4 hold the blocks exactly (3 of 27 cells occupied); other sizes
            // cut through them, but every size leaves most of the grid empty.
            let saving = if size == 4 { 4 } else { 1 };
            assert!(
                skip * saving < all,
                "{name}, {m}: macrocells of {size} took {skip} density evaluations, \
                 {all} without skipping: the empty cells were not skipped"
            );
        }
    }
}

/// Test 4a: skipping empty macrocells does not move the lattice. Macrocells of 1–5
/// voxels (5 leaves partial cells at the far faces) skip most of the grid; one cell
/// of 12 skips nothing; the images agree to 1e-6.
#[test]
fn empty_space_skipping_keeps_the_lattice() {
    let vol = Arc::new(sparse_volume());
    let mut scene = Scene::from_volume(vol.clone(), sparse_tfs());
    scene.camera = Some(Camera::look_at(
        Vec3::new(-9.0, 21.0, 27.0),
        Vec3::splat(6.0),
        Vec3::Y,
        26.0,
    ));
    // Fixture sanity: with cells of 4 only the three cells holding blocks can hold
    // medium, under either majorant.
    let r = Renderer::new(&scene, sparse_settings(Method::RmDensity, 4)).expect("renderer");
    let medium = &r.media()[0];
    let cells = medium.cells().num_cells() as u32;
    let occupied = (0..cells)
        .filter(|&c| medium.majorants().sum(c) > 0.0)
        .count();
    let occupied_max = (0..cells)
        .filter(|&c| medium.majorants().max(c) > 0.0)
        .count();
    assert_eq!(
        (cells, occupied, occupied_max),
        (27, 3, 3),
        "fixture: cells, cells with medium"
    );
    assert_skipping_keeps_the_image("one instance", &scene, &[1, 2, 3, 4, 5], 12);
}

/// Test 4b: the same with two overlapping instances (the marcher's several-instance
/// path, which looks up each instance's cell per step), one rotated.
#[test]
fn empty_space_skipping_keeps_the_lattice_two_instances() {
    let vol = Arc::new(sparse_volume());
    let second = Affine3A::from_rotation_translation(
        glam::Quat::from_axis_angle(Vec3::new(0.2, 1.0, 0.1).normalize(), 0.5),
        Vec3::new(3.0, -2.0, 2.5),
    );
    let mut scene = Scene {
        instances: vec![
            VolumeInstance::new(vol.clone(), sparse_tfs()),
            VolumeInstance {
                transform: second,
                ..VolumeInstance::new(vol, sparse_tfs())
            },
        ],
        ..Default::default()
    };
    scene.camera = Some(Camera::look_at(
        Vec3::new(-9.0, 22.0, 30.0),
        Vec3::new(7.5, 5.0, 7.5),
        Vec3::Y,
        30.0,
    ));
    assert_skipping_keeps_the_image("two instances", &scene, &[2, 4], 12);
}

/// Test 5: early termination at alpha 0.99. On a dense version of the smooth scene,
/// sample by sample (same seed, so the same pixel position and lattice): a sample
/// that stopped early took fewer density evaluations and has alpha ≥ 0.99; one that
/// did not is bit-identical to the unterminated sample. A stopped sample misses the
/// rest of the ray, `Σ_{later} w·c + T_end·bg`, and keeps `(1 − α)·bg` instead: both
/// carry total weight at most `1 − α ≤ 0.01`, so its RGB differs by at most `0.01 ×`
/// the largest colour (over the blend's colours and the background; the mix blend's
/// colour `Σ σ_m c_m / max σ_m` can reach `Σ_m max c_m`) and its alpha by at most
/// 0.01. Pixel means (the rendered images) then obey the same bounds.
#[test]
fn early_termination_changes_little() {
    let scene = smooth_scene();
    let tf_max = |tf: &TransferFunction| {
        tf.color
            .iter()
            .flat_map(|p| p[1..].iter().copied())
            .fold(0.0f32, f32::max)
    };
    let tfs = &scene.instances[0].transfer_functions;
    let bg_max = BG.iter().copied().fold(0.0f32, f32::max);
    for m in Method::MARCHERS {
        let colour_max = match m.blend() {
            RmBlend::Mix => tfs.iter().map(tf_max).sum::<f32>(),
            _ => tfs.iter().map(tf_max).fold(0.0f32, f32::max),
        }
        .max(bg_max);
        // Dense enough that many samples reach alpha 0.99: the max and mix blends'
        // σ = max σ_m is thinner than the density blend's sum.
        let unit = if m == Method::RmDensity { 0.5 } else { 0.25 };
        let base = RenderSettings {
            unit_distance: Some(unit),
            jitter: true,
            step: None,
            ..settings(m, 70, 32)
        };
        let (full, full_e) = render(&scene, base.clone());
        let (term, term_e) = render(
            &scene,
            RenderSettings {
                early_termination: 0.99,
                ..base.clone()
            },
        );
        let bound = 0.01 * colour_max as f64 + 1e-6;
        let (mut stopped, mut total) = (0u32, 0u32);
        for y in 0..H {
            for x in 0..W {
                for s in 0..base.spp {
                    let (a, b) = (term.trace_sample(x, y, s), full.trace_sample(x, y, s));
                    total += 1;
                    if a.density_samples == b.density_samples {
                        assert_eq!(
                            a.rgba, b.rgba,
                            "{m}: pixel ({x}, {y}) sample {s} did not stop early but differs"
                        );
                        continue;
                    }
                    stopped += 1;
                    assert!(
                        a.density_samples < b.density_samples,
                        "{m}: pixel ({x}, {y}) sample {s}: {} density evaluations with \
                         early termination, {} without",
                        a.density_samples,
                        b.density_samples
                    );
                    assert!(
                        a.rgba[3] >= 0.99 && b.rgba[3] - a.rgba[3] <= 0.01 + 1e-6,
                        "{m}: pixel ({x}, {y}) sample {s} stopped at alpha {} (unterminated \
                         {})",
                        a.rgba[3],
                        b.rgba[3]
                    );
                    for (c, name) in RGBA.iter().enumerate().take(3) {
                        let d = (a.rgba[c] - b.rgba[c]).abs() as f64;
                        assert!(
                            d <= bound,
                            "{m}: pixel ({x}, {y}) sample {s} {name}: early termination \
                             changes it by {d:.3e}, more than 0.01 × {colour_max}"
                        );
                    }
                }
            }
        }
        let fraction = stopped as f64 / total as f64;
        assert!(
            (0.2..0.9).contains(&fraction),
            "{m}: fixture: {stopped} of {total} samples stopped early; the test wants many \
             but not all"
        );
        let mut worst = 0.0f64;
        for (i, (a, b)) in term_e.means.iter().zip(&full_e.means).enumerate() {
            let d = (a - b).abs();
            let (x, y, c) = at(i);
            let limit = if i % 4 == 3 { 0.01 + 1e-6 } else { bound };
            assert!(
                d <= limit,
                "{m}: pixel ({x}, {y}) {c}: early termination changes the image by {d:.3e}"
            );
            if i % 4 == 3 {
                // Where every sample of the pixel stopped, so did the mean.
                let all_stopped = (0..base.spp).all(|s| {
                    term.trace_sample(x, y, s).density_samples
                        < full.trace_sample(x, y, s).density_samples
                });
                assert!(
                    !all_stopped || *a >= 0.99,
                    "{m}: pixel ({x}, {y}) alpha {a}"
                );
            } else {
                worst = worst.max(d);
            }
        }
        let (ds_term, ds_full) = (term.stats().density_samples, full.stats().density_samples);
        eprintln!(
            "{m}: {stopped} of {total} samples stopped early; largest RGB change of a pixel \
             {worst:.2e} (bound {bound:.2e}); density evaluations {ds_term} vs {ds_full}"
        );
        assert!(ds_term < ds_full, "{m}: early termination saved no work");
    }
}

/// Test 0, a closed form. Two homogeneous channels fill a 4×4×8 box and a pixel-centre
/// ray runs down its 8-unit z axis: `σ` and the colour are constant per blend
/// (density: `σ₁ + σ₂` and the `σ`-weighted colour; max: `σ₁`, `c₁`; mix: `σ₁` and
/// `(σ₁c₁ + σ₂c₂)/σ₁`). With step `Δ = 0.3` the lattice `t₀ + (k + ξ)Δ` puts
/// `n = 27` samples in the box when `ξ < f = 8/Δ − 26 = ⅔`, else 26, and the marched
/// sample is exactly `c·(1 − e^{−σΔn}) + e^{−σΔn}·bg` with alpha `1 − e^{−σΔn}`. So
/// every sample must take one of two values (with `n` read from its density
/// evaluations: one per channel per step), the share of `n = 27` must be `f`, and the
/// pixel mean the mixture of the two. Also checks the default step (half the smallest
/// world voxel spacing) on a scaled instance.
#[test]
fn homogeneous_box_closed_form() {
    let dims = UVec3::new(4, 4, 8);
    let cells = (dims.x * dims.y * dims.z) as usize;
    let vol = Arc::new(volume(dims, Vec3::ONE, vec![vec![0.5; cells]; 2]));
    let (c1, c2) = ([0.9f32, 0.2, 0.1], [0.1f32, 0.3, 0.8]);
    let (s1, s2) = (0.3f32, 0.2f32);
    let mut scene = Scene::from_volume(vol.clone(), vec![constant_tf(c1, s1), constant_tf(c2, s2)]);
    scene.camera = Some(Camera::look_at(
        Vec3::new(2.0, 2.0, 20.0),
        Vec3::new(2.0, 2.0, 4.0),
        Vec3::Y,
        10.0,
    ));
    let (s1, s2) = (s1 as f64, s2 as f64);
    let c1 = c1.map(f64::from);
    let c2 = c2.map(f64::from);
    let step = 0.3f32;
    let (len, spp) = (8.0f64, 4096u32);
    let m = (len / step as f64).floor();
    let f = len / step as f64 - m;
    for method in Method::MARCHERS {
        let (sigma, colour): (f64, [f64; 3]) = match method.blend() {
            RmBlend::Density => (
                s1 + s2,
                std::array::from_fn(|c| (s1 * c1[c] + s2 * c2[c]) / (s1 + s2)),
            ),
            RmBlend::Max => (s1, c1),
            RmBlend::Mix => (s1, std::array::from_fn(|c| (s1 * c1[c] + s2 * c2[c]) / s1)),
        };
        let value = |n: f64| -> [f64; 4] {
            let t = (-sigma * step as f64 * n).exp();
            let bg = BG.map(f64::from);
            [
                colour[0] * (1.0 - t) + t * bg[0],
                colour[1] * (1.0 - t) + t * bg[1],
                colour[2] * (1.0 - t) + t * bg[2],
                1.0 - t,
            ]
        };
        let settings = RenderSettings {
            width: 1,
            height: 1,
            spp,
            method,
            seed: 80,
            macrocell_size: Some(4),
            background: Some(Vec3::from(BG)),
            unit_distance: Some(1.0),
            jitter: false,
            step: Some(step),
            early_termination: NO_TERMINATION,
            ..RenderSettings::default()
        };
        let (r, e) = render(&scene, settings);
        let mut long = 0u32;
        for s in 0..spp {
            let sample = r.trace_sample(0, 0, s);
            let n = sample.density_samples as f64 / 2.0;
            assert!(
                n == m || n == m + 1.0,
                "{method}: sample {s} took {n} steps, expected {m} or {}",
                m + 1.0
            );
            long += (n == m + 1.0) as u32;
            let want = value(n);
            for c in 0..4 {
                let d = (sample.rgba[c] as f64 - want[c]).abs();
                assert!(
                    d <= 2e-6,
                    "{method}: sample {s} ({n} steps) {}: {} vs closed form {:.7} ({d:.1e})",
                    RGBA[c],
                    sample.rgba[c],
                    want[c]
                );
            }
        }
        let share = long as f64 / spp as f64;
        let share_se = (f * (1.0 - f) / spp as f64).sqrt();
        assert!(
            (share - f).abs() <= 5.0 * share_se,
            "{method}: {share:.4} of samples took {} steps, expected {f:.4}",
            m + 1.0
        );
        let (vm, vm1) = (value(m), value(m + 1.0));
        for c in 0..4 {
            let want = f * vm1[c] + (1.0 - f) * vm[c];
            let se = e.ses[c].max(1e-9);
            assert!(
                (e.means[c] - want).abs() <= 5.0 * se + F32_SLACK,
                "{method} {}: pixel {:.7} vs closed-form expectation {want:.7} (se {se:.1e})",
                RGBA[c],
                e.means[c]
            );
        }
    }

    // The default step: half the smallest world spacing. Spacing (1, 0.5, 2) scaled
    // by 2 gives world spacings (2, 1, 4).
    let scaled = Volume::new(dims, Vec3::new(1.0, 0.5, 2.0), vol.channels().to_vec())
        .expect("scaled volume");
    let mut scene = scene.clone();
    scene.instances[0] = VolumeInstance {
        transform: Affine3A::from_scale(Vec3::splat(2.0)),
        ..VolumeInstance::new(
            Arc::new(scaled),
            scene.instances[0].transfer_functions.clone(),
        )
    };
    let r = Renderer::new(
        &scene,
        RenderSettings {
            width: 1,
            height: 1,
            method: Method::RmDensity,
            ..RenderSettings::default()
        },
    )
    .expect("renderer");
    assert_eq!(
        r.march_step(),
        0.5,
        "default step: half of the world spacing 1"
    );
}
