//! Turning the volume arguments into a scene, through `mdwt-io`.

use crate::CliError;
use crate::args::VolumeArgs;
use glam::{UVec3, Vec3};
use mdwt_core::{ScalarType, Scene, TransferFunction};
use mdwt_io::IoError;
use mdwt_io::raw::RawOptions;
use mdwt_io::volume_file::{
    VolumeFile, VolumeFormat, extension, load_volume_file, volume_from_files,
};
use std::path::PathBuf;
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
/// directory or manifest, volume files of any supported format, or the demo scene
/// when none is given.
pub fn load(args: &VolumeArgs, tfs: &[String]) -> Result<Input, CliError> {
    let start = Instant::now();
    let mut warnings = Vec::new();
    let described = args.scene.as_ref().filter(|p| is_gltf(p) || is_manifest(p));
    let files = volume_files(args);
    let (scene, label) = match described {
        Some(path) if !(args.more.is_empty() && args.volumes.is_empty()) => {
            return Err(CliError(format!(
                "{}: give either a scene or manifest, or volume files (--volume, --raw), not both",
                path.display()
            )));
        }
        Some(path) if is_gltf(path) => {
            if args.dims.is_some()
                || args.scalar_type.is_some()
                || args.spacing.is_some()
                || !tfs.is_empty()
            {
                return Err(CliError(format!(
                    "{}: --dims, --type, --spacing and --tf apply to volume files; the scene sets them",
                    path.display()
                )));
            }
            let loaded = mdwt_io::load_gltf_scene(path)?;
            warnings.extend(loaded.warnings);
            (loaded.scene, path.display().to_string())
        }
        Some(path) => {
            let loaded = mdwt_io::manifest::load_volume_path(path)?;
            if args.dims.is_some() || args.scalar_type.is_some() || args.spacing.is_some() {
                return Err(CliError(format!(
                    "{}: --dims, --type and --spacing apply to volume files; the manifest sets them",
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
            s.instances[0].transform = loaded.transform;
            (s, path.display().to_string())
        }
        None if !files.is_empty() => {
            let loaded = read_files(args, &files)?;
            scene_from_files(args, &loaded, tfs, &mut warnings)?
        }
        None => {
            if !tfs.is_empty() {
                return Err(CliError(
                    "--tf needs volume files (--volume, --raw) or a scene".into(),
                ));
            }
            (
                mdwt_core::demo::demo_scene(),
                "built-in demo scene".to_string(),
            )
        }
    };
    Ok(finish(scene, label, warnings, args, start))
}

/// The loaded scene with the checks and defaults every input gets: warnings about
/// non-finite voxels, the `--macrocell` size (over the scene's own, else the default).
pub fn finish(
    mut scene: Scene,
    label: String,
    mut warnings: Vec<String>,
    args: &VolumeArgs,
    start: Instant,
) -> Input {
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
    // `--macrocell` wins over the scene's sizes; without it, volumes that set none get
    // the default.
    for inst in &mut scene.instances {
        inst.macrocell_size = args
            .macrocell
            .or(inst.macrocell_size)
            .or(Some(crate::args::DEFAULT_MACROCELL));
    }
    Input {
        scene,
        label,
        load_seconds: start.elapsed().as_secs_f64(),
        warnings,
    }
}

/// The volume files the arguments name, in order: the positional file and those after
/// it, then every `--volume` (`--raw`). Positional files after a missing first one
/// (cleared by `bench`) are not volume files of this volume.
pub fn volume_files(args: &VolumeArgs) -> Vec<PathBuf> {
    let positional = args
        .scene
        .iter()
        .filter(|p| !(is_gltf(p) || is_manifest(p)))
        .chain(args.scene.as_ref().map_or(&[][..], |_| &args.more[..]));
    positional.chain(&args.volumes).cloned().collect()
}

/// The raw-file layout the flags give.
pub fn raw_options(args: &VolumeArgs) -> Result<RawOptions, CliError> {
    let scalar_type = match &args.scalar_type {
        Some(t) => Some(ScalarType::parse(t).ok_or_else(|| {
            CliError(format!(
                "--type: unknown voxel type `{t}` (accepted: {})",
                type_names()
            ))
        })?),
        None => None,
    };
    Ok(RawOptions {
        dims: args.dims.map(UVec3::from_array),
        scalar_type,
    })
}

/// Reads the volume files `files` (raw ones with the layout the flags give).
pub fn read_files(args: &VolumeArgs, files: &[PathBuf]) -> Result<Vec<VolumeFile>, CliError> {
    let opts = raw_options(args)?;
    // Raw layouts are known from names and flags alone: refuse mismatched channels
    // before gigabytes are read.
    let raw: Vec<(&PathBuf, UVec3)> = files
        .iter()
        .filter(|p| extension(p) == "raw")
        .map(|p| mdwt_io::raw::resolve_layout(p, &opts).map(|l| (p, l.dims)))
        .collect::<Result<_, _>>()?;
    if let Some(&(first, d0)) = raw.first() {
        if let Some(&(p, d)) = raw.iter().find(|(_, d)| *d != d0) {
            return Err(IoError::ChannelDims {
                path: p.clone(),
                dims: d,
                first: first.clone(),
                first_dims: d0,
            }
            .into());
        }
    }
    let loaded = files
        .iter()
        .map(|p| load_volume_file(p, &opts))
        .collect::<Result<Vec<_>, _>>()?;
    if (opts.dims.is_some() || opts.scalar_type.is_some())
        && loaded.iter().all(|f| f.format != VolumeFormat::Raw)
    {
        return Err(CliError(format!(
            "{}: --dims and --type apply to raw files; a {} file carries its own",
            loaded[0].path.display(),
            loaded[0].format.name()
        )));
    }
    Ok(loaded)
}

/// The scene of one volume instance holding every channel of `loaded`, in order, with
/// `tfs` paired to the channels (see
/// [`volume_from_files`](mdwt_io::volume_file::volume_from_files) for placement and
/// `--spacing`), and its label.
pub fn scene_from_files(
    args: &VolumeArgs,
    loaded: &[VolumeFile],
    tfs: &[String],
    warnings: &mut Vec<String>,
) -> Result<(Scene, String), CliError> {
    let spacing = args.spacing.map(Vec3::from_array);
    if let Some(s) = spacing.filter(|s| !(s.is_finite() && s.min_element() > 0.0)) {
        return Err(CliError(format!("--spacing: {s} must be positive")));
    }
    for f in loaded {
        warnings.extend(f.warnings.iter().cloned());
    }
    let chosen: Vec<_> = loaded
        .iter()
        .map(|f| (f, f.channels.iter().collect::<Vec<_>>()))
        .collect();
    let placed = volume_from_files(&chosen, spacing)?;
    warnings.extend(placed.warnings.iter().cloned());
    let channels = placed.volume.num_channels();
    if tfs.len() > channels {
        return Err(CliError(format!(
            "{}: more --tf than the {channels} channels of the --volume/--raw files ({} > {channels})",
            tfs[channels],
            tfs.len(),
        )));
    }
    // Channels without a --tf get default maps here, as for manifests: every consumer
    // of the scene (`info` too) sees one TF per channel.
    let mut tf_list = vec![None; channels];
    for (slot, arg) in tf_list.iter_mut().zip(tfs) {
        let t = mdwt_io::tf_file::tf_from_arg(arg)?;
        warnings.extend(t.warnings);
        *slot = Some(t.tf);
    }
    let label = loaded
        .iter()
        .map(|f| f.path.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let mut s = Scene::from_volume(Arc::new(placed.volume), complete(&tf_list));
    s.instances[0].transform = placed.transform;
    Ok((s, label))
}

/// Whether `path` is a volume directory or a JSON manifest.
pub fn is_manifest(path: &std::path::Path) -> bool {
    path.is_dir() || extension(path) == "json"
}

/// Whether `path` names a glTF scene (by extension).
pub fn is_gltf(path: &std::path::Path) -> bool {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    ext.eq_ignore_ascii_case("gltf") || ext.eq_ignore_ascii_case("glb")
}

/// Channels without a TF get the default colour map of their index.
pub(crate) fn complete(tfs: &[Option<TransferFunction>]) -> Vec<TransferFunction> {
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
