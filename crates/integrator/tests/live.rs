//! The live embedding API: a `Renderer` changed in place renders exactly what a fresh
//! one with the same scene and settings renders, passes can be cancelled from another
//! thread without losing consistency, and pixels can be read into caller buffers.

use glam::{UVec3, Vec3};
use mdwt_core::{
    Camera, Channel, Exposure, Image, Light, Scene, TransferFunction, Volume, VoxelData,
};
use mdwt_integrator::{
    MediumError, Method, PassOutcome, RenderError, RenderSettings, Renderer, ShadowEstimator,
};
use std::sync::Arc;

/// Two overlapping smooth channels on a 12³ grid.
fn scene() -> Scene {
    let n = 12u32;
    let dims = UVec3::splat(n);
    let field = |f: &dyn Fn(Vec3) -> f32| {
        let mut v = Vec::with_capacity((n * n * n) as usize);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    v.push(f((UVec3::new(i, j, k).as_vec3() + 0.5) / n as f32 - 0.5));
                }
            }
        }
        Arc::new(Channel::new("f", dims, VoxelData::F32(v.into())).unwrap())
    };
    let a = field(&|p| (1.0 - p.length() / 0.45).max(0.0));
    let b = field(&|p| (1.0 - (p.x + 0.4 * p.y).abs() / 0.2).max(0.0));
    let vol = Arc::new(Volume::new(dims, Vec3::ONE, vec![a, b]).unwrap());
    let tfs = vec![
        TransferFunction::new(vec![[0.0, 0.9, 0.3, 0.1]], vec![[0.0, 0.0], [1.0, 0.6]]),
        TransferFunction::new(vec![[0.0, 0.1, 0.4, 0.9]], vec![[0.0, 0.0], [1.0, 0.4]]),
    ];
    let mut s = Scene::from_volume(vol, tfs);
    s.lights = vec![Light::directional(Vec3::new(0.3, -1.0, 0.2), Vec3::ONE)];
    s
}

fn settings() -> RenderSettings {
    RenderSettings {
        width: 24,
        height: 16,
        spp: 6,
        seed: 5,
        ..RenderSettings::default()
    }
}

fn rendered(mut r: Renderer) -> Image {
    r.render();
    r.image()
}

fn camera(x: f32) -> Camera {
    Camera::look_at(Vec3::new(x, 8.0, 30.0), Vec3::splat(6.0), Vec3::Y, 35.0)
}

#[test]
fn renderer_is_send_and_sync() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Renderer>();
    assert_send_sync::<mdwt_integrator::AbortHandle>();
}

#[test]
fn every_live_change_renders_what_a_fresh_renderer_renders() {
    let s = scene();
    let mut live = Renderer::new(&s, settings()).unwrap();
    live.render();

    let mut with_camera = s.clone();
    with_camera.camera = Some(camera(-9.0));
    live.set_camera(camera(-9.0)).unwrap();
    assert_eq!(live.samples_done(), 0, "a camera move restarts");
    let fresh = rendered(Renderer::new(&with_camera, settings()).unwrap());
    assert_eq!(rendered_in_place(&mut live), fresh, "camera");

    let lights = vec![
        Light::directional(Vec3::new(-1.0, -0.5, 0.0), Vec3::splat(0.7)),
        Light::point(Vec3::new(20.0, 20.0, 20.0), Vec3::splat(300.0)),
    ];
    let mut lit = with_camera.clone();
    lit.lights = lights.clone();
    live.set_lights(lights).unwrap();
    let fresh = rendered(Renderer::new(&lit, settings()).unwrap());
    assert_eq!(rendered_in_place(&mut live), fresh, "lights");

    // Exposure scales the lights (not the ambient term): +1 EV doubles them.
    live.set_exposure(Some(Exposure::Ev(1.0))).unwrap();
    let exposed = RenderSettings {
        exposure: Some(Exposure::Ev(1.0)),
        ..settings()
    };
    let fresh = rendered(Renderer::new(&lit, exposed).unwrap());
    assert_eq!(rendered_in_place(&mut live), fresh, "exposure");
    assert_eq!(live.exposed_lights()[0], live.lights()[0].scaled(2.0));
    live.set_exposure(None).unwrap();

    for method in Method::ALL {
        live.set_method(method).unwrap();
        let fresh = rendered(
            Renderer::new(
                &lit,
                RenderSettings {
                    method,
                    ..settings()
                },
            )
            .unwrap(),
        );
        assert_eq!(rendered_in_place(&mut live), fresh, "method {method}");
    }
    live.set_method(Method::OneDda).unwrap();

    live.set_shadow_estimator(ShadowEstimator::Delta);
    live.set_ambient(0.3).unwrap();
    live.set_background(Vec3::new(0.1, 0.2, 0.3)).unwrap();
    live.set_gradient_shading(true);
    let changed = RenderSettings {
        shadow_estimator: ShadowEstimator::Delta,
        ambient: Some(0.3),
        background: Some(Vec3::new(0.1, 0.2, 0.3)),
        gradient_shading: true,
        ..settings()
    };
    let fresh = rendered(Renderer::new(&lit, changed.clone()).unwrap());
    assert_eq!(rendered_in_place(&mut live), fresh, "shading settings");

    live.set_shadows(false);
    let no_shadows = RenderSettings {
        shadows: false,
        ..changed.clone()
    };
    let fresh = rendered(Renderer::new(&lit, no_shadows.clone()).unwrap());
    assert_eq!(rendered_in_place(&mut live), fresh, "shadows off");

    live.resize(17, 9).unwrap();
    let resized = RenderSettings {
        width: 17,
        height: 9,
        ..no_shadows
    };
    let fresh = rendered(Renderer::new(&lit, resized.clone()).unwrap());
    assert_eq!(rendered_in_place(&mut live), fresh, "resize");

    let green = TransferFunction::new(vec![[0.0, 0.2, 0.9, 0.2]], vec![[0.0, 0.0], [1.0, 0.9]]);
    let mut retf = lit.clone();
    retf.instances[0].transfer_functions[0] = green.clone();
    let fresh = rendered(Renderer::new(&retf, resized.clone()).unwrap());
    live.set_transfer_function(0, 0, green.clone()).unwrap();
    assert_eq!(rendered_in_place(&mut live), fresh, "one transfer function");
    assert_eq!(live.transfer_functions(0).unwrap()[0], green);

    let faint = green.clone().with_opacity_scale(0.25);
    let both = vec![faint.clone(), green.clone()];
    retf.instances[0].transfer_functions = both.clone();
    let fresh = rendered(Renderer::new(&retf, resized).unwrap());
    live.set_transfer_functions(0, &both).unwrap();
    assert_eq!(rendered_in_place(&mut live), fresh, "transfer functions");
    assert_eq!(live.transfer_functions(0).unwrap(), both.as_slice());
}

fn rendered_in_place(r: &mut Renderer) -> Image {
    assert_eq!(r.render(), PassOutcome::Complete);
    r.image()
}

#[test]
fn bad_live_changes_are_errors_and_change_nothing() {
    let mut r = Renderer::new(&scene(), settings()).unwrap();
    r.render();
    let before = r.image();
    let bad_camera = Camera::look_at(Vec3::ONE, Vec3::ONE, Vec3::Y, 30.0);
    assert!(r.set_camera(bad_camera).is_err());
    let bad_light = Light::directional(Vec3::ZERO, Vec3::ONE);
    assert!(matches!(
        r.set_lights(vec![bad_light]),
        Err(RenderError::Light { index: 0, .. })
    ));
    assert!(r.set_ambient(f32::NAN).is_err());
    assert!(r.set_exposure(Some(Exposure::Ev(f32::NAN))).is_err());
    assert!(r.set_exposure(Some(Exposure::Ev(1e9))).is_err());
    assert!(r.set_background(Vec3::splat(f32::INFINITY)).is_err());
    assert!(r.resize(0, 4).is_err());
    assert!(r.resize(100_000, 100_000).is_err());
    assert!(r.set_transfer_functions(3, &[]).is_err());
    let tf = r.transfer_functions(0).unwrap()[0].clone();
    assert!(r.set_transfer_function(0, 2, tf.clone()).is_err());
    assert!(
        r.set_transfer_function(0, 0, tf.clone().with_opacity_scale(-1.0))
            .is_err()
    );
    // A host setting an absurd opacity scale gets an error, not an endless render.
    let dense = tf.clone().with_opacity_scale(1e30);
    assert!(matches!(
        r.set_transfer_function(0, 0, dense),
        Err(RenderError::Medium {
            instance: 0,
            source: MediumError::TooDense { .. }
        })
    ));
    assert_eq!(r.transfer_functions(0).unwrap()[0], tf);
    assert_eq!(r.samples_done(), 6, "failed changes keep the accumulation");
    assert_eq!(r.image(), before);
}

#[test]
fn an_aborted_pass_leaves_whole_samples_and_the_render_completes_identically() {
    let s = scene();
    let big = RenderSettings {
        width: 64,
        height: 48,
        spp: 40,
        ..settings()
    };
    let reference = rendered(Renderer::new(&s, big.clone()).unwrap());

    // Aborted before it starts: nothing is traced.
    let mut r = Renderer::new(&s, big.clone()).unwrap();
    r.abort_handle().abort();
    assert_eq!(r.render(), PassOutcome::Aborted);
    assert_eq!(r.samples_done(), 0);
    assert!(r.image().pixels.iter().all(|p| *p == [0.0; 4]));

    // Aborted from another thread while running (wherever it lands), then finished:
    // the same image as an uninterrupted render.
    let handle = r.abort_handle();
    let outcome = std::thread::scope(|scope| {
        scope.spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(5));
            handle.abort();
        });
        r.render()
    });
    let done = r.samples_done();
    if outcome == PassOutcome::Aborted {
        assert!(done < 40);
    }
    // Every pixel is the mean of whole samples: its statistics are finite.
    let (mean, se) = r.pixel_statistics(32, 24);
    assert!(mean.iter().chain(&se).all(|v| v.is_finite()));
    while r.render() != PassOutcome::Complete {}
    assert_eq!(r.samples_done(), 40);
    assert_eq!(r.image(), reference);
}

#[test]
fn a_render_split_into_passes_equals_one_pass() {
    let s = scene();
    let one = rendered(Renderer::new(&s, settings()).unwrap());
    let mut r = Renderer::new(&s, settings()).unwrap();
    for _ in 0..3 {
        r.render_pass(2);
    }
    assert_eq!(r.samples_done(), 6);
    assert_eq!(r.image(), one);
}

#[test]
fn pixels_read_into_caller_buffers() {
    let mut r = Renderer::new(&scene(), settings()).unwrap();
    r.render();
    let image = r.image();
    let mut rgba = vec![0.0f32; 24 * 16 * 4];
    r.image_into(&mut rgba).unwrap();
    assert_eq!(rgba.as_slice(), image.pixels.as_flattened());
    let mut words = vec![0u32; 24 * 16];
    r.display_into(&mut words, &mut rgba).unwrap();
    for (w, p) in words.iter().zip(&image.pixels) {
        let q = |v: f32| mdwt_core::image::quantise(v) as u32;
        assert_eq!(*w, (q(p[0]) << 16) | (q(p[1]) << 8) | q(p[2]));
    }
    assert!(words.iter().any(|&w| w != 0), "something is visible");
    assert!(matches!(
        r.image_into(&mut [0.0; 3]),
        Err(RenderError::BufferSize {
            expected: 1536,
            got: 3
        })
    ));
    assert!(r.display_into(&mut [0; 5], &mut rgba).is_err());
}

#[test]
fn a_preview_shows_one_sample_per_block_and_leaves_the_accumulation() {
    let big = RenderSettings {
        width: 23,
        height: 17,
        ..settings()
    };
    let mut r = Renderer::new(&scene(), big).unwrap();
    r.render_pass(3);
    let image = r.image();
    let n = 23 * 17;
    let mut words = vec![0u32; n];
    // Block 1 is the picture after one sample: that of a fresh one-sample render.
    r.preview_into(1, &mut words).unwrap();
    let mut one = Renderer::new(&scene(), r.settings().clone()).unwrap();
    one.render_pass(1);
    let (mut want, mut scratch) = (vec![0u32; n], vec![0.0; 4 * n]);
    one.display_into(&mut want, &mut scratch).unwrap();
    assert_eq!(words, want);
    // Block 4: each block shows its centre pixel's first sample (edge blocks are
    // clipped, their centre clamped into the image).
    r.preview_into(4, &mut words).unwrap();
    for y in 0..17usize {
        for x in 0..23usize {
            let cy = ((y / 4) * 4 + 2).min(16);
            let cx = ((x / 4) * 4 + 2).min(22);
            assert_eq!(words[y * 23 + x], want[cy * 23 + cx], "({x}, {y})");
        }
    }
    // Absurd blocks are one block; the accumulation is untouched.
    r.preview_into(u32::MAX, &mut words).unwrap();
    assert!(words.iter().all(|&w| w == words[0]));
    assert_eq!(r.samples_done(), 3);
    assert_eq!(r.image(), image);
    assert!(r.preview_into(2, &mut [0; 4]).is_err());
}
