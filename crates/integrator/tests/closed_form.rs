//! Closed-form checks: homogeneous boxes, where every method's expectation is known.

use crate::util::render_pixel;
use glam::{UVec3, Vec3};
use mdwt_core::{Camera, Channel, Scene, TransferFunction, Volume, VoxelData};
use mdwt_integrator::{Method, RenderSettings, Renderer};
use std::sync::Arc;

/// A `4 × 4 × 10` box of constant channels, seen along −Z through its centre by a
/// one-pixel camera without jitter, so the only ray crosses `L = 10·sz` of medium.
fn scene(alphas: &[f32], colors: &[[f32; 3]], spacing: Vec3) -> (Scene, f32) {
    let dims = UVec3::new(4, 4, 10);
    let channels = alphas
        .iter()
        .map(|_| Arc::new(Channel::new("c", dims, VoxelData::F32(vec![0.5; 160].into())).unwrap()))
        .collect();
    let volume = Arc::new(Volume::new(dims, spacing, channels).unwrap());
    let tfs = alphas
        .iter()
        .zip(colors)
        .map(|(&a, c)| {
            TransferFunction::new(vec![[0.0, c[0], c[1], c[2]]], vec![[0.0, a]])
                .with_domain(0.0, 1.0)
        })
        .collect();
    let b = volume.bounds();
    let mut s = Scene::from_volume(volume, tfs);
    let c = b.center();
    s.camera = Some(Camera::look_at(
        Vec3::new(c.x, c.y, b.max.z + 5.0),
        c,
        Vec3::Y,
        10.0,
    ));
    (s, b.extent().z)
}

fn render(scene: &Scene, method: Method, spp: u32, bg: Vec3) -> ([f64; 4], [f64; 4]) {
    let settings = RenderSettings {
        width: 1,
        height: 1,
        spp,
        method,
        jitter: false,
        background: Some(bg),
        seed: 11,
        macrocell_size: Some(3),
        ..RenderSettings::default()
    };
    render_pixel(scene, settings)
}

fn assert_close(what: &str, (mean, se): ([f64; 4], [f64; 4]), expect: [f64; 4]) {
    for c in 0..4 {
        let tol = 4.5 * se[c] + 1e-6;
        assert!(
            (mean[c] - expect[c]).abs() <= tol,
            "{what} component {c}: {} vs {} (se {})",
            mean[c],
            expect[c],
            se[c]
        );
    }
}

#[test]
fn one_channel_box_gives_c_times_one_minus_exp() {
    let (s, l) = scene(&[0.15], &[[0.9, 0.5, 0.2]], Vec3::new(1.0, 1.0, 0.8));
    let bg = Vec3::new(0.1, 0.2, 0.3);
    let a = 1.0 - (-0.15f64 * l as f64).exp();
    let expect = [
        0.9 * a + 0.1 * (1.0 - a),
        0.5 * a + 0.2 * (1.0 - a),
        0.2 * a + 0.3 * (1.0 - a),
        a,
    ];
    for m in Method::TRACKERS {
        assert_close(m.name(), render(&s, m, 40_000, bg), expect);
    }
}

#[test]
fn unit_distance_scales_extinction() {
    let (mut s, l) = scene(&[0.3], &[[1.0, 1.0, 1.0]], Vec3::ONE);
    s.unit_distance = Some(2.0);
    let a = 1.0 - (-0.15f64 * l as f64).exp();
    assert_close(
        "unit distance",
        render(&s, Method::OneDda, 40_000, Vec3::ZERO),
        [a, a, a, a],
    );
}

#[test]
fn two_channel_box_for_each_blend() {
    let (alphas, colors) = ([0.1f32, 0.25], [[1.0f32, 0.0, 0.0], [0.0, 0.0, 1.0]]);
    let (s, l) = scene(&alphas, &colors, Vec3::ONE);
    let l = l as f64;
    let (s1, s2) = (0.1f64, 0.25f64);
    // Density blend: collide with channel k in proportion to σ_k.
    let a = 1.0 - (-(s1 + s2) * l).exp();
    let density = [a * s1 / (s1 + s2), 0.0, a * s2 / (s1 + s2), a];
    for m in Method::DENSITY {
        assert_close(m.name(), render(&s, m, 40_000, Vec3::ZERO), density);
    }
    // Max blend: σ = max, colour of the arg-max (channel 2).
    let a = 1.0 - (-s2 * l).exp();
    assert_close(
        "blend-max",
        render(&s, Method::BlendMax, 40_000, Vec3::ZERO),
        [0.0, 0.0, a, a],
    );
    // Mix blend: σ = max, colour Σ σ c / max.
    assert_close(
        "blend-mix",
        render(&s, Method::BlendMix, 40_000, Vec3::ZERO),
        [a * s1 / s2, 0.0, a, a],
    );
}

#[test]
fn marchers_are_exact_on_a_box_whose_length_is_a_whole_number_of_steps() {
    // L = 10 and Δ = 0.5: every jittered lattice puts exactly 20 samples in the box,
    // and compositing 20 steps of α = 1 − e^{−σΔ} is exactly 1 − e^{−σL}.
    let (alphas, colors) = ([0.1f32, 0.25], [[1.0f32, 0.0, 0.0], [0.0, 0.0, 1.0]]);
    let (s, l) = scene(&alphas, &colors, Vec3::ONE);
    let (s1, s2, l) = (0.1f64, 0.25f64, l as f64);
    let dens = 1.0 - (-(s1 + s2) * l).exp();
    let max = 1.0 - (-s2 * l).exp();
    let cases = [
        (
            Method::RmDensity,
            [dens * s1 / (s1 + s2), 0.0, dens * s2 / (s1 + s2), dens],
        ),
        (Method::RmMax, [0.0, 0.0, max, max]),
        (Method::RmMix, [max * s1 / s2, 0.0, max, max]),
    ];
    for (m, expect) in cases {
        let settings = RenderSettings {
            width: 1,
            height: 1,
            spp: 16,
            method: m,
            jitter: false,
            step: Some(0.5),
            early_termination: 2.0,
            macrocell_size: Some(3),
            ..RenderSettings::default()
        };
        let mut r = Renderer::new(&s, settings).unwrap();
        r.render();
        let (mean, _) = r.pixel_statistics(0, 0);
        for c in 0..4 {
            assert!(
                (mean[c] - expect[c]).abs() < 2e-5,
                "{m} component {c}: {} vs {}",
                mean[c],
                expect[c]
            );
        }
    }
}

#[test]
fn marcher_default_step_is_half_the_smallest_spacing() {
    let (s, _) = scene(&[0.1], &[[1.0, 1.0, 1.0]], Vec3::new(1.0, 0.6, 2.0));
    let settings = RenderSettings {
        method: Method::RmDensity,
        ..RenderSettings::default()
    };
    let r = Renderer::new(&s, settings).unwrap();
    assert!((r.march_step() - 0.3).abs() < 1e-6);
}
