//! VTK image data: the XML format (`.vti`, [`xml`]) and the legacy format's
//! `STRUCTURED_POINTS` (`.vtk`, [`legacy`]), read by our own code.
//!
//! Why not `vtkio`: its only release line for current Rust is a release candidate,
//! it parses every array into its own buffers (a copy of each volume, more for
//! conversions), and it has no LZ4 without C. The image-data subset is small: a
//! handful of XML elements, or a few text lines, over payloads `decode` already reads.
//!
//! # Placement
//!
//! VTK puts point `n` of an image at `origin + D · (spacing ⊙ n)`, with `D` the
//! `Direction` matrix (identity in legacy files) and `n` counted from the extent's
//! start. Point data are samples at those points: voxel centres, so mdwt's volume
//! gets the frame `(D, origin + D·(spacing ⊙ extent_start))` and the −½-voxel shift of
//! [`volume_file`](crate::volume_file) puts its voxel centres on the points. Cell data
//! have one value per cell, `(X−1) × (Y−1) × (Z−1)` of them (an axis one point thick
//! keeps one cell), centred half a spacing further on: their volume's box is exactly
//! the image's cells. Point and cell data of one file are therefore two grids; the
//! channels of one render share one (SPEC section 7), so a file with both needs
//! `"array"` in a manifest to pick one side.
//!
//! Every array is read, in file order (point data first); an array of `N` components
//! gives `N` channels. 64-bit integers become `float64`; string and bit arrays are
//! skipped with a warning.

pub mod legacy;
pub mod xml;

use crate::volume_file::{
    ChannelLayout, Frame, Placement, VolumeFile, VolumeFileLayout, VolumeFormat,
};
use glam::{Mat3, UVec3, Vec3};
use std::path::Path;

/// What a reader's walk over a file gives: the file loaded, or (asked for layouts, of
/// a file whose arrays can all stay in it) the warnings of a file whose arrays were
/// left there.
pub(crate) enum Parsed {
    Loaded(VolumeFile),
    Opened { warnings: Vec<String> },
}

impl Parsed {
    /// The file opened by offset: the `layouts` the walk noted, or, for a file it
    /// loaded, the file loaded whole with the reason `why` gives.
    pub(crate) fn into_layout(
        self,
        path: &Path,
        format: VolumeFormat,
        layouts: Vec<ChannelLayout>,
        why: impl FnOnce(&VolumeFile) -> String,
    ) -> VolumeFileLayout {
        match self {
            Parsed::Loaded(file) => {
                let why = why(&file);
                VolumeFileLayout::loaded(file, why)
            }
            Parsed::Opened { warnings } => VolumeFileLayout {
                path: path.to_path_buf(),
                format,
                channels: layouts,
                warnings,
                loaded_whole: None,
            },
        }
    }

    /// The loaded file of a walk that was asked for no layouts.
    pub(crate) fn loaded(self) -> VolumeFile {
        match self {
            Parsed::Loaded(file) => file,
            Parsed::Opened { .. } => unreachable!("no layouts were asked for"),
        }
    }
}

/// Point dims and the cell grid of an image with `points` points per axis.
pub(crate) fn cell_dims(points: UVec3) -> UVec3 {
    (points.max(UVec3::splat(2))) - 1
}

/// The placement of point data (`cell = false`) or cell data of an image.
pub(crate) fn placement(
    origin: Vec3,
    spacing: Vec3,
    direction: Mat3,
    extent_start: Vec3,
    points: UVec3,
    cell: bool,
) -> Option<Placement> {
    let s = spacing.abs();
    // A negative spacing flips its axis.
    let axes = Mat3::from_cols(
        direction.x_axis * spacing.x.signum(),
        direction.y_axis * spacing.y.signum(),
        direction.z_axis * spacing.z.signum(),
    );
    let mut first = extent_start;
    if cell {
        for a in 0..3 {
            if points[a] > 1 {
                first[a] += 0.5;
            }
        }
    }
    let m = Mat3::from_cols(axes.x_axis * s.x, axes.y_axis * s.y, axes.z_axis * s.z);
    let (frame, spacing) = Frame::from_index_affine(m, origin + m * first)?;
    Some(Placement {
        spacing,
        frame: Some(frame),
        spacing_in_file: true,
        source: if cell {
            "origin, spacing and direction (cell data)".into()
        } else {
            "origin, spacing and direction".into()
        },
    })
}
