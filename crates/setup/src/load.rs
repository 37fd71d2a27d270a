//! From a source and the options to a scene: what `mdwt render` loads, with the same
//! transfer functions, defaults and warnings whichever front end asks.

use crate::SetupError;
use crate::options::{Naming, Options, TfSpec};
use glam::{UVec3, Vec3};
use mdwt_core::{Channel, Scene, TransferFunction, Volume};
use mdwt_io::IoError;
use mdwt_io::raw::RawOptions;
use mdwt_io::tf_file::TfLoad;
use mdwt_io::volume_file::{
    VolumeFile, VolumeFormat, extension, load_volume_file, volume_from_files,
};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// What to render.
#[derive(Clone, Debug)]
pub enum Source {
    /// The built-in demo scene (`mdwt render` without input).
    Demo,
    /// A glTF scene (`.gltf`, `.glb`), or a volume directory holding `volume.json` or
    /// such a manifest: a source that sets its own layout and placement.
    Described(PathBuf),
    /// Volume files of any supported format: every array or component of every file is
    /// one channel of one volume, in order.
    Files(Vec<PathBuf>),
    /// Channels already in memory (a host's arrays or buffers), one volume at the
    /// origin with the options' spacing. `label` names them in messages.
    Channels {
        /// What messages call them (`arrays`, `channel buffers`).
        label: String,
        /// The channels, all of the same dimensions.
        channels: Vec<Arc<Channel>>,
    },
}

impl Source {
    /// The source of a scene or manifest `scene` (if given) or of volume `files`, the
    /// demo when neither is given; both is an error naming the scene.
    pub fn scene_or_files(
        scene: Option<&Path>,
        files: Vec<PathBuf>,
        naming: Naming,
    ) -> Result<Source, SetupError> {
        match scene {
            Some(path) if !files.is_empty() => Err(SetupError::Usage(format!(
                "{}: give either a scene or manifest, or {}, not both",
                path.display(),
                naming.files()
            ))),
            Some(path) => Ok(Source::Described(path.to_path_buf())),
            None if files.is_empty() => Ok(Source::Demo),
            None => Ok(Source::Files(files)),
        }
    }

    /// The source of `paths` as a binding receives them: a scene or manifest alone, or
    /// volume files.
    pub fn from_paths(paths: Vec<PathBuf>, naming: Naming) -> Result<Source, SetupError> {
        match paths.split_first() {
            Some((first, rest)) if is_gltf(first) || is_manifest(first) => {
                Self::scene_or_files(Some(first), rest.to_vec(), naming)
            }
            _ => Self::scene_or_files(None, paths, naming),
        }
    }
}

/// A loaded source.
pub struct Input {
    /// The scene, with one transfer function per channel and every instance's
    /// macrocell size set.
    pub scene: Scene,
    /// Where the volume came from, for messages.
    pub label: String,
    /// Seconds spent loading.
    pub load_seconds: f64,
    /// Warnings from loading (approximated ParaView TFs, non-finite voxels, replaced
    /// spacings, …), for the front end to show.
    pub warnings: Vec<String>,
}

/// Loads `source` with `options` and applies the view options to it: what
/// `mdwt render` renders. Options about the view are checked before anything is read.
pub fn load(source: &Source, options: &Options) -> Result<Input, SetupError> {
    check_view(options)?;
    let mut input = load_scene(source, options)?;
    apply_view(&mut input.scene, options)?;
    Ok(input)
}

/// Loads `source` with the volume options (`dims`, `scalar_type`, `spacing`,
/// `macrocell`, `tfs`) only: the scene as the files describe it.
pub fn load_scene(source: &Source, options: &Options) -> Result<Input, SetupError> {
    let start = Instant::now();
    let naming = options.naming;
    let flag = |f: &str| naming.option(f);
    let mut warnings = Vec::new();
    let (scene, label) = match source {
        Source::Described(path) if is_gltf(path) => {
            if options.dims.is_some()
                || options.scalar_type.is_some()
                || options.spacing.is_some()
                || !options.tfs.is_empty()
            {
                return Err(SetupError::Usage(format!(
                    "{}: {}, {}, {} and {} apply to volume files; the scene sets them",
                    path.display(),
                    flag("dims"),
                    flag("type"),
                    flag("spacing"),
                    flag("tf")
                )));
            }
            let loaded = mdwt_io::load_gltf_scene(path)?;
            warnings.extend(loaded.warnings);
            (loaded.scene, path.display().to_string())
        }
        Source::Described(path) => {
            let loaded = mdwt_io::manifest::load_volume_path(path)?;
            if options.dims.is_some() || options.scalar_type.is_some() || options.spacing.is_some()
            {
                return Err(SetupError::Usage(format!(
                    "{}: {}, {} and {} apply to volume files; the manifest sets them",
                    path.display(),
                    flag("dims"),
                    flag("type"),
                    flag("spacing")
                )));
            }
            warnings.extend(loaded.warnings);
            let mut tf_list = loaded.transfer_functions;
            for (i, spec) in options.tfs.iter().enumerate() {
                if i >= tf_list.len() {
                    return Err(SetupError::Usage(format!(
                        "{}: more {} than the {} channels of {}",
                        tf_label(spec, i, naming),
                        flag("tf"),
                        tf_list.len(),
                        path.display()
                    )));
                }
                let t = resolve_tf(spec, i, naming)?;
                warnings.extend(t.warnings);
                tf_list[i] = Some(t.tf);
            }
            let volume = Arc::new(loaded.volume);
            let mut s = Scene::from_volume(volume, complete(&tf_list));
            s.instances[0].macrocell_size = loaded.macrocell_size;
            s.instances[0].unit_distance = loaded.unit_distance;
            s.instances[0].transform = loaded.transform;
            (s, path.display().to_string())
        }
        Source::Files(files) => {
            let loaded = read_files(files, options)?;
            scene_from_files(&loaded, options, &mut warnings)?
        }
        Source::Channels { label, channels } => (
            scene_from_channels(label, channels, options, &mut warnings)?,
            label.clone(),
        ),
        Source::Demo => {
            if !options.tfs.is_empty() {
                return Err(SetupError::Usage(format!(
                    "{} needs {} or a scene",
                    flag("tf"),
                    naming.files()
                )));
            }
            (
                mdwt_core::demo::demo_scene(),
                "built-in demo scene".to_string(),
            )
        }
    };
    Ok(finish(scene, label, warnings, options, start))
}

/// The loaded scene with the checks and defaults every source gets: warnings about
/// non-finite voxels, and the macrocell size (the option's over the scene's own; with
/// neither, the renderer chooses one per volume).
pub fn finish(
    mut scene: Scene,
    label: String,
    mut warnings: Vec<String>,
    options: &Options,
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
    for inst in &mut scene.instances {
        inst.macrocell_size = options.macrocell.or(inst.macrocell_size);
    }
    Input {
        scene,
        label,
        load_seconds: start.elapsed().as_secs_f64(),
        warnings,
    }
}

/// The raw-file layout the options give.
pub fn raw_options(options: &Options) -> RawOptions {
    RawOptions {
        dims: options.dims,
        scalar_type: options.scalar_type,
    }
}

/// Refuses raw files of different dims among `files` (their layouts are known from
/// names and `opts` alone) before anything is read or opened: one error naming the
/// first file and the first that differs.
pub fn check_raw_dims(files: &[PathBuf], opts: &RawOptions) -> Result<(), IoError> {
    let raw: Vec<(&PathBuf, UVec3)> = files
        .iter()
        .filter(|p| extension(p) == "raw")
        .map(|p| mdwt_io::raw::resolve_layout(p, opts).map(|l| (p, l.dims)))
        .collect::<Result<_, _>>()?;
    if let Some(&(first, d0)) = raw.first() {
        if let Some(&(p, d)) = raw.iter().find(|(_, d)| *d != d0) {
            return Err(IoError::ChannelDims {
                path: p.clone(),
                dims: d,
                first: first.clone(),
                first_dims: d0,
            });
        }
    }
    Ok(())
}

/// Reads the volume files `files` (raw ones with the layout the options give).
pub fn read_files(files: &[PathBuf], options: &Options) -> Result<Vec<VolumeFile>, SetupError> {
    let opts = raw_options(options);
    check_raw_dims(files, &opts)?;
    let loaded = files
        .iter()
        .map(|p| load_volume_file(p, &opts))
        .collect::<Result<Vec<_>, _>>()?;
    if (opts.dims.is_some() || opts.scalar_type.is_some())
        && loaded.iter().all(|f| f.format != VolumeFormat::Raw)
    {
        let naming = options.naming;
        return Err(SetupError::Usage(format!(
            "{}: {} and {} apply to raw files; a {} file carries its own",
            loaded[0].path.display(),
            naming.option("dims"),
            naming.option("type"),
            loaded[0].format.name()
        )));
    }
    Ok(loaded)
}

/// The scene of one volume instance holding every channel of `loaded`, in order, with
/// the options' TFs paired to the channels (see
/// [`volume_from_files`](mdwt_io::volume_file::volume_from_files) for placement and
/// spacing), and its label.
pub fn scene_from_files(
    loaded: &[VolumeFile],
    options: &Options,
    warnings: &mut Vec<String>,
) -> Result<(Scene, String), SetupError> {
    let spacing = checked_spacing(options)?;
    for f in loaded {
        warnings.extend(f.warnings.iter().cloned());
    }
    let chosen: Vec<_> = loaded
        .iter()
        .map(|f| (f, f.channels.iter().collect::<Vec<_>>()))
        .collect();
    let placed = volume_from_files(&chosen, spacing)?;
    warnings.extend(placed.warnings.iter().cloned());
    let tfs = paired_tfs(
        placed.volume.num_channels(),
        options,
        options.naming.the_files(),
        warnings,
    )?;
    let label = loaded
        .iter()
        .map(|f| f.path.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let mut s = Scene::from_volume(Arc::new(placed.volume), tfs);
    s.instances[0].transform = placed.transform;
    Ok((s, label))
}

/// The scene of one volume instance at the origin holding `channels` (in memory), with
/// the options' spacing and TFs: the scene of the same voxels in raw files.
fn scene_from_channels(
    label: &str,
    channels: &[Arc<Channel>],
    options: &Options,
    warnings: &mut Vec<String>,
) -> Result<Scene, SetupError> {
    let naming = options.naming;
    if options.dims.is_some() || options.scalar_type.is_some() {
        return Err(SetupError::Usage(format!(
            "{label}: {} and {} apply to raw files; {label} carry their own",
            naming.option("dims"),
            naming.option("type"),
        )));
    }
    let Some(first) = channels.first() else {
        return Err(SetupError::Usage(format!("{label}: no channels given")));
    };
    let dims = first.dims();
    if let Some((i, c)) = channels.iter().enumerate().find(|(_, c)| c.dims() != dims) {
        let d = c.dims();
        return Err(SetupError::Usage(format!(
            "{label}: channel {i} is {}x{}x{} but channel 0 is {}x{}x{}; all channels of a \
             volume share dimensions",
            d.x, d.y, d.z, dims.x, dims.y, dims.z
        )));
    }
    let spacing = checked_spacing(options)?.unwrap_or(Vec3::ONE);
    let volume = Volume::new(dims, spacing, channels.to_vec())
        .map_err(|e| SetupError::Usage(format!("{label}: {e}")))?;
    let tfs = paired_tfs(channels.len(), options, label, warnings)?;
    Ok(Scene::from_volume(Arc::new(volume), tfs))
}

/// The spacing option, checked.
fn checked_spacing(options: &Options) -> Result<Option<Vec3>, SetupError> {
    match options.spacing {
        Some(s) if !(s.is_finite() && s.min_element() > 0.0) => {
            Err(options.error("spacing", format_args!("{s} must be positive")))
        }
        s => Ok(s),
    }
}

/// One TF per channel: the options' in order, default maps for the rest. Channels
/// without a TF get default maps here, so that every consumer of the scene (`mdwt info`
/// too) sees one TF per channel.
fn paired_tfs(
    channels: usize,
    options: &Options,
    what: &str,
    warnings: &mut Vec<String>,
) -> Result<Vec<TransferFunction>, SetupError> {
    let naming = options.naming;
    let tfs = &options.tfs;
    if tfs.len() > channels {
        return Err(SetupError::Usage(format!(
            "{}: more {} than the {channels} channels of {what} ({} > {channels})",
            tf_label(&tfs[channels], channels, naming),
            naming.option("tf"),
            tfs.len(),
        )));
    }
    let mut tf_list = vec![None; channels];
    for (i, (slot, spec)) in tf_list.iter_mut().zip(tfs).enumerate() {
        let t = resolve_tf(spec, i, naming)?;
        warnings.extend(t.warnings);
        *slot = Some(t.tf);
    }
    Ok(complete(&tf_list))
}

/// The transfer function `spec` (the `index`th), validated, with its warnings.
pub fn resolve_tf(spec: &TfSpec, index: usize, naming: Naming) -> Result<TfLoad, SetupError> {
    match spec {
        TfSpec::Arg(arg) => Ok(mdwt_io::tf_file::tf_from_arg(arg)?),
        TfSpec::Json(text) => Ok(mdwt_io::tf_file::parse_tf_json(
            text,
            &tf_label(spec, index, naming),
        )?),
        TfSpec::Tf(tf) => {
            tf.validate().map_err(|e| {
                SetupError::Usage(format!("{}: {e}", tf_label(spec, index, naming)))
            })?;
            Ok(TfLoad {
                tf: tf.clone(),
                warnings: Vec::new(),
            })
        }
    }
}

/// What messages call the `index`th transfer function: its argument on the command
/// line, its place in the list otherwise.
fn tf_label(spec: &TfSpec, index: usize, naming: Naming) -> String {
    match (spec, naming) {
        (TfSpec::Arg(arg), Naming::Flags) => arg.clone(),
        _ => format!("{}[{index}]", naming.option("tf")),
    }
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

/// Checks the view options that need no scene: unit distance, step, ambient, lights.
pub fn check_view(options: &Options) -> Result<(), SetupError> {
    let positive = |flag: &str, v: Option<f32>, what: &str| match v {
        Some(d) if !(d.is_finite() && d > 0.0) => {
            Err(options.error(flag, format_args!("{d} must be a positive {what}")))
        }
        _ => Ok(()),
    };
    positive(
        "unit-distance",
        options.unit_distance,
        "number of world units",
    )?;
    positive("step", options.step, "step in world units")?;
    if let Some(a) = options.ambient.filter(|a| !(a.is_finite() && *a >= 0.0)) {
        return Err(options.error(
            "ambient",
            format_args!("{a} must be finite and non-negative"),
        ));
    }
    for light in &options.lights {
        light.validate().map_err(|e| options.error("light", e))?;
    }
    Ok(())
}

/// Applies the view options to a loaded scene: the camera and lights replace the
/// scene's when given (and lights given so are not auto-exposed, SPEC section 3).
pub fn apply_view(scene: &mut Scene, options: &Options) -> Result<(), SetupError> {
    if let Some(camera) = options.camera {
        // Checked here so that the message names the option, not the scene.
        camera.validate().map_err(|e| options.error("camera", e))?;
        scene.camera = Some(camera);
    }
    if !options.lights.is_empty() {
        scene.lights = options.lights.clone();
        scene.exposure = None;
    }
    Ok(())
}

/// Whether `path` is a volume directory or a JSON manifest.
pub fn is_manifest(path: &Path) -> bool {
    path.is_dir() || extension(path) == "json"
}

/// Whether `path` names a glTF scene (by extension).
pub fn is_gltf(path: &Path) -> bool {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    ext.eq_ignore_ascii_case("gltf") || ext.eq_ignore_ascii_case("glb")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings_for;
    use mdwt_core::VoxelData;
    use mdwt_integrator::Renderer;

    /// The scene `source` loads to under `options`, and its pixels rendered so.
    fn rendered(source: &Source, options: &Options) -> (Scene, Vec<[f32; 4]>) {
        let input = load(source, options).unwrap();
        let s = settings_for(options, &input.scene);
        let mut r = Renderer::new(&input.scene, s).unwrap();
        r.render();
        (input.scene, r.image().pixels)
    }

    fn voxels(seed: u8) -> Vec<u8> {
        (0..6 * 5 * 4)
            .map(|i| (i as u8).wrapping_mul(seed))
            .collect()
    }

    #[test]
    fn channels_in_memory_render_as_the_same_raw_files() {
        let dir = tempfile::tempdir().unwrap();
        let dims = UVec3::new(6, 5, 4);
        let mut files = Vec::new();
        let mut channels = Vec::new();
        for (i, seed) in [3u8, 7].into_iter().enumerate() {
            let data = VoxelData::from(voxels(seed));
            let path = dir.path().join(format!("c{i}_6x5x4_uint8.raw"));
            mdwt_io::write_raw(&path, &data).unwrap();
            files.push(path);
            channels.push(Arc::new(Channel::new(format!("a{i}"), dims, data).unwrap()));
        }
        let mut options = Options {
            spacing: Some(Vec3::new(1.0, 2.0, 0.5)),
            tfs: vec![TfSpec::Arg("magma".into())],
            spp: 2,
            width: Some(24),
            ..Options::default()
        };
        let render = |source: &Source, options: &Options| {
            let (scene, pixels) = rendered(source, options);
            let inst = &scene.instances[0];
            assert_eq!(inst.macrocell_size, None, "chosen by the renderer");
            assert_eq!(inst.transfer_functions.len(), 2);
            pixels
        };
        let from_files = render(&Source::Files(files.clone()), &options);
        let label = "arrays".to_string();
        let from_memory = render(&Source::Channels { label, channels }, &options);
        assert!(from_files.iter().any(|p| p[3] > 0.0));
        assert_eq!(from_files, from_memory, "the same voxels, the same pixels");

        // Keyword naming reaches the messages.
        options.naming = Naming::Keywords;
        options.tfs = vec![TfSpec::Json("{\"color\": []}".into()); 3];
        let e = load(&Source::Files(files.clone()), &options)
            .err()
            .unwrap()
            .to_string();
        assert!(e.starts_with("tfs[2]: more tfs than the 2 channels"), "{e}");
        options.tfs.clear();
        options.spacing = Some(Vec3::new(1.0, -1.0, 1.0));
        let e = load(&Source::Files(files), &options)
            .err()
            .unwrap()
            .to_string();
        assert!(e.starts_with("spacing: [1, -1, 1] must be positive"), "{e}");
    }

    #[test]
    fn a_manifests_unit_distance_renders_as_the_option_does() {
        let dir = tempfile::tempdir().unwrap();
        let raw = dir.path().join("c_6x5x4_uint8.raw");
        mdwt_io::write_raw(&raw, &VoxelData::from(voxels(5))).unwrap();
        let manifest = |name: &str, unit: &str| {
            let path = dir.path().join(name);
            let text = format!(r#"{{ "channels": [ {{ "uri": "c_6x5x4_uint8.raw" }} ] {unit} }}"#);
            std::fs::write(&path, text).unwrap();
            Source::Described(path)
        };
        let options = Options {
            spp: 2,
            width: Some(24),
            ..Options::default()
        };
        let render = |source: &Source, options: &Options| {
            let (scene, pixels) = rendered(source, options);
            (scene.instances[0].unit_distance, pixels)
        };
        let (unit, own) = render(&manifest("own.json", r#", "unit_distance": 4"#), &options);
        assert_eq!(unit, Some(4.0));
        let flagged = Options {
            unit_distance: Some(4.0),
            ..options.clone()
        };
        let plain = manifest("plain.json", "");
        let (_, by_option) = render(&plain, &flagged);
        let (_, unscaled) = render(&plain, &options);
        assert_eq!(own, by_option);
        assert_ne!(own, unscaled, "a unit distance of 4 thins the medium");
    }

    #[test]
    fn options_are_checked_with_the_callers_names() {
        let mut o = Options::with_naming(Naming::Keywords);
        o.unit_distance = Some(-1.0);
        let e = check_view(&o).unwrap_err().to_string();
        assert_eq!(
            e,
            "unit_distance: -1 must be a positive number of world units"
        );
        o.unit_distance = None;
        o.tfs = vec![TfSpec::Arg("viridis".into())];
        let e = load(&Source::Demo, &o).err().unwrap().to_string();
        assert_eq!(e, "tfs needs volume files or a scene");
        let e = Source::from_paths(vec!["s.gltf".into(), "a.raw".into()], Naming::Keywords)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("s.gltf: give either"), "{e}");
        let e = load(&Source::Files(vec!["missing.nii".into()]), &o)
            .err()
            .unwrap();
        assert!(matches!(e.io_root(), Some(IoError::File { .. })), "{e}");
        let bad = Source::Channels {
            label: "arrays".into(),
            channels: vec![
                Arc::new(Channel::new("a", UVec3::splat(2), vec![0u8; 8].into()).unwrap()),
                Arc::new(Channel::new("b", UVec3::ONE, vec![0u8].into()).unwrap()),
            ],
        };
        o.tfs.clear();
        let e = load(&bad, &o).err().unwrap().to_string();
        assert!(
            e.contains("channel 1 is 1x1x1 but channel 0 is 2x2x2"),
            "{e}"
        );
    }
}
