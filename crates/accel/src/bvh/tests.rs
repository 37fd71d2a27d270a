//! Both hierarchies against brute-force loops over every primitive: random triangle
//! soups and rays (a property test), and the edge cases the module docs name.

use super::*;
use glam::Vec3;
use mdwt_core::{Aabb, Mesh, Ray};
use mdwt_core::{Material, Rng};
use proptest::prelude::*;
use std::time::Instant;

fn mesh(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Mesh {
    Mesh {
        positions,
        triangles,
        uvs: None,
        normals: None,
        material: Material::default(),
    }
}

/// Plain Möller–Trumbore on core vectors, two-sided, `t ∈ [t_min, t_max]`.
fn moller_trumbore(
    [a, b, c]: [Vec3; 3],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
) -> Option<(f32, f32, f32)> {
    let (e1, e2) = (b - a, c - a);
    let p = ray.dir.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return None;
    }
    let s = ray.origin - a;
    let u = s.dot(p) / det;
    let q = s.cross(e1);
    let v = ray.dir.dot(q) / det;
    let t = e2.dot(q) / det;
    let inside = (0.0..=1.0).contains(&u) && v >= 0.0 && u + v <= 1.0;
    (inside && t >= t_min && t <= t_max).then_some((t, u, v))
}

fn tri_of(meshes: &[Mesh], m: usize, t: usize) -> [Vec3; 3] {
    meshes[m].triangles[t].map(|i| meshes[m].positions[i as usize])
}

/// Nearest hit over all triangles: `(t, mesh, triangle)`.
fn brute_nearest(
    meshes: &[Mesh],
    ray: &Ray,
    t_min: f32,
    t_max: f32,
) -> Option<(f32, usize, usize)> {
    let mut best: Option<(f32, usize, usize)> = None;
    for (mi, m) in meshes.iter().enumerate() {
        for ti in 0..m.triangles.len() {
            if let Some((t, ..)) = moller_trumbore(tri_of(meshes, mi, ti), ray, t_min, t_max)
                && best.is_none_or(|b| t < b.0)
            {
                best = Some((t, mi, ti));
            }
        }
    }
    best
}

fn brute_any(meshes: &[Mesh], ray: &Ray, t_min: f32, t_max: f32) -> bool {
    meshes.iter().enumerate().any(|(mi, m)| {
        (0..m.triangles.len())
            .any(|ti| moller_trumbore(tri_of(meshes, mi, ti), ray, t_min, t_max).is_some())
    })
}

fn uniform(rng: &mut Rng, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * rng.next_f32()
}

fn rand_vec(rng: &mut Rng, lo: f32, hi: f32) -> Vec3 {
    Vec3::new(
        uniform(rng, lo, hi),
        uniform(rng, lo, hi),
        uniform(rng, lo, hi),
    )
}

/// 1–3 meshes of random triangles in `[-10, 10]³`, of very different sizes, with
/// shared vertices, some degenerate (repeated vertex, collinear) ones and
/// axis-aligned quads.
fn random_soup(rng: &mut Rng) -> Vec<Mesh> {
    let n_meshes = 1 + rng.next_u32() % 3;
    (0..n_meshes)
        .map(|_| {
            let n = rng.next_u32() % 300;
            let mut positions = Vec::new();
            let mut triangles = Vec::new();
            for _ in 0..n {
                let base = positions.len() as u32;
                let centre = rand_vec(rng, -10.0, 10.0);
                let size = 0.05 * 60f32.powf(rng.next_f32());
                let kind = rng.next_u32() % 16;
                if kind == 0 && base > 0 {
                    // Share two vertices with earlier triangles.
                    let a = rng.next_u32() % base;
                    let b = rng.next_u32() % base;
                    positions.push(centre);
                    triangles.push([a, b, base]);
                    continue;
                }
                let a = centre + rand_vec(rng, -size, size);
                let mut b = centre + rand_vec(rng, -size, size);
                let mut c = centre + rand_vec(rng, -size, size);
                match kind {
                    1 => b = a,                 // repeated vertex
                    2 => c = a + (b - a) * 2.0, // collinear
                    3 => c = a,                 // a point
                    4 => {
                        // axis-aligned
                        let axis = (rng.next_u32() % 3) as usize;
                        b[axis] = a[axis];
                        c[axis] = a[axis];
                    }
                    _ => {}
                }
                positions.extend([a, b, c]);
                triangles.push([base, base + 1, base + 2]);
            }
            mesh(positions, triangles)
        })
        .collect()
}

/// A random ray: from inside or outside the soup, sometimes aimed at a vertex,
/// with zero (or negative zero) components, and unnormalised.
fn random_ray(rng: &mut Rng, meshes: &[Mesh]) -> Ray {
    let origin = rand_vec(rng, -15.0, 15.0);
    let mut dir = rand_vec(rng, -1.0, 1.0);
    let vertices: Vec<Vec3> = meshes
        .iter()
        .flat_map(|m| m.positions.iter().copied())
        .collect();
    if !vertices.is_empty() && rng.next_u32() % 2 == 0 {
        let target = vertices[rng.next_u32() as usize % vertices.len()];
        dir = target + rand_vec(rng, -0.01, 0.01) - origin;
    }
    for axis in 0..3 {
        match rng.next_u32() % 8 {
            0 => dir[axis] = 0.0,
            1 => dir[axis] = -0.0,
            _ => {}
        }
    }
    if dir.length() < 1e-3 {
        dir = Vec3::Z;
    }
    let scale = 10f32.powf(uniform(rng, -2.0, 2.0));
    Ray::new(origin, dir.normalize() * scale)
}

fn random_interval(rng: &mut Rng, ray: &Ray) -> (f32, f32) {
    let len = ray.dir.length();
    let t_min = match rng.next_u32() % 3 {
        0 => 0.0,
        1 => uniform(rng, 0.0, 20.0) / len,
        _ => uniform(rng, -20.0, 0.0) / len,
    };
    let t_max = match rng.next_u32() % 3 {
        0 => f32::INFINITY,
        _ => t_min + uniform(rng, 0.0, 30.0) / len,
    };
    (t_min, t_max)
}

fn check_against_brute(meshes: &[Mesh], bvh: &TriangleBvh, ray: &Ray, t_min: f32, t_max: f32) {
    let got = bvh.intersect(ray, t_min, t_max);
    let want = brute_nearest(meshes, ray, t_min, t_max);
    match (got, want) {
        (None, None) => {}
        (Some(h), Some((t, m, tri))) => {
            assert!(
                (h.t - t).abs() <= 1e-4 * t.abs().max(1e-3),
                "t {} vs brute {t} for {ray:?} [{t_min}, {t_max}]",
                h.t
            );
            if (h.mesh, h.triangle) != (m, tri) {
                // Only a tie may pick another triangle: it must be hit at that t.
                let (t2, ..) =
                    moller_trumbore(tri_of(meshes, h.mesh, h.triangle), ray, t_min, t_max)
                        .expect("reported triangle is hit");
                assert!(
                    (t2 - t).abs() <= 1e-6 * t.abs().max(1e-3),
                    "not a tie: {t2} vs {t}"
                );
            }
            let (t2, u, v) =
                moller_trumbore(tri_of(meshes, h.mesh, h.triangle), ray, t_min, t_max).unwrap();
            assert!((t2 - h.t).abs() <= 1e-5 * t2.abs().max(1e-3));
            assert!(
                (u - h.u).abs() < 1e-4 && (v - h.v).abs() < 1e-4,
                "uv {u} {v} vs {h:?}"
            );
        }
        (got, want) => panic!("bvh {got:?} vs brute {want:?} for {ray:?} [{t_min}, {t_max}]"),
    }
    assert_eq!(
        bvh.occluded(ray, t_min, t_max),
        brute_any(meshes, ray, t_min, t_max),
        "occluded for {ray:?} [{t_min}, {t_max}]"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    #[test]
    fn triangle_bvh_matches_brute_force(seed in any::<u64>()) {
        let mut rng = Rng::new(seed, 7);
        let meshes = random_soup(&mut rng);
        let bvh = TriangleBvh::build(&meshes);
        // All but those repeating vertex 0.
        let total: usize = meshes
            .iter()
            .map(|m| {
                let p = |i: u32| m.positions[i as usize];
                m.triangles.iter().filter(|t| p(t[0]) != p(t[1]) && p(t[0]) != p(t[2])).count()
            })
            .sum();
        prop_assert_eq!(bvh.num_triangles(), total);
        for _ in 0..300 {
            let ray = random_ray(&mut rng, &meshes);
            let (t_min, t_max) = random_interval(&mut rng, &ray);
            check_against_brute(&meshes, &bvh, &ray, t_min, t_max);
        }
    }

    #[test]
    fn instance_bvh_matches_brute_force(seed in any::<u64>()) {
        let mut rng = Rng::new(seed, 9);
        let n = rng.next_u32() % 120;
        let boxes: Vec<Aabb> = (0..n)
            .map(|_| {
                let c = rand_vec(&mut rng, -10.0, 10.0);
                let mut h = rand_vec(&mut rng, 0.0, 3.0);
                match rng.next_u32() % 10 {
                    0 => h[(rng.next_u32() % 3) as usize] = 0.0, // flat
                    1 => return Aabb::EMPTY,
                    2 => return Aabb::new(c + h, c - h), // inverted: empty
                    _ => {}
                }
                Aabb::new(c - h, c + h)
            })
            .collect();
        let bvh = InstanceBvh::build(&boxes);
        prop_assert_eq!(bvh.len(), boxes.len());
        let mut out = vec![(1.0, 2.0, 3)];
        let mut lin = Vec::new();
        for _ in 0..200 {
            let ray = random_ray(&mut rng, &[]);
            let (t_min, t_max) = random_interval(&mut rng, &ray);
            let mut want: Vec<(f32, f32, u32)> = boxes
                .iter()
                .enumerate()
                .filter(|(_, b)| !b.is_empty())
                .filter_map(|(i, b)| b.intersect(&ray, t_min, t_max).map(|(a, b)| (a, b, i as u32)))
                .collect();
            want.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.2.cmp(&b.2)));
            bvh.overlaps_bvh(&ray, t_min, t_max, &mut out);
            prop_assert_eq!(&out, &want, "bvh for {:?} [{}, {}]", ray, t_min, t_max);
            bvh.overlaps_linear(&ray, t_min, t_max, &mut lin);
            prop_assert_eq!(&lin, &want);
            bvh.overlaps(&ray, t_min, t_max, &mut out);
            prop_assert_eq!(&out, &want);
        }
    }
}

#[test]
fn empty_inputs_hit_nothing() {
    let ray = Ray::new(Vec3::ZERO, Vec3::X);
    for meshes in [
        vec![],
        vec![mesh(vec![], vec![])],
        vec![mesh(vec![Vec3::ZERO], vec![])],
    ] {
        let bvh = TriangleBvh::build(&meshes);
        assert!(bvh.is_empty());
        assert_eq!(bvh.num_triangles(), 0);
        assert!(bvh.build_seconds() >= 0.0);
        assert_eq!(bvh.intersect(&ray, 0.0, f32::INFINITY), None);
        assert!(!bvh.occluded(&ray, 0.0, f32::INFINITY));
    }
    let inst = InstanceBvh::build(&[]);
    assert!(inst.is_empty());
    assert_eq!(inst.len(), 0);
    let mut out = vec![(0.0, 1.0, 0)];
    inst.overlaps(&ray, 0.0, f32::INFINITY, &mut out);
    assert!(out.is_empty());
    out.push((0.0, 1.0, 0));
    inst.overlaps_bvh(&ray, 0.0, f32::INFINITY, &mut out);
    assert!(out.is_empty());
    // Only invalid boxes.
    let inst = InstanceBvh::build(&[Aabb::EMPTY, Aabb::new(Vec3::NAN, Vec3::ONE)]);
    assert!(inst.is_empty() && inst.len() == 2);
    inst.overlaps(&ray, 0.0, f32::INFINITY, &mut out);
    assert!(out.is_empty());
}

#[test]
fn invalid_triangles_are_skipped_and_degenerate_ones_never_hit() {
    let p = vec![
        Vec3::ZERO,
        Vec3::X,
        Vec3::Y,
        Vec3::new(f32::NAN, 0.0, 0.0),
        Vec3::new(2.0, 0.0, 0.0),
    ];
    let m = mesh(
        p,
        vec![
            [0, 1, 2],
            [0, 1, 3],
            [0, 1, 9],
            [0, 0, 0],
            [0, 1, 4],
            [1, 1, 2],
        ],
    );
    let bvh = TriangleBvh::build(std::slice::from_ref(&m));
    // The NaN one, the out-of-range one and those repeating vertex 0 are left out.
    assert_eq!(bvh.num_triangles(), 2);
    let ray = Ray::new(Vec3::new(0.25, 0.25, 1.0), -Vec3::Z);
    let hit = bvh.intersect(&ray, 0.0, f32::INFINITY).unwrap();
    assert_eq!((hit.mesh, hit.triangle), (0, 0));
    assert!(
        (hit.t - 1.0).abs() < 1e-6 && (hit.u - 0.25).abs() < 1e-6 && (hit.v - 0.25).abs() < 1e-6
    );
    // A ray in the plane of the collinear triangle [0, 1, 4], along its edge.
    let along = Ray::new(Vec3::new(-1.0, 0.0, 0.0), Vec3::X);
    let valid = mesh(
        m.positions.clone(),
        vec![[0, 1, 2], [0, 0, 0], [0, 1, 4], [1, 1, 2]],
    );
    check_against_brute(&[valid], &bvh, &along, 0.0, f32::INFINITY);
    // Many identical triangles (all centroids equal) must still build and trace.
    let many = mesh(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]; 5000]);
    let bvh = TriangleBvh::build(std::slice::from_ref(&many));
    assert_eq!(bvh.num_triangles(), 5000);
    let hit = bvh.intersect(&ray, 0.0, f32::INFINITY).unwrap();
    assert!((hit.t - 1.0).abs() < 1e-6);
    assert!(bvh.occluded(&ray, 0.0, 2.0));
    assert!(!bvh.occluded(&ray, 0.0, 0.5));
}

#[test]
fn extreme_coordinates_do_not_panic() {
    // Beyond `MAX_BVH_COORD` but still within what Möller–Trumbore can evaluate
    // (its products overflow for coordinates near 1e13), and far beyond.
    let big = 2e12f32;
    let m = mesh(
        vec![
            Vec3::splat(-big),
            Vec3::new(big, -big, 0.0),
            Vec3::new(0.0, big, big),
            Vec3::ZERO,
            Vec3::new(1e-15, 0.0, 0.0),
            Vec3::new(0.0, 1e-15, 0.0),
            Vec3::new(f32::MAX, 0.0, 0.0),
        ],
        vec![[0, 1, 2], [3, 4, 5], [3, 4, 6], [6, 6, 6], [7, 8, 9]],
    );
    let mut m = m;
    m.positions.extend([
        Vec3::splat(-1e30),
        Vec3::new(1e30, 0.0, 0.0),
        Vec3::new(0.0, 1e30, 0.0),
    ]);
    let bvh = TriangleBvh::build(std::slice::from_ref(&m));
    let inst = InstanceBvh::build(&[
        Aabb::new(Vec3::splat(-big), Vec3::splat(big)),
        Aabb::new(Vec3::ZERO, Vec3::splat(1e-30)),
        Aabb::new(Vec3::ZERO, Vec3::new(f32::MAX, 1.0, 1.0)),
    ]);
    let (mut out, mut lin) = (Vec::new(), Vec::new());
    let mut rng = Rng::new(3, 3);
    for _ in 0..200 {
        let mut ray = random_ray(&mut rng, &[]);
        if rng.next_u32() % 2 == 0 {
            ray.origin *= 1e28;
        }
        let (t_min, t_max) = random_interval(&mut rng, &ray);
        check_against_brute(std::slice::from_ref(&m), &bvh, &ray, t_min, t_max);
        inst.overlaps_bvh(&ray, t_min, t_max, &mut out);
        inst.overlaps_linear(&ray, t_min, t_max, &mut lin);
        assert_eq!(out, lin);
    }
    // The tiny triangle is in the hierarchy, the huge ones outside it.
    assert_eq!(bvh.num_triangles(), 4);
    assert_eq!(bvh.n_bvh, 1);
    let ray = Ray::new(Vec3::new(0.25e-15, 0.25e-15, 1.0), -Vec3::Z);
    let hit = bvh.intersect(&ray, 0.0, 2.0).unwrap();
    assert_eq!((hit.triangle, hit.t), (1, 1.0));
    let ray = Ray::new(Vec3::new(1.0, 1e11, -3e12), Vec3::Z);
    check_against_brute(std::slice::from_ref(&m), &bvh, &ray, 0.0, f32::INFINITY);
    assert_eq!(
        bvh.intersect(&ray, 0.0, f32::INFINITY).map(|h| h.triangle),
        Some(0)
    );
    assert!(bvh.occluded(&ray, 0.0, f32::INFINITY));
    let mut ids: Vec<u32> = Vec::new();
    let ray = Ray::new(Vec3::new(-1.0, 0.5, 0.5), Vec3::X);
    inst.overlaps_bvh(&ray, 0.0, f32::INFINITY, &mut out);
    ids.extend(out.iter().map(|o| o.2));
    assert_eq!(ids, vec![0, 2]);
}

#[test]
fn rays_along_and_through_edges() {
    // A unit quad in z = 0 as two triangles sharing the diagonal (0,0)-(1,1).
    let quad = mesh(
        vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
        vec![[0, 1, 2], [0, 2, 3]],
    );
    let meshes = [quad];
    let bvh = TriangleBvh::build(&meshes);
    let d = Vec3::new(1.0, 1.0, 0.0);
    let rays = [
        // Exactly along the shared edge, in the plane (from outside and from a vertex).
        Ray::new(Vec3::new(-1.0, -1.0, 0.0), d),
        Ray::new(Vec3::ZERO, d * 3.0),
        // Along an outer edge.
        Ray::new(Vec3::new(-1.0, 0.0, 0.0), Vec3::X),
        // Through the shared edge and through a vertex, perpendicular.
        Ray::new(Vec3::new(0.5, 0.5, 1.0), -Vec3::Z),
        Ray::new(Vec3::new(1.0, 1.0, -2.0), Vec3::Z * 0.5),
    ];
    for ray in &rays {
        check_against_brute(&meshes, &bvh, ray, 0.0, f32::INFINITY);
    }
    let hit = bvh
        .intersect(&rays[3], 0.0, f32::INFINITY)
        .expect("shared edge is hit");
    assert!((hit.t - 1.0).abs() < 1e-6);
}

#[test]
fn hits_near_the_origin_and_unnormalised_directions() {
    let tri = mesh(
        vec![
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ],
        vec![[0, 1, 2]],
    );
    let meshes = [tri];
    let bvh = TriangleBvh::build(&meshes);
    for scale in [1e-3f32, 1.0, 1e3] {
        for height in [1e-6f32, 1e-5, 1e-3, 1.0] {
            for dir in [
                -Vec3::Z,
                Vec3::new(1e-8, 0.0, -1.0).normalize(),
                Vec3::new(-0.0, -0.0, -1.0),
            ] {
                let ray = Ray::new(Vec3::new(0.0, 0.0, height), dir * scale);
                let hit = bvh.intersect(&ray, 0.0, f32::INFINITY).expect("hit");
                let want = height / scale;
                assert!((hit.t - want).abs() <= 1e-5 * want, "{hit:?} vs {want}");
                assert!(bvh.occluded(&ray, 0.0, f32::INFINITY));
                assert!(bvh.occluded(&ray, 0.0, want * 1.001));
                assert!(!bvh.occluded(&ray, 0.0, want * 0.999));
                assert!(bvh.intersect(&ray, want * 1.001, f32::INFINITY).is_none());
            }
        }
    }
    // Starting behind the origin (negative t_min) finds the hit behind it.
    let ray = Ray::new(Vec3::new(0.0, 0.0, -1.0), -Vec3::Z);
    assert_eq!(bvh.intersect(&ray, 0.0, f32::INFINITY), None);
    let hit = bvh.intersect(&ray, -5.0, f32::INFINITY).unwrap();
    assert!((hit.t + 1.0).abs() < 1e-6);
    // Unusable rays and intervals.
    assert_eq!(
        bvh.intersect(&Ray::new(Vec3::Z, Vec3::ZERO), 0.0, 10.0),
        None
    );
    assert_eq!(bvh.intersect(&Ray::new(Vec3::Z, -Vec3::Z), 2.0, 1.0), None);
    assert_eq!(bvh.intersect(&Ray::new(Vec3::Z, Vec3::NAN), 0.0, 1.0), None);
    assert!(!bvh.occluded(&Ray::new(Vec3::Z, -Vec3::Z), f32::NAN, 1.0));
}

#[test]
fn axis_aligned_rays_grazing_node_faces() {
    // A floor grid and a wall at x = 1; rays run parallel to the wall just inside
    // it, which obvhs' own reciprocal of a zero direction would cut short.
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let n = 40;
    for i in 0..n {
        for j in 0..n {
            let (x0, z0) = (i as f32 / n as f32, -(j as f32) * 10.0);
            let base = positions.len() as u32;
            positions.extend([
                Vec3::new(x0, 0.0, z0),
                Vec3::new(x0 + 1.0 / n as f32, 0.0, z0),
                Vec3::new(x0, 0.0, z0 - 10.0),
            ]);
            triangles.push([base, base + 1, base + 2]);
        }
    }
    let base = positions.len() as u32;
    positions.extend([
        Vec3::new(1.0, -1.0, 1.0),
        Vec3::new(1.0, 5.0, 1.0),
        Vec3::new(1.0, -1.0, -500.0),
    ]);
    triangles.push([base, base + 1, base + 2]);
    let meshes = [mesh(positions, triangles)];
    let bvh = TriangleBvh::build(&meshes);
    for eps in [0.0f32, 1e-7, 1e-6, 1e-4] {
        for dir in [Vec3::new(0.0, -0.01, -1.0), Vec3::new(-0.0, -0.001, -1.0)] {
            let ray = Ray::new(Vec3::new(1.0 - eps, 1.0, 0.0), dir);
            check_against_brute(&meshes, &bvh, &ray, 0.0, f32::INFINITY);
            let ray = Ray::new(Vec3::new(0.5, 1e-5 + eps, 0.0), -Vec3::Z);
            check_against_brute(&meshes, &bvh, &ray, 0.0, f32::INFINITY);
        }
    }
}

#[test]
fn instance_bvh_small_and_large_counts() {
    // A row of unit boxes along x; the ray crosses all of them.
    let k = INSTANCE_LINEAR_SCAN_MAX;
    for n in [1usize, 2, k, k + 1, 50] {
        let boxes: Vec<Aabb> = (0..n)
            .map(|i| {
                Aabb::new(
                    Vec3::new(i as f32 * 2.0, 0.0, 0.0),
                    Vec3::new(i as f32 * 2.0 + 1.0, 1.0, 1.0),
                )
            })
            .rev()
            .collect();
        let bvh = InstanceBvh::build(&boxes);
        let ray = Ray::new(Vec3::new(-1.0, 0.5, 0.5), Vec3::X * 2.0);
        let mut out = Vec::new();
        for via in 0..3 {
            match via {
                0 => bvh.overlaps(&ray, 0.0, f32::INFINITY, &mut out),
                1 => bvh.overlaps_bvh(&ray, 0.0, f32::INFINITY, &mut out),
                _ => bvh.overlaps_linear(&ray, 0.0, f32::INFINITY, &mut out),
            }
            assert_eq!(out.len(), n);
            for (k, &(t0, t1, i)) in out.iter().enumerate() {
                assert_eq!(i as usize, n - 1 - k);
                assert!(
                    (t0 - (0.5 + k as f32)).abs() < 1e-6 && (t1 - (1.0 + k as f32)).abs() < 1e-6
                );
            }
        }
        // Clipped to [t_min, t_max]: starting inside the first box.
        bvh.overlaps_bvh(&ray, 0.75, 1.25, &mut out);
        assert_eq!(out, vec![(0.75, 1.0, (n - 1) as u32)]);
        // Rays lying exactly in the boxes' face planes (zero direction components)
        // get whatever [`Aabb::intersect`] says, through the BVH too.
        let mut lin = Vec::new();
        for (y, z) in [(0.0, 0.5), (1.0, 0.5), (1.0, 1.0), (0.0, 0.0), (0.5, 1.0)] {
            let ray = Ray::new(Vec3::new(-1.0, y, z), Vec3::X * 2.0);
            bvh.overlaps_bvh(&ray, 0.0, f32::INFINITY, &mut out);
            bvh.overlaps_linear(&ray, 0.0, f32::INFINITY, &mut lin);
            assert_eq!(out, lin, "face ray {ray:?}");
        }
        // A box touched exactly at t_max overlaps over [t_max, t_max].
        if n > 1 {
            bvh.overlaps_bvh(&ray, 0.75, 1.5, &mut out);
            assert_eq!(
                out,
                vec![(0.75, 1.0, (n - 1) as u32), (1.5, 1.5, (n - 2) as u32)]
            );
        }
    }
}

/// `cargo test --release -p mdwt-accel -- --ignored --nocapture build_timing`
#[test]
#[ignore]
fn build_timing_100k_triangles() {
    let mut rng = Rng::new(1, 1);
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for i in 0..100_000u32 {
        let c = rand_vec(&mut rng, -10.0, 10.0);
        positions.extend([
            c,
            c + rand_vec(&mut rng, -0.2, 0.2),
            c + rand_vec(&mut rng, -0.2, 0.2),
        ]);
        triangles.push([3 * i, 3 * i + 1, 3 * i + 2]);
    }
    let meshes = [mesh(positions, triangles)];
    // Best of a few runs: the machine may be busy.
    let mut builds = Vec::new();
    let mut bvh = TriangleBvh::default();
    for _ in 0..5 {
        bvh = TriangleBvh::build(&meshes);
        builds.push(bvh.build_seconds());
    }
    builds.sort_by(f64::total_cmp);
    let rays: Vec<Ray> = (0..100_000).map(|_| random_ray(&mut rng, &[])).collect();
    let mut best_rate = 0.0f64;
    let mut hits = 0;
    for _ in 0..3 {
        let start = Instant::now();
        hits = rays
            .iter()
            .filter(|r| bvh.intersect(r, 0.0, f32::INFINITY).is_some())
            .count();
        best_rate = best_rate.max(rays.len() as f64 / start.elapsed().as_secs_f64());
    }
    println!(
        "100k triangles: build {:.1} ms (best of 5, median {:.1} ms, {} threads), \
         {:.2} Mrays/s single-threaded ({hits} of {} hit)",
        builds[0] * 1e3,
        builds[2] * 1e3,
        rayon::current_num_threads(),
        best_rate / 1e6,
        rays.len()
    );
}
