//! Shadowed DVR against closed forms: a lit homogeneous slab, an occluding channel,
//! both transmittance estimators, gradient shading.

use crate::util::render_pixel as render;
use glam::{UVec3, Vec3};
use mdwt_core::{Camera, Light, Scene, Shading, TransferFunction, Volume};
use mdwt_integrator::{Method, RenderSettings, ShadowEstimator};
use mdwt_test_support::fixtures::f32_volume;
use std::sync::Arc;

fn volume(dims: UVec3, channels: Vec<Vec<f32>>) -> Arc<Volume> {
    Arc::new(f32_volume(dims, Vec3::ONE, channels))
}

fn tf(color: [f32; 3], ramp: bool, a: f32) -> TransferFunction {
    let opacity = if ramp {
        vec![[0.0, 0.0], [1.0, a]]
    } else {
        vec![[0.0, a]]
    };
    TransferFunction::new(vec![[0.0, color[0], color[1], color[2]]], opacity).with_domain(0.0, 1.0)
}

/// One pixel, no jitter, looking down −Z at `(x, y)` from above the box.
fn settings(method: Method, estimator: ShadowEstimator, spp: u32) -> RenderSettings {
    RenderSettings {
        width: 1,
        height: 1,
        spp,
        method,
        jitter: false,
        shadow_estimator: estimator,
        background: Some(Vec3::ZERO),
        seed: 3,
        macrocell_size: Some(2),
        ..RenderSettings::default()
    }
}

fn top_camera(x: f32, y: f32, top: f32) -> Camera {
    Camera::look_at(
        Vec3::new(x, y, top + 4.0),
        Vec3::new(x, y, 0.0),
        Vec3::Y,
        5.0,
    )
}

#[test]
fn lit_slab_matches_the_closed_form_for_both_estimators() {
    // σ = 0.2 over L = 10; light travelling down the camera axis, so a collision at
    // depth d sees V = e^{−σd}: L = c·[a·(1 − e^{−σL}) + E/2·(1 − e^{−2σL})].
    let (sigma, l, e, ambient, c) = (0.2f64, 10.0f64, 1.5f64, 0.1f64, [0.9f64, 0.6, 0.3]);
    let dims = UVec3::new(4, 4, 10);
    let v = volume(dims, vec![vec![0.5; 160]]);
    let mut scene = Scene::from_volume(v, vec![tf([0.9, 0.6, 0.3], false, sigma as f32)]);
    scene.camera = Some(top_camera(2.0, 2.0, 10.0));
    scene.lights = vec![Light::directional(Vec3::NEG_Z, Vec3::splat(e as f32))];
    scene.ambient = Some(ambient as f32);
    let k = ambient * (1.0 - (-sigma * l).exp()) + e / 2.0 * (1.0 - (-2.0 * sigma * l).exp());
    for est in [ShadowEstimator::Delta, ShadowEstimator::Ratio] {
        for method in [Method::OneDda, Method::Ndda, Method::Cumulative] {
            let (mean, se) = render(&scene, settings(method, est, 40_000));
            for i in 0..3 {
                let expect = c[i] * k;
                assert!(
                    (mean[i] - expect).abs() < 4.5 * se[i] + 1e-5,
                    "{method} {est:?} component {i}: {} vs {expect} (se {})",
                    mean[i],
                    se[i]
                );
            }
        }
    }
}

/// A 10 × 4 × 4 grid: channel 0 fills x ∈ voxels 0..5, channel 1 (the occluder) voxels
/// 6 and 7. The camera looks down at x = 2; the light travels along −x, so every shadow
/// ray crosses the occluder's whole width.
fn occluder_scene(occluder: f32) -> Scene {
    let dims = UVec3::new(10, 4, 4);
    let field = |lo: u32, hi: u32| {
        (0..160)
            .map(|i| {
                if (lo..hi).contains(&(i % 10)) {
                    1.0
                } else {
                    0.0
                }
            })
            .collect()
    };
    let v = volume(dims, vec![field(0, 5), field(6, 8)]);
    let mut scene = Scene::from_volume(
        v,
        vec![
            tf([1.0, 1.0, 1.0], true, 0.3),
            tf([1.0, 0.0, 0.0], true, occluder),
        ],
    );
    scene.camera = Some(top_camera(2.0, 2.0, 4.0));
    scene.lights = vec![Light::directional(Vec3::NEG_X, Vec3::ONE)];
    scene.ambient = Some(0.0);
    scene
}

#[test]
fn a_dense_channel_darkens_what_lies_behind_it_by_its_transmittance() {
    // σ is linear in the data, so the occluder's optical depth along the light is
    // a·Σ values·spacing = a·2 whatever the trilinear ramps at its faces look like.
    let a = 0.8f32;
    let expected = (-2.0 * a as f64).exp();
    let s = settings(Method::OneDda, ShadowEstimator::Ratio, 60_000);
    let (open, se_open) = render(&occluder_scene(0.0), s.clone());
    let (shut, se_shut) = render(&occluder_scene(a), s);
    let ratio = shut[0] / open[0];
    let se = ratio * ((se_open[0] / open[0]).powi(2) + (se_shut[0] / shut[0]).powi(2)).sqrt();
    assert!(
        (ratio - expected).abs() < 4.5 * se,
        "ratio {ratio} vs {expected} (se {se})"
    );
}

#[test]
fn estimators_agree_and_ratio_tracking_has_lower_variance() {
    let scene = occluder_scene(0.5);
    let (d, se_d) = render(
        &scene,
        settings(Method::OneDda, ShadowEstimator::Delta, 40_000),
    );
    let (r, se_r) = render(
        &scene,
        settings(Method::OneDda, ShadowEstimator::Ratio, 40_000),
    );
    let se = (se_d[0].powi(2) + se_r[0].powi(2)).sqrt();
    assert!(
        (d[0] - r[0]).abs() < 4.5 * se,
        "delta {} vs ratio {} (se {se})",
        d[0],
        r[0]
    );
    assert!(
        se_r[0] < se_d[0],
        "ratio se {} should be below delta se {}",
        se_r[0],
        se_d[0]
    );
}

#[test]
fn gradient_shading_scales_by_the_diffuse_term_on_a_ramp() {
    // f = z / Z rising upwards: −∇σ points down, is turned to face the camera (up) and
    // meets a light from above head-on, so g = diffuse when specular is 0.
    let dims = UVec3::new(4, 4, 8);
    let v = volume(
        dims,
        vec![(0..128).map(|i| ((i / 16) as f32 + 0.5) / 8.0).collect()],
    );
    let mut t = tf([1.0, 1.0, 1.0], true, 0.4);
    t.shading = Some(Shading {
        diffuse: 0.5,
        specular: 0.0,
        shininess: 1.0,
    });
    let mut scene = Scene::from_volume(v, vec![t]);
    scene.camera = Some(top_camera(2.0, 2.0, 8.0));
    scene.lights = vec![Light::directional(Vec3::NEG_Z, Vec3::ONE)];
    scene.ambient = Some(0.0);
    let mut s = settings(Method::OneDda, ShadowEstimator::Ratio, 20_000);
    s.shadows = false;
    let (flat, _) = render(&scene, s.clone());
    s.gradient_shading = true;
    let (shaded, _) = render(&scene, s);
    // Same seed and no shadow rays: the same collisions, each scaled by exactly 0.5.
    assert!(
        flat[0] > 0.1 && (shaded[0] - 0.5 * flat[0]).abs() < 1e-4,
        "{} vs {}",
        shaded[0],
        0.5 * flat[0]
    );
}

/// A thin homogeneous slab resting on a ground plane far from the origin, lit at a low
/// angle from its far side: ground points just beside it see the light through its
/// edge, `V = exp(−σ·(H − d·tanθ)/sinθ)` at distance `d` from the edge. The shadow ray
/// must cross the medium from the ground point itself; an origin lifted off the ground
/// by the offset that keeps it from its own triangle (here ~0.03, most of the slab's
/// 0.05) would pass over the slab.
#[test]
fn a_thin_slab_resting_on_a_plane_shadows_the_ground_from_the_surface_up() {
    let (h, sigma, e, ambient) = (0.05f64, 10.0f64, 2.0f64, 0.1f64);
    let theta = 10f64.to_radians();
    let origin = Vec3::new(300.0, 0.0, 300.0);
    // 8 x 2 x 8 voxels of 1.25 x 0.025 x 1.25: a 10 x 0.05 x 10 slab on y = 0.
    let v = Arc::new(f32_volume(
        UVec3::new(8, 2, 8),
        Vec3::new(1.25, 0.025, 1.25),
        vec![vec![0.5; 128]],
    ));
    let slab = tf([0.5, 0.5, 0.5], false, 1.0).with_opacity_scale(sigma as f32);
    let mut scene = Scene::from_volume(v, vec![slab]);
    scene.instances[0].transform = glam::Affine3A::from_translation(origin);
    let (a, b) = (
        origin - Vec3::new(10.0, 0.0, 10.0),
        origin + Vec3::new(20.0, 0.0, 20.0),
    );
    scene.meshes = vec![mdwt_core::Mesh {
        positions: vec![
            Vec3::new(a.x, 0.0, a.z),
            Vec3::new(b.x, 0.0, a.z),
            Vec3::new(b.x, 0.0, b.z),
            Vec3::new(a.x, 0.0, b.z),
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        uvs: None,
        normals: None,
        material: mdwt_core::Material::default(),
    }];
    // Travelling towards −x and down: the light is up and to +x of the slab.
    let to_light = Vec3::new(theta.cos() as f32, theta.sin() as f32, 0.0);
    scene.lights = vec![Light::directional(-to_light, Vec3::splat(e as f32))];
    scene.ambient = Some(ambient as f32);
    let albedo = 0.8f64;
    for (d, seed) in [(0.02f64, 1), (0.1, 2), (0.2, 3), (0.5, 4)] {
        // A ground point d before the slab's x = 300 edge, mid-way along z, seen from
        // above and behind it, so the camera ray never enters the slab.
        let p = Vec3::new(origin.x - d as f32, 0.0, origin.z + 5.0);
        scene.camera = Some(Camera::look_at(
            p + Vec3::new(-4.0, 5.0, 0.0),
            p,
            Vec3::Y,
            5.0,
        ));
        let (mean, se) = render(
            &scene,
            RenderSettings {
                seed,
                ..settings(Method::OneDda, ShadowEstimator::Ratio, 20_000)
            },
        );
        let inside = (h - d * theta.tan()).max(0.0) / theta.sin();
        let v = (-sigma * inside).exp();
        let want = albedo * (ambient + e * theta.sin() * v);
        assert!(
            (mean[0] - want).abs() <= 4.5 * se[0] + 1e-6,
            "ground {d} before the slab: {} vs {want} (V = {v:.4}, se {})",
            mean[0],
            se[0]
        );
    }
}
