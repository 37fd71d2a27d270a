//! Statistical correctness of the Woodcock trackers (SPEC sections 4 and 5).
//!
//! Every Monte Carlo method must converge to the image its blend defines. These tests
//! render small volumes at thousands of samples per pixel and compare each pixel's
//! sample mean with an independent expectation, in units of its standard error: the
//! `f64` quadrature of `mdwt_test_support::reference`, another method rendered with a
//! different seed, or a plain single-channel Woodcock tracker written out below.
//! [`check_many`] adds the χ² bound over all values, so a bias smaller than the noise
//! of one pixel but shared by many still fails.
//!
//! Seeds are fixed, so every run draws the same samples; the tolerances are the
//! statistical ones (5 standard errors per value, mean χ² ≤ 2), not tuned to them.

use crate::util::{
    PARTLY_TRANSPARENT, assert_partly_transparent, camera, converged_reference, render,
};
use glam::{Affine3A, Quat, UVec3, Vec3};
use mdwt_core::{
    Aabb, BakedTf, Camera, Channel, Ray, Rng, Scene, TransferFunction, Volume, VolumeInstance,
    VoxelData,
};
use mdwt_integrator::{Method, RenderSettings};
use mdwt_test_support::estimate::{Estimate, RGBA, compare, min_ses};
use mdwt_test_support::fixtures::{f32_values as values, random_volume};
use mdwt_test_support::stats::{Tolerance, Welford};
use mdwt_test_support::{Blend, ReferenceSettings};
use std::sync::Arc;

fn channel(name: &str, dims: UVec3, data: VoxelData) -> Arc<Channel> {
    Arc::new(Channel::new(name, dims, data).expect("test channel"))
}

/// A piecewise-linear TF without a domain (so the channel's finite range is used),
/// control points at multiples of 1/1024 so the baked table is exact.
fn tf(color: &[[f32; 4]], opacity: &[[f32; 2]], scale: f32) -> TransferFunction {
    let tf = TransferFunction::new(color.to_vec(), opacity.to_vec()).with_opacity_scale(scale);
    tf.validate().expect("test transfer function");
    tf
}

/// Three channels of different types and value ranges on a 12×10×8 grid with spacing
/// (1, 1.5, 1), each with its own colours and opacity curve, default TF domains.
fn three_channel_scene() -> Scene {
    let dims = UVec3::new(12, 10, 8);
    let base = random_volume(dims, 3, 2024);
    // float32 in [2, 10], uint8 in [20, 220], float64 in [-0.005, 0.005].
    let c0: Vec<f32> = values(&base, 0).iter().map(|v| 2.0 + 8.0 * v).collect();
    let c1: Vec<u8> = values(&base, 1)
        .iter()
        .map(|v| (20.0 + 200.0 * v).round() as u8)
        .collect();
    let c2: Vec<f64> = values(&base, 2)
        .iter()
        .map(|&v| (v as f64 - 0.5) * 0.01)
        .collect();
    let vol = Volume::new(
        dims,
        Vec3::new(1.0, 1.5, 1.0),
        vec![
            channel("dens", dims, VoxelData::F32(c0.into())),
            channel("temp", dims, VoxelData::U8(c1.into())),
            channel("metal", dims, VoxelData::F64(c2.into())),
        ],
    )
    .expect("three-channel volume");
    let tfs = vec![
        tf(
            &[
                [0.0, 0.9, 0.2, 0.1],
                [0.5, 1.0, 0.8, 0.2],
                [1.0, 0.6, 0.1, 0.9],
            ],
            &[[0.0, 0.0], [0.25, 0.05], [1.0, 0.5]],
            1.0,
        ),
        tf(
            &[[0.0, 0.1, 0.9, 0.3], [1.0, 0.0, 0.3, 1.0]],
            &[[0.0, 0.02], [0.5, 0.3], [0.75, 0.1], [1.0, 0.4]],
            1.0,
        ),
        tf(
            &[
                [0.0, 0.2, 0.2, 0.8],
                [0.625, 0.95, 0.95, 0.95],
                [1.0, 1.0, 1.0, 0.0],
            ],
            &[[0.0, 0.0], [0.375, 0.0], [1.0, 0.4]],
            1.5,
        ),
    ];
    let mut scene = Scene::from_volume(Arc::new(vol), tfs);
    scene.camera = Some(Camera::look_at(
        Vec3::new(14.0, 17.0, 24.0),
        Vec3::new(6.0, 7.5, 4.0),
        Vec3::Y,
        20.0,
    ));
    scene
}

/// Background, unit distance and image of the three-channel tests.
const BG: [f32; 3] = [0.2, 0.25, 0.3];
const UNIT: f32 = 2.5;
const W: u32 = 8;
const H: u32 = 8;
const SPP: u32 = 4096;

/// Settings of the three-channel tests: 3×3×2 macrocells of 4 voxels (the last row
/// partial), the scene's camera, jitter on.
fn settings(method: Method, seed: u64) -> RenderSettings {
    RenderSettings {
        width: W,
        height: H,
        spp: SPP,
        method,
        seed,
        macrocell_size: Some(4),
        background: Some(Vec3::from(BG)),
        unit_distance: Some(UNIT),
        threads: None,
        jitter: true,
        ..RenderSettings::default()
    }
}

/// The quadrature matching [`settings`]: 16 × 16 sub-pixel positions (the stratified
/// counterpart of uniform jitter) or the pixel centre, 16 steps per world unit.
fn reference_settings(blend: Blend, jitter_samples: u32) -> ReferenceSettings {
    ReferenceSettings {
        background: BG.map(f64::from),
        unit_distance: UNIT as f64,
        blend,
        steps_per_unit: 16.0,
        jitter_samples,
    }
}

/// Test 1: each density method converges to the density-blend quadrature, on three
/// channels of different types and default domains, non-unit spacing, several
/// macrocells, a unit distance of 2.5 and jittered pixels.
#[test]
fn density_methods_match_the_quadrature() {
    let scene = three_channel_scene();
    let runs: Vec<(Method, Estimate)> = Method::DENSITY
        .iter()
        .zip(100..)
        .map(|(&m, seed)| (m, render(&scene, settings(m, seed)).1))
        .collect();
    let ses = min_ses(runs.iter().map(|(_, e)| e));
    let reference = converged_reference(
        "density quadrature",
        &scene,
        &camera(&scene),
        (W, H),
        &reference_settings(Blend::Density, 16),
        &ses,
    );
    assert_partly_transparent("density quadrature", W, &reference, PARTLY_TRANSPARENT);
    let zero = vec![0.0; reference.len()];
    for (m, e) in &runs {
        compare(
            &format!("{m} vs density quadrature"),
            e,
            &reference,
            &zero,
            &Tolerance::default(),
        );
    }
}

/// Test 2a: the four density methods agree with each other pixel by pixel (each pair
/// rendered with different seeds, so independent), here at pixel centres, and with
/// the pixel-centre quadrature.
#[test]
fn density_methods_agree_with_each_other() {
    let scene = three_channel_scene();
    let runs: Vec<(Method, Estimate)> = Method::DENSITY
        .iter()
        .zip(200..)
        .map(|(&m, seed)| {
            let s = RenderSettings {
                jitter: false,
                ..settings(m, seed)
            };
            (m, render(&scene, s).1)
        })
        .collect();
    for (i, (a, ea)) in runs.iter().enumerate() {
        for (b, eb) in &runs[i + 1..] {
            compare(
                &format!("{a} vs {b}"),
                ea,
                &eb.means,
                &eb.ses,
                &Tolerance::default(),
            );
        }
    }
    let ses = min_ses(runs.iter().map(|(_, e)| e));
    let reference = converged_reference(
        "pixel-centre density quadrature",
        &scene,
        &camera(&scene),
        (W, H),
        &reference_settings(Blend::Density, 0),
        &ses,
    );
    assert_partly_transparent(
        "pixel-centre density quadrature",
        W,
        &reference,
        PARTLY_TRANSPARENT,
    );
    let zero = vec![0.0; reference.len()];
    for (m, e) in &runs {
        compare(
            &format!("{m} (no jitter) vs pixel-centre quadrature"),
            e,
            &reference,
            &zero,
            &Tolerance::default(),
        );
    }
}

/// Test 2b: blend-max and blend-mix converge to the quadrature of their blends. The
/// max blend's colour jumps wherever the densest channel changes, along the ray and
/// across the image, so its quadrature converges only to first order: it is compared
/// at pixel centres (no pixel integral) with a fine step. The mix blend's emission is
/// continuous, so it is compared with jitter like the density blend.
#[test]
fn blends_match_their_quadrature() {
    let scene = three_channel_scene();
    for (method, blend, jitter, seed) in [
        (Method::BlendMax, Blend::Max, false, 300),
        (Method::BlendMix, Blend::Mix, true, 301),
    ] {
        let s = RenderSettings {
            jitter,
            ..settings(method, seed)
        };
        let (_, e) = render(&scene, s);
        let name = format!("{blend:?} quadrature");
        let reference = if jitter {
            reference_settings(blend, 16)
        } else {
            ReferenceSettings {
                steps_per_unit: 1024.0,
                ..reference_settings(blend, 0)
            }
        };
        let reference =
            converged_reference(&name, &scene, &camera(&scene), (W, H), &reference, &e.ses);
        assert_partly_transparent(&name, W, &reference, PARTLY_TRANSPARENT);
        compare(
            &format!("{method} (jitter {jitter}) vs {name}"),
            &e,
            &reference,
            &vec![0.0; reference.len()],
            &Tolerance::default(),
        );
    }
}

/// One `float32` channel in `[−3, 5]` on a 10×9×7 grid with spacing (1, 1, 2), placed
/// by a rotation, uniform scale and translation, a scene unit distance of 2 and an
/// explicit camera that the volume fills.
fn one_channel_scene() -> Scene {
    let dims = UVec3::new(10, 9, 7);
    let base = random_volume(dims, 1, 77);
    let v: Vec<f32> = values(&base, 0).iter().map(|v| -3.0 + 8.0 * v).collect();
    let vol = Volume::new(
        dims,
        Vec3::new(1.0, 1.0, 2.0),
        vec![channel("single", dims, VoxelData::F32(v.into()))],
    )
    .expect("one-channel volume");
    let tfs = vec![tf(
        &[
            [0.0, 0.1, 0.2, 0.9],
            [0.5, 0.9, 0.9, 0.2],
            [1.0, 0.8, 0.1, 0.1],
        ],
        &[[0.0, 0.0], [0.5, 0.6], [0.75, 0.2], [1.0, 0.8]],
        1.0,
    )];
    let transform = Affine3A::from_scale_rotation_translation(
        Vec3::splat(1.25),
        Quat::from_axis_angle(Vec3::new(0.3, 1.0, 0.2).normalize(), 0.6),
        Vec3::new(1.0, -2.0, 0.5),
    );
    let mut scene = Scene {
        instances: vec![VolumeInstance {
            transform,
            ..VolumeInstance::new(Arc::new(vol), tfs)
        }],
        unit_distance: Some(2.0),
        ..Default::default()
    };
    let centre = scene.bounds().center();
    scene.camera = Some(Camera::look_at(
        centre + Vec3::new(-8.0, 10.0, 26.0),
        centre,
        Vec3::Y,
        18.0,
    ));
    scene
}

/// Plain Woodcock (delta) tracking of a one-channel, one-instance scene, written from
/// SPEC sections 1, 2 and 4 without the renderer's macrocells or DDA: one global
/// majorant, the largest extinction in the whole baked TF table; the ray is mapped into
/// the volume's grid space (voxel units, direction not renormalised so `t` stays world
/// distance) and clipped to the grid box; extinction is per local unit, so along a unit
/// world direction `ω` it is scaled by `|A⁻¹ω|` (SPEC section 2); sampling and the TF go
/// through the public core API ([`Channel::sample`], [`BakedTf::sigma`],
/// [`BakedTf::color`]).
struct PlainWoodcock<'a> {
    channel: &'a Channel,
    tf: BakedTf,
    majorant: f32,
    world_to_grid: Affine3A,
    world_to_local: Affine3A,
    grid_box: Aabb,
    background: [f32; 3],
}

impl<'a> PlainWoodcock<'a> {
    fn new(scene: &'a Scene, unit_distance: f32, background: [f32; 3]) -> Self {
        assert_eq!(scene.instances.len(), 1, "one instance");
        let inst = &scene.instances[0];
        let vol = &inst.volume;
        assert_eq!(vol.num_channels(), 1, "one channel");
        let channel = &*vol.channels()[0];
        let tf = BakedTf::new(&inst.transfer_functions[0], channel.range(), unit_distance);
        let majorant = tf.max_sigma_overall();
        assert!(majorant > 0.0, "the fixture needs some medium");
        Self {
            channel,
            tf,
            majorant,
            world_to_grid: (inst.transform * Affine3A::from_scale(vol.spacing())).inverse(),
            world_to_local: inst.transform.inverse(),
            grid_box: Aabb::new(Vec3::ZERO, vol.dims().as_vec3()),
            background,
        }
    }

    /// One sample along the world ray `ray` (unit direction).
    fn sample(&self, ray: &Ray, rng: &mut Rng) -> [f32; 4] {
        let g = Ray::new(
            self.world_to_grid.transform_point3(ray.origin),
            self.world_to_grid.transform_vector3(ray.dir),
        );
        let [r, gr, b] = self.background;
        let miss = [r, gr, b, 0.0];
        let Some((t0, t1)) = self.grid_box.intersect(&g, 0.0, f32::INFINITY) else {
            return miss;
        };
        let scale = self.world_to_local.transform_vector3(ray.dir).length();
        let majorant = self.majorant * scale;
        let mut t = t0;
        loop {
            t += rng.exponential() / majorant;
            if t >= t1 {
                return miss;
            }
            let f = self.channel.sample(g.at(t));
            if rng.next_f32() * majorant < self.tf.sigma(f) * scale {
                let c = self.tf.color(f);
                return [c.x, c.y, c.z, 1.0];
            }
        }
    }

    /// Renders `spp` jittered samples per pixel through `camera`'s rays (the renderer's
    /// ray generation, SPEC section 5) with its own random numbers from `seed`.
    fn render(&self, camera: &Camera, (w, h): (u32, u32), spp: u32, seed: u64) -> Estimate {
        let rays = camera.rays(w, h);
        let (mut means, mut ses) = (Vec::new(), Vec::new());
        for py in 0..h {
            for px in 0..w {
                let mut acc = [Welford::new(); 4];
                for s in 0..spp {
                    let pixel = (py * w + px) as u64;
                    let mut rng = Rng::for_sample(seed, pixel, s as u64);
                    let (jx, jy) = (rng.next_f32(), rng.next_f32());
                    let v = self.sample(&rays.ray(px as f32 + jx, py as f32 + jy), &mut rng);
                    for (a, v) in acc.iter_mut().zip(v) {
                        a.push(v as f64);
                    }
                }
                means.extend(acc.iter().map(Welford::mean));
                ses.extend(acc.iter().map(Welford::standard_error));
            }
        }
        assert!(
            means.iter().all(|m| m.is_finite()),
            "plain Woodcock rendered a non-finite pixel"
        );
        Estimate {
            width: w,
            means,
            ses,
        }
    }
}

/// Test 3: with one channel every density method is plain Woodcock tracking, so each
/// matches the tracker above (independent random numbers) pixel by pixel.
///
/// Also, with one channel N-DDA and 1-DDA consume random numbers identically (one
/// exponential per walk, then at each tentative collision one exponential and one
/// uniform, over the same DDA segments and per-channel majorants), so with the same
/// seed their images are equal bit for bit. The other two are not, and need not be:
/// 1-DDA-clocks draws the uniform before the next exponential and computes collision
/// points as `t0 + τ/m` instead of `t + τ·(1/m)`; cumulative tracks the *summed*
/// majorant, which `MajorantGrid::build` pads by a factor `1 + N·ε` so that the `f32`
/// sum stays a bound, so with one channel its majorant is an ulp or two above the
/// channel's and its tentative collisions move by as much (the count of differing
/// values is printed).
#[test]
fn one_channel_methods_equal_plain_woodcock() {
    let scene = one_channel_scene();
    let (bg, seed, spp) = ([0.05f32, 0.1, 0.15], 400, SPP);
    let settings = |method| RenderSettings {
        width: W,
        height: H,
        spp,
        method,
        seed,
        macrocell_size: Some(3),
        background: Some(Vec3::from(bg)),
        unit_distance: None,
        threads: None,
        jitter: true,
        ..RenderSettings::default()
    };
    let unit = scene
        .unit_distance
        .expect("the fixture sets a unit distance");
    let plain = PlainWoodcock::new(&scene, unit, bg).render(
        &scene.camera.expect("camera"),
        (W, H),
        spp,
        0x5eed_0f91_a1a1,
    );
    let alpha_range = plain
        .means
        .iter()
        .skip(3)
        .step_by(4)
        .fold((1.0f64, 0.0f64), |(lo, hi), &a| (lo.min(a), hi.max(a)));
    assert!(
        alpha_range.0 > 0.05 && alpha_range.1 < 0.97,
        "fixture: plain Woodcock alpha spans {alpha_range:?}; every pixel should be \
         partly transparent"
    );
    let mut images = Vec::new();
    for m in Method::DENSITY {
        let (r, e) = render(&scene, settings(m));
        compare(
            &format!("{m} vs plain Woodcock (one channel)"),
            &e,
            &plain.means,
            &plain.ses,
            &Tolerance::default(),
        );
        images.push((m, r.image()));
    }
    let bits = |im: &mdwt_core::Image| -> Vec<u32> {
        im.pixels.iter().flatten().map(|v| v.to_bits()).collect()
    };
    let (ndda, one_dda) = (&images[0], &images[1]);
    assert_eq!((ndda.0, one_dda.0), (Method::Ndda, Method::OneDda));
    let (a, b) = (bits(&ndda.1), bits(&one_dda.1));
    if let Some(i) = (0..a.len()).find(|&i| a[i] != b[i]) {
        panic!(
            "one channel: ndda and 1dda images differ first at pixel ({}, {}) {}: {} vs {}",
            (i / 4) as u32 % W,
            (i / 4) as u32 / W,
            RGBA[i % 4],
            f32::from_bits(a[i]),
            f32::from_bits(b[i])
        );
    }
    for (m, im) in &images[2..] {
        let other = bits(im);
        let differ = (0..a.len()).filter(|&i| a[i] != other[i]).count();
        eprintln!(
            "one channel: {m} differs from ndda in {differ} of {} values",
            a.len()
        );
    }
}

/// Two `float32` channels on a 10×8×8 grid; the first has non-finite voxels: a 2×2×2
/// block of NaN in the middle, every 29th voxel NaN, one +inf and one −inf (their
/// stencils cover about a third of the box). The second is finite everywhere, so
/// points where only the first channel's stencil is non-finite still carry the second
/// channel's medium. The first channel's opacity is 0.1 even at the bottom of its
/// domain, so reading a non-finite value as any data value would show as extra medium.
fn nan_scene() -> (Scene, u64) {
    let dims = UVec3::new(10, 8, 8);
    let base = random_volume(dims, 2, 555);
    let mut v0 = values(&base, 0);
    let index = |i: u32, j: u32, k: u32| (i + dims.x * (j + dims.y * k)) as usize;
    for k in 3..5 {
        for j in 3..5 {
            for i in 4..6 {
                v0[index(i, j, k)] = f32::NAN;
            }
        }
    }
    for (n, v) in v0.iter_mut().enumerate() {
        if n % 29 == 0 {
            *v = f32::NAN;
        }
    }
    v0[index(7, 2, 5)] = f32::INFINITY;
    v0[index(2, 6, 2)] = f32::NEG_INFINITY;
    let v1: Vec<f32> = values(&base, 1).iter().map(|v| 10.0 * v).collect();
    let non_finite = v0.iter().filter(|v| !v.is_finite()).count() as u64;
    let c0 = channel("gas", dims, VoxelData::F32(v0.into()));
    assert_eq!(
        c0.non_finite(),
        non_finite,
        "fixture: non-finite voxels counted"
    );
    let vol = Volume::new(
        dims,
        Vec3::ONE,
        vec![c0, channel("dust", dims, VoxelData::F32(v1.into()))],
    )
    .expect("NaN volume");
    let tfs = vec![
        tf(
            &[[0.0, 1.0, 0.3, 0.1], [1.0, 1.0, 0.9, 0.5]],
            &[[0.0, 0.1], [1.0, 0.6]],
            1.0,
        ),
        tf(
            &[[0.0, 0.1, 0.4, 1.0], [1.0, 0.3, 1.0, 0.6]],
            &[[0.0, 0.0], [0.5, 0.05], [1.0, 0.4]],
            1.0,
        ),
    ];
    let mut scene = Scene::from_volume(Arc::new(vol), tfs);
    scene.camera = Some(Camera::look_at(
        Vec3::new(-9.0, 12.0, 22.0),
        Vec3::new(5.0, 4.0, 4.0),
        Vec3::Y,
        17.0,
    ));
    (scene, non_finite)
}

/// Unit distance of the NaN tests.
const NAN_UNIT: f32 = 1.5;

/// Settings of the NaN tests: pixel centres (non-finite stencils make the image jump,
/// which the quadrature's stratified pixel grid would integrate only to first order),
/// macrocells of 4.
fn nan_settings(method: Method, seed: u64) -> RenderSettings {
    RenderSettings {
        jitter: false,
        unit_distance: Some(NAN_UNIT),
        ..settings(method, seed)
    }
}

/// The NaN scene's quadrature at pixel centres: fine steps, because the medium jumps
/// at the edges of non-finite stencils (first order there).
fn nan_reference(scene: &Scene, blend: Blend, ses: &[f64]) -> Vec<f64> {
    let s = ReferenceSettings {
        unit_distance: NAN_UNIT as f64,
        steps_per_unit: 1024.0,
        ..reference_settings(blend, 0)
    };
    let reference = converged_reference(
        &format!("NaN {blend:?} quadrature"),
        scene,
        &camera(scene),
        (W, H),
        &s,
        ses,
    );
    assert_partly_transparent("NaN scene", W, &reference, PARTLY_TRANSPARENT);
    reference
}

/// Test 4a: non-finite voxels carry no medium (SPEC section 1): the density methods
/// render no NaN and match the quadrature, which drops every non-finite stencil.
#[test]
fn nan_voxels_carry_no_medium_density_methods() {
    let (scene, non_finite) = nan_scene();
    assert!(non_finite > 30, "fixture: {non_finite} non-finite voxels");
    let runs: Vec<(Method, Estimate)> = Method::DENSITY
        .iter()
        .zip(500..)
        .map(|(&m, seed)| (m, render(&scene, nan_settings(m, seed)).1))
        .collect();
    let ses = min_ses(runs.iter().map(|(_, e)| e));
    let reference = nan_reference(&scene, Blend::Density, &ses);
    let zero = vec![0.0; reference.len()];
    for (m, e) in &runs {
        compare(
            &format!("{m} vs NaN-volume density quadrature"),
            e,
            &reference,
            &zero,
            &Tolerance::default(),
        );
    }
}

/// Test 4b: the same for blend-max and blend-mix against their blends' quadrature.
#[test]
fn nan_voxels_carry_no_medium_blends() {
    let (scene, _) = nan_scene();
    for (m, blend, seed) in [
        (Method::BlendMax, Blend::Max, 510),
        (Method::BlendMix, Blend::Mix, 511),
    ] {
        let (_, e) = render(&scene, nan_settings(m, seed));
        let reference = nan_reference(&scene, blend, &e.ses);
        compare(
            &format!("{m} vs NaN-volume {blend:?} quadrature"),
            &e,
            &reference,
            &vec![0.0; reference.len()],
            &Tolerance::default(),
        );
    }
}

/// Test 6: majorants change the cost, not the expectation. Macrocells of one voxel
/// (tight majorants) and of eight (4096 voxels each under one bound) give statistically
/// equal images for every tracker, rendered with different seeds; the tight grid must
/// also reject fewer tentative collisions, or the two grids were not different.
#[test]
fn macrocell_size_does_not_change_the_expectation() {
    let dims = UVec3::splat(16);
    let vol = random_volume(dims, 2, 606);
    // Sparse, peaked opacity: most of the volume is nearly empty, so coarse cells are
    // loose bounds and fine ones tight.
    let tfs = vec![
        tf(
            &[[0.0, 0.9, 0.5, 0.1], [1.0, 1.0, 0.2, 0.2]],
            &[[0.0, 0.0], [0.375, 0.0], [0.75, 0.6], [1.0, 1.0]],
            0.35,
        ),
        tf(
            &[[0.0, 0.1, 0.5, 0.9], [1.0, 0.6, 1.0, 0.4]],
            &[[0.0, 0.0], [0.5, 0.0], [1.0, 1.0]],
            0.45,
        ),
    ];
    let mut scene = Scene::from_volume(Arc::new(vol), tfs);
    scene.camera = Some(Camera::look_at(
        Vec3::new(30.0, 22.0, 36.0),
        Vec3::splat(8.0),
        Vec3::Y,
        14.0,
    ));
    let methods = Method::DENSITY
        .into_iter()
        .chain([Method::BlendMax, Method::BlendMix]);
    for (m, seed) in methods.zip((600..).step_by(2)) {
        let run = |size: u32, seed: u64| {
            render(
                &scene,
                RenderSettings {
                    macrocell_size: Some(size),
                    unit_distance: Some(1.0),
                    ..settings(m, seed)
                },
            )
        };
        let (fine_r, fine) = run(1, seed);
        let (coarse_r, coarse) = run(8, seed + 1);
        compare(
            &format!("{m}: macrocells of 1 vs 8 voxels"),
            &fine,
            &coarse.means,
            &coarse.ses,
            &Tolerance::default(),
        );
        let (nf, nc) = (
            fine_r.stats().null_collisions,
            coarse_r.stats().null_collisions,
        );
        assert!(
            nf * 2 < nc,
            "{m}: {nf} null collisions with 1-voxel macrocells vs {nc} with 8-voxel ones; \
             tight majorants should reject far fewer"
        );
    }
}
