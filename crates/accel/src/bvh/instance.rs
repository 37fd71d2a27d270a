//! [`InstanceBvh`]: the world boxes of the volume instances in a binary BVH, listing
//! every box a ray overlaps.

use super::node::{NodeRay, usable};
use super::{build_box, bvh_safe, padded};
use mdwt_core::{Aabb, Ray};
use obvhs::{
    BvhBuildParams,
    aabb::Aabb as ObAabb,
    bvh2::{Bvh2, reinsertion::ReinsertionOptimizer},
    faststack::FastStack,
    ploc::PlocBuilder,
};
use std::fmt;

/// Up to this many boxes, [`InstanceBvh::overlaps`] tests every box instead of
/// traversing the BVH: for a few dozen instances a linear scan is cheaper (measured
/// on random boxes: 57 vs 81 ns a ray for 16 boxes, 113 vs 123 for 32, 213 vs 186
/// for 64).
pub const INSTANCE_LINEAR_SCAN_MAX: usize = 32;

/// A BVH over the world boxes of volume instances, listing every box a ray overlaps.
///
/// Empty boxes ([`Aabb::is_empty`]) and boxes with a NaN coordinate are never
/// reported. Boxes reaching beyond `1e12` units (or infinite ones) are kept out of the
/// hierarchy and tested on every query.
#[derive(Clone)]
pub struct InstanceBvh {
    bvh: Bvh2,
    /// Valid boxes with their input index: the first `n_bvh` in BVH primitive order,
    /// then those kept out of the hierarchy (see `MAX_BVH_COORD`).
    boxes: Vec<(Aabb, u32)>,
    n_bvh: usize,
    /// Padded bounds of all valid boxes.
    bounds: Aabb,
    scale: f32,
    /// The number of boxes passed to `build`.
    len: usize,
}

impl Default for InstanceBvh {
    /// The BVH over no box.
    fn default() -> Self {
        InstanceBvh {
            bvh: Bvh2::default(),
            boxes: Vec::new(),
            n_bvh: 0,
            bounds: Aabb::EMPTY,
            scale: 0.0,
            len: 0,
        }
    }
}

impl fmt::Debug for InstanceBvh {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("InstanceBvh")
            .field("len", &self.len)
            .field("valid_boxes", &self.boxes.len())
            .field("nodes", &self.bvh.nodes.len())
            .field("bounds", &self.bounds)
            .finish()
    }
}

impl InstanceBvh {
    /// Builds the BVH over `bounds` (obvhs' PLOC builder and reinsertion); instance
    /// `i` is `bounds[i]`.
    pub fn build(bounds: &[Aabb]) -> Self {
        let (valid, extra): (Vec<_>, Vec<_>) = bounds
            .iter()
            .enumerate()
            .filter(|(_, b)| !b.is_empty() && !b.min.is_nan() && !b.max.is_nan())
            .map(|(i, b)| (*b, i as u32))
            .partition(|(b, _)| bvh_safe(b.min) && bvh_safe(b.max));
        let mut inst = InstanceBvh {
            len: bounds.len(),
            ..Default::default()
        };
        if !valid.is_empty() {
            let total = valid.iter().fold(Aabb::EMPTY, |acc, (b, _)| acc.union(b));
            (inst.bounds, inst.scale) = padded(total);
            let aabbs: Vec<ObAabb> = valid
                .iter()
                .enumerate()
                .map(|(k, (b, _))| build_box(b.min.into(), b.max.into(), k as u32, inst.scale))
                .collect();
            let params = BvhBuildParams::medium_build();
            inst.bvh = PlocBuilder::with_capacity(aabbs.len()).build(
                params.ploc_search_distance,
                &aabbs,
                (0..aabbs.len() as u32).collect(),
                params.sort_precision,
                params.search_depth_threshold,
            );
            ReinsertionOptimizer::default().run(
                &mut inst.bvh,
                params.reinsertion_batch_ratio,
                None,
            );
            // Leaves hold one box each and index `primitive_indices`; store the boxes
            // in that order.
            inst.boxes = inst
                .bvh
                .primitive_indices
                .iter()
                .map(|&i| valid[i as usize])
                .collect();
        }
        inst.n_bvh = inst.boxes.len();
        inst.boxes.extend(extra);
        inst
    }

    /// The number of boxes the BVH was built from (valid or not).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no box can ever be reported (there is none, or none is valid).
    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// Clears `out` and fills it with `(t_enter, t_exit, instance)` for every box the
    /// ray overlaps within `[t_min, t_max]` (the interval is clipped to it, as
    /// [`Aabb::intersect`] does), sorted by `t_enter` (ties by instance index).
    /// `out` is reused, so nothing allocates once it has grown. With at most
    /// [`INSTANCE_LINEAR_SCAN_MAX`] boxes every box is tested directly; otherwise the
    /// BVH is traversed. Same ray conventions as [`TriangleBvh::intersect`](super::TriangleBvh::intersect).
    pub fn overlaps(&self, ray: &Ray, t_min: f32, t_max: f32, out: &mut Vec<(f32, f32, u32)>) {
        if self.boxes.len() <= INSTANCE_LINEAR_SCAN_MAX {
            self.overlaps_linear(ray, t_min, t_max, out);
        } else {
            self.overlaps_bvh(ray, t_min, t_max, out);
        }
    }

    /// [`InstanceBvh::overlaps`] by testing every box.
    pub(super) fn overlaps_linear(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        out: &mut Vec<(f32, f32, u32)>,
    ) {
        out.clear();
        if !usable(ray, t_min, t_max) {
            return;
        }
        for (b, i) in &self.boxes {
            if let Some((t0, t1)) = b.intersect(ray, t_min, t_max) {
                out.push((t0, t1, *i));
            }
        }
        sort_overlaps(out);
    }

    /// [`InstanceBvh::overlaps`] by traversing the BVH.
    pub(super) fn overlaps_bvh(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        out: &mut Vec<(f32, f32, u32)>,
    ) {
        out.clear();
        if !usable(ray, t_min, t_max) {
            return;
        }
        for (b, i) in &self.boxes[self.n_bvh..] {
            if let Some((t0, t1)) = b.intersect(ray, t_min, t_max) {
                out.push((t0, t1, *i));
            }
        }
        let node_ray = if self.n_bvh > 0 {
            NodeRay::new(&self.bounds, self.scale, ray, t_min, t_max)
        } else {
            None
        };
        let Some(nr) = node_ray else {
            sort_overlaps(out);
            return;
        };
        let nodes = &self.bvh.nodes;
        // Each pop pushes at most two children: at most depth + 1 entries.
        obvhs::fast_stack!(u32, (96, 192), self.bvh.max_depth + 2, stack, {
            stack.push(0);
            while let Some(index) = stack.pop() {
                let node = &nodes[index as usize];
                let aabb = node.aabb();
                if !nr.hits_box(aabb.min, aabb.max, nr.s_max) {
                    continue;
                }
                if node.is_leaf() {
                    for id in node.first_index..node.first_index + node.prim_count {
                        let (b, i) = &self.boxes[id as usize];
                        if let Some((t0, t1)) = b.intersect(ray, t_min, t_max) {
                            out.push((t0, t1, *i));
                        }
                    }
                    continue;
                }
                stack.push(node.first_index);
                stack.push(node.first_index + 1);
            }
        });
        sort_overlaps(out);
    }
}

fn sort_overlaps(out: &mut [(f32, f32, u32)]) {
    out.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.2.cmp(&b.2)));
}
