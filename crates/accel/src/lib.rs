//! `mdwt-accel` is the acceleration layer of mdwt, above `mdwt-core` and below the
//! integrator: the data structures that let trackers skip space and bound densities.
//!
//! - [`MacrocellGrid`]: per-macrocell, per-channel value ranges of a volume, built once
//!   (in parallel) with the one-voxel apron trilinear stencils need.
//! - [`MajorantGrid`]: per-channel, summed and max extinction majorants per macrocell,
//!   recomputed from the cached ranges whenever a transfer function changes.
//! - [`FineMajorants`]: majorants of small cells looked up at a point, the second
//!   level that lets trackers step the coarse grid and still reject most null
//!   collisions without evaluating a density.
//! - [`sizing`]: the macrocell size a volume gets when nobody chooses one, from a
//!   cost model of steps against tentative collisions on the fine value ranges.
//! - [`Dda`]: the traversal of a ray through the macrocell grid, yielding
//!   [`Segment`]s `(cell, t0, t1)` in ray order. The integrator's medium turns these
//!   into majorant segments `(t0, t1, majorants)` for its trackers, which never see a
//!   cell index. [`DdaPacket`] steps eight of them at once, without branches.
//! - [`TriangleBvh`] and [`InstanceBvh`]: bounding volume hierarchies (built in
//!   parallel on the `obvhs` crate, which stays private to this crate) over all mesh
//!   triangles, for nearest [`SurfaceHit`]s and shadow-ray occlusion, and over the
//!   world boxes of volume instances, for the sorted list of instances a ray overlaps.

#![warn(missing_docs)]

pub mod bvh;
pub mod dda;
pub mod fine;
pub mod macrocell;
pub mod majorant;
pub mod sizing;

pub use bvh::{INSTANCE_LINEAR_SCAN_MAX, InstanceBvh, SurfaceHit, TriangleBvh};
pub use dda::packet::{DdaPacket, PacketSegments};
pub use dda::{Dda, Segment};
pub use fine::FineMajorants;
pub use macrocell::{GridError, MacrocellGrid};
pub use majorant::MajorantGrid;
