//! SPEC section 9 without MPI: several "processes" as threads of this test, meeting
//! through an in-process [`Collectives`]. `samples` shares add up to the single-process
//! sums (up to summation order); `bricks` renders are unbiased estimates of the same
//! image (compared pixel by pixel with an independent single-process render).

use crate::util::{estimate, render};
use glam::{Affine3A, UVec3, Vec3};
use mdwt_core::{Camera, Light, Material, Mesh, Scene};
use mdwt_integrator::brick::{
    self, BrickLayout, ChannelRows, Occupancy, VoxelRows, WholeVolume, brick_medium, read_brick,
};
use mdwt_integrator::{
    BrickMedium, BrickRenderer, Collectives, Method, PixelSums, RenderSettings, Renderer,
    SampleSet, ShadowEstimator, SumsMerge, VolumeMedium,
};
use mdwt_test_support::estimate::compare;
use mdwt_test_support::fixtures::{ramp_tf, random_volume};
use mdwt_test_support::stats::Tolerance;
use std::sync::{Arc, Barrier, Mutex};

/// Threads standing in for processes: each deposits its values, all wait, each
/// reduces every deposit into its own slice, all wait again.
struct Shared {
    barrier: Barrier,
    u64s: Mutex<Vec<Vec<u64>>>,
    f32s: Mutex<Vec<Vec<f32>>>,
}

struct Ranks {
    rank: usize,
    shared: Arc<Shared>,
}

fn ranks(n: usize) -> Vec<Ranks> {
    let shared = Arc::new(Shared {
        barrier: Barrier::new(n),
        u64s: Mutex::new(vec![Vec::new(); n]),
        f32s: Mutex::new(vec![Vec::new(); n]),
    });
    (0..n)
        .map(|rank| Ranks {
            rank,
            shared: shared.clone(),
        })
        .collect()
}

impl Ranks {
    fn reduce<T: Copy>(&self, slot: &Mutex<Vec<Vec<T>>>, v: &mut [T], op: impl Fn(T, T) -> T) {
        slot.lock().unwrap()[self.rank] = v.to_vec();
        self.shared.barrier.wait();
        {
            let all = slot.lock().unwrap();
            for (i, x) in v.iter_mut().enumerate() {
                *x = all.iter().map(|d| d[i]).reduce(&op).unwrap();
            }
        }
        self.shared.barrier.wait();
    }
}

impl Collectives for Ranks {
    fn rank(&self) -> usize {
        self.rank
    }
    fn ranks(&self) -> usize {
        self.shared.u64s.lock().unwrap().len()
    }
    fn all_min(&self, v: &mut [u64]) {
        self.reduce(&self.shared.u64s, v, u64::min);
    }
    fn all_product(&self, v: &mut [f32]) {
        self.reduce(&self.shared.f32s, v, |a, b| a * b);
    }
}

/// Two overlapping instances (three channels on 12×10×8, one channel on 9×9×9 turned
/// and shifted), a ground quad under them, a directional light, ambient 0.2.
fn scene() -> Scene {
    let a = Arc::new(random_volume(UVec3::new(12, 10, 8), 3, 77));
    let b = Arc::new(random_volume(UVec3::new(9, 9, 9), 1, 78));
    let tfs_a = vec![
        ramp_tf([0.9, 0.2, 0.1], [1.0, 0.9, 0.3], 0.35),
        ramp_tf([0.1, 0.8, 0.3], [0.2, 0.3, 1.0], 0.25),
        ramp_tf([0.5, 0.5, 0.9], [1.0, 1.0, 1.0], 0.2),
    ];
    let mut scene = Scene::from_volume(a, tfs_a);
    let mut second =
        mdwt_core::VolumeInstance::new(b, vec![ramp_tf([0.9, 0.9, 0.2], [0.2, 0.9, 0.9], 0.3)]);
    second.transform =
        Affine3A::from_translation(Vec3::new(5.0, 3.0, 2.0)) * Affine3A::from_rotation_y(0.4);
    second.macrocell_size = Some(3);
    scene.instances.push(second);
    scene.meshes = vec![Mesh {
        positions: vec![
            Vec3::new(-20.0, -0.5, -20.0),
            Vec3::new(40.0, -0.5, -20.0),
            Vec3::new(40.0, -0.5, 40.0),
            Vec3::new(-20.0, -0.5, 40.0),
        ],
        triangles: vec![[0, 2, 1], [0, 3, 2]],
        uvs: None,
        normals: None,
        material: Material::default(),
    }];
    scene.lights = vec![Light::directional(
        Vec3::new(-0.3, -1.0, -0.4),
        Vec3::splat(1.5),
    )];
    scene.ambient = Some(0.2);
    scene.camera = Some(Camera::look_at(
        Vec3::new(22.0, 16.0, 26.0),
        Vec3::new(7.0, 4.0, 5.0),
        Vec3::Y,
        34.0,
    ));
    scene
}

fn settings(method: Method, seed: u64, spp: u32) -> RenderSettings {
    RenderSettings {
        width: 10,
        height: 8,
        spp,
        method,
        seed,
        macrocell_size: Some(4),
        background: Some(Vec3::new(0.1, 0.15, 0.2)),
        shadow_estimator: ShadowEstimator::Ratio,
        threads: Some(1),
        jitter: true,
        ..RenderSettings::default()
    }
}

/// Process `rank`'s bricks of every instance of `scene`, split `parts` ways.
fn bricks_of(scene: &Scene, s: &RenderSettings, rank: usize, parts: usize) -> Vec<BrickMedium> {
    let apron = brick::apron(s.gradient_shading);
    let mut out = Vec::new();
    for (i, inst) in scene.instances.iter().enumerate() {
        let m = inst.macrocell_size.or(s.macrocell_size).unwrap();
        let unit = inst.resolved_unit_distance(s.unit_distance, scene.unit_distance);
        let v = &inst.volume;
        let whole = VolumeMedium::new(v.clone(), inst.transform, &inst.transfer_functions, unit, m)
            .unwrap();
        let layout = BrickLayout::split(&Occupancy::of_medium(&whole), v.dims(), m, parts).unwrap();
        let b = layout.bricks[rank];
        if b.is_empty() {
            continue;
        }
        let rows: Vec<ChannelRows> = v
            .channels()
            .iter()
            .map(|c| ChannelRows(c.clone()))
            .collect();
        let rows: Vec<&dyn VoxelRows> = rows.iter().map(|r| r as &dyn VoxelRows).collect();
        let data = Arc::new(read_brick(&rows, &b, apron, v.spacing()).unwrap());
        let info = WholeVolume {
            dims: v.dims(),
            spacing: v.spacing(),
            transform: inst.transform,
            value_ranges: v.channels().iter().map(|c| c.range()).collect(),
        };
        let medium =
            brick_medium(data, &b, apron, &info, m, &inst.transfer_functions, unit).unwrap();
        // Small bricks carry the single-process fine level: these tests render with it.
        assert_eq!(medium.fine_cell(), Some(mdwt_integrator::FINE_CELL));
        out.push(BrickMedium {
            instance: i,
            id: (i * parts + rank) as u64,
            medium,
        });
    }
    out
}

/// A `bricks` render of `scene` by `parts` threads; the merged sums installed in
/// process 0's renderer.
fn bricks_render(scene: &Scene, s: &RenderSettings, parts: usize) -> BrickRenderer {
    let bounds = scene
        .instances
        .iter()
        .fold(mdwt_core::Aabb::EMPTY, |b, i| b.union(&i.world_bounds()));
    let slots = scene
        .instances
        .iter()
        .map(|i| i.volume.num_channels())
        .max()
        .unwrap();
    let mut out: Vec<(BrickRenderer, PixelSums)> = std::thread::scope(|scope| {
        let handles: Vec<_> = ranks(parts)
            .into_iter()
            .map(|comm| {
                scope.spawn(move || {
                    let bricks = bricks_of(scene, s, comm.rank, parts);
                    let mut r =
                        BrickRenderer::new(scene, bounds, bricks, slots, s.clone(), comm.rank)
                            .unwrap();
                    for _ in 0..s.spp {
                        r.render_pass(&comm).unwrap();
                    }
                    let sums = r.renderer().sums().clone();
                    (r, sums)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let (mut first, mut merged) = out.remove(0);
    for (_, sums) in &out {
        merged.merge(sums, SumsMerge::Shares).unwrap();
    }
    first.renderer_mut().set_sums(merged).unwrap();
    assert_eq!(first.renderer().samples_done(), s.spp);
    first
}

/// `bricks` renders with 1 to 4 processes are unbiased estimates of the image: each
/// agrees with an independent single-process render pixel by pixel (with shadows
/// through both instances, a surface, overlapping instances, ratio tracking).
#[test]
fn bricks_renders_agree_with_one_process() {
    let scene = scene();
    let spp = 1500;
    for (parts, method) in [
        (1, Method::OneDda),
        (2, Method::Ndda),
        (3, Method::OneDda),
        (4, Method::Cumulative),
    ] {
        let s = settings(method, 40 + parts as u64, spp);
        let (_, single) = render(&scene, settings(method, 7, spp));
        let est = estimate(bricks_render(&scene, &s, parts).renderer());
        compare(
            &format!("{method}, {parts} bricks vs one process"),
            &est,
            &single.means,
            &single.ses,
            &Tolerance::default(),
        );
    }
}

/// Gradient shading (the two-voxel apron) and delta-tracked shadows across bricks.
#[test]
fn bricks_with_gradient_shading_and_delta_shadows_agree_with_one_process() {
    let scene = scene();
    let s = RenderSettings {
        gradient_shading: true,
        shadow_estimator: ShadowEstimator::Delta,
        ..settings(Method::OneDdaClocks, 3, 1500)
    };
    let (_, single) = render(
        &scene,
        RenderSettings {
            seed: 4,
            ..s.clone()
        },
    );
    let est = estimate(bricks_render(&scene, &s, 3).renderer());
    compare(
        "gradient shading, 3 bricks vs one process",
        &est,
        &single.means,
        &single.ses,
        &Tolerance::default(),
    );
}

/// Marchers composite front to back: bricks refuse them.
#[test]
fn bricks_refuse_ray_marchers() {
    let scene = scene();
    let e = BrickRenderer::new(
        &scene,
        scene.bounds(),
        Vec::new(),
        3,
        settings(Method::RmDensity, 1, 1),
        0,
    )
    .err()
    .expect("a marcher is refused");
    assert!(e.to_string().contains("ray marcher"), "{e}");
}

/// `samples` shares: P renderers taking strided sample sets add up to the sums of one
/// renderer, up to the order of the additions (at most an ulp or so of `f32` in the
/// image; here exactly equal in all but a few values).
#[test]
fn sample_shares_add_up_to_one_process() {
    let scene = scene();
    let s = RenderSettings {
        aovs: mdwt_integrator::Aovs {
            depth: true,
            channel: true,
            samples: true,
        },
        ..settings(Method::OneDda, 9, 37)
    };
    let mut one = Renderer::new(&scene, s.clone()).unwrap();
    one.render();
    let want = one.image();
    for parts in [2u32, 3, 4] {
        let mut merged: Option<PixelSums> = None;
        let mut first = None;
        for rank in 0..parts {
            let mut r = Renderer::new(&scene, s.clone()).unwrap();
            let set = SampleSet::strided(rank, parts).unwrap();
            // Passes of one sample, as the command line renders them.
            for _ in 0..set.count_below(s.spp) {
                r.render_pass_of(set, 1);
            }
            match &mut merged {
                None => merged = Some(r.sums().clone()),
                Some(m) => m.merge(r.sums(), SumsMerge::Samples).unwrap(),
            }
            first.get_or_insert(r);
        }
        let mut r = first.unwrap();
        r.set_sums(merged.unwrap()).unwrap();
        assert_eq!(r.samples_done(), s.spp);
        let got = r.image();
        let (mut differ, mut worst) = (0, 0u32);
        for (a, b) in got
            .pixels
            .iter()
            .flatten()
            .zip(want.pixels.iter().flatten())
        {
            let ulps = a.to_bits().abs_diff(b.to_bits());
            differ += (ulps > 0) as u32;
            worst = worst.max(ulps);
        }
        assert!(worst <= 2, "{parts} shares: a value {worst} ulps off");
        eprintln!(
            "{parts} sample shares: {differ} of {} values differ (by at most {worst} ulp)",
            4 * got.pixels.len()
        );
        for (la, lb) in got.layers.iter().zip(&want.layers) {
            assert_eq!(la.name, lb.name);
            for (a, b) in la.values.iter().zip(&lb.values) {
                assert!(
                    a == b || (a - b).abs() <= 1e-5 * a.abs(),
                    "{}: {a} vs {b}",
                    la.name
                );
            }
        }
    }
}
