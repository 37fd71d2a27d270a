//! `mdwt-io` turns files into core types and images into files. It sits above
//! `mdwt-core`, whose types it produces, beside `mdwt-accel` (neither depends on the
//! other) and below the front ends (the `mdwt` command, `mdwt-bench`), which use it to
//! load scenes and write images. `mdwt-accel` and `mdwt-integrator` never touch a file
//! format: a host that builds its scene in memory renders without this crate.
//!
//! - [`volume_file`]: every volume file format (SPEC section 7), picked by content and
//!   extension, loaded as channels with their placement: [`raw`] voxel files with the
//!   layout in the name or given explicitly (SPEC section 1), [`nifti`], [`nrrd`],
//!   [`vtk`] image data and [`tiff_stack`]s. Headers are checked before anything is
//!   allocated; [`decode`] fills buffers of exactly the promised size (bombs and short
//!   payloads are errors), and [`source`] memory-maps voxels that can be used in place.
//!   [`volume_file::open_volume_file`] opens the same files without reading their
//!   voxels where they are stored uncompressed at a known offset (raw, `.nii`,
//!   `.hdr`/`.img`, NRRD `encoding: raw`), and [`rows`] reads parts of them by offset,
//!   converted as the whole-file load converts them (a distributed render's bricks).
//! - [`tf_file`]: transfer functions from native JSON, ParaView exports or built-in
//!   colour-map names (SPEC section 2), returned with warnings as [`TfLoad`].
//! - [`manifest`]: the volume description object of SPEC section 3 (`MDWT_volume`),
//!   on its own as a `volume.json` manifest, with a cache that loads each file once.
//! - [`gltf_scene`]: glTF 2.0 scenes (`.gltf`, `.glb`; SPEC section 3): `MDWT_volume`
//!   instances, triangle meshes with base colour textures, the camera,
//!   `KHR_lights_punctual` lights and the `extras.mdwt` render settings, returned with
//!   warnings as [`LoadedScene`].
//! - [`png_file`], [`exr_file`], [`image_file`]: image output (SPEC section 6: PNG with
//!   straight alpha, EXR premultiplied) and reading back for tests and benchmarks.
//!
//! Every failure is an [`IoError`] whose message begins with the file it is about.

#![warn(missing_docs)]

pub mod decode;
pub mod error;
pub mod exr_file;
pub mod gltf_scene;
pub mod image_file;
pub mod manifest;
pub mod nifti;
pub mod nrrd;
pub mod png_file;
pub mod raw;
pub mod rows;
pub mod source;
pub mod tf_file;
pub mod tiff_stack;
pub mod volume_file;
pub mod vtk;

pub use error::{IoError, Result};
pub use exr_file::{read_exr_rgba, write_exr};
pub use gltf_scene::{LoadedScene, load_gltf_from_slice, load_gltf_scene};
pub use image_file::write_image;
pub use png_file::{read_png, write_png};
pub use raw::{
    RawLayout, RawOptions, load_raw_channel, load_raw_from_slice, load_raw_volume, parse_raw_name,
    parse_scalar_type, write_raw,
};
pub use rows::{FileRows, StoredVoxels};
pub use tf_file::{TfLoad, load_tf, parse_tf_json, tf_from_arg, tf_from_value, tf_to_json};
pub use volume_file::{VolumeFile, load_volume_file};
