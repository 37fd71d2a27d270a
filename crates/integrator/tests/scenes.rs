//! Scenes of several instances and surfaces (SPEC sections 3 and 4), statistically:
//! a volume split into two abutting instances, two identical overlapping instances,
//! an instance under a general affine transform, and the shadow of a homogeneous box
//! on a ground plane under both shadow-transmittance estimators.
//!
//! As in `unbiased.rs`, every comparison is in units of the estimates' own standard
//! errors ([`check_many`]: each value within 5 standard errors plus a small slack, and
//! the mean squared normalised error below its χ² bound), against the `f64` quadrature
//! of `mdwt_test_support::reference`, against another render with a different seed, or against
//! a closed form. Seeds are fixed.

use crate::util::{PARTLY_TRANSPARENT, assert_partly_transparent, converged_reference, render};
use glam::{Affine3A, DVec3, Quat, UVec3, Vec3};
use mdwt_core::{Camera, Light, Material, Mesh, Scene, TransferFunction, Volume};
use mdwt_integrator::{Method, RenderSettings, ShadowEstimator};
use mdwt_test_support::estimate::{Estimate, RGBA, compare, min_ses};
use mdwt_test_support::fixtures::{
    f32_values as values, f32_volume, instance, linear_tf, ramp_tf, random_volume,
};
use mdwt_test_support::reference::medium_at;
use mdwt_test_support::stats::{Summary, Tolerance, check_many};
use mdwt_test_support::{Blend, ReferenceSettings};
use std::sync::Arc;

const W: u32 = 8;
const H: u32 = 8;
const SPP: u32 = 4096;
const BG: [f32; 3] = [0.2, 0.25, 0.3];

/// Jittered 8×8 renders at 4096 samples per pixel over a coloured background.
fn settings(method: Method, seed: u64, unit_distance: f32) -> RenderSettings {
    RenderSettings {
        width: W,
        height: H,
        spp: SPP,
        method,
        seed,
        macrocell_size: Some(3),
        background: Some(Vec3::from(BG)),
        unit_distance: Some(unit_distance),
        jitter: true,
        ..RenderSettings::default()
    }
}

/// The quadrature matching [`settings`]: 8 × 8 sub-pixel positions, 16 steps per unit.
fn reference_settings(unit_distance: f32) -> ReferenceSettings {
    ReferenceSettings {
        background: BG.map(f64::from),
        unit_distance: unit_distance as f64,
        blend: Blend::Density,
        steps_per_unit: 16.0,
        jitter_samples: 8,
    }
}

/// A `float32` volume of `channels` (x fastest) on `dims` with `spacing`.
fn volume_of(dims: UVec3, spacing: Vec3, channels: Vec<Vec<f32>>) -> Arc<Volume> {
    Arc::new(f32_volume(dims, spacing, channels))
}

/// The voxel columns `x0..x1` of a field on `dims`.
fn columns(values: &[f32], dims: UVec3, x0: u32, x1: u32) -> Vec<f32> {
    let mut out = Vec::with_capacity(((x1 - x0) * dims.y * dims.z) as usize);
    for k in 0..dims.z {
        for j in 0..dims.y {
            let row = ((k * dims.y + j) * dims.x) as usize;
            out.extend_from_slice(&values[row + x0 as usize..row + x1 as usize]);
        }
    }
    out
}

/// A camera at `distance` from the world point `centre`, looking at it from `from`.
fn camera_at(centre: Vec3, from: Vec3, distance: f32, fovy: f32) -> Camera {
    Camera::look_at(centre + from.normalize() * distance, centre, Vec3::Y, fovy)
}

/// Test 2: a volume split into two abutting instances, each its own volume of half the
/// voxels placed by a translation, renders the same expected image as the whole.
///
/// Why the data are built as they are: the field is trilinear interpolation of voxel
/// values at voxel centres, clamped to the edge (SPEC section 1). In the whole volume,
/// between the centres of voxel columns 7 and 8 (local x ∈ [7.5, 8.5]·sx) the field
/// interpolates between those two columns; in the halves, the same stretch is the
/// clamped edge of each half: column 7 on [7.5, 8]·sx in the left half, column 8 on
/// [8, 8.5]·sx in the right. The two agree only when columns 7 and 8 hold the same
/// values, so the fixture duplicates column 7 into column 8: a one-voxel plateau in x
/// across the cut, on an otherwise random field (varying in x everywhere else, so the
/// halves are really different data). Away from the cut every trilinear stencil lies
/// inside one half and is the same. The test first checks this premise pointwise on the
/// quadrature's own field, and that without the plateau the fields would differ.
///
/// TF domains are explicit: each half has its own value range, which a default domain
/// would follow. Macrocells of 3 voxels put the cells of the halves on other boundaries
/// than those of the whole. The whole and both halves share one rotated and translated
/// placement, so the halves' translation is composed with it.
#[test]
fn a_volume_split_into_two_abutting_instances_renders_as_the_whole() {
    let dims = UVec3::new(16, 10, 8);
    let spacing = Vec3::new(0.75, 1.0, 1.25);
    let base = random_volume(dims, 2, 2222);
    let with_plateau = |c: usize| {
        let mut v = values(&base, c);
        for k in 0..dims.z {
            for j in 0..dims.y {
                let row = ((k * dims.y + j) * dims.x) as usize;
                v[row + 8] = v[row + 7];
            }
        }
        v
    };
    let fields: Vec<Vec<f32>> = (0..2).map(with_plateau).collect();
    let tfs = vec![
        ramp_tf([0.9, 0.3, 0.1], [1.0, 0.9, 0.2], 0.3),
        linear_tf([0.1, 0.5, 0.9], 0.25),
    ];
    let place = Affine3A::from_rotation_translation(
        Quat::from_axis_angle(Vec3::new(0.2, 1.0, 0.1).normalize(), 0.4),
        Vec3::new(-3.0, 1.0, 2.0),
    );
    let half_dims = UVec3::new(8, dims.y, dims.z);
    let split_of = |fields: &[Vec<f32>]| -> Scene {
        let half = |x0: u32| {
            volume_of(
                half_dims,
                spacing,
                fields
                    .iter()
                    .map(|f| columns(f, dims, x0, x0 + 8))
                    .collect(),
            )
        };
        let shift = Affine3A::from_translation(Vec3::new(8.0 * spacing.x, 0.0, 0.0));
        Scene {
            instances: vec![
                instance(half(0), tfs.clone(), place),
                instance(half(8), tfs.clone(), place * shift),
            ],
            ..Default::default()
        }
    };
    let whole = Scene {
        instances: vec![instance(
            volume_of(dims, spacing, fields.clone()),
            tfs.clone(),
            place,
        )],
        ..Default::default()
    };
    let split = split_of(&fields);

    // The premise, on the quadrature's own field: σ and σ·c agree at random points of
    // the box, densely around the cut; and they would not without the plateau.
    let unit = 2.0f32;
    let raw_fields: Vec<Vec<f32>> = (0..2).map(|c| values(&base, c)).collect();
    let no_plateau = split_of(&raw_fields);
    let whole_raw = Scene {
        instances: vec![instance(
            volume_of(dims, spacing, raw_fields.clone()),
            tfs.clone(),
            place,
        )],
        ..Default::default()
    };
    let mut rng = mdwt_core::Rng::new(7, 7);
    let extent = (dims.as_vec3() * spacing).as_dvec3();
    let to_world = |l: DVec3| place.transform_point3(l.as_vec3()).as_dvec3();
    let mut raw_differs = false;
    for n in 0..4000 {
        let mut l = DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * extent;
        if n % 2 == 0 {
            // Within a voxel of the cut.
            l.x = (7.0 + 2.0 * rng.next_f64()) * spacing.x as f64;
        }
        let p = to_world(l);
        let (a, b) = (
            medium_at(&whole, p, unit as f64, Blend::Density),
            medium_at(&split, p, unit as f64, Blend::Density),
        );
        // Up to f32 rounding of the placements (the halves' is a product of two).
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-6 * (1.0 + x.abs());
        assert!(
            close(a.0, b.0) && (0..3).all(|c| close(a.1[c], b.1[c])),
            "the halves do not reproduce the whole's field at local {l:?}: {a:?} vs {b:?}"
        );
        let (a, b) = (
            medium_at(&whole_raw, p, unit as f64, Blend::Density),
            medium_at(&no_plateau, p, unit as f64, Blend::Density),
        );
        raw_differs |= (a.0 - b.0).abs() > 1e-3;
    }
    assert!(
        raw_differs,
        "without the plateau the halves should differ from the whole near the cut"
    );

    let centre = place.transform_point3(extent.as_vec3() * 0.5);
    let camera = camera_at(centre, Vec3::new(0.8, 0.6, 1.0), 40.0, 9.0);
    let (mut whole, mut split) = (whole, split);
    whole.camera = Some(camera);
    split.camera = Some(camera);

    let mut runs = Vec::new();
    for (method, seed) in [(Method::OneDda, 2001), (Method::Ndda, 2003)] {
        let (_, w) = render(&whole, settings(method, seed, unit));
        let (_, s) = render(&split, settings(method, seed + 1, unit));
        compare(
            &format!("{method}: two abutting halves vs the whole"),
            &s,
            &w.means,
            &w.ses,
            &Tolerance::default(),
        );
        runs.push((method, w, s));
    }
    let ses = min_ses(runs.iter().flat_map(|(_, w, s)| [w, s]));
    let reference = converged_reference(
        "whole volume quadrature",
        &whole,
        &camera,
        (W, H),
        &reference_settings(unit),
        &ses,
    );
    assert_partly_transparent("whole volume quadrature", W, &reference, PARTLY_TRANSPARENT);
    let zero = vec![0.0; reference.len()];
    for (method, w, s) in &runs {
        compare(
            &format!("{method}: whole vs quadrature"),
            w,
            &reference,
            &zero,
            &Tolerance::default(),
        );
        compare(
            &format!("{method}: halves vs quadrature of the whole"),
            s,
            &reference,
            &zero,
            &Tolerance::default(),
        );
    }
}

/// Test 3: two identical overlapping instances (one volume, one placement) are one
/// instance with twice the opacity scale: under the density blend extinctions add
/// (SPEC section 4) and both carry the same colour, so `σ` doubles and `Σσc / Σσ` is
/// unchanged. Checked render against render (different seeds, two methods) and both
/// against the quadrature of the single doubled instance.
#[test]
fn two_identical_overlapping_instances_double_the_opacity() {
    let dims = UVec3::new(12, 9, 7);
    let vol = Arc::new(random_volume(dims, 2, 3333));
    let tfs = |scale: f32| -> Vec<TransferFunction> {
        vec![
            ramp_tf([0.2, 0.9, 0.3], [0.9, 0.2, 0.6], 0.2).with_opacity_scale(0.8 * scale),
            linear_tf([0.9, 0.6, 0.1], 0.15).with_opacity_scale(scale),
        ]
    };
    let place = Affine3A::from_scale_rotation_translation(
        Vec3::new(1.2, 0.9, 1.1),
        Quat::from_axis_angle(Vec3::new(1.0, 0.3, -0.4).normalize(), 0.6),
        Vec3::new(4.0, -2.0, 1.0),
    );
    let centre = place.transform_point3(dims.as_vec3() * 0.5);
    let camera = camera_at(centre, Vec3::new(-0.5, 0.7, 1.0), 35.0, 8.0);
    let twice = Scene {
        instances: vec![
            instance(vol.clone(), tfs(1.0), place),
            instance(vol.clone(), tfs(1.0), place),
        ],
        camera: Some(camera),
        ..Default::default()
    };
    let doubled = Scene {
        instances: vec![instance(vol.clone(), tfs(2.0), place)],
        camera: Some(camera),
        ..Default::default()
    };
    let unit = 2.5;
    let mut runs = Vec::new();
    for (method, seed) in [(Method::OneDda, 3001), (Method::Cumulative, 3003)] {
        let (_, a) = render(&twice, settings(method, seed, unit));
        let (_, b) = render(&doubled, settings(method, seed + 1, unit));
        compare(
            &format!("{method}: two overlapping instances vs one at twice the opacity"),
            &a,
            &b.means,
            &b.ses,
            &Tolerance::default(),
        );
        runs.push((method, a, b));
    }
    let ses = min_ses(runs.iter().flat_map(|(_, a, b)| [a, b]));
    let reference = converged_reference(
        "doubled instance quadrature",
        &doubled,
        &camera,
        (W, H),
        &reference_settings(unit),
        &ses,
    );
    assert_partly_transparent(
        "doubled instance quadrature",
        W,
        &reference,
        PARTLY_TRANSPARENT,
    );
    let zero = vec![0.0; reference.len()];
    for (method, a, b) in &runs {
        compare(
            &format!("{method}: two overlapping instances vs quadrature"),
            a,
            &reference,
            &zero,
            &Tolerance::default(),
        );
        compare(
            &format!("{method}: doubled instance vs quadrature"),
            b,
            &reference,
            &zero,
            &Tolerance::default(),
        );
    }
}

/// Test 4: an instance under a general affine transform (a rotation, a non-uniform
/// scale, another rotation, so the composite shears the box, and a translation), with
/// non-unit spacing, converges to the `f64` quadrature of the transformed field, with
/// extinction per world unit (SPEC section 3), for every density method. A second
/// placement mirrors the box (negative determinant: the grid's axes change
/// handedness, so the DDA walks some axes backwards).
#[test]
fn a_rotated_and_non_uniformly_scaled_instance_matches_the_quadrature() {
    let dims = UVec3::new(10, 8, 6);
    let base = random_volume(dims, 2, 4444);
    let vol = volume_of(
        dims,
        Vec3::new(1.0, 1.25, 1.5),
        (0..2).map(|c| values(&base, c)).collect(),
    );
    let tfs = vec![
        ramp_tf([1.0, 0.4, 0.1], [0.3, 0.3, 1.0], 0.35),
        linear_tf([0.2, 0.9, 0.4], 0.3),
    ];
    let sheared = Affine3A::from_translation(Vec3::new(5.0, -3.0, 2.0))
        * Affine3A::from_quat(Quat::from_axis_angle(
            Vec3::new(1.0, 2.0, 0.5).normalize(),
            0.7,
        ))
        * Affine3A::from_scale(Vec3::new(1.7, 0.6, 1.2))
        * Affine3A::from_quat(Quat::from_axis_angle(Vec3::Z, 0.5));
    let mirrored = Affine3A::from_scale_rotation_translation(
        Vec3::new(-1.3, 0.8, 1.1),
        Quat::from_axis_angle(Vec3::new(-0.4, 1.0, 0.2).normalize(), 1.1),
        Vec3::new(-2.0, 4.0, 1.0),
    );
    assert!(mirrored.matrix3.determinant() < 0.0);
    for (name, transform, seed) in [("sheared", sheared, 4001), ("mirrored", mirrored, 4101)] {
        let centre = transform.transform_point3(vol.bounds().center());
        let camera = camera_at(centre, Vec3::new(0.3, 0.5, 1.0), 30.0, 9.0);
        let scene = Scene {
            instances: vec![instance(vol.clone(), tfs.clone(), transform)],
            camera: Some(camera),
            ..Default::default()
        };
        let unit = 1.5;
        let runs: Vec<(Method, Estimate)> = Method::DENSITY
            .iter()
            .zip(seed..)
            .map(|(&m, seed)| (m, render(&scene, settings(m, seed, unit)).1))
            .collect();
        let ses = min_ses(runs.iter().map(|(_, e)| e));
        let what = format!("{name} instance quadrature");
        let reference = converged_reference(
            &what,
            &scene,
            &camera,
            (W, H),
            &reference_settings(unit),
            &ses,
        );
        assert_partly_transparent(&what, W, &reference, PARTLY_TRANSPARENT);
        let zero = vec![0.0; reference.len()];
        for (m, e) in &runs {
            compare(
                &format!("{m}: {name} instance vs quadrature"),
                e,
                &reference,
                &zero,
                &Tolerance::default(),
            );
        }
    }
}

// ----- shadows on a plane ------------------------------------------------------------

/// World box of the shadow caster: x, z ∈ [−2, 2], y ∈ [2, 4] (thickness L = 2 along
/// the light), above a ground plane at y = 0.
const BOX_MIN: DVec3 = DVec3::new(-2.0, 2.0, -2.0);
const BOX_MAX: DVec3 = DVec3::new(2.0, 4.0, 2.0);
/// Half the side of the square ground quad, centred on the origin.
const GROUND: f32 = 20.0;
const ALBEDO: [f32; 3] = [0.8, 0.6, 0.4];
const IRRADIANCE: [f32; 3] = [1.2, 1.0, 0.8];
const AMBIENT: f32 = 0.15;
/// Distance from box faces and slab boundaries within which pixels are not checked
/// (their hit points would be too close to a shadow edge for a clean expectation).
const MARGIN: f64 = 0.05;

/// A ground quad of two triangles at y = 0 with albedo [`ALBEDO`].
fn ground() -> Mesh {
    let g = GROUND;
    Mesh {
        positions: vec![
            Vec3::new(-g, 0.0, -g),
            Vec3::new(g, 0.0, -g),
            Vec3::new(g, 0.0, g),
            Vec3::new(-g, 0.0, g),
        ],
        triangles: vec![[0, 2, 1], [0, 3, 2]],
        uvs: None,
        normals: None,
        material: Material {
            base_color: Vec3::from(ALBEDO),
            texture: None,
            emissive: Vec3::ZERO,
        },
    }
}

/// `o + t·d` enters the box grown by `grow` at some `t > 0`.
fn hits_box(o: DVec3, d: DVec3, grow: f64) -> bool {
    let (lo, hi) = (BOX_MIN - grow, BOX_MAX + grow);
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < lo[a] || o[a] > hi[a] {
                return false;
            }
            continue;
        }
        let (ta, tb) = ((lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    t0 <= t1
}

/// What a pixel centre's camera ray sees, by `f64` geometry independent of the renderer.
enum View {
    /// Not checked: its ray passes through (or near) the box's world bounds.
    ThroughBox,
    /// Not checked: its ray misses the ground (or lands near its edge).
    NoGround,
    /// The ground at world point `p`, seen through no medium.
    Ground(DVec3),
}

fn classify(camera: &Camera, w: u32, h: u32, px: u32, py: u32) -> View {
    let ray = camera.rays(w, h).ray(px as f32 + 0.5, py as f32 + 0.5);
    let (o, d) = (ray.origin.as_dvec3(), ray.dir.as_dvec3());
    if hits_box(o, d, MARGIN) {
        return View::ThroughBox;
    }
    if d.y >= 0.0 {
        return View::NoGround;
    }
    let p = o + d * (-o.y / d.y);
    if p.x.abs() > GROUND as f64 - MARGIN || p.z.abs() > GROUND as f64 - MARGIN {
        return View::NoGround;
    }
    View::Ground(p)
}

/// The box instance: `columns` voxel values along x (8 of them, each column constant
/// in y and z), on a 8×4×4 grid of unit spacing, scaled by (0.5, 0.5, 1) and
/// translated onto [`BOX_MIN`]..[`BOX_MAX`]: a non-uniform scale, so that extinction
/// per world unit (SPEC section 3) is what the shadow depends on. TF: opacity `alpha ·
/// value` (values in [0, 1]), constant colour.
fn box_scene(columns: [f32; 8], alpha: f32, camera: Camera) -> Scene {
    let dims = UVec3::new(8, 4, 4);
    let values: Vec<f32> = (0..dims.x * dims.y * dims.z)
        .map(|i| columns[(i % dims.x) as usize])
        .collect();
    let vol = volume_of(dims, Vec3::ONE, vec![values]);
    let transform = Affine3A::from_translation(BOX_MIN.as_vec3())
        * Affine3A::from_scale(Vec3::new(0.5, 0.5, 1.0));
    let mut inst = instance(vol, vec![linear_tf([0.9, 0.9, 0.9], alpha)], transform);
    // Extinction is per local unit (SPEC section 2) and the box is squashed to half its
    // height: a unit distance of 2 local units makes `alpha` the extinction per world
    // unit along the vertical shadow rays, as the expectations below assume.
    inst.unit_distance = Some(2.0);
    assert_eq!(
        inst.world_bounds().min.as_dvec3(),
        BOX_MIN,
        "fixture placement"
    );
    assert_eq!(inst.world_bounds().max.as_dvec3(), BOX_MAX);
    Scene {
        instances: vec![inst],
        meshes: vec![ground()],
        lights: vec![Light::directional(
            Vec3::NEG_Y * 2.0,
            Vec3::from(IRRADIANCE),
        )],
        camera: Some(camera),
        ambient: Some(AMBIENT),
        ..Default::default()
    }
}

/// The camera of the shadow tests: below the box's bottom face (y = 1.8 < 2), so every
/// ray that reaches the ground descends all the way and cannot pass through the box,
/// looking obliquely down at the shadow from the +z side. Its upper rows see the box
/// (and are skipped).
fn shadow_camera() -> Camera {
    Camera::look_at(
        Vec3::new(0.0, 1.8, 4.5),
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::Y,
        50.0,
    )
}

const SW: u32 = 32;
const SH: u32 = 24;

/// Renders a shadow scene with `estimator` (pixel centres, 2048 samples) and checks
/// every ground pixel that sees no medium against `a·(ambient + E·T(p))`, alpha 1,
/// where `transmittance(p)` is the closed-form transmittance from ground point `p` up
/// through the box (`None`: too close to an edge to check). Returns the summary and
/// the checked pixels' standard errors of R by their transmittance, for estimator
/// comparisons.
fn check_shadow(
    name: &str,
    scene: &Scene,
    estimator: ShadowEstimator,
    seed: u64,
    transmittance: &dyn Fn(DVec3) -> Option<f64>,
) -> (Summary, Vec<(f64, f64)>) {
    let settings = RenderSettings {
        width: SW,
        height: SH,
        spp: 2048,
        method: Method::OneDda,
        seed,
        background: Some(Vec3::from(BG)),
        jitter: false,
        shadows: true,
        shadow_estimator: estimator,
        ..RenderSettings::default()
    };
    let (renderer, _) = render(scene, settings);
    let camera = scene.camera.unwrap();
    let (mut means, mut ses, mut want) = (Vec::new(), Vec::new(), Vec::new());
    let (mut shadowed, mut lit, mut skipped, mut through_box) = (0, 0, 0, 0);
    let mut se_by_t = Vec::new();
    for py in 0..SH {
        for px in 0..SW {
            let p = match classify(&camera, SW, SH, px, py) {
                View::Ground(p) => p,
                View::ThroughBox => {
                    through_box += 1;
                    continue;
                }
                View::NoGround => {
                    skipped += 1;
                    continue;
                }
            };
            let Some(t) = transmittance(p) else {
                skipped += 1;
                continue;
            };
            let (m, s) = renderer.pixel_statistics(px, py);
            let expected: [f64; 3] = std::array::from_fn(|c| {
                ALBEDO[c] as f64 * (AMBIENT as f64 + IRRADIANCE[c] as f64 * t)
            });
            // Alpha is 1 wherever a surface is hit (SPEC section 4), whatever the shadow.
            assert!(
                (m[3] - 1.0).abs() <= 1e-6,
                "{name}: pixel ({px}, {py}) sees the ground but has alpha {}",
                m[3]
            );
            if t == 1.0 {
                // No medium between the ground point and the light: every shadow ray
                // sees transmittance 1, so the pixel is exact.
                lit += 1;
                for c in 0..3 {
                    assert!(
                        (m[c] - expected[c]).abs() <= 1e-5 && s[c] <= 1e-6,
                        "{name}: lit ground pixel ({px}, {py}) {}: {:.6} ± {:.1e}, expected \
                         exactly {:.6} = a·(ambient + E)",
                        RGBA[c],
                        m[c],
                        s[c],
                        expected[c]
                    );
                }
                continue;
            }
            shadowed += 1;
            means.extend(&m[..3]);
            ses.extend(&s[..3]);
            want.extend(expected);
            se_by_t.push((t, s[0]));
        }
    }
    assert!(
        shadowed >= 20 && lit >= 20 && through_box >= 20,
        "{name}: the view should hold shadowed ({shadowed}), lit ({lit}) and \
         box-crossing ({through_box}) pixels"
    );
    let s = check_many(
        &format!("{name}: shadowed ground"),
        &means,
        &ses,
        &want,
        &Tolerance::default(),
    );
    eprintln!(
        "{name}: {lit} lit ground pixels exact; {shadowed} shadowed ones ({} values): max \
         |z| {:.2}, mean chi2 {:.3}, mean error {:+.2e}; skipped {through_box} pixels whose ray \
         crosses the box and {skipped} others",
        s.n, s.max_z, s.mean_chi2, s.mean_error
    );
    (s, se_by_t)
}

/// Whether ground point `p` lies under the box's footprint (shrunk by the margin),
/// clear of it (grown by the margin), or too close to its edge.
fn under_box(p: DVec3) -> Option<bool> {
    let inside = p.x.abs() < BOX_MAX.x - MARGIN && p.z.abs() < BOX_MAX.z - MARGIN;
    let outside = p.x.abs() > BOX_MAX.x + MARGIN || p.z.abs() > BOX_MAX.z + MARGIN;
    match (inside, outside) {
        (true, _) => Some(true),
        (_, true) => Some(false),
        _ => None,
    }
}

/// Test 5: a homogeneous box between a ground plane and a directional light travelling
/// straight down casts its Beer–Lambert shadow: ground pixels seen through no medium
/// are `a·(ambient + E·e^{−σL})` under the box and `a·(ambient + E)` beside it, with
/// both shadow estimators. `L` = 2 world units (the box is 4 voxels scaled by ½), `σ`
/// = 0.35 per world unit.
#[test]
fn a_homogeneous_box_casts_its_beer_lambert_shadow() {
    let alpha = 0.35;
    let scene = box_scene([1.0; 8], alpha, shadow_camera());
    let tau = alpha as f64 * (BOX_MAX.y - BOX_MIN.y);
    let t = |p: DVec3| under_box(p).map(|under| if under { (-tau).exp() } else { 1.0 });
    for (estimator, seed) in [
        (ShadowEstimator::Delta, 5001),
        (ShadowEstimator::Ratio, 5002),
    ] {
        check_shadow(
            &format!("homogeneous box, {} shadow rays", estimator.name()),
            &scene,
            estimator,
            seed,
            &t,
        );
    }
}

/// Test 5b: the same with a box of two homogeneous slabs, σ = 1 for x < 0 and 0.25
/// for x > 0 (per world unit), under one macrocell: over the thin slab the majorant
/// (that of the dense one) is four times the extinction, so ratio tracking takes
/// fractional steps (and Russian roulette) rather than the all-or-nothing of a tight
/// bound. The columns' values jump between the two middle voxel columns, so the
/// field ramps over world x ∈ [−¼, ¼]; ground points whose shadow ray passes there are
/// not checked. Ratio tracking must also be the lower-variance estimator over the
/// thin slab, or it was not tracking ratios.
#[test]
fn a_two_slab_box_shadows_with_loose_majorants() {
    let mut columns = [1.0f32; 8];
    columns[4..].fill(0.25);
    let scene = box_scene(columns, 1.0, shadow_camera());
    let l = BOX_MAX.y - BOX_MIN.y;
    let t = |p: DVec3| match under_box(p)? {
        false => Some(1.0),
        true if p.x < -0.25 - MARGIN => Some((-l).exp()),
        true if p.x > 0.25 + MARGIN => Some((-0.25 * l).exp()),
        true => None,
    };
    let thin = (-0.25 * l).exp();
    let mut mean_se = Vec::new();
    for (estimator, seed) in [
        (ShadowEstimator::Delta, 5101),
        (ShadowEstimator::Ratio, 5102),
    ] {
        let (_, se_by_t) = check_shadow(
            &format!("two-slab box, {} shadow rays", estimator.name()),
            &scene,
            estimator,
            seed,
            &t,
        );
        let thin_ses: Vec<f64> = se_by_t
            .iter()
            .filter(|(t, _)| *t == thin)
            .map(|(_, s)| *s)
            .collect();
        assert!(thin_ses.len() >= 10, "pixels under the thin slab");
        mean_se.push(thin_ses.iter().sum::<f64>() / thin_ses.len() as f64);
    }
    eprintln!(
        "under the thin slab: mean standard error {:.3e} (ratio) vs {:.3e} (delta)",
        mean_se[1], mean_se[0]
    );
    assert!(
        mean_se[1] < 0.7 * mean_se[0],
        "under the thin slab ratio tracking should be much less noisy than delta \
         tracking: mean standard error {:.3e} (ratio) vs {:.3e} (delta)",
        mean_se[1],
        mean_se[0]
    );
}
