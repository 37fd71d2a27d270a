//! The conservative node tests of the hierarchies (see the module docs of
//! [`bvh`](super)): a query ray clipped to the hierarchy's bounds, restarted a little
//! before its clipped start, tested against node boxes with both faces included.

use glam::{BVec3A, BVec4A, Vec3, Vec3A, Vec4};
use mdwt_core::{Aabb, Ray};
use obvhs::cwbvh::node::{CwBvhNode, extract_byte64};

/// The per-query constants of the conservative node tests (see the module docs): a
/// traversal ray that starts `delta` (world units) before `ray.at(t0)` and runs along
/// the unit direction, where `[t0, t1]` is the query interval clipped to the
/// hierarchy's bounds. Its parameter `s` is a distance from that start.
pub(super) struct NodeRay {
    origin: Vec3A,
    /// Unit direction; axes treated as parallel hold `+0`.
    pub(super) dir: Vec3A,
    /// `1 / dir` on the other axes, `0` on parallel ones.
    inv: Vec3A,
    /// All-true lanes on parallel axes.
    parallel: BVec3A,
    /// `origin ∓ drift` on parallel axes, `∓∞` on the others: a box overlaps the ray
    /// only if it reaches into `[par_lo, par_hi]` on every axis.
    par_lo: Vec3A,
    par_hi: Vec3A,
    /// Traversal parameter of `t1`, padded.
    pub(super) s_max: f32,
    t0: f32,
    len: f32,
    delta: f32,
}

/// Whether a query can hit anything at all: finite origin and direction, a non-zero
/// direction and `t_min <= t_max` (neither NaN).
pub(super) fn usable(ray: &Ray, t_min: f32, t_max: f32) -> bool {
    t_min <= t_max && ray.origin.is_finite() && ray.dir.is_finite() && ray.dir != Vec3::ZERO
}

/// A unit direction component below this magnitude is treated as zero (parallel).
const TINY_DIR: f32 = 1e-20;

impl NodeRay {
    /// `None` when the query cannot hit anything in `bounds` (or the ray is unusable:
    /// non-finite, zero direction, `t_min > t_max` or a NaN bound).
    pub(super) fn new(
        bounds: &Aabb,
        scale: f32,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
    ) -> Option<NodeRay> {
        if !usable(ray, t_min, t_max) {
            return None;
        }
        let len = ray.dir.length();
        if !(len > 0.0 && len.is_finite()) {
            return None;
        }
        let (t0, t1) = bounds.intersect(ray, t_min, t_max)?;
        if !(t0.is_finite() && t1.is_finite()) {
            return None;
        }
        let n = Vec3A::from(ray.dir / len);
        let start = Vec3A::from(ray.at(t0));
        // Covers the rounding of the shifted origin and of slab tests at the scene's
        // magnitude.
        let delta = 4.0e-6 * scale.max(start.abs().max_element()) + 1e-30;
        let origin = start - n * delta;
        let s_max = (t1 - t0) * len + 2.0 * delta;
        let parallel = n.abs().cmplt(Vec3A::splat(TINY_DIR));
        let dir = Vec3A::select(parallel, Vec3A::ZERO, n);
        let inv = Vec3A::select(parallel, Vec3A::ZERO, n.recip());
        // How far the true ray can stray on a parallel axis over the interval.
        let drift = Vec3A::splat(TINY_DIR * (s_max + delta));
        let par_lo = Vec3A::select(parallel, origin - drift, Vec3A::NEG_INFINITY);
        let par_hi = Vec3A::select(parallel, origin + drift, Vec3A::INFINITY);
        Some(NodeRay {
            origin,
            dir,
            inv,
            parallel,
            par_lo,
            par_hi,
            s_max,
            t0,
            len,
            delta,
        })
    }

    /// The traversal parameter of the caller's `t`, padded so that culling against it
    /// stays conservative.
    #[inline(always)]
    pub(super) fn local(&self, t: f32) -> f32 {
        (t - self.t0) * self.len + 2.0 * self.delta
    }

    /// Whether the box `[min, max]` overlaps the traversal ray for `s ∈ [0, s_max]`,
    /// boundaries included.
    #[inline(always)]
    pub(super) fn hits_box(&self, min: Vec3A, max: Vec3A, s_max: f32) -> bool {
        if !(min.cmple(self.par_hi).all() && max.cmpge(self.par_lo).all()) {
            return false;
        }
        let ta = (min - self.origin) * self.inv;
        let tb = (max - self.origin) * self.inv;
        let lo = Vec3A::select(self.parallel, Vec3A::NEG_INFINITY, ta.min(tb));
        let hi = Vec3A::select(self.parallel, Vec3A::INFINITY, ta.max(tb));
        lo.max_element().max(0.0) <= hi.min_element().min(s_max)
    }

    /// The hit mask of the children of a CWBVH node overlapping the traversal ray for
    /// `s ∈ [0, s_max]`, in the layout obvhs' `traverse!` expects (as
    /// `CwBvhNode::intersect_ray` makes it, without its `1e-4` near clamp and with
    /// parallel axes tested as slabs).
    #[inline(always)]
    pub(super) fn hit_children(&self, node: &CwBvhNode, s_max: f32, oct_inv4: u32) -> u32 {
        let ext = node.compute_extent();
        let p = Vec3A::from(node.p);
        let adj_inv = ext * self.inv;
        let adj_origin = (p - self.origin) * self.inv;
        let planes = [
            (&node.child_min_x, &node.child_max_x),
            (&node.child_min_y, &node.child_max_y),
            (&node.child_min_z, &node.child_max_z),
        ];
        let quad = |q: &[u8; 8], i: usize| {
            Vec4::new(
                q[4 * i] as f32,
                q[4 * i + 1] as f32,
                q[4 * i + 2] as f32,
                q[4 * i + 3] as f32,
            )
        };
        let parallel = self.parallel.bitmask();
        let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
        let mut hit_mask = 0u32;
        for i in 0..2 {
            let mut t_lo = Vec4::ZERO;
            let mut t_hi = Vec4::splat(s_max);
            let mut inside = BVec4A::splat(true);
            for (axis, (qmin, qmax)) in planes.iter().enumerate() {
                let (lo, hi) = (quad(qmin, i), quad(qmax, i));
                if parallel & (1 << axis) != 0 {
                    let lo_w = lo * ext[axis] + Vec4::splat(p[axis]);
                    let hi_w = hi * ext[axis] + Vec4::splat(p[axis]);
                    inside &= lo_w.cmple(Vec4::splat(self.par_hi[axis]))
                        & hi_w.cmpge(Vec4::splat(self.par_lo[axis]));
                } else {
                    let (near, far) = if self.dir[axis] < 0.0 {
                        (hi, lo)
                    } else {
                        (lo, hi)
                    };
                    let (a, b) = (Vec4::splat(adj_inv[axis]), Vec4::splat(adj_origin[axis]));
                    t_lo = t_lo.max(near * a + b);
                    t_hi = t_hi.min(far * a + b);
                }
            }
            let mask = (t_lo.cmple(t_hi) & inside).bitmask();
            for j in 0..4 {
                if mask & (1 << j) != 0 {
                    let child = 4 * i + j;
                    let child_bits = extract_byte64(child_bits8, child);
                    let bit_index = extract_byte64(bit_index8, child);
                    hit_mask |= child_bits << bit_index;
                }
            }
        }
        hit_mask
    }
}
