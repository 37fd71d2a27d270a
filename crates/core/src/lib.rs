//! `mdwt-core` is the bottom layer of mdwt: the vocabulary every other crate speaks.
//!
//! It holds math on [`glam`] ([`Aabb`], [`Ray`]), the pinhole [`Camera`] of SPEC
//! section 5, [`TransferFunction`]s with their baked form [`BakedTf`] (SPEC section 2),
//! structured multi-channel [`Volume`]s with trilinear sampling exactly as SPEC
//! section 1 defines it, the deterministic per-sample [`Rng`], float RGBA [`Image`]s,
//! and the in-memory [`Scene`] description that loaders (`mdwt-io`) produce and the
//! renderer (`mdwt-integrator`) consumes. It depends on nothing of ours.

#![warn(missing_docs)]

pub mod camera;
pub mod colormap;
pub mod demo;
pub mod image;
pub mod light;
pub mod math;
pub mod memory;
pub mod mesh;
pub mod rng;
pub mod scene;
pub mod tf;
pub mod volume;

pub use camera::{Camera, Projection};
pub use image::Image;
pub use light::{Exposure, Light};
pub use math::{Aabb, Ray};
pub use mesh::{Material, Mesh, Texture};
pub use rng::Rng;
pub use scene::{Scene, VolumeInstance};
pub use tf::{BakedTf, Shading, TfError, TransferFunction};
pub use volume::{Channel, ScalarType, Stencil, ValueRange, Volume, VolumeError, VoxelData};

/// Re-export of the math crate, so hosts use the same `glam` version as mdwt.
pub use glam;
