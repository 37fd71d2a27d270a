//! Turning the volume arguments into a scene, through `mdwt-io`.

use crate::CliError;
use crate::args::VolumeArgs;
use glam::{UVec3, Vec3};
use mdwt_core::{ScalarType, Scene, TransferFunction};
use mdwt_io::raw::{RawOptions, load_raw_volume};
use std::sync::Arc;
use std::time::Instant;

/// What the user asked to render, loaded.
pub struct Input {
    pub scene: Scene,
    /// Where the volume came from, for messages.
    pub label: String,
    pub load_seconds: f64,
    /// Warnings from loading (approximated ParaView TFs, non-finite voxels).
    pub warnings: Vec<String>,
}

/// Loads the scene named by `args` and `tfs`: a glTF scene (`.gltf`, `.glb`), a volume
/// directory or manifest, raw files, or the demo scene when none is given.
pub fn load(args: &VolumeArgs, tfs: &[String]) -> Result<Input, CliError> {
    let start = Instant::now();
    let mut warnings = Vec::new();
    let (mut scene, label) = match (&args.scene, args.raw.is_empty()) {
        (Some(_), false) => {
            return Err(CliError(
                "give either a scene or --raw files, not both".into(),
            ));
        }
        (Some(path), true) if is_gltf(path) => {
            if args.dims.is_some()
                || args.scalar_type.is_some()
                || args.spacing.is_some()
                || !tfs.is_empty()
            {
                return Err(CliError(format!(
                    "{}: --dims, --type, --spacing and --tf apply to --raw files; the scene sets them",
                    path.display()
                )));
            }
            let loaded = mdwt_io::load_gltf_scene(path)?;
            warnings.extend(loaded.warnings);
            (loaded.scene, path.display().to_string())
        }
        (Some(path), true) => {
            let loaded = mdwt_io::manifest::load_volume_path(path)?;
            if args.dims.is_some() || args.scalar_type.is_some() || args.spacing.is_some() {
                return Err(CliError(format!(
                    "{}: --dims, --type and --spacing apply to --raw files; the manifest sets them",
                    path.display()
                )));
            }
            warnings.extend(loaded.warnings);
            let mut tf_list = loaded.transfer_functions;
            for (i, arg) in tfs.iter().enumerate() {
                if i >= tf_list.len() {
                    return Err(CliError(format!(
                        "{arg}: more --tf than the {} channels of {}",
                        tf_list.len(),
                        path.display()
                    )));
                }
                let t = mdwt_io::tf_file::tf_from_arg(arg)?;
                warnings.extend(t.warnings);
                tf_list[i] = Some(t.tf);
            }
            let volume = Arc::new(loaded.volume);
            let tfs = complete(&tf_list);
            let mut s = Scene::from_volume(volume, tfs);
            s.instances[0].macrocell_size = loaded.macrocell_size;
            (s, path.display().to_string())
        }
        (None, false) => {
            if tfs.len() > args.raw.len() {
                return Err(CliError(format!(
                    "{}: more --tf than --raw files ({} > {})",
                    tfs[args.raw.len()],
                    tfs.len(),
                    args.raw.len()
                )));
            }
            let scalar_type = match &args.scalar_type {
                Some(t) => Some(ScalarType::parse(t).ok_or_else(|| {
                    CliError(format!(
                        "--type: unknown voxel type `{t}` (accepted: {})",
                        type_names()
                    ))
                })?),
                None => None,
            };
            let opts = RawOptions {
                dims: args.dims.map(UVec3::from_array),
                scalar_type,
            };
            let spacing = Vec3::from_array(args.spacing.unwrap_or([1.0; 3]));
            if !(spacing.is_finite() && spacing.min_element() > 0.0) {
                return Err(CliError(format!("--spacing: {spacing} must be positive")));
            }
            let volume = load_raw_volume(&args.raw, &opts, spacing)?;
            // Channels without a --tf get default maps here, as for manifests: every
            // consumer of the scene (`info` too) sees one TF per channel.
            let mut tf_list = vec![None; volume.num_channels()];
            for (slot, arg) in tf_list.iter_mut().zip(tfs) {
                let t = mdwt_io::tf_file::tf_from_arg(arg)?;
                warnings.extend(t.warnings);
                *slot = Some(t.tf);
            }
            let label = args
                .raw
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ");
            (
                Scene::from_volume(Arc::new(volume), complete(&tf_list)),
                label,
            )
        }
        (None, true) => {
            if !tfs.is_empty() {
                return Err(CliError("--tf needs --raw files or a scene".into()));
            }
            (
                mdwt_core::demo::demo_scene(),
                "built-in demo scene".to_string(),
            )
        }
    };
    for inst in &scene.instances {
        for c in inst.volume.channels() {
            if c.non_finite() > 0 {
                warnings.push(format!(
                    "channel {}: {} non-finite voxels carry no medium",
                    c.name(),
                    c.non_finite()
                ));
            }
        }
    }
    if scene.instances.iter().all(|i| i.macrocell_size.is_none()) {
        scene
            .instances
            .iter_mut()
            .for_each(|i| i.macrocell_size = Some(args.macrocell));
    }
    Ok(Input {
        scene,
        label,
        load_seconds: start.elapsed().as_secs_f64(),
        warnings,
    })
}

/// Whether `path` names a glTF scene (by extension).
fn is_gltf(path: &std::path::Path) -> bool {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    ext.eq_ignore_ascii_case("gltf") || ext.eq_ignore_ascii_case("glb")
}

/// Channels without a TF get the default colour map of their index.
fn complete(tfs: &[Option<TransferFunction>]) -> Vec<TransferFunction> {
    tfs.iter()
        .enumerate()
        .map(|(i, t)| {
            t.clone()
                .unwrap_or_else(|| mdwt_core::colormap::default_for_channel(i))
        })
        .collect()
}

fn type_names() -> String {
    ScalarType::ALL
        .iter()
        .map(|t| t.name())
        .collect::<Vec<_>>()
        .join(", ")
}
