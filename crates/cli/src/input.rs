//! Turning the volume arguments into a scene: argv → [`mdwt_setup`] options and source,
//! which load it as every front end does.

use crate::CliError;
use crate::args::VolumeArgs;
use glam::{UVec3, Vec3};
use mdwt_core::Scene;
use mdwt_io::volume_file::VolumeFile;
use mdwt_setup::{Naming, Options, Source, TfSpec};
use std::path::PathBuf;
use std::time::Instant;

pub use mdwt_setup::{Input, is_gltf, is_manifest};

/// The options of the volume arguments and `--tf` files.
pub fn volume_options(args: &VolumeArgs, tfs: &[String]) -> Result<Options, CliError> {
    let scalar_type = match &args.scalar_type {
        Some(t) => Some(mdwt_setup::parse_scalar_type(t, Naming::Flags)?),
        None => None,
    };
    Ok(Options {
        dims: args.dims.map(UVec3::from_array),
        scalar_type,
        spacing: args.spacing.map(Vec3::from_array),
        macrocell: args.macrocell,
        tfs: tfs.iter().map(|t| TfSpec::Arg(t.clone())).collect(),
        ..Options::default()
    })
}

/// What the volume arguments name: a glTF scene or manifest (the positional argument),
/// volume files, or the demo.
pub fn source(args: &VolumeArgs) -> Result<Source, CliError> {
    let described = args
        .scene
        .as_deref()
        .filter(|p| is_gltf(p) || is_manifest(p));
    Ok(Source::scene_or_files(
        described,
        volume_files(args),
        Naming::Flags,
    )?)
}

/// Loads the scene named by `args` and `tfs`: a glTF scene (`.gltf`, `.glb`), a volume
/// directory or manifest, volume files of any supported format, or the demo scene
/// when none is given.
pub fn load(args: &VolumeArgs, tfs: &[String]) -> Result<Input, CliError> {
    let source = source(args)?;
    let options = volume_options(args, tfs)?;
    Ok(mdwt_setup::load_scene(&source, &options)?)
}

/// The loaded scene with the checks and defaults every input gets (see
/// [`mdwt_setup::finish`]).
pub fn finish(
    scene: Scene,
    label: String,
    warnings: Vec<String>,
    args: &VolumeArgs,
    start: Instant,
) -> Input {
    let options = Options {
        macrocell: args.macrocell,
        ..Options::default()
    };
    mdwt_setup::finish(scene, label, warnings, &options, start)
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

/// Reads the volume files `files` (raw ones with the layout the flags give).
pub fn read_files(args: &VolumeArgs, files: &[PathBuf]) -> Result<Vec<VolumeFile>, CliError> {
    Ok(mdwt_setup::read_files(files, &volume_options(args, &[])?)?)
}

/// The scene of one volume instance holding every channel of `loaded`, in order, with
/// `tfs` paired to the channels, and its label (see [`mdwt_setup::scene_from_files`]).
pub fn scene_from_files(
    args: &VolumeArgs,
    loaded: &[VolumeFile],
    tfs: &[String],
    warnings: &mut Vec<String>,
) -> Result<(Scene, String), CliError> {
    let options = volume_options(args, tfs)?;
    Ok(mdwt_setup::scene_from_files(loaded, &options, warnings)?)
}
