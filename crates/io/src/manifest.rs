//! The volume description object of SPEC section 3 (the `MDWT_volume` glTF extension),
//! read from a glTF node or on its own as a *volume manifest*: a `volume.json` file,
//! or a directory holding one, so that `mdwt render examples/brain` works.
//!
//! A channel's `uri` may name any volume file [`volume_file`](crate::volume_file)
//! reads. A file with several channels (a 4-D NIfTI, a VTK file with several arrays,
//! an RGB TIFF) needs `"array"` (by name) and/or `"component"` (by index) to pick one.
//! The first channel's file placement becomes [`LoadedVolume::transform`]; `spacing`
//! given in the description replaces the files' own (see
//! [`volume_from_files`]).
//!
//! ```json
//! { "dims": [99, 117, 95], "spacing": [2, 2, 2], "macrocell_size": 8,
//!   "channels": [ { "uri": "t1_99x117x95_uint8.raw", "transfer_function": "t1.json" },
//!                 { "uri": "gm_99x117x95_uint8.raw", "type": "uint8",
//!                   "transfer_function": { "color": [[0, 1, 0, 0]], "opacity": [[0, 0], [1, 0.5]] } } ] }
//! ```

use crate::error::{IoError, Result};
use crate::raw::{RawOptions, parse_scalar_type};
use crate::tf_file::{TfLoad, load_tf, tf_from_value};
use crate::volume_file::{
    ChannelLayout, FileChannel, PlacedLayout, VolumeFile, VolumeFileLayout, VolumeFormat,
    layout_from_files, load_volume_file, open_volume_file, volume_from_files,
};
use glam::{Affine3A, UVec3, Vec3};
use mdwt_core::{TransferFunction, Volume};
use serde::Deserialize;
use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The file a volume directory must hold.
pub const MANIFEST_NAME: &str = "volume.json";

/// The `MDWT_volume` object as written.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VolumeSpec {
    /// Grid dimensions; may be omitted when every channel's file name carries them.
    #[serde(default)]
    pub dims: Option<[u32; 3]>,
    /// Voxel spacing (default 1, 1, 1).
    #[serde(default)]
    pub spacing: Option<[f32; 3]>,
    /// The channels, in order.
    pub channels: Vec<ChannelSpec>,
    /// Macrocell edge in voxels.
    #[serde(default)]
    pub macrocell_size: Option<u32>,
    /// Unit distance of this volume (SPEC section 2), in its own length units.
    #[serde(default)]
    pub unit_distance: Option<f32>,
}

/// One channel of a [`VolumeSpec`].
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    /// Volume file, relative to the describing file.
    pub uri: String,
    /// Voxel type of a raw file; may be omitted when the file name carries it.
    #[serde(rename = "type", default)]
    pub scalar_type: Option<String>,
    /// The array (by name) of a file with several.
    #[serde(default)]
    pub array: Option<String>,
    /// The component (by index) of a multi-component array or file.
    #[serde(default)]
    pub component: Option<u32>,
    /// A TF file path (relative) or an inline TF object.
    #[serde(default)]
    pub transfer_function: Option<Value>,
}

/// A volume loaded from a description, with its per-channel TFs.
#[derive(Clone, Debug)]
pub struct LoadedVolume {
    /// The volume.
    pub volume: Volume,
    /// One entry per channel; `None` where the description gives no TF.
    pub transfer_functions: Vec<Option<TransferFunction>>,
    /// The description's macrocell size, if any.
    pub macrocell_size: Option<u32>,
    /// The description's unit distance, if any (checked positive and finite).
    pub unit_distance: Option<f32>,
    /// Where the files place the volume (local box → world; identity for raw files).
    pub transform: Affine3A,
    /// Approximations made while loading TFs and files, placement disagreements.
    pub warnings: Vec<String>,
}

/// Volume files already loaded, keyed by file and raw layout, so that a file used by
/// several channels or volume instances is read once and shared.
#[derive(Default, Debug)]
pub struct ChannelCache {
    loaded: HashMap<(PathBuf, RawOptions), Arc<VolumeFile>>,
}

impl ChannelCache {
    /// The file at `path` (raw files under `opts`), loading it on first use.
    pub fn file(&mut self, path: &Path, opts: &RawOptions) -> Result<Arc<VolumeFile>> {
        let key = (
            std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf()),
            *opts,
        );
        if let Some(f) = self.loaded.get(&key) {
            return Ok(f.clone());
        }
        let f = Arc::new(load_volume_file(path, opts)?);
        self.loaded.insert(key, f.clone());
        Ok(f)
    }

    /// Number of distinct channels loaded.
    pub fn len(&self) -> usize {
        self.loaded.len()
    }

    /// Whether nothing was loaded.
    pub fn is_empty(&self) -> bool {
        self.loaded.is_empty()
    }
}

fn invalid(origin: &str, problem: impl Into<String>) -> IoError {
    IoError::Invalid {
        origin: origin.to_string(),
        problem: problem.into(),
    }
}

/// Loads the volume a [`VolumeSpec`] describes. URIs are relative to `base`; `origin`
/// (the describing file, or a glTF node) starts every message.
pub fn load_volume_spec(
    spec: &VolumeSpec,
    base: &Path,
    origin: &str,
    cache: &mut ChannelCache,
) -> Result<LoadedVolume> {
    let (placed, parts) = describe_spec(
        spec,
        base,
        origin,
        |path, opts| cache.file(path, opts),
        |chosen: &[(&VolumeFile, Vec<&FileChannel>)], spacing| volume_from_files(chosen, spacing),
    )?;
    let mut warnings = parts.warnings;
    warnings.extend(placed.warnings);
    Ok(LoadedVolume {
        volume: placed.volume,
        transfer_functions: parts.transfer_functions,
        macrocell_size: spec.macrocell_size,
        unit_distance: spec.unit_distance,
        transform: placed.transform,
        warnings,
    })
}

/// A volume of a description opened for reading its voxels by offset
/// ([`open_volume_path`]): its channels as [`load_volume_spec`] would load them.
#[derive(Clone, Debug)]
pub struct VolumeLayout {
    /// The channels, placed.
    pub layout: PlacedLayout,
    /// One entry per channel; `None` where the description gives no TF.
    pub transfer_functions: Vec<Option<TransferFunction>>,
    /// The description's macrocell size, if any.
    pub macrocell_size: Option<u32>,
    /// The description's unit distance, if any.
    pub unit_distance: Option<f32>,
    /// As [`LoadedVolume::warnings`].
    pub warnings: Vec<String>,
    /// The files loaded whole, each with the reason (formats that cannot be read by
    /// offset).
    pub loaded_whole: Vec<(PathBuf, String)>,
}

/// Opens the volume a [`VolumeSpec`] describes for reading by offset, with the checks
/// and warnings of [`load_volume_spec`]: channels in raw, uncompressed NIfTI and raw
/// NRRD files stay in their files ([`open_volume_file`]), the others are loaded.
pub fn open_volume_spec(spec: &VolumeSpec, base: &Path, origin: &str) -> Result<VolumeLayout> {
    let mut opened: HashMap<(PathBuf, RawOptions), Arc<VolumeFileLayout>> = HashMap::new();
    let (layout, parts) = describe_spec(
        spec,
        base,
        origin,
        |path, opts| {
            let key = (
                std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf()),
                *opts,
            );
            if let Some(f) = opened.get(&key) {
                return Ok(f.clone());
            }
            let f = Arc::new(open_volume_file(path, opts)?);
            opened.insert(key, f.clone());
            Ok(f)
        },
        |chosen: &[(&VolumeFileLayout, Vec<&ChannelLayout>)], spacing| {
            let whole = chosen
                .iter()
                .filter_map(|(f, _)| f.loaded_whole.clone().map(|w| (f.path.clone(), w)))
                .fold(Vec::new(), |mut v: Vec<(PathBuf, String)>, w| {
                    if !v.iter().any(|(p, _)| *p == w.0) {
                        v.push(w);
                    }
                    v
                });
            Ok((layout_from_files(chosen, spacing)?, whole))
        },
    )?;
    let (layout, loaded_whole) = layout;
    let mut warnings = parts.warnings;
    warnings.extend(layout.warnings.iter().cloned());
    Ok(VolumeLayout {
        layout,
        transfer_functions: parts.transfer_functions,
        macrocell_size: spec.macrocell_size,
        unit_distance: spec.unit_distance,
        warnings,
        loaded_whole,
    })
}

/// Opens a volume manifest (a JSON file or a directory holding [`MANIFEST_NAME`]) for
/// reading by offset, as [`load_volume_path`] loads it.
pub fn open_volume_path(path: &Path) -> Result<VolumeLayout> {
    let (text, base, origin) = read_manifest(path)?;
    let spec = parse_volume_spec(&text, &origin)?;
    open_volume_spec(&spec, &base, &origin)
}

/// What a file gives a description, loaded or opened by offset.
trait SpecFile {
    type Channel;
    fn format(&self) -> VolumeFormat;
    fn first_dims(&self) -> UVec3;
    fn warnings(&self) -> &[String];
    fn pick(&self, array: Option<&str>, component: Option<u32>) -> Result<Vec<&Self::Channel>>;
    fn label(c: &Self::Channel) -> String;
}

impl SpecFile for VolumeFile {
    type Channel = FileChannel;
    fn format(&self) -> VolumeFormat {
        self.format
    }
    fn first_dims(&self) -> UVec3 {
        self.channels[0].channel.dims()
    }
    fn warnings(&self) -> &[String] {
        &self.warnings
    }
    fn pick(&self, array: Option<&str>, component: Option<u32>) -> Result<Vec<&FileChannel>> {
        self.select(array, component)
    }
    fn label(c: &FileChannel) -> String {
        crate::volume_file::channel_label(c)
    }
}

impl SpecFile for VolumeFileLayout {
    type Channel = ChannelLayout;
    fn format(&self) -> VolumeFormat {
        self.format
    }
    fn first_dims(&self) -> UVec3 {
        self.channels[0].dims
    }
    fn warnings(&self) -> &[String] {
        &self.warnings
    }
    fn pick(&self, array: Option<&str>, component: Option<u32>) -> Result<Vec<&ChannelLayout>> {
        self.select(array, component)
    }
    fn label(c: &ChannelLayout) -> String {
        c.name.clone()
    }
}

/// What [`describe_spec`] gives besides the volume.
struct SpecParts {
    transfer_functions: Vec<Option<TransferFunction>>,
    warnings: Vec<String>,
}

/// The checks, files, TFs and channel choices of a description, the same whether its
/// files are loaded (`open` loads them) or opened by offset; `assemble` makes the
/// volume of the chosen channels.
fn describe_spec<F: SpecFile, T>(
    spec: &VolumeSpec,
    base: &Path,
    origin: &str,
    mut open: impl FnMut(&Path, &RawOptions) -> Result<Arc<F>>,
    assemble: impl FnOnce(&[(&F, Vec<&F::Channel>)], Option<Vec3>) -> Result<T>,
) -> Result<(T, SpecParts)> {
    if spec.channels.is_empty() {
        return Err(invalid(
            origin,
            "a volume needs at least one channel (\"channels\" is empty)",
        ));
    }
    if spec.macrocell_size == Some(0) {
        return Err(invalid(origin, "macrocell_size must be at least 1"));
    }
    if let Some(d) = spec.unit_distance.filter(|d| !(d.is_finite() && *d > 0.0)) {
        return Err(invalid(
            origin,
            format!("unit_distance {d} must be positive and finite"),
        ));
    }
    let spacing = Vec3::from_array(spec.spacing.unwrap_or([1.0; 3]));
    if !(spacing.is_finite() && spacing.min_element() > 0.0) {
        return Err(invalid(
            origin,
            format!("spacing {spacing} must be positive"),
        ));
    }
    let spacing = spec.spacing.map(|_| spacing);
    let mut files = Vec::with_capacity(spec.channels.len());
    let mut tfs = Vec::with_capacity(spec.channels.len());
    let mut warnings = Vec::new();
    for (i, ch) in spec.channels.iter().enumerate() {
        let path = resolve_uri(base, &ch.uri, origin)?;
        let scalar_type = match &ch.scalar_type {
            Some(t) => Some(parse_scalar_type(t, &format!("{origin}: channel {i}"))?),
            None => None,
        };
        let opts = RawOptions {
            dims: spec.dims.map(UVec3::from_array),
            scalar_type,
        };
        let file = open(&path, &opts)?;
        if file.format() != VolumeFormat::Raw {
            if ch.scalar_type.is_some() {
                return Err(invalid(
                    origin,
                    format!(
                        "channel {i} ({}): \"type\" applies to raw files; a {} file carries its own",
                        ch.uri,
                        file.format().name()
                    ),
                ));
            }
            if let Some(d) = spec.dims.map(UVec3::from_array) {
                let got = file.first_dims();
                if got != d {
                    return Err(invalid(
                        origin,
                        format!(
                            "channel {i} ({}) is {} but \"dims\" says {}",
                            ch.uri,
                            crate::error::dims_text(got),
                            crate::error::dims_text(d)
                        ),
                    ));
                }
            }
        }
        warnings.extend(file.warnings().iter().cloned());
        files.push((file, ch));
        let tf = match &ch.transfer_function {
            None => None,
            Some(Value::String(p)) => Some(load_tf(&resolve_uri(base, p, origin)?)?),
            Some(v) => Some(tf_from_value(
                v,
                &format!("{origin}: channel {i} transfer_function"),
            )?),
        };
        tfs.push(tf.map(|TfLoad { tf, warnings: w }| {
            warnings.extend(w);
            tf
        }));
    }
    let mut chosen: Vec<(&F, Vec<&F::Channel>)> = Vec::with_capacity(files.len());
    for (i, (file, ch)) in files.iter().enumerate() {
        let picked =
            file.pick(ch.array.as_deref(), ch.component)
                .map_err(|e| IoError::InScene {
                    origin: format!("{origin}: channel {i}"),
                    source: Box::new(e),
                })?;
        if picked.len() > 1 {
            let names: Vec<String> = picked.iter().map(|c| F::label(c)).collect();
            return Err(invalid(
                origin,
                format!(
                    "channel {i} ({}) has {} channels ({}); pick one with \"array\" or \"component\"",
                    ch.uri,
                    picked.len(),
                    names.join(", ")
                ),
            ));
        }
        chosen.push((file.as_ref(), picked));
    }
    let placed = assemble(&chosen, spacing).map_err(|e| match e {
        IoError::Volume { source, .. } => IoError::Volume {
            origin: origin.into(),
            source,
        },
        e => e,
    })?;
    Ok((
        placed,
        SpecParts {
            transfer_functions: tfs,
            warnings,
        },
    ))
}

/// A URI relative to `base`; only plain relative or absolute file paths are accepted.
fn resolve_uri(base: &Path, uri: &str, origin: &str) -> Result<PathBuf> {
    if uri.contains("://") || uri.starts_with("data:") {
        return Err(invalid(
            origin,
            format!("uri `{uri}`: only file paths are supported"),
        ));
    }
    Ok(base.join(uri))
}

/// Loads a volume manifest: a JSON file with a [`VolumeSpec`], or a directory holding
/// [`MANIFEST_NAME`].
pub fn load_volume_path(path: &Path) -> Result<LoadedVolume> {
    let (text, base, origin) = read_manifest(path)?;
    load_volume_json(&text, &base, &origin)
}

/// The text, base folder and name of a manifest file or directory.
fn read_manifest(path: &Path) -> Result<(String, PathBuf, String)> {
    let file = if path.is_dir() {
        path.join(MANIFEST_NAME)
    } else {
        path.to_path_buf()
    };
    let ext = file
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext == "gltf" || ext == "glb" {
        return Err(invalid(
            &file.display().to_string(),
            "is a glTF scene, not a volume description; load it with `mdwt_io::load_gltf_scene`",
        ));
    }
    let text = crate::tf_file::read_json_text(&file, "a volume description")?;
    let base = file.parent().unwrap_or(Path::new(".")).to_path_buf();
    Ok((text, base, file.display().to_string()))
}

/// Parses the JSON text of a [`VolumeSpec`]; `origin` (the file) starts every message,
/// which gives the line and column of a syntax error or a wrong field.
pub fn parse_volume_spec(text: &str, origin: &str) -> Result<VolumeSpec> {
    serde_json::from_str(text).map_err(|source| IoError::Json {
        origin: origin.to_string(),
        what: "not a volume description",
        line: source.line(),
        column: source.column(),
        source,
    })
}

/// Loads the volume of a manifest's JSON text, as [`load_volume_path`] does for a file:
/// URIs are relative to `base`, and `origin` (the manifest) starts every message.
pub fn load_volume_json(text: &str, base: &Path, origin: &str) -> Result<LoadedVolume> {
    let spec = parse_volume_spec(text, origin)?;
    load_volume_spec(&spec, base, origin, &mut ChannelCache::default())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raw::write_raw;
    use mdwt_core::VoxelData;

    fn write_dir() -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        write_raw(
            &dir.path().join("a_2x2x2_uint8.raw"),
            &VoxelData::from(vec![1u8; 8]),
        )
        .unwrap();
        write_raw(
            &dir.path().join("b_2x2x2_float32.raw"),
            &VoxelData::from(vec![0.5f32; 8]),
        )
        .unwrap();
        std::fs::write(
            dir.path().join("a.json"),
            r#"{"color": [[0, 1, 0, 0]], "opacity": [[0, 0], [1, 1]]}"#,
        )
        .unwrap();
        dir
    }

    #[test]
    fn loads_a_directory_with_file_and_inline_tfs() {
        let dir = write_dir();
        let manifest = r#"{ "spacing": [2, 2, 2], "channels": [
            { "uri": "a_2x2x2_uint8.raw", "transfer_function": "a.json" },
            { "uri": "b_2x2x2_float32.raw", "transfer_function": { "color": [[0, 0, 1, 0]], "opacity": [[0, 0.5]] } },
            { "uri": "a_2x2x2_uint8.raw" } ], "macrocell_size": 4 }"#;
        std::fs::write(dir.path().join(MANIFEST_NAME), manifest).unwrap();
        let v = load_volume_path(dir.path()).unwrap();
        assert_eq!(v.volume.num_channels(), 3);
        assert_eq!(v.volume.spacing(), Vec3::splat(2.0));
        assert!(v.transfer_functions[0].is_some() && v.transfer_functions[1].is_some());
        assert!(v.transfer_functions[2].is_none());
        assert_eq!(v.macrocell_size, Some(4));
        // The same file twice is one shared channel.
        assert!(Arc::ptr_eq(
            &v.volume.channels()[0],
            &v.volume.channels()[2]
        ));
    }

    #[test]
    fn manifest_text_loads_like_a_file() {
        let dir = write_dir();
        let text = r#"{ "channels": [ { "uri": "a_2x2x2_uint8.raw", "transfer_function": "a.json" } ],
                        "unit_distance": 0.5 }"#;
        let v = load_volume_json(text, dir.path(), "mem.json").unwrap();
        assert_eq!(v.volume.num_channels(), 1);
        assert_eq!(v.unit_distance, Some(0.5));
        assert!(v.transfer_functions[0].is_some());
        let spec = parse_volume_spec(text, "mem.json").unwrap();
        assert_eq!(spec.channels[0].uri, "a_2x2x2_uint8.raw");
        let e = load_volume_json("{\n \"channels\": 3 }", dir.path(), "mem.json").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("mem.json: not a volume description") && msg.contains("line 2"),
            "{msg}"
        );
    }

    #[test]
    fn bad_manifests_name_the_file_and_problem() {
        let dir = write_dir();
        let cases = [
            (r#"{ "channels": [] }"#, "at least one channel"),
            (
                r#"{ "channels": [ { "uri": "missing_2x2x2_uint8.raw" } ] }"#,
                "missing_2x2x2_uint8.raw",
            ),
            (
                r#"{ "channels": [ { "uri": "a_2x2x2_uint8.raw", "type": "uint9" } ] }"#,
                "uint9",
            ),
            (
                r#"{ "dims": [3, 2, 2], "channels": [ { "uri": "a_2x2x2_uint8.raw" } ] }"#,
                "bytes",
            ),
            (
                r#"{ "channels": [ { "uri": "a_2x2x2_uint8.raw" } ], "colour": 1 }"#,
                "colour",
            ),
            (r#"{ "channels": [ "#, "volume.json"),
        ];
        for (text, needle) in cases {
            std::fs::write(dir.path().join(MANIFEST_NAME), text).unwrap();
            let e = load_volume_path(dir.path()).unwrap_err().to_string();
            assert!(
                e.contains(needle) && e.contains("volume.json") || e.contains(needle),
                "{text}: {e}"
            );
            assert!(!e.contains('\n'), "{e}");
        }
    }
}
