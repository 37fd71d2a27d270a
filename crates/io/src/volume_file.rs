//! Volume files of every supported format (SPEC section 7), picked by content and
//! extension, loaded as channels with their placement.
//!
//! | format | extensions | reader |
//! | --- | --- | --- |
//! | raw (SPEC section 1) | `.raw` (or any file, given `--dims` and `--type`) | [`raw`](crate::raw) |
//! | NIfTI-1, NIfTI-2 | `.nii`, `.nii.gz`, `.hdr` + `.img` | [`nifti`](crate::nifti) |
//! | NRRD | `.nrrd`, `.nhdr` + detached data | [`nrrd`](crate::nrrd) |
//! | VTK XML image data | `.vti` | [`vtk::xml`](crate::vtk::xml) |
//! | VTK legacy `STRUCTURED_POINTS` | `.vtk` | [`vtk::legacy`](crate::vtk::legacy) |
//! | TIFF z-stack | `.tif`, `.tiff` | [`tiff_stack`](crate::tiff_stack) |
//!
//! # Placement
//!
//! Every format that says where its samples are gives, per voxel index
//! `n = (i, j, k)`, the world position of that sample: `world(n) = A · (s ⊙ n) + o`,
//! with `s` the voxel size (spacing), `A` the axis directions (unit columns; any
//! rotation, flip or shear) and `o` the position of sample `(0, 0, 0)`. mdwt puts
//! voxel values at voxel centres (SPEC section 1): voxel `n` sits at local
//! `p = s ⊙ (n + ½)`. So the instance transform (local → world) is
//!
//! `T(p) = A · (p − s/2) + o`
//!
//! — the −½-voxel shift makes every voxel centre land exactly where the file puts the
//! sample. The volume's spacing is `s`, so its local box is `[0, X·sx] × …` and the
//! world box reaches half a voxel beyond the outermost samples, as a voxel's cell does.
//! Files that carry no placement (raw, TIFF) get `T = identity`: the local box at the
//! world origin, as before.
//!
//! The world frame is the file's: NIfTI's RAS+ millimetres (`xyzt_units` reports the
//! unit), NRRD's `space` (converted to RAS+ where it is LPS, so NIfTI and NRRD of one
//! head line up), VTK's and TIFF's own units.

use crate::error::{IoError, Result};
use crate::raw::{RawOptions, load_raw_channel};
use crate::rows::StoredVoxels;
use glam::{Affine3A, Mat3, UVec3, Vec3};
use mdwt_core::{Channel, ScalarType, Volume, VoxelData};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A volume file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VolumeFormat {
    /// Raw voxels (SPEC section 1).
    Raw,
    /// NIfTI-1 (`.nii`, `.nii.gz`, `.hdr`/`.img`).
    Nifti1,
    /// NIfTI-2.
    Nifti2,
    /// NRRD (`.nrrd`, `.nhdr`).
    Nrrd,
    /// VTK XML image data (`.vti`).
    VtkXml,
    /// VTK legacy `STRUCTURED_POINTS` (`.vtk`).
    VtkLegacy,
    /// A TIFF z-stack.
    Tiff,
}

impl VolumeFormat {
    /// The name users know.
    pub fn name(self) -> &'static str {
        match self {
            VolumeFormat::Raw => "raw",
            VolumeFormat::Nifti1 => "NIfTI-1",
            VolumeFormat::Nifti2 => "NIfTI-2",
            VolumeFormat::Nrrd => "NRRD",
            VolumeFormat::VtkXml => "VTK XML image data",
            VolumeFormat::VtkLegacy => "VTK legacy structured points",
            VolumeFormat::Tiff => "TIFF stack",
        }
    }
}

/// Where a file puts its samples in the world (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Axis directions: unit columns (any rotation, flip or shear).
    pub axes: Mat3,
    /// World position of sample `(0, 0, 0)`.
    pub origin: Vec3,
}

impl Frame {
    /// The frame and spacing of an index-to-world affine `world = m · n + t`: the
    /// spacing is the length of each column. `None` when a column is zero or not finite.
    pub fn from_index_affine(m: Mat3, t: Vec3) -> Option<(Frame, Vec3)> {
        let s = Vec3::new(m.x_axis.length(), m.y_axis.length(), m.z_axis.length());
        if !(s.is_finite() && s.min_element() > 0.0 && t.is_finite()) {
            return None;
        }
        let axes = Mat3::from_cols(m.x_axis / s.x, m.y_axis / s.y, m.z_axis / s.z);
        let det = axes.determinant();
        if det.is_nan() || det.abs() <= 1e-6 {
            return None;
        }
        Some((Frame { axes, origin: t }, s))
    }
}

/// The spacing and world placement of a file's grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Placement {
    /// Voxel size: the volume's spacing.
    pub spacing: Vec3,
    /// Where the samples are; `None` for files that do not say (raw, TIFF).
    pub frame: Option<Frame>,
    /// Whether the file gave the spacing (and `--spacing` would replace it).
    pub spacing_in_file: bool,
    /// What the placement came from, for `mdwt info` (`sform`, `space directions`, …).
    pub source: String,
}

impl Placement {
    /// No placement: the local box at the origin, with `spacing` from elsewhere.
    pub fn local(spacing: Vec3) -> Self {
        Self {
            spacing,
            frame: None,
            spacing_in_file: false,
            source: "none (the local box at the origin)".into(),
        }
    }

    /// The instance transform, local box → world: `A · (p − s/2) + o`.
    pub fn local_to_world(&self) -> Affine3A {
        match self.frame {
            None => Affine3A::IDENTITY,
            Some(f) => {
                Affine3A::from_mat3_translation(f.axes, f.origin - f.axes * (self.spacing * 0.5))
            }
        }
    }

    /// Whether two placements put voxels at the same places (to a relative 10⁻⁴ of the
    /// box size).
    pub fn agrees_with(&self, other: &Placement, dims: UVec3) -> bool {
        let a = self.local_to_world();
        let b = other.local_to_world();
        let extent = (dims.as_vec3() * self.spacing).max_element().max(1e-30);
        let corners = [Vec3::ZERO, dims.as_vec3() * self.spacing];
        let lens = (self.spacing - other.spacing).abs().max_element() / extent;
        lens < 1e-4
            && (0..8).all(|c| {
                let p = Vec3::new(
                    corners[c & 1].x,
                    corners[(c >> 1) & 1].y,
                    corners[(c >> 2) & 1].z,
                );
                (a.transform_point3(p) - b.transform_point3(p)).length() / extent < 1e-4
            })
    }

    /// This placement with the voxel size replaced by `spacing` (the frame's origin and
    /// axes kept).
    pub fn with_spacing(&self, spacing: Vec3) -> Self {
        Self {
            spacing,
            ..self.clone()
        }
    }

    /// A one-line description: spacing, then the transform where there is one.
    pub fn describe(&self) -> String {
        let s = self.spacing;
        let mut text = format!("spacing {} x {} x {}", s.x, s.y, s.z);
        if let Some(f) = self.frame {
            let m = f.axes;
            let o = f.origin;
            text += &format!(
                "; first voxel centre at ({}, {}, {}); axes ({}, {}, {}) ({}, {}, {}) ({}, {}, {}) from {}",
                o.x,
                o.y,
                o.z,
                m.x_axis.x,
                m.x_axis.y,
                m.x_axis.z,
                m.y_axis.x,
                m.y_axis.y,
                m.y_axis.z,
                m.z_axis.x,
                m.z_axis.y,
                m.z_axis.z,
                self.source
            );
        } else {
            text += &format!("; placement {}", self.source);
        }
        text
    }
}

/// One channel of a file: one component of one array.
#[derive(Clone, Debug)]
pub struct FileChannel {
    /// The voxels.
    pub channel: Arc<Channel>,
    /// The array's name in the file (the file stem where the format has no names).
    pub array: String,
    /// Which component of the array (0 for a scalar array).
    pub component: u32,
    /// How many components the array has.
    pub components: u32,
    /// The type stored in the file, where it differs from the channel's (`int64`
    /// kept as `float64`, scaled values), for `mdwt info`.
    pub stored_type: Option<String>,
    /// Where the channel's grid lies. (VTK point and cell data of one file lie on
    /// different grids.)
    pub placement: Placement,
}

/// The channels of one array of the file `path`: one per component of `data` (in
/// component order, `components` of them), labelled `array` or `array[c]`, all on
/// `placement`, each with the stored type `stored_type`.
pub(crate) fn array_channels(
    path: &Path,
    array: &str,
    dims: UVec3,
    data: Vec<VoxelData>,
    components: usize,
    stored_type: Option<String>,
    placement: &Placement,
) -> Result<Vec<FileChannel>> {
    data.into_iter()
        .enumerate()
        .map(|(c, v)| {
            let label = if components > 1 {
                format!("{array}[{c}]")
            } else {
                array.to_string()
            };
            Channel::new(label, dims, v)
                .map(|ch| FileChannel {
                    channel: Arc::new(ch),
                    array: array.to_string(),
                    component: c as u32,
                    components: components as u32,
                    stored_type: stored_type.clone(),
                    placement: placement.clone(),
                })
                .map_err(|source| IoError::Volume {
                    origin: path.display().to_string(),
                    source,
                })
        })
        .collect()
}

/// A loaded volume file.
#[derive(Clone, Debug)]
pub struct VolumeFile {
    /// The file.
    pub path: PathBuf,
    /// Its format.
    pub format: VolumeFormat,
    /// How the voxels were stored: encoding, compression, byte order.
    pub encoding: String,
    /// Its channels, in file order (arrays in order, components within each).
    pub channels: Vec<FileChannel>,
    /// The unit of world lengths, where the file says (`mm`, `micron`, …).
    pub units: Option<String>,
    /// Things worth telling the user (ignored fields, converted types).
    pub warnings: Vec<String>,
}

impl VolumeFile {
    /// The channels that `array` (by name) and `component` select: all without a
    /// selection; a name or index that matches nothing is an error listing what exists.
    pub fn select(&self, array: Option<&str>, component: Option<u32>) -> Result<Vec<&FileChannel>> {
        let metas: Vec<ChannelMeta> = self.channels.iter().map(FileChannel::meta).collect();
        let chosen = select_in(&self.path, &metas, array, component)?;
        Ok(chosen.into_iter().map(|i| &self.channels[i]).collect())
    }
}

/// What selection and placement need of a channel, loaded or opened by offset.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ChannelMeta<'a> {
    pub array: &'a str,
    pub component: u32,
    pub components: u32,
    pub dims: UVec3,
    pub placement: &'a Placement,
}

impl ChannelMeta<'_> {
    fn label(&self) -> String {
        if self.components > 1 {
            format!("{}[{}]", self.array, self.component)
        } else {
            self.array.to_string()
        }
    }
}

impl FileChannel {
    pub(crate) fn meta(&self) -> ChannelMeta<'_> {
        ChannelMeta {
            array: &self.array,
            component: self.component,
            components: self.components,
            dims: self.channel.dims(),
            placement: &self.placement,
        }
    }
}

/// The indices of the channels of the file `path` (`metas`) that `array` and
/// `component` select (see [`VolumeFile::select`]).
pub(crate) fn select_in(
    path: &Path,
    metas: &[ChannelMeta],
    array: Option<&str>,
    component: Option<u32>,
) -> Result<Vec<usize>> {
    let chosen: Vec<usize> = (0..metas.len())
        .filter(|&i| array.is_none_or(|a| metas[i].array == a))
        .filter(|&i| component.is_none_or(|k| metas[i].component == k))
        .collect();
    if chosen.is_empty() {
        let list: Vec<String> = metas.iter().map(ChannelMeta::label).collect();
        let what = match (array, component) {
            (Some(a), Some(k)) => format!("array `{a}` component {k}"),
            (Some(a), None) => format!("array `{a}`"),
            (None, Some(k)) => format!("component {k}"),
            (None, None) => "a channel".into(),
        };
        return Err(IoError::Invalid {
            origin: path.display().to_string(),
            problem: format!("has no {what} (it has: {})", list.join(", ")),
        });
    }
    Ok(chosen)
}

/// `name` for a scalar array, `name[k]` for component `k` of a multi-component one.
pub fn channel_label(c: &FileChannel) -> String {
    if c.components > 1 {
        format!("{}[{}]", c.array, c.component)
    } else {
        c.array.clone()
    }
}

/// What a file's first bytes (and, failing that, its name) say it is.
pub fn detect_format(path: &Path, head: &[u8]) -> Option<VolumeFormat> {
    let ext = extension(path);
    if ext == "raw" {
        return Some(VolumeFormat::Raw);
    }
    if head.starts_with(&[0x1f, 0x8b]) {
        // gzip: NIfTI is the only format stored wholly compressed.
        return Some(VolumeFormat::Nifti1);
    }
    if head.starts_with(b"NRRD000") {
        return Some(VolumeFormat::Nrrd);
    }
    if head.starts_with(b"# vtk DataFile") {
        return Some(VolumeFormat::VtkLegacy);
    }
    if head.starts_with(b"II*\0")
        || head.starts_with(b"MM\0*")
        || head.starts_with(b"II+\0")
        || head.starts_with(b"MM\0+")
    {
        return Some(VolumeFormat::Tiff);
    }
    let text = String::from_utf8_lossy(&head[..head.len().min(1024)]);
    let trimmed = text.trim_start_matches('\u{feff}').trim_start();
    if (trimmed.starts_with("<?xml") || trimmed.starts_with("<VTKFile"))
        && text.contains("<VTKFile")
    {
        return Some(VolumeFormat::VtkXml);
    }
    if let Some(f) = crate::nifti::sniff(head) {
        return Some(f);
    }
    None
}

/// The lower-case extension, with `.nii.gz` as `nii.gz`.
pub fn extension(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if name.ends_with(".nii.gz") {
        return "nii.gz".into();
    }
    Path::new(&name)
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The format an extension promises, to explain a file whose content disagrees.
fn format_of_extension(ext: &str) -> Option<VolumeFormat> {
    Some(match ext {
        "nii" | "nii.gz" | "hdr" => VolumeFormat::Nifti1,
        "nrrd" | "nhdr" => VolumeFormat::Nrrd,
        "vti" => VolumeFormat::VtkXml,
        "vtk" => VolumeFormat::VtkLegacy,
        "tif" | "tiff" => VolumeFormat::Tiff,
        _ => return None,
    })
}

/// Whether `path` looks like a volume file by name (for the command line's choice
/// between a scene, a manifest and a volume file).
pub fn is_volume_file_name(path: &Path) -> bool {
    let ext = extension(path);
    ext == "raw" || format_of_extension(&ext).is_some()
}

/// The format of the file `path`, by content, then name (see [`load_volume_file`]).
fn format_of(path: &Path, raw: &RawOptions) -> Result<VolumeFormat> {
    let mut file = crate::source::InputFile::open(path)?;
    let head = file.prefix(1024)?;
    let ext = extension(path);
    let format = match detect_format(path, &head) {
        Some(f) => f,
        None => match format_of_extension(&ext) {
            Some(f) => {
                return Err(IoError::Invalid {
                    origin: path.display().to_string(),
                    problem: format!(
                        "the name says {} but the content does not start like one{}",
                        f.name(),
                        if file.len == 0 {
                            " (the file is empty)"
                        } else {
                            ""
                        }
                    ),
                });
            }
            None if raw.dims.is_some() && raw.scalar_type.is_some() => VolumeFormat::Raw,
            None => {
                return Err(IoError::Invalid {
                    origin: path.display().to_string(),
                    problem: "unknown volume format (accepted: .raw, .nii, .nii.gz, .nrrd, \
                              .nhdr, .vti, .vtk, .tif, .tiff; a headerless file with --dims \
                              and --type is raw)"
                        .into(),
                });
            }
        },
    };
    Ok(format)
}

/// Loads any supported volume file. `raw` gives the layout of raw files (and of
/// files with no recognised header when both dims and type are set). Raw files get
/// unit spacing; see [`volume_from_files`] for `--spacing`.
pub fn load_volume_file(path: &Path, raw: &RawOptions) -> Result<VolumeFile> {
    let format = format_of(path, raw)?;
    match format {
        VolumeFormat::Raw => {
            let channel = load_raw_channel(path, raw)?;
            Ok(VolumeFile {
                path: path.to_path_buf(),
                format,
                encoding: "little-endian, memory-mapped".into(),
                channels: vec![FileChannel {
                    array: channel.name().to_string(),
                    channel: Arc::new(channel),
                    component: 0,
                    components: 1,
                    stored_type: None,
                    placement: Placement::local(Vec3::ONE),
                }],
                units: None,
                warnings: Vec::new(),
            })
        }
        VolumeFormat::Nifti1 | VolumeFormat::Nifti2 => crate::nifti::load(path),
        VolumeFormat::Nrrd => crate::nrrd::load(path),
        VolumeFormat::VtkXml => crate::vtk::xml::load(path),
        VolumeFormat::VtkLegacy => crate::vtk::legacy::load(path),
        VolumeFormat::Tiff => crate::tiff_stack::load(path),
    }
}

/// The channels of several files assembled into one volume with its placement.
#[derive(Clone, Debug)]
pub struct PlacedVolume {
    /// The volume.
    pub volume: Volume,
    /// Its instance transform (local box → world).
    pub transform: Affine3A,
    /// The placement used.
    pub placement: Placement,
    /// Placement disagreements and overridden spacings.
    pub warnings: Vec<String>,
}

/// One volume from the channels of `files`, in order: every channel of every file
/// (`selected` says which, per file; `None` takes all).
///
/// - All channels share dims: a mismatch is an error naming both files.
/// - The first file's placement is the volume's. A later file whose placement differs
///   gets a warning (its voxels are drawn on the first file's grid all the same: the
///   channels of one volume share one grid).
/// - `spacing` (from `--spacing` or a manifest) replaces every file's voxel size; where a
///   file carried its own, a warning says it was replaced. Files with a frame keep
///   their origin and axes.
pub fn volume_from_files(
    files: &[(&VolumeFile, Vec<&FileChannel>)],
    spacing: Option<Vec3>,
) -> Result<PlacedVolume> {
    let metas: Vec<(&Path, Vec<ChannelMeta>)> = files
        .iter()
        .map(|(f, chosen)| (f.path.as_path(), chosen.iter().map(|c| c.meta()).collect()))
        .collect();
    let (placement, dims, first, warnings) = place(&metas, spacing)?;
    let channels = files
        .iter()
        .flat_map(|(_, chosen)| chosen.iter().map(|c| c.channel.clone()))
        .collect();
    let volume =
        Volume::new(dims, placement.spacing, channels).map_err(|source| IoError::Volume {
            origin: first.display().to_string(),
            source,
        })?;
    Ok(PlacedVolume {
        volume,
        transform: placement.local_to_world(),
        placement,
        warnings,
    })
}

/// The placement, dims and first file of one volume of the chosen channels of
/// `files` (in order), and the warnings [`volume_from_files`] describes.
fn place<'a>(
    files: &[(&'a Path, Vec<ChannelMeta>)],
    spacing: Option<Vec3>,
) -> Result<(Placement, UVec3, &'a Path, Vec<String>)> {
    let mut warnings = Vec::new();
    let mut first: Option<(&Path, ChannelMeta)> = None;
    for (path, chosen) in files {
        if let (Some(s), Some(c)) = (spacing, chosen.first()) {
            if c.placement.spacing_in_file && c.placement.spacing != s {
                let f = c.placement.spacing;
                warnings.push(format!(
                    "{}: spacing {} x {} x {} replaces the file's {} x {} x {}",
                    path.display(),
                    s.x,
                    s.y,
                    s.z,
                    f.x,
                    f.y,
                    f.z
                ));
            }
        }
        for c in chosen {
            match first {
                None => first = Some((path, *c)),
                Some((p0, c0)) => {
                    let (d0, d) = (c0.dims, c.dims);
                    if d != d0 {
                        return Err(IoError::Invalid {
                            origin: path.display().to_string(),
                            problem: format!(
                                "channel `{}` is {} but `{}` of {} is {}; all channels of a \
                                 volume share dimensions",
                                c.label(),
                                crate::error::dims_text(d),
                                c0.label(),
                                p0.display(),
                                crate::error::dims_text(d0)
                            ),
                        });
                    }
                    let pl0 =
                        spacing.map_or(c0.placement.clone(), |s| c0.placement.with_spacing(s));
                    let pl = spacing.map_or(c.placement.clone(), |s| c.placement.with_spacing(s));
                    if !pl.agrees_with(&pl0, d) && *path != p0 {
                        let w = format!(
                            "{}: placement differs from {} ({} vs {}); the first file's is used",
                            path.display(),
                            p0.display(),
                            pl.describe(),
                            pl0.describe()
                        );
                        if !warnings.contains(&w) {
                            warnings.push(w);
                        }
                    }
                }
            }
        }
    }
    let Some((p0, c0)) = first else {
        return Err(IoError::Volume {
            origin: "volume".into(),
            source: mdwt_core::VolumeError::NoChannels,
        });
    };
    let placement = spacing.map_or(c0.placement.clone(), |s| c0.placement.with_spacing(s));
    Ok((placement, c0.dims, p0, warnings))
}

/// Where the voxels of a channel of a file opened by offset come from.
#[derive(Clone, Debug)]
pub enum ChannelVoxels {
    /// Stored uncompressed: channel `index` of `voxels`, read by offset.
    Stored {
        /// Where the file keeps them.
        voxels: Arc<StoredVoxels>,
        /// Which of its channels.
        index: usize,
    },
    /// Loaded whole (a format that does not allow reading by offset).
    Loaded(Arc<Channel>),
}

/// One channel of a file opened by offset: what [`FileChannel`] says of it, with its
/// voxels left in the file where the format allows.
#[derive(Clone, Debug)]
pub struct ChannelLayout {
    /// The channel's name, as the whole-file load names it.
    pub name: String,
    /// Voxels along x, y and z.
    pub dims: UVec3,
    /// The type the values are kept in.
    pub scalar_type: ScalarType,
    /// Where its voxels are.
    pub voxels: ChannelVoxels,
    /// As [`FileChannel::array`].
    pub array: String,
    /// As [`FileChannel::component`].
    pub component: u32,
    /// As [`FileChannel::components`].
    pub components: u32,
    /// As [`FileChannel::stored_type`].
    pub stored_type: Option<String>,
    /// As [`FileChannel::placement`].
    pub placement: Placement,
}

impl ChannelLayout {
    fn meta(&self) -> ChannelMeta<'_> {
        ChannelMeta {
            array: &self.array,
            component: self.component,
            components: self.components,
            dims: self.dims,
            placement: &self.placement,
        }
    }

    /// A channel already loaded.
    pub fn loaded(c: &FileChannel) -> Self {
        Self {
            name: c.channel.name().to_string(),
            dims: c.channel.dims(),
            scalar_type: c.channel.data().scalar_type(),
            voxels: ChannelVoxels::Loaded(c.channel.clone()),
            array: c.array.clone(),
            component: c.component,
            components: c.components,
            stored_type: c.stored_type.clone(),
            placement: c.placement.clone(),
        }
    }
}

/// A volume file opened for reading its voxels by offset ([`open_volume_file`]): its
/// channels as [`load_volume_file`] gives them, without reading their voxels where
/// the format stores them uncompressed at a known offset.
#[derive(Clone, Debug)]
pub struct VolumeFileLayout {
    /// The file.
    pub path: PathBuf,
    /// Its format.
    pub format: VolumeFormat,
    /// Its channels, in file order.
    pub channels: Vec<ChannelLayout>,
    /// As [`VolumeFile::warnings`].
    pub warnings: Vec<String>,
    /// Why the voxels were loaded whole, `None` where they are read by offset.
    pub loaded_whole: Option<String>,
}

impl VolumeFileLayout {
    /// A file loaded whole, for the reason `why`.
    pub fn loaded(file: VolumeFile, why: impl Into<String>) -> Self {
        Self {
            channels: file.channels.iter().map(ChannelLayout::loaded).collect(),
            path: file.path,
            format: file.format,
            warnings: file.warnings,
            loaded_whole: Some(why.into()),
        }
    }

    /// The channels that `array` and `component` select (see [`VolumeFile::select`]).
    pub fn select(
        &self,
        array: Option<&str>,
        component: Option<u32>,
    ) -> Result<Vec<&ChannelLayout>> {
        let metas: Vec<ChannelMeta> = self.channels.iter().map(ChannelLayout::meta).collect();
        let chosen = select_in(&self.path, &metas, array, component)?;
        Ok(chosen.into_iter().map(|i| &self.channels[i]).collect())
    }
}

/// The channels of one array of a file opened by offset (as [`array_channels`] makes
/// them of a loaded file): component `c` is channel `c` of `voxels`.
pub(crate) fn array_layouts(
    array: &str,
    voxels: Arc<StoredVoxels>,
    stored_type: Option<String>,
    placement: &Placement,
) -> Vec<ChannelLayout> {
    let components = voxels.comps;
    (0..components)
        .map(|c| ChannelLayout {
            name: if components > 1 {
                format!("{array}[{c}]")
            } else {
                array.to_string()
            },
            dims: voxels.dims,
            scalar_type: voxels.conversion.out_type(),
            voxels: ChannelVoxels::Stored {
                voxels: voxels.clone(),
                index: c,
            },
            array: array.to_string(),
            component: c as u32,
            components: components as u32,
            stored_type: stored_type.clone(),
            placement: placement.clone(),
        })
        .collect()
}

/// Opens any supported volume file for reading its voxels by offset: raw files,
/// uncompressed NIfTI (`.nii`, `.hdr`/`.img`), NRRD with `encoding: raw`, `BINARY`
/// legacy VTK and VTK XML whose arrays are all appended raw and uncompressed are read
/// by offset (the same header code as [`load_volume_file`] decides where and how);
/// compressed, base64 and text encodings and TIFF are loaded whole, and
/// [`VolumeFileLayout::loaded_whole`] says why.
pub fn open_volume_file(path: &Path, raw: &RawOptions) -> Result<VolumeFileLayout> {
    let format = format_of(path, raw)?;
    match format {
        VolumeFormat::Raw => {
            let voxels = Arc::new(StoredVoxels::raw(path, raw)?);
            let name = crate::raw::channel_name(path);
            Ok(VolumeFileLayout {
                path: path.to_path_buf(),
                format,
                channels: array_layouts(&name, voxels, None, &Placement::local(Vec3::ONE)),
                warnings: Vec::new(),
                loaded_whole: None,
            })
        }
        VolumeFormat::Nifti1 | VolumeFormat::Nifti2 => crate::nifti::open(path),
        VolumeFormat::Nrrd => crate::nrrd::open(path),
        VolumeFormat::VtkLegacy => crate::vtk::legacy::open(path),
        VolumeFormat::VtkXml => crate::vtk::xml::open(path),
        VolumeFormat::Tiff => Ok(VolumeFileLayout::loaded(
            load_volume_file(path, raw)?,
            "TIFF stack: its pages are decoded strip by strip or tile by tile",
        )),
    }
}

/// The channels of a file-opened-by-offset volume, placed as [`volume_from_files`]
/// places the loaded ones.
#[derive(Clone, Debug)]
pub struct PlacedLayout {
    /// Voxels along x, y and z.
    pub dims: UVec3,
    /// The channels, in order.
    pub channels: Vec<ChannelLayout>,
    /// The instance transform (local box → world).
    pub transform: Affine3A,
    /// The placement used.
    pub placement: Placement,
    /// Placement disagreements and overridden spacings.
    pub warnings: Vec<String>,
}

/// One volume from the chosen channels of files opened by offset, placed exactly as
/// [`volume_from_files`] places the same files loaded whole (same checks, same
/// warnings).
pub fn layout_from_files(
    files: &[(&VolumeFileLayout, Vec<&ChannelLayout>)],
    spacing: Option<Vec3>,
) -> Result<PlacedLayout> {
    let metas: Vec<(&Path, Vec<ChannelMeta>)> = files
        .iter()
        .map(|(f, chosen)| (f.path.as_path(), chosen.iter().map(|c| c.meta()).collect()))
        .collect();
    let (placement, dims, first, warnings) = place(&metas, spacing)?;
    if !(placement.spacing.is_finite() && placement.spacing.min_element() > 0.0) {
        return Err(IoError::Volume {
            origin: first.display().to_string(),
            source: mdwt_core::VolumeError::BadSpacing(placement.spacing.to_array()),
        });
    }
    Ok(PlacedLayout {
        dims,
        channels: files
            .iter()
            .flat_map(|(_, chosen)| chosen.iter().map(|&c| c.clone()))
            .collect(),
        transform: placement.local_to_world(),
        placement,
        warnings,
    })
}

/// The type name shown for a channel: its type, and the stored type where different.
pub fn type_text(c: &FileChannel) -> String {
    let t = c.channel.data().scalar_type();
    match &c.stored_type {
        Some(s) => format!("{t} (stored {s})"),
        None => t.name().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voxel_centres_land_on_the_files_samples() {
        // A rotated, anisotropic, shifted grid: world(n) = m·n + t.
        let m = Mat3::from_cols(
            Vec3::new(0.0, 2.0, 0.0),
            Vec3::new(-0.5, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 3.0),
        );
        let t = Vec3::new(10.0, -4.0, 1.0);
        let (frame, s) = Frame::from_index_affine(m, t).unwrap();
        assert_eq!(s, Vec3::new(2.0, 0.5, 3.0));
        let p = Placement {
            spacing: s,
            frame: Some(frame),
            spacing_in_file: true,
            source: "test".into(),
        };
        let x = p.local_to_world();
        for n in [Vec3::ZERO, Vec3::new(3.0, 1.0, 2.0)] {
            let got = x.transform_point3((n + 0.5) * s);
            assert!((got - (m * n + t)).length() < 1e-5, "{n}: {got}");
        }
        // Replacing the spacing keeps the first voxel centre and the axes.
        let q = p.with_spacing(Vec3::ONE);
        assert!((q.local_to_world().transform_point3(Vec3::splat(0.5)) - t).length() < 1e-5);
        assert!(!q.agrees_with(&p, UVec3::splat(4)) && p.agrees_with(&p.clone(), UVec3::splat(4)));
        // No frame: the identity, whatever the spacing.
        assert_eq!(Placement::local(s).local_to_world(), Affine3A::IDENTITY);
        // Degenerate affines are refused.
        assert!(Frame::from_index_affine(Mat3::ZERO, t).is_none());
        let flat = Mat3::from_cols(Vec3::X, Vec3::X, Vec3::Z);
        assert!(Frame::from_index_affine(flat, t).is_none());
    }

    #[test]
    fn formats_are_detected_by_content_before_name() {
        let p = |s: &str| PathBuf::from(s);
        assert_eq!(
            detect_format(&p("a.raw"), b"NRRD0004"),
            Some(VolumeFormat::Raw)
        );
        assert_eq!(
            detect_format(&p("a.dat"), b"NRRD0004\n"),
            Some(VolumeFormat::Nrrd)
        );
        assert_eq!(
            detect_format(&p("a"), b"II*\0...."),
            Some(VolumeFormat::Tiff)
        );
        assert_eq!(
            detect_format(&p("a.nii"), b"\x1f\x8b\x08"),
            Some(VolumeFormat::Nifti1)
        );
        assert_eq!(
            detect_format(
                &p("a.vti"),
                b"<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\">"
            ),
            Some(VolumeFormat::VtkXml)
        );
        assert_eq!(
            detect_format(&p("a.vtk"), b"# vtk DataFile Version 3.0"),
            Some(VolumeFormat::VtkLegacy)
        );
        assert_eq!(detect_format(&p("a.nii"), b"hello"), None);
        assert_eq!(extension(&p("dir/Brain.NII.GZ")), "nii.gz");
        assert!(is_volume_file_name(&p("x.nhdr")) && !is_volume_file_name(&p("x.gltf")));
    }
}
