//! The one error type of mdwt-io. Every message starts with the file (or other origin)
//! it is about, so the CLI can print `error: {err}` as its one-line diagnostic.

use glam::UVec3;
use mdwt_core::{ScalarType, TfError, VolumeError};
use std::path::PathBuf;

/// `Result` with an [`IoError`].
pub type Result<T> = std::result::Result<T, IoError>;

/// Why a file could not be turned into a core type, or an image into a file.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The file is missing, unreadable or unwritable.
    #[error("{}: {source}", .path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },

    /// A raw file's length is not `X·Y·Z·bytes(type)`.
    #[error("{}: file is {actual} bytes but {} {scalar_type} needs {expected}",
            .path.display(), dims_text(*.dims))]
    SizeMismatch {
        /// The raw file.
        path: PathBuf,
        /// Its length.
        actual: u64,
        /// What the layout needs.
        expected: u64,
        /// The layout's dimensions.
        dims: UVec3,
        /// The layout's voxel type.
        scalar_type: ScalarType,
    },

    /// A voxel type name is not one of SPEC section 1.
    #[error("{origin}: unknown voxel type `{name}` (accepted: {})", type_names())]
    UnknownType {
        /// Where the name came from (a file or a flag).
        origin: String,
        /// The unknown name.
        name: String,
    },

    /// Neither the file name nor the options give the dimensions or the type.
    #[error("{}: no {missing} given, and the name does not carry the layout \
             `<name>_<X>x<Y>x<Z>_<type>.raw`; pass --dims X,Y,Z and --type T", .path.display())]
    MissingLayout {
        /// The raw file.
        path: PathBuf,
        /// What is missing: "dimensions", "voxel type" or both.
        missing: &'static str,
    },

    /// The dimensions are zero or their voxel count overflows.
    #[error("{}: {source}", .path.display())]
    BadDims {
        /// The raw file.
        path: PathBuf,
        /// What core's check found.
        source: VolumeError,
    },

    /// The voxel bytes do not fit in this machine's address space.
    #[error("{}: {} {scalar_type} needs more bytes than this machine can address",
            .path.display(), dims_text(*.dims))]
    Overflow {
        /// The raw file.
        path: PathBuf,
        /// The layout's dimensions.
        dims: UVec3,
        /// The layout's voxel type.
        scalar_type: ScalarType,
    },

    /// Loading would need more memory than the machine has available.
    #[error("{}: loading needs {needed} bytes but only {available} bytes of memory \
             are available", .path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Bytes the data needs.
        needed: u64,
        /// `MemAvailable` of `/proc/meminfo`.
        available: u64,
    },

    /// The channels of one volume have different dimensions.
    #[error("{}: channel is {} but {} is {}; all channels of a volume share dimensions",
            .path.display(), dims_text(*.dims), .first.display(), dims_text(*.first_dims))]
    ChannelDims {
        /// The offending channel's file.
        path: PathBuf,
        /// Its dimensions.
        dims: UVec3,
        /// The first channel's file.
        first: PathBuf,
        /// The first channel's dimensions.
        first_dims: UVec3,
    },

    /// Core refused to build a channel or volume (spacing, no channels, …).
    #[error("{origin}: {source}")]
    Volume {
        /// The file or volume concerned.
        origin: String,
        /// What core's check found.
        source: VolumeError,
    },

    /// JSON that does not parse, or does not have the shape of a transfer function.
    #[error("{origin}: {what}: {source}")]
    Json {
        /// The file (or scene location) of the JSON text.
        origin: String,
        /// "invalid JSON" or "not a transfer function".
        what: &'static str,
        /// 1-based line of the problem (0 when parsed from a JSON value, not text).
        line: usize,
        /// 1-based column of the problem (0 when unknown).
        column: usize,
        /// serde_json's message, which carries the position too.
        source: serde_json::Error,
    },

    /// A transfer function breaks a rule of SPEC section 2.
    #[error("{origin}: {source}")]
    Tf {
        /// Where the TF came from.
        origin: String,
        /// The broken rule.
        source: TfError,
    },

    /// A JSON array that is not a ParaView colour-map export mdwt understands.
    #[error("{origin}: not a ParaView colour-map export: {problem}")]
    ParaView {
        /// Where the JSON came from.
        origin: String,
        /// What is missing or malformed.
        problem: String,
    },

    /// A scene or volume description that is well-formed JSON but says something
    /// mdwt cannot use (no channels, a bad macrocell size, an unsupported URI, …).
    #[error("{origin}: {problem}")]
    Invalid {
        /// The describing file, or the place in it.
        origin: String,
        /// What is wrong.
        problem: String,
    },

    /// An error about a file a scene refers to (a raw file, a TF file), prefixed with
    /// the place in the scene that refers to it (`scene.gltf: node 2 'brain'`).
    #[error("{origin}: {source}")]
    InScene {
        /// The scene file and the node (or other object) in it.
        origin: String,
        /// The error about the referenced file.
        source: Box<IoError>,
    },

    /// A `--tf` argument that is neither a file nor a built-in colour map.
    #[error("{arg}: no such transfer-function file, and not a built-in colour map ({})",
            mdwt_core::colormap::NAMES.join(", "))]
    NoSuchTf {
        /// The argument.
        arg: String,
    },

    /// An image whose extension names no format mdwt writes.
    #[error("{}: unknown image format; accepted extensions are .png and .exr", .path.display())]
    ImageFormat {
        /// The image file.
        path: PathBuf,
    },

    /// An image whose contents cannot be written or were not what a reader expects
    /// (size mismatch, bad layer names, missing channels).
    #[error("{}: {problem}", .path.display())]
    ImageLayout {
        /// The image file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },

    /// The PNG encoder or decoder failed.
    #[error("{}: PNG: {source}", .path.display())]
    Png {
        /// The image file.
        path: PathBuf,
        /// The `image` crate's error.
        source: image::ImageError,
    },

    /// The EXR encoder or decoder failed.
    #[error("{}: EXR: {source}", .path.display())]
    Exr {
        /// The image file.
        path: PathBuf,
        /// The `exr` crate's error.
        source: exr::error::Error,
    },
}

impl IoError {
    /// A [`IoError::File`] for `path`.
    pub(crate) fn file(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::File {
            path: path.into(),
            source,
        }
    }
}

/// `e`, prefixed with `path` unless its message already starts with it (an error about
/// a data file a header refers to).
pub(crate) fn in_file(path: &std::path::Path, e: IoError) -> IoError {
    let origin = path.display().to_string();
    if e.to_string().starts_with(&origin) {
        e
    } else {
        IoError::InScene {
            origin,
            source: Box::new(e),
        }
    }
}

/// Dimensions as file names and users write them: `99x117x95`.
pub(crate) fn dims_text(d: UVec3) -> String {
    format!("{}x{}x{}", d.x, d.y, d.z)
}

/// The accepted voxel type names, `double64` included.
fn type_names() -> String {
    let mut names: Vec<&str> = ScalarType::ALL.iter().map(|t| t.name()).collect();
    names.push("double64");
    names.join(", ")
}
