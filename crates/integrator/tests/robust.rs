//! Inputs legal on their own that would drive a loop or an allocation past what the
//! code assumes: each is rendered in bounded time or refused with an error up front,
//! never a hang, a NaN ray or a panic (issue: robustness).

use glam::{Affine3A, UVec3, Vec3};
use mdwt_accel::MacrocellGrid;
use mdwt_core::{Camera, Channel, Light, Scene, TransferFunction, Volume, VoxelData};
use mdwt_integrator::{MediumError, Method, RenderError, RenderSettings, Renderer, VolumeMedium};
use std::sync::Arc;

fn volume(spacing: Vec3) -> Arc<Volume> {
    let dims = UVec3::new(6, 5, 4);
    let values: Vec<f32> = (0..120).map(|i| (i % 7) as f32 / 6.0).collect();
    let ch = Channel::new("c", dims, VoxelData::F32(values.into())).unwrap();
    Arc::new(Volume::new(dims, spacing, vec![Arc::new(ch)]).unwrap())
}

fn tf(opacity: f32) -> TransferFunction {
    TransferFunction::new(vec![[0.0, 0.8, 0.5, 0.2]], vec![[0.0, 0.0], [1.0, opacity]])
}

fn small() -> RenderSettings {
    RenderSettings {
        width: 8,
        height: 6,
        spp: 2,
        ..RenderSettings::default()
    }
}

fn placement_error(scene: &Scene) -> String {
    match Renderer::new(scene, small()) {
        Err(
            e @ RenderError::Medium {
                source: MediumError::Placement(_),
                ..
            },
        ) => e.to_string(),
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("placement accepted"),
    }
}

#[test]
fn placements_rays_cannot_be_traced_through_are_refused_up_front() {
    // Spacings so small that the inverse transform overflows f32: 1e-20 per voxel never
    // returned at 3e0a87e (NaN rays); it is refused now.
    for s in [1e-20, 1e-30] {
        let tiny = Scene::from_volume(volume(Vec3::splat(s)), vec![tf(0.5)]);
        assert!(placement_error(&tiny).contains("not invertible"));
    }
    // So large that the inverse underflows, or so far out that squared coordinates
    // overflow.
    let huge = Scene::from_volume(volume(Vec3::splat(1e20)), vec![tf(0.5)]);
    assert!(placement_error(&huge).contains("not invertible"));
    let mut far = Scene::from_volume(volume(Vec3::ONE), vec![tf(0.5)]);
    far.instances[0].transform = Affine3A::from_translation(Vec3::new(3e19, 0.0, 0.0));
    assert!(placement_error(&far).contains("beyond 1e18"));
    // A flattened instance, and a transform with a NaN.
    let mut flat = Scene::from_volume(volume(Vec3::ONE), vec![tf(0.5)]);
    flat.instances[0].transform = Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0));
    assert!(placement_error(&flat).contains("not invertible"));
    let mut nan = Scene::from_volume(volume(Vec3::ONE), vec![tf(0.5)]);
    nan.instances[0].transform = Affine3A::from_translation(Vec3::new(f32::NAN, 0.0, 0.0));
    assert!(placement_error(&nan).contains("not finite"));
}

#[test]
fn tiny_but_traceable_spacings_render() {
    // Nanometre voxels in metre units.
    let mut r = Renderer::new(
        &Scene::from_volume(volume(Vec3::splat(1e-9)), vec![tf(0.5)]),
        small(),
    )
    .unwrap();
    r.render();
    assert!(
        r.image()
            .pixels
            .iter()
            .all(|p| p.iter().all(|v| v.is_finite()))
    );
}

#[test]
fn a_dense_medium_far_from_the_camera_is_tracked_in_bounded_time() {
    // Near the density limit and a million units away: free paths are far below an
    // ulp of t, so a clock that could not advance t would spin forever on nulls.
    let vol = volume(Vec3::splat(1e-3));
    let mut s = Scene::from_volume(vol.clone(), vec![tf(1.0).with_opacity_scale(9.0)]);
    let c = vol.bounds().center();
    s.camera = Some(Camera::look_at(
        c + Vec3::new(0.0, 0.0, 1e6),
        c,
        Vec3::Y,
        1e-6,
    ));
    for method in Method::ALL {
        let mut r = Renderer::new(
            &s,
            RenderSettings {
                method,
                step: Some(1e-3),
                ..small()
            },
        )
        .unwrap();
        r.render();
        let img = r.image();
        assert!(
            img.pixels.iter().all(|p| p.iter().all(|v| v.is_finite())),
            "{method}"
        );
    }
}

#[test]
fn a_marching_step_that_would_take_unbounded_time_is_refused() {
    let s = Scene::from_volume(volume(Vec3::ONE), vec![tf(0.5)]);
    let settings = RenderSettings {
        method: Method::RmDensity,
        step: Some(1e-9),
        ..small()
    };
    let e = Renderer::new(&s, settings.clone()).err().expect("refused");
    assert!(matches!(e, RenderError::StepTooSmall { .. }), "{e}");
    // Trackers ignore the step; switching to a marcher checks it.
    let mut r = Renderer::new(
        &s,
        RenderSettings {
            method: Method::OneDda,
            ..settings
        },
    )
    .unwrap();
    assert!(r.set_method(Method::RmMix).is_err());
    assert_eq!(r.settings().method, Method::OneDda);
}

#[test]
fn directions_that_normalise_to_nothing_are_errors() {
    for d in [
        Vec3::new(1e30, 0.0, 0.0),
        Vec3::new(1e-30, 0.0, 0.0),
        Vec3::new(f32::NAN, 1.0, 0.0),
        Vec3::ZERO,
    ] {
        let mut s = Scene::from_volume(volume(Vec3::ONE), vec![tf(0.5)]);
        s.lights = vec![Light::directional(d, Vec3::ONE)];
        assert!(
            matches!(
                Renderer::new(&s, small()),
                Err(RenderError::Light { index: 0, .. })
            ),
            "light direction {d} accepted"
        );
        let c = Camera::look_at(Vec3::new(0.0, 0.0, 10.0), Vec3::ZERO, d, 30.0);
        assert!(c.validate().is_err(), "camera up {d} accepted");
    }
    let far = Camera::look_at(Vec3::splat(3e19), Vec3::ZERO, Vec3::Y, 30.0);
    assert!(far.validate().is_err(), "an eye whose distance overflows");
}

#[test]
fn volume_medium_constructors_check_what_they_are_given() {
    let vol = volume(Vec3::ONE);
    let make = |tfs: &[TransferFunction], unit: f32| {
        VolumeMedium::new(vol.clone(), Affine3A::IDENTITY, tfs, unit, 4).err()
    };
    assert!(matches!(
        make(&[], 1.0),
        Some(MediumError::TfCount {
            tfs: 0,
            channels: 1
        })
    ));
    assert!(matches!(
        make(&[tf(0.5), tf(0.5)], 1.0),
        Some(MediumError::TfCount { tfs: 2, .. })
    ));
    assert!(matches!(
        make(&[tf(0.5).with_opacity_scale(f32::NAN)], 1.0),
        Some(MediumError::TransferFunction { channel: 0, .. })
    ));
    assert!(matches!(
        make(&[tf(0.5)], 0.0),
        Some(MediumError::UnitDistance(_))
    ));
    assert!(matches!(
        make(&[tf(1.0).with_opacity_scale(1e30)], 1.0),
        Some(MediumError::TooDense { .. })
    ));
    assert!(make(&[tf(0.5)], 1.0).is_none());
    // Ranges built for another volume.
    let other = volume(Vec3::ONE);
    let wrong = Arc::new(
        MacrocellGrid::build(
            &Volume::new(
                UVec3::new(2, 2, 2),
                Vec3::ONE,
                vec![Arc::new(
                    Channel::new("x", UVec3::splat(2), VoxelData::U8(vec![0; 8].into())).unwrap(),
                )],
            )
            .unwrap(),
            1,
        )
        .unwrap(),
    );
    assert!(matches!(
        VolumeMedium::with_cells(
            other.clone(),
            Affine3A::IDENTITY,
            &[tf(0.5)],
            1.0,
            wrong.clone()
        )
        .err(),
        Some(MediumError::ForeignCells)
    ));
    // Fine ranges of another volume are refused too.
    let own = Arc::new(MacrocellGrid::build(&other, 4).unwrap());
    assert!(matches!(
        VolumeMedium::with_shared_cells(
            other,
            Affine3A::IDENTITY,
            &[tf(0.5)],
            1.0,
            own,
            Some(wrong)
        )
        .err(),
        Some(MediumError::ForeignCells)
    ));
    // A failed TF change keeps the medium as it was.
    let mut m = VolumeMedium::new(vol.clone(), Affine3A::IDENTITY, &[tf(0.5)], 1.0, 4).unwrap();
    assert!(m.set_transfer_functions(&[]).is_err());
    assert_eq!(m.transfer_function_sources(), &[tf(0.5)]);
}
