//! SPEC section 5: "the image is a function of the scene, the settings and `--seed`
//! only: the same inputs give the same bytes whatever the thread count or tile order",
//! and progressive passes add up to the same image as one pass.

use glam::{Affine3A, UVec3, Vec3};
use mdwt_core::{Camera, Image, Scene};
use mdwt_integrator::{Method, RenderSettings, Renderer};
use mdwt_test_support::fixtures::{ramp_tf, random_volume, scene_with};

/// Three channels over 3×3×2 macrocells: every method makes many random decisions
/// per sample, across cells and channels.
fn scene() -> Scene {
    let vol = random_volume(UVec3::new(10, 9, 8), 3, 31);
    let tfs = vec![
        ramp_tf([0.9, 0.2, 0.1], [1.0, 0.9, 0.3], 0.5),
        ramp_tf([0.1, 0.8, 0.3], [0.2, 0.3, 1.0], 0.4),
        ramp_tf([0.5, 0.5, 0.9], [1.0, 1.0, 1.0], 0.3),
    ];
    let mut scene = scene_with(vol, tfs, Affine3A::IDENTITY);
    scene.camera = Some(Camera::look_at(
        Vec3::new(16.0, 14.0, 24.0),
        Vec3::new(5.0, 4.5, 4.0),
        Vec3::Y,
        24.0,
    ));
    scene
}

/// A 9×7 image: rows do not divide into equal bands, so two threads split it unevenly.
fn settings(method: Method, threads: usize, spp: u32) -> RenderSettings {
    RenderSettings {
        width: 9,
        height: 7,
        spp,
        method,
        seed: 0xdec0de,
        macrocell_size: Some(4),
        background: Some(Vec3::new(0.1, 0.2, 0.3)),
        threads: Some(threads),
        jitter: true,
        ..RenderSettings::default()
    }
}

fn renderer(method: Method, threads: usize, spp: u32) -> Renderer {
    Renderer::new(&scene(), settings(method, threads, spp))
        .unwrap_or_else(|e| panic!("{method}: renderer: {e}"))
}

/// Panics at the first pixel whose bits differ, naming it and both values.
fn assert_same_bits(what: &str, a: &Image, b: &Image) {
    assert_eq!((a.width, a.height), (b.width, b.height), "{what}: sizes");
    for (i, (pa, pb)) in a.pixels.iter().zip(&b.pixels).enumerate() {
        let same = pa.iter().zip(pb).all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(
            same,
            "{what}: pixel ({}, {}) differs: {pa:?} vs {pb:?}",
            i as u32 % a.width,
            i as u32 / a.width
        );
    }
}

/// Test 5a: one thread and two threads give the same bits, for every method.
#[test]
fn thread_count_does_not_change_the_image() {
    for m in Method::ALL {
        let mut one = renderer(m, 1, 64);
        let mut two = renderer(m, 2, 64);
        one.render();
        two.render();
        assert_eq!(two.stats().threads, 2, "{m}: two threads requested");
        let (a, b) = (one.image(), two.image());
        assert!(
            a.pixels.iter().flatten().any(|&v| v != 0.0),
            "{m}: the image should not be empty"
        );
        assert_same_bits(&format!("{m}: 1 vs 2 threads"), &a, &b);
        for y in 0..7 {
            for x in 0..9 {
                assert_eq!(
                    one.pixel_statistics(x, y),
                    two.pixel_statistics(x, y),
                    "{m}: pixel ({x}, {y}) statistics, 1 vs 2 threads"
                );
            }
        }
    }
}

/// Test 5b: passes of 3 and 5 samples give the same bits as one pass of 8 (and as
/// `render()` with 8 samples per pixel), for every method; a different seed does not.
#[test]
fn passes_add_up_to_one_pass() {
    for m in Method::ALL {
        let mut split = renderer(m, 2, 8);
        split.render_pass(3);
        assert_eq!(split.samples_done(), 3, "{m}");
        split.render_pass(5);
        assert_eq!(split.samples_done(), 8, "{m}");
        let mut whole = renderer(m, 2, 8);
        whole.render_pass(8);
        let mut still = renderer(m, 1, 8);
        still.render();
        let (a, b, c) = (split.image(), whole.image(), still.image());
        assert_same_bits(&format!("{m}: passes 3 + 5 vs 8"), &a, &b);
        assert_same_bits(&format!("{m}: render_pass(8) vs render()"), &b, &c);

        let mut other = Renderer::new(
            &scene(),
            RenderSettings {
                seed: 1,
                ..settings(m, 2, 8)
            },
        )
        .expect("renderer");
        other.render();
        assert_ne!(
            other.image().pixels,
            b.pixels,
            "{m}: a different seed should give a different image"
        );
    }
}

/// A macrocell size nobody sets is chosen per volume (a candidate of
/// `mdwt_accel::sizing`), reported in the stats, and its grid is the one that size
/// given builds: the same bytes. Instances of one volume with different TFs may choose
/// differently, and each gets its own choice.
#[test]
fn a_chosen_macrocell_size_renders_as_that_size_given() {
    let mut scene = scene();
    let mut second = scene.instances[0].clone();
    second.transform = Affine3A::from_translation(Vec3::new(0.0, 9.5, 0.0));
    // Nearly transparent: the cheapest grid is the coarsest.
    second.transfer_functions = second
        .transfer_functions
        .iter()
        .map(|t| t.clone().with_opacity_scale(1e-4))
        .collect();
    scene.instances.push(second);
    let chosen = |scene: &Scene| {
        let s = RenderSettings {
            macrocell_size: None,
            ..settings(Method::OneDda, 2, 4)
        };
        let mut r = Renderer::new(scene, s).unwrap();
        r.render();
        (r.stats().macrocell_sizes.clone(), r.image())
    };
    let (sizes, auto) = chosen(&scene);
    assert_eq!(sizes.len(), 2);
    assert!(
        sizes.iter().all(|s| [2, 4, 8, 16, 32].contains(s)),
        "{sizes:?}"
    );
    assert_eq!(sizes[1], 32, "a nearly transparent instance: {sizes:?}");
    for (i, &size) in sizes.iter().enumerate() {
        scene.instances[i].macrocell_size = Some(size);
    }
    let (given, fixed) = chosen(&scene);
    assert_eq!(given, sizes);
    assert_same_bits("chosen vs given macrocell sizes", &auto, &fixed);
}

/// Method #2 traces samples eight at a time, their rays walked together
/// (`one_dda_packet`): a pixel's own samples, or at fewer samples per visit those of
/// neighbouring pixels of a row, the row's last few alone; except where extra layers
/// are kept. The layers' sample-by-sample path gives the same bits, for 1 to 4
/// channels, with and without a light, at 1, 3, 4 and 24 samples per pixel (rows of
/// 9 pixels: 9, 27 and 36 samples, so packets span pixels and leave some over).
#[test]
fn samples_traced_in_packets_are_the_samples_traced_alone() {
    for channels in 1..=4 {
        let vol = random_volume(UVec3::new(10, 9, 8), channels, 40 + channels as u64);
        let tfs = (0..channels)
            .map(|k| ramp_tf([0.9, 0.2, 0.1 * k as f32], [1.0, 0.9, 0.3], 0.5))
            .collect();
        let mut scene = scene_with(vol, tfs, Affine3A::IDENTITY);
        scene.camera = self::scene().camera;
        for light in [false, true] {
            if light {
                scene.lights = vec![mdwt_core::Light::Directional {
                    direction: Vec3::new(-0.3, -1.0, -0.5),
                    irradiance: Vec3::splat(1.5),
                }];
            }
            for spp in [1, 3, 4, 24] {
                let render = |aovs: mdwt_integrator::Aovs| {
                    let mut r = Renderer::new(
                        &scene,
                        RenderSettings {
                            aovs,
                            ..settings(Method::OneDda, 2, spp)
                        },
                    )
                    .expect("renderer");
                    r.render();
                    r.image()
                };
                let packets = render(mdwt_integrator::Aovs::default());
                let alone = render(mdwt_integrator::Aovs {
                    depth: true,
                    ..Default::default()
                });
                assert!(
                    packets.pixels.iter().any(|p| p[3] > 0.0),
                    "{channels}: empty"
                );
                assert_same_bits(
                    &format!("{channels} channels, light {light}, {spp} spp: packets vs alone"),
                    &packets,
                    &alone,
                );
            }
        }
    }
}
