//! Bounding volume hierarchies over the scene's surfaces and volume instances, built
//! on the [`obvhs`] crate and wrapped so that nothing above `mdwt-accel` sees it.
//!
//! - [`TriangleBvh`]: every triangle of every [`Mesh`](mdwt_core::Mesh), in a
//!   compressed wide BVH8 (obvhs' CWBVH, converted from a PLOC-built binary BVH
//!   refined by parallel reinsertion). Answers nearest-hit
//!   ([`TriangleBvh::intersect`]) and any-hit ([`TriangleBvh::occluded`]) queries with
//!   two-sided Möller–Trumbore tests.
//! - [`InstanceBvh`]: the world boxes of the volume instances, in a binary BVH
//!   (obvhs' PLOC builder), listing every box a ray overlaps with its parameter
//!   interval ([`InstanceBvh::overlaps`]).
//!
//! Both take core [`Ray`](mdwt_core::Ray)s whose direction need not be unit length:
//! every `t` in and out is in the ray's own parameter, `r(t) = origin + t·dir`.
//!
//! # Traversal
//!
//! The hierarchies are obvhs', and so is the CWBVH traversal loop (its `traverse!`
//! macro), but the node tests are ours (`NodeRay`), because obvhs' own would lose
//! hits: its wide-node test ignores the ray's `tmin` and drops every child box the ray
//! leaves before a fixed `t = 1e-4`, and with a zero (or tiny) direction component
//! no finite reciprocal keeps a ray lying exactly in a box's upper face plane inside
//! that box (`Ray::new` even flips the sign of `-0.0` components). So a query ray is
//! clipped to the hierarchy's bounds, restarted a little before the clipped start
//! along its unit direction, and tested against node boxes with both faces included,
//! axes it is parallel to as plain slab-containment tests. Node tests only cull; the
//! primitives (triangles, or boxes with [`Aabb::intersect`]) are always tested
//! against the caller's ray and interval, so results match a brute-force loop.
//!
//! # Files
//!
//! `triangle.rs` holds [`TriangleBvh`], `instance.rs` [`InstanceBvh`], `node.rs` the
//! conservative node tests both traverse with, and this file the build-time helpers
//! they share; `tests.rs` checks both against brute-force loops.

mod instance;
mod node;
mod triangle;

#[cfg(test)]
mod tests;

pub use instance::{INSTANCE_LINEAR_SCAN_MAX, InstanceBvh};
pub use triangle::{SurfaceHit, TriangleBvh};

use glam::{Vec3, Vec3A};
use mdwt_core::Aabb;
use obvhs::aabb::Aabb as ObAabb;

/// Primitives with a coordinate beyond this magnitude are kept out of the hierarchies
/// and tested one by one on every query: obvhs' surface-area costs overflow for
/// scenes near `1e19` units across (which breaks its CWBVH conversion).
const MAX_BVH_COORD: f32 = 1e12;

fn bvh_safe(v: Vec3) -> bool {
    v.abs().max_element() <= MAX_BVH_COORD
}

/// The box handed to obvhs' builder for primitive `i`: `[min, max]` grown outwards by
/// a tiny, pseudo-random amount per face. obvhs' PLOC pairs each cluster with the
/// neighbour whose union has the least area and breaks exact ties badly: many equal
/// boxes, or equal boxes evenly spaced in a row, merge one pair per pass, which takes
/// quadratic time and (for equal boxes) builds a linear chain too deep to traverse or
/// convert. Growing every box by a different few parts in a million (at least a few
/// ulps of its coordinates) makes such ties vanish; a grown box still bounds its
/// primitive, so traversal stays conservative.
fn build_box(min: Vec3A, max: Vec3A, i: u32, scale: f32) -> ObAabb {
    // SplitMix64 of the index: six 10-bit fractions in [0.5, 1).
    let mut z = (i as u64).wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    let f = |k: u32| 0.5 + ((z >> (10 * k)) & 0x3ff) as f32 / 2048.0;
    let size = (max - min).max_element();
    let magnitude = min.abs().max(max.abs()).max_element();
    let eps = 1e-5 * size + 2.5e-7 * magnitude + 1e-9 * scale;
    ObAabb::new(
        min - Vec3A::new(f(0), f(1), f(2)) * eps,
        max + Vec3A::new(f(3), f(4), f(5)) * eps,
    )
}

/// `bounds` padded by a small relative margin, and the magnitude of its coordinates.
fn padded(bounds: Aabb) -> (Aabb, f32) {
    let scale = bounds.min.abs().max(bounds.max.abs()).max_element();
    let pad = Vec3::splat(1e-5 * scale + 1e-6);
    (Aabb::new(bounds.min - pad, bounds.max + pad), scale)
}
