//! glTF 2.0 scenes (SPEC section 3): `.gltf` files with external or embedded (base64
//! `data:` URI) buffers, and binary `.glb` files, as exporters such as Blender's write
//! them.
//!
//! [`load_gltf_scene`] walks the node hierarchy of the default scene (or scene 0, or
//! every root node when the file has no scenes), composing each node's world transform
//! as `parent world × node local` (TRS or matrix; any affine transform), and builds a
//! core [`Scene`]:
//!
//! - **Volume instances**: every node carrying the `MDWT_volume` extension (a
//!   [`VolumeSpec`], URIs relative to the glTF file) becomes a [`VolumeInstance`] whose
//!   transform is the node's world transform composed with the placement the files
//!   give their voxels (a NIfTI sform, NRRD space directions; the identity for raw
//!   files), and whose unit distance is the
//!   extension's `unit_distance` (in the volume's own units). One [`ChannelCache`]
//!   serves the whole scene, so a raw file used by several nodes is read once, and
//!   nodes whose channels, dims and spacing agree share one `Arc<Volume>` (and hence
//!   one macrocell grid in the renderer). Channels without a TF get
//!   [`default_for_channel`].
//! - **Meshes**: every triangle primitive of every mesh node becomes one core [`Mesh`]
//!   in world space (winding flipped under mirroring transforms so normals stay
//!   consistent), with its `NORMAL`s (transformed by the inverse transpose, for smooth
//!   shading), `baseColorFactor` RGB as albedo (0.8 grey without a material), the base
//!   colour texture (PNG or JPEG from a file, a `data:` URI or a buffer view) decoded
//!   from sRGB to linear and `emissiveFactor` × `KHR_materials_emissive_strength` as
//!   emission. The texture's UV set is `TEXCOORD_<texCoord>` of the texture reference
//!   (`TEXCOORD_0` by default), with its `KHR_texture_transform` applied to the UVs.
//!   Other primitive modes (points, lines, strips, fans) are skipped with a warning.
//! - **Camera**: the first node in traversal order with a camera; it looks down the
//!   node's −Z with the node's +Y up. Perspective cameras keep `yfov` (in degrees) and
//!   `aspectRatio`, orthographic ones `ymag` as the half height and `xmag / ymag` as
//!   the aspect ratio; the aspect ratio sizes the image when the user does not.
//! - **Lights** (`KHR_lights_punctual`, intensities in lux and candela): directional
//!   lights travel along the node's −Z, point lights sit at the node's origin, spot
//!   lights also point along −Z with their cone angles; all with `color × intensity`
//!   and, for point and spot lights, `range`.
//! - **Render settings**: `extras.mdwt` of the glTF root and of the chosen glTF scene
//!   object, `{"background": [r, g, b], "ambient": a, "unit_distance": d,
//!   "exposure": ev | "auto"}`. Both may be present; key by key, the scene object's
//!   value wins over the root's (it is the more specific place). Without an
//!   `exposure`, a scene whose file holds lights gets [`Exposure::Auto`].
//!
//! Extensions: those of [`SUPPORTED_EXTENSIONS`] are read; any other extension in
//! `extensionsUsed` is ignored with one warning; one listed in `extensionsRequired` is
//! an error. Every failure is an [`IoError`] whose one-line message starts with the
//! glTF file and names the node, buffer, image or accessor concerned. Errors about
//! files the scene refers to (raw volumes, TF files) are [`IoError::InScene`],
//! prefixed with the node that refers to them.
//!
//! The code is split by concern: `container` (GLB chunks, buffers, URIs), `accessor`
//! (typed views of buffer data), `nodes` (the hierarchy and volume instances), `mesh`
//! (primitives, materials, textures), `view` (camera and lights) and `settings`
//! (`extras.mdwt`).
//!
//! [`VolumeSpec`]: crate::manifest::VolumeSpec
//! [`VolumeInstance`]: mdwt_core::VolumeInstance
//! [`default_for_channel`]: mdwt_core::colormap::default_for_channel
//! [`Mesh`]: mdwt_core::Mesh
//! [`Exposure::Auto`]: mdwt_core::Exposure::Auto

mod accessor;
mod container;
mod mesh;
mod nodes;
mod settings;
#[cfg(test)]
mod tests;
mod view;

use crate::error::{IoError, Result};
use crate::manifest::ChannelCache;
use gltf::{Document, Node};
use mdwt_core::{Scene, Texture, Volume};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The name of mdwt's node extension placing a volume.
pub const VOLUME_EXTENSION: &str = "MDWT_volume";

/// The extensions mdwt reads, which a file may therefore list in `extensionsRequired`.
pub const SUPPORTED_EXTENSIONS: [&str; 4] = [
    VOLUME_EXTENSION,
    "KHR_lights_punctual",
    "KHR_texture_transform",
    "KHR_materials_emissive_strength",
];

/// A scene loaded from a glTF file, with what the loader ignored or approximated.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// The scene.
    pub scene: Scene,
    /// One line per ignored or approximated feature, each starting with the file.
    pub warnings: Vec<String>,
}

fn invalid(origin: impl Into<String>, problem: impl Into<String>) -> IoError {
    IoError::Invalid {
        origin: origin.into(),
        problem: problem.into(),
    }
}

/// Loads a `.gltf` or `.glb` scene. URIs are relative to the file's directory.
pub fn load_gltf_scene(path: &Path) -> Result<LoadedScene> {
    let bytes = std::fs::read(path).map_err(|e| IoError::file(path, e))?;
    let file = path.display().to_string();
    let base = path.parent().unwrap_or(Path::new("")).to_path_buf();
    let glb_name = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"));
    // The gltf crate unwraps values its validation has vouched for; should some input
    // slip past that validation, report it like any other bad input instead of
    // unwinding through the caller.
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        load_from_bytes(&bytes, glb_name || bytes.starts_with(b"glTF"), &file, base)
    }))
    .unwrap_or_else(|panic| {
        let what = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_default();
        Err(invalid(
            &file,
            format!("the glTF document could not be read ({})", one_line(&what)),
        ))
    })
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Loads a scene from the bytes of a `.gltf` file, or of a `.glb` file when `glb`.
fn load_from_bytes(bytes: &[u8], glb: bool, file: &str, base: PathBuf) -> Result<LoadedScene> {
    let (json, blob) = if glb {
        let (json, bin) = container::split_glb(bytes, file)?;
        (json, bin)
    } else {
        // JSON must not start with a byte order mark, but readers should ignore one.
        (bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes), None)
    };
    let mut root: gltf::json::Root = gltf::json::deserialize::from_slice(json)
        .map_err(|e| invalid(file, format!("invalid glTF JSON: {e}")))?;
    for ext in &root.extensions_required {
        if !SUPPORTED_EXTENSIONS.contains(&ext.as_str()) {
            return Err(invalid(
                file,
                format!(
                    "the file requires the glTF extension `{ext}`, which mdwt does not \
                     support (supported: {})",
                    SUPPORTED_EXTENSIONS.join(", ")
                ),
            ));
        }
    }
    // All are checked above; the gltf crate's validation would reject MDWT_volume,
    // which it does not know.
    root.extensions_required.clear();
    let doc = Document::from_json(root)
        .map_err(|e| invalid(file, one_line(&e.to_string()).trim_end_matches(';')))?;
    let mut warnings = Vec::new();
    // One warning per extension, not one per object that carries it.
    for ext in doc.extensions_used() {
        if !SUPPORTED_EXTENSIONS.contains(&ext) {
            warnings.push(format!(
                "{file}: extension `{ext}` is not supported; what it adds is ignored"
            ));
        }
    }
    let mut loader = Loader {
        file: file.to_string(),
        base,
        doc: &doc,
        buffers: Vec::new(),
        textures: HashMap::new(),
        cache: ChannelCache::default(),
        volumes: HashMap::new(),
        warnings,
        scene: Scene::default(),
        camera_node: None,
    };
    loader.load_buffers(blob)?;
    loader.walk()?;
    loader.settings()?;
    let Loader {
        scene, warnings, ..
    } = loader;
    Ok(LoadedScene { scene, warnings })
}

/// State while one file is turned into a [`Scene`].
struct Loader<'d> {
    file: String,
    base: PathBuf,
    doc: &'d Document,
    /// Buffer data, each cut to its `byteLength`.
    buffers: Vec<Vec<u8>>,
    /// Decoded base colour textures, by image index.
    textures: HashMap<usize, Arc<Texture>>,
    cache: ChannelCache,
    /// Volumes by (channel pointers, dims, spacing bits), shared between nodes.
    volumes: HashMap<VolumeKey, Arc<Volume>>,
    warnings: Vec<String>,
    scene: Scene,
    /// The node the camera came from.
    camera_node: Option<usize>,
}

type VolumeKey = (Vec<usize>, [u32; 3], [u32; 3]);

/// `"node 3 'name'"`, or `"node 3"` for an unnamed node.
fn node_label(node: &Node) -> String {
    match node.name() {
        Some(name) => format!("node {} '{name}'", node.index()),
        None => format!("node {}", node.index()),
    }
}

impl Loader<'_> {
    fn at(&self, what: &str) -> String {
        format!("{}: {what}", self.file)
    }

    fn warn(&mut self, what: &str, message: impl AsRef<str>) {
        let line = format!("{}: {what}: {}", self.file, message.as_ref());
        self.warnings.push(line);
    }
}
