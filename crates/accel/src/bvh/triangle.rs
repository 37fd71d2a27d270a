//! [`TriangleBvh`]: every triangle of every mesh in obvhs' compressed wide BVH8, for
//! nearest-hit and any-hit queries.

use super::node::NodeRay;
use super::{build_box, bvh_safe, padded};
use glam::{UVec2, Vec3, Vec3A};
use mdwt_core::{Aabb, Mesh, Ray};
use obvhs::{
    BvhBuildParams,
    aabb::Aabb as ObAabb,
    bvh2::reinsertion::ReinsertionOptimizer,
    cwbvh::{CwBvh, bvh2_to_cwbvh::bvh2_to_cwbvh},
    ploc::PlocBuilder,
};
use rayon::prelude::*;
use std::fmt;
use std::time::{Duration, Instant};

/// The nearest intersection of a ray with a triangle of a [`TriangleBvh`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit {
    /// Ray parameter of the hit (`origin + t·dir`, in the ray's own parameter).
    pub t: f32,
    /// Index of the mesh in the slice the BVH was built from.
    pub mesh: usize,
    /// Index of the triangle within that mesh's `triangles`.
    pub triangle: usize,
    /// Barycentric weight of the triangle's vertex 1 (Möller–Trumbore `u`).
    pub u: f32,
    /// Barycentric weight of the triangle's vertex 2 (Möller–Trumbore `v`); vertex 0
    /// weighs `1 − u − v`.
    pub v: f32,
}

/// A triangle stored for intersection: a vertex and the two edges from it.
#[derive(Clone, Copy, Debug)]
struct Tri {
    v0: Vec3A,
    e1: Vec3A,
    e2: Vec3A,
}

impl Tri {
    fn new(a: Vec3, b: Vec3, c: Vec3) -> Self {
        Tri {
            v0: a.into(),
            e1: (b - a).into(),
            e2: (c - a).into(),
        }
    }

    /// Two-sided Möller–Trumbore: `(t, u, v)` when the ray `o + t·d` crosses the
    /// triangle with `t ∈ [t_min, t_max]`. Degenerate triangles (zero determinant)
    /// and NaNs miss.
    #[inline(always)]
    fn intersect(&self, o: Vec3A, d: Vec3A, t_min: f32, t_max: f32) -> Option<(f32, f32, f32)> {
        let p = d.cross(self.e2);
        let det = self.e1.dot(p);
        if det == 0.0 {
            return None;
        }
        let inv_det = 1.0 / det;
        let s = o - self.v0;
        let u = s.dot(p) * inv_det;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = s.cross(self.e1);
        let v = d.dot(q) * inv_det;
        if !(v >= 0.0 && u + v <= 1.0) {
            return None;
        }
        let t = self.e2.dot(q) * inv_det;
        (t >= t_min && t <= t_max).then_some((t, u, v))
    }
}

/// A BVH over all triangles of a set of meshes (world space), for nearest-hit and
/// occlusion queries. Triangles are two-sided.
///
/// Triangles with an out-of-range vertex index, a non-finite vertex, or vertex 0
/// repeated (which Möller–Trumbore can never hit) are left out; other degenerate
/// (zero-area) triangles are kept and simply (almost) never hit. Triangles reaching
/// beyond `1e12` units are kept out of the hierarchy and tested on every query.
#[derive(Clone)]
pub struct TriangleBvh {
    bvh: CwBvh,
    /// The first `n_bvh` triangles in BVH primitive order, then those kept out of the
    /// hierarchy (see `MAX_BVH_COORD`).
    tris: Vec<Tri>,
    pub(super) n_bvh: usize,
    /// `(mesh, triangle)` of each entry of `tris`.
    ids: Vec<[u32; 2]>,
    /// Padded bounds of all triangles.
    bounds: Aabb,
    scale: f32,
    build_time: Duration,
}

impl Default for TriangleBvh {
    /// The empty BVH.
    fn default() -> Self {
        TriangleBvh {
            bvh: CwBvh::default(),
            tris: Vec::new(),
            n_bvh: 0,
            ids: Vec::new(),
            bounds: Aabb::EMPTY,
            scale: 0.0,
            build_time: Duration::ZERO,
        }
    }
}

impl fmt::Debug for TriangleBvh {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TriangleBvh")
            .field("triangles", &self.tris.len())
            .field("outside_hierarchy", &(self.tris.len() - self.n_bvh))
            .field("nodes", &self.bvh.nodes.len())
            .field("bounds", &self.bounds)
            .field("build_time", &self.build_time)
            .finish()
    }
}

impl TriangleBvh {
    /// Builds the BVH over every triangle of `meshes` (in parallel: gathering with
    /// rayon, then obvhs' PLOC builder, parallel reinsertion and CWBVH conversion).
    pub fn build(meshes: &[Mesh]) -> Self {
        let start = Instant::now();
        // (bounds min, bounds max, triangle for intersection, (mesh, triangle)).
        let mut prims: Vec<(Vec3A, Vec3A, Tri, [u32; 2])> = Vec::new();
        for (mi, mesh) in meshes.iter().enumerate() {
            let positions = &mesh.positions;
            prims.par_extend(
                mesh.triangles
                    .par_iter()
                    .enumerate()
                    .filter_map(|(ti, idx)| {
                        let [a, b, c] = idx.map(|i| positions.get(i as usize).copied());
                        let (a, b, c) = (a?, b?, c?);
                        // Non-finite ones cannot be hit sensibly; with a repeated
                        // vertex 0 an edge is exactly zero, so Möller–Trumbore's
                        // determinant is exactly zero for every ray.
                        if !(a.is_finite() && b.is_finite() && c.is_finite()) || a == b || a == c {
                            return None;
                        }
                        let (min, max) = (a.min(b).min(c).into(), a.max(b).max(c).into());
                        Some((min, max, Tri::new(a, b, c), [mi as u32, ti as u32]))
                    }),
            );
        }
        let (prims, extra): (Vec<_>, Vec<_>) = prims
            .into_par_iter()
            .partition(|(min, max, ..)| bvh_safe((*min).into()) && bvh_safe((*max).into()));
        let mut bvh = CwBvh::default();
        let mut bounds = Aabb::EMPTY;
        let mut scale = 0.0;
        if !prims.is_empty() {
            let b = prims
                .par_iter()
                .map(|(min, max, ..)| Aabb::new((*min).into(), (*max).into()))
                .reduce(|| Aabb::EMPTY, |a, b| a.union(&b));
            (bounds, scale) = padded(b);
            let boxes: Vec<ObAabb> = prims
                .par_iter()
                .enumerate()
                .map(|(i, (min, max, ..))| build_box(*min, *max, i as u32, scale))
                .collect();
            let params = BvhBuildParams::medium_build();
            let mut bvh2 = PlocBuilder::with_capacity(boxes.len()).build(
                params.ploc_search_distance,
                &boxes,
                (0..boxes.len() as u32).collect(),
                params.sort_precision,
                params.search_depth_threshold,
            );
            drop(boxes);
            ReinsertionOptimizer::default().run(&mut bvh2, params.reinsertion_batch_ratio, None);
            // CWBVH leaves hold at most 3 primitives.
            bvh = bvh2_to_cwbvh(&bvh2, 3, true, false);
        }

        // Store the triangles in BVH order so traversal indexes them directly.
        let (mut tris, mut ids): (Vec<Tri>, Vec<[u32; 2]>) = bvh
            .primitive_indices
            .par_iter()
            .map(|&i| {
                let p = &prims[i as usize];
                (p.2, p.3)
            })
            .unzip();
        let n_bvh = tris.len();
        tris.extend(extra.iter().map(|p| p.2));
        ids.extend(extra.iter().map(|p| p.3));
        TriangleBvh {
            bvh,
            tris,
            n_bvh,
            ids,
            bounds,
            scale,
            build_time: start.elapsed(),
        }
    }

    /// Whether the BVH holds no triangle (every query misses).
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// The number of triangles indexed.
    pub fn num_triangles(&self) -> usize {
        self.tris.len()
    }

    /// Wall-clock seconds [`TriangleBvh::build`] took.
    pub fn build_seconds(&self) -> f64 {
        self.build_time.as_secs_f64()
    }

    /// Bounds (slightly padded) of the indexed triangles, leaving out any reaching
    /// beyond `1e12` units; [`Aabb::EMPTY`] when there are none.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// The nearest triangle the ray hits with `t ∈ [t_min, t_max]`, if any. Works for
    /// unnormalised directions (`t` is the ray's parameter); a zero or non-finite
    /// direction, a non-finite origin or `t_min > t_max` hits nothing.
    pub fn intersect(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<SurfaceHit> {
        if self.is_empty() {
            return None;
        }
        let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
        let mut best_t = t_max;
        let mut best: Option<(f32, f32, f32, usize)> = None;
        let node_ray = if self.n_bvh > 0 {
            NodeRay::new(&self.bounds, self.scale, ray, t_min, t_max)
        } else {
            None
        };
        if let Some(nr) = node_ray {
            let mut s_max = nr.s_max;
            let mut state = self.bvh.new_traversal(nr.dir);
            let mut node;
            obvhs::traverse!(
                self.bvh,
                node,
                state,
                nr.hit_children(node, s_max, state.oct_inv4),
                {
                    let id = state.primitive_id as usize;
                    if let Some((t, u, v)) = self.tris[id].intersect(o, d, t_min, best_t) {
                        best_t = t;
                        best = Some((t, u, v, id));
                        s_max = s_max.min(nr.local(t));
                    }
                }
            );
        }
        for (id, tri) in self.tris.iter().enumerate().skip(self.n_bvh) {
            if let Some((t, u, v)) = tri.intersect(o, d, t_min, best_t) {
                best_t = t;
                best = Some((t, u, v, id));
            }
        }
        best.map(|(t, u, v, id)| {
            let [mesh, triangle] = self.ids[id];
            SurfaceHit {
                t,
                mesh: mesh as usize,
                triangle: triangle as usize,
                u,
                v,
            }
        })
    }

    /// Whether the ray hits any triangle with `t ∈ [t_min, t_max]` (stops at the first
    /// one found). Same conventions as [`TriangleBvh::intersect`].
    pub fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        if self.is_empty() {
            return false;
        }
        let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
        let outside = &self.tris[self.n_bvh..];
        if outside
            .iter()
            .any(|tri| tri.intersect(o, d, t_min, t_max).is_some())
        {
            return true;
        }
        if self.n_bvh == 0 {
            return false;
        }
        let Some(nr) = NodeRay::new(&self.bounds, self.scale, ray, t_min, t_max) else {
            return false;
        };
        let mut state = self.bvh.new_traversal(nr.dir);
        let mut node;
        let mut hit = false;
        'trace: {
            obvhs::traverse!(
                self.bvh,
                node,
                state,
                nr.hit_children(node, nr.s_max, state.oct_inv4),
                {
                    let id = state.primitive_id as usize;
                    if self.tris[id].intersect(o, d, t_min, t_max).is_some() {
                        hit = true;
                        break 'trace;
                    }
                }
            );
        }
        hit
    }
}
