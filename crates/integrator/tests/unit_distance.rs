//! Per-volume unit distance (SPEC section 2): extinction is per unit of the volume's
//! own frame, so an instance keeps its look under any placement; the unit distance
//! comes from the command line, else the instance, else the scene, else 1.

use glam::{Affine3A, Quat, UVec3, Vec3};
use mdwt_core::{Camera, Channel, Scene, TransferFunction, Volume, VolumeInstance, VoxelData};
use mdwt_integrator::{Method, RenderSettings, Renderer};
use std::sync::Arc;

const ALPHA: f32 = 0.15;
/// Local length of the box along z (10 voxels of spacing 1).
const LENGTH: f64 = 10.0;

/// A `4 × 4 × 10` box of constant extinction `ALPHA` per local unit placed by
/// `transform`, seen by a one-pixel camera without jitter along the image of the local
/// z axis through the box's centre.
fn scene(transform: Affine3A, unit_distance: Option<f32>) -> Scene {
    let dims = UVec3::new(4, 4, 10);
    let channel = Channel::new("c", dims, VoxelData::F32(vec![0.5; 160].into())).unwrap();
    let volume = Arc::new(Volume::new(dims, Vec3::ONE, vec![Arc::new(channel)]).unwrap());
    let tf =
        TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0]], vec![[0.0, ALPHA]]).with_domain(0.0, 1.0);
    let centre = transform.transform_point3(volume.bounds().center());
    let axis = transform.transform_vector3(Vec3::Z);
    let side = transform.transform_vector3(Vec3::X);
    let mut s = Scene {
        instances: vec![VolumeInstance {
            transform,
            unit_distance,
            ..VolumeInstance::new(volume, vec![tf])
        }],
        ..Default::default()
    };
    s.camera = Some(Camera::look_at(
        centre + axis.normalize() * 40.0,
        centre,
        side,
        5.0,
    ));
    s
}

/// Mean and standard error of the single pixel's alpha.
fn alpha(scene: &Scene, method: Method, unit_distance: Option<f32>) -> (f64, f64) {
    let settings = RenderSettings {
        width: 1,
        height: 1,
        spp: 20_000,
        method,
        jitter: false,
        seed: 29,
        unit_distance,
        macrocell_size: Some(3),
        ..RenderSettings::default()
    };
    let mut r = Renderer::new(scene, settings).unwrap();
    r.render();
    let (mean, se) = r.pixel_statistics(0, 0);
    (mean[3], se[3])
}

fn check(what: &str, scene: &Scene, settings_unit: Option<f32>, unit: f64) {
    let want = 1.0 - (-(ALPHA as f64) * LENGTH / unit).exp();
    for m in Method::TRACKERS {
        let (got, se) = alpha(scene, m, settings_unit);
        assert!(
            (got - want).abs() <= 4.5 * se + 1e-6,
            "{what}, {m}: alpha {got} vs {want} (se {se})"
        );
    }
}

#[test]
fn scaling_an_instance_keeps_its_optical_depth() {
    let rigid = Affine3A::from_rotation_translation(
        Quat::from_axis_angle(Vec3::new(0.2, 1.0, -0.4).normalize(), 0.8),
        Vec3::new(3.0, -1.0, 2.0),
    );
    let uniform = Affine3A::from_scale(Vec3::splat(3.0));
    let stretched = Affine3A::from_scale_rotation_translation(
        Vec3::new(2.0, 0.5, 4.0),
        Quat::from_axis_angle(Vec3::new(1.0, 0.3, 0.2).normalize(), -0.6),
        Vec3::new(-5.0, 4.0, 1.0),
    );
    let shear = Affine3A::from_cols(
        Vec3::new(1.5, 0.0, 0.0).into(),
        Vec3::new(0.4, 0.7, 0.0).into(),
        Vec3::new(0.3, -0.2, 2.5).into(),
        Vec3::ZERO.into(),
    );
    for (what, t) in [
        ("identity", Affine3A::IDENTITY),
        ("rigid", rigid),
        ("uniform scale", uniform),
        ("non-uniform scale", stretched),
        ("shear", shear),
    ] {
        check(what, &scene(t, None), None, 1.0);
    }
}

/// `--unit-distance` (settings) over the volume's own over the scene's
/// (`extras.mdwt.unit_distance`) over 1: the more specific setting in a file wins, the
/// command line overrides the file.
#[test]
fn unit_distance_precedence() {
    let placed = Affine3A::from_scale(Vec3::new(0.25, 0.5, 2.0));
    check("default 1", &scene(placed, None), None, 1.0);
    check("instance 2", &scene(placed, Some(2.0)), None, 2.0);
    check(
        "settings 4 over instance 2",
        &scene(placed, Some(2.0)),
        Some(4.0),
        4.0,
    );
    let mut s = scene(placed, Some(2.0));
    s.unit_distance = Some(5.0);
    check("instance 2 over scene 5", &s, None, 2.0);
    check("settings 4 over both", &s, Some(4.0), 4.0);
    let mut s = scene(placed, None);
    s.unit_distance = Some(5.0);
    check("scene 5 for an instance without its own", &s, None, 5.0);
}

#[test]
fn a_bad_instance_unit_distance_is_an_error() {
    for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        let s = scene(Affine3A::IDENTITY, Some(bad));
        let err = Renderer::new(&s, RenderSettings::default()).err();
        assert!(
            err.is_some_and(|e| e.to_string().contains("unit distance")),
            "unit distance {bad} accepted"
        );
    }
}
