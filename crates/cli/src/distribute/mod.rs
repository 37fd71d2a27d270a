//! `--distribute` (SPEC section 9): one image from the ranks of `mpirun`. What is
//! exchanged and why it is exact is `mdwt_integrator`'s (its `render::distributed`
//! and `brick` modules); this module gets the inputs to every rank, each rank only
//! the voxels of its bricks where the file format lets it (raw files, uncompressed
//! NIfTI, raw NRRD, binary legacy VTK and appended raw VTK XML are read by offset),
//! and carries the messages over MPI (the `mpi` module, behind the `mpi`
//! feature). `mdwt info --distribute bricks --ranks P` uses the same layout code
//! without MPI.

// Without MPI only `info`'s layout is reachable.
#![cfg_attr(not(feature = "mpi"), allow(dead_code))]

#[cfg(feature = "mpi")]
mod mpi;

use crate::CliError;
use crate::args::{RenderArgs, ViewArgs, VolumeArgs};
use crate::input;
use glam::UVec3;
use mdwt_core::{BakedTf, ScalarType, Scene, TransferFunction};
use mdwt_integrator::brick::{
    BrickLayout, ChannelRows, Occupancy, VoxelRows, WholeVolume, scan_slab, slab_cells,
};
use mdwt_io::volume_file::{
    ChannelLayout, ChannelVoxels, VolumeFormat, layout_from_files, open_volume_file,
};
use std::process::ExitCode;

/// How the ranks share the render.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Every rank holds the scene and renders a share of every pixel's samples.
    Samples,
    /// Every rank holds one brick of each volume.
    Bricks,
}

impl Mode {
    /// Parses `--distribute`.
    pub fn parse(s: &str) -> Result<Self, CliError> {
        match s {
            "samples" => Ok(Self::Samples),
            "bricks" => Ok(Self::Bricks),
            other => Err(CliError(format!(
                "--distribute: unknown mode `{other}` (accepted: samples, bricks)"
            ))),
        }
    }
}

/// Whether this process was started by an MPI launcher (`mpirun`, `mpiexec`, `srun`
/// with PMI/PMIx), so that `render` takes part in a distributed render even without
/// `--distribute`. Always false without the `mpi` feature.
pub fn launched_by_mpi() -> bool {
    cfg!(feature = "mpi")
        && [
            "OMPI_COMM_WORLD_SIZE",
            "PMI_SIZE",
            "PMIX_RANK",
            "MPI_LOCALNRANKS",
        ]
        .iter()
        .any(|v| std::env::var_os(v).is_some())
}

/// `mdwt render` over MPI.
pub fn run(a: RenderArgs) -> Result<ExitCode, CliError> {
    let mode = match &a.distribute {
        Some(m) => Mode::parse(m)?,
        None => Mode::Samples,
    };
    #[cfg(feature = "mpi")]
    {
        mpi::run(a, mode)
    }
    #[cfg(not(feature = "mpi"))]
    {
        let _ = (a, mode);
        Err(CliError(
            "--distribute: this mdwt was built without MPI (build it with `cargo build \
             --release -p mdwt-cli --features mpi` and run it under mpirun)"
                .into(),
        ))
    }
}

/// One volume instance as bricks are cut from it: its channels as rows of voxels and
/// what its bricks need of the whole.
pub struct BrickSource {
    /// Where it comes from, for messages.
    pub label: String,
    /// Its channels.
    pub rows: Vec<Box<dyn VoxelRows>>,
    /// Placement of the whole volume (its value ranges come from the scan).
    pub whole: WholeVolume,
    /// One TF per channel.
    pub tfs: Vec<TransferFunction>,
    /// Macrocell edge in voxels.
    pub macrocell: u32,
    /// Unit distance in force.
    pub unit_distance: f32,
}

impl BrickSource {
    /// Voxels per axis.
    pub fn dims(&self) -> UVec3 {
        self.whole.dims
    }

    /// Bytes of one voxel of every channel.
    pub fn voxel_bytes(&self) -> u64 {
        self.rows
            .iter()
            .map(|r| r.scalar_type().size() as u64)
            .sum()
    }

    /// Bytes of the whole volume's voxels.
    pub fn data_bytes(&self) -> u64 {
        self.dims().as_u64vec3().element_product() * self.voxel_bytes()
    }
}

/// A channel of a file as [`VoxelRows`], read by offset.
struct OffsetRows(mdwt_io::FileRows);

impl VoxelRows for OffsetRows {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn dims(&self) -> UVec3 {
        self.0.dims()
    }
    fn scalar_type(&self) -> ScalarType {
        self.0.scalar_type()
    }
    fn read_voxels(&self, x0: u32, y: u32, z: u32, out: &mut [u8]) -> Result<(), String> {
        self.0.read_voxels(x0, y, z, out).map_err(|e| e.to_string())
    }
}

/// A channel of a file opened by offset as [`VoxelRows`]: its file opened for reading
/// by offset, or its voxels in memory where the format had them loaded whole.
fn rows_of(c: &ChannelLayout) -> Result<Box<dyn VoxelRows>, CliError> {
    Ok(match &c.voxels {
        ChannelVoxels::Stored { voxels, index } => Box::new(OffsetRows(mdwt_io::FileRows::open(
            voxels.clone(),
            *index,
            &c.name,
        )?)),
        ChannelVoxels::Loaded(channel) => Box::new(ChannelRows(channel.clone())),
    })
}

/// The input of a `bricks` render: the scene without its volumes (surfaces, lights,
/// camera, settings) and the volumes as sources of bricks.
pub struct BrickInput {
    /// The scene; its instances are not rendered (the bricks replace them).
    pub scene: Scene,
    /// One source per volume instance.
    pub sources: Vec<BrickSource>,
    /// Where it comes from, for messages.
    pub label: String,
    /// Warnings from loading.
    pub warnings: Vec<String>,
    /// The inputs every rank loaded whole before cutting its bricks, each with the
    /// reason; empty when every voxel is read by offset (each rank reads only its
    /// part).
    pub loaded_whole: Vec<String>,
}

/// Opens the input of a `bricks` render. Volume files and manifests whose channels
/// are stored uncompressed at a known offset (raw, `.nii`, `.hdr`/`.img`, NRRD
/// `encoding: raw`, `BINARY` legacy VTK, appended raw uncompressed VTK XML) are opened
/// without reading a voxel (each rank reads its slab for the layout, then its brick);
/// compressed, base64 and text encodings and TIFF files are loaded whole, and so are
/// glTF scenes, and their bricks copied out (the whole
/// volume is freed before the render starts). The volume and its placement are those
/// of the single-process load: the same header code and placement rules
/// ([`mdwt_io::volume_file::open_volume_file`]).
pub fn brick_input(volume: &VolumeArgs, view: &ViewArgs) -> Result<BrickInput, CliError> {
    let files = input::volume_files(volume);
    let described = volume
        .scene
        .as_ref()
        .filter(|p| input::is_gltf(p) || input::is_manifest(p));
    match described {
        None if !files.is_empty() => files_input(&files, volume, view),
        Some(p) if files.is_empty() && input::is_manifest(p) => manifest_input(p, volume, view),
        _ => {
            let mut input = crate::setup::scene(volume, view)?;
            let sources = sources_of_scene(&input.scene, view.unit_distance);
            input.scene.instances.clear();
            let why = match described {
                Some(_) => "a glTF scene",
                None => "the built-in demo scene",
            };
            Ok(BrickInput {
                scene: input.scene,
                sources,
                loaded_whole: vec![format!("{} ({why})", input.label)],
                label: input.label,
                warnings: input.warnings,
            })
        }
    }
}

/// The scene of a `bricks` render without volumes: the view options applied to an
/// empty scene, as [`mdwt_setup::load`] applies them to a loaded one.
fn empty_scene(options: &mdwt_setup::Options) -> Result<Scene, CliError> {
    mdwt_setup::check_view(options)?;
    let mut scene = Scene::default();
    mdwt_setup::apply_view(&mut scene, options)?;
    Ok(scene)
}

/// The files of one layout that were loaded whole, as the note names them.
fn whole_files<'a>(files: impl IntoIterator<Item = (&'a std::path::Path, &'a str)>) -> Vec<String> {
    files
        .into_iter()
        .map(|(p, why)| format!("{} ({why})", p.display()))
        .collect()
}

/// `--volume`/`--raw` files as one brick source, with the checks, placement, TFs and
/// warnings of the single-process load ([`mdwt_setup::read_files`] and
/// [`mdwt_setup::scene_from_files`]).
fn files_input(
    files: &[std::path::PathBuf],
    volume: &VolumeArgs,
    view: &ViewArgs,
) -> Result<BrickInput, CliError> {
    let options = crate::setup::options(volume, view)?;
    let scene = empty_scene(&options)?;
    let opts = mdwt_setup::raw_options(&options);
    // Before anything is opened, as the single-process load does.
    mdwt_setup::check_raw_dims(files, &opts)?;
    let opened = files
        .iter()
        .map(|p| open_volume_file(p, &opts))
        .collect::<Result<Vec<_>, _>>()?;
    if (opts.dims.is_some() || opts.scalar_type.is_some())
        && opened.iter().all(|f| f.format != VolumeFormat::Raw)
    {
        return Err(CliError(format!(
            "{}: --dims and --type apply to raw files; a {} file carries its own",
            opened[0].path.display(),
            opened[0].format.name()
        )));
    }
    let spacing = match options.spacing {
        Some(s) if !(s.is_finite() && s.min_element() > 0.0) => {
            return Err(CliError(format!("--spacing: {s} must be positive")));
        }
        s => s,
    };
    let mut warnings: Vec<String> = opened.iter().flat_map(|f| f.warnings.clone()).collect();
    let chosen: Vec<_> = opened
        .iter()
        .map(|f| (f, f.channels.iter().collect::<Vec<_>>()))
        .collect();
    let placed = layout_from_files(&chosen, spacing)?;
    warnings.extend(placed.warnings.iter().cloned());
    let n = placed.channels.len();
    if options.tfs.len() > n {
        return Err(CliError(format!(
            "{}: more --tf than the {n} channels of the --volume/--raw files ({} > {n})",
            view.tf[n],
            options.tfs.len()
        )));
    }
    let mut tfs = Vec::with_capacity(n);
    for i in 0..n {
        tfs.push(match options.tfs.get(i) {
            Some(spec) => {
                let t = mdwt_setup::resolve_tf(spec, i, options.naming)?;
                warnings.extend(t.warnings);
                t.tf
            }
            // Channels without a TF get the default colour map of their index.
            None => mdwt_core::colormap::default_for_channel(i),
        });
    }
    let label = files
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let loaded_whole = whole_files(
        opened
            .iter()
            .filter_map(|f| Some((f.path.as_path(), f.loaded_whole.as_deref()?))),
    );
    let source = BrickSource {
        label: label.clone(),
        rows: placed
            .channels
            .iter()
            .map(rows_of)
            .collect::<Result<_, _>>()?,
        whole: WholeVolume {
            dims: placed.dims,
            spacing: placed.placement.spacing,
            transform: placed.transform,
            value_ranges: Vec::new(),
        },
        tfs,
        macrocell: volume.macrocell.unwrap_or(crate::args::DEFAULT_MACROCELL),
        unit_distance: view.unit_distance.unwrap_or(1.0),
    };
    Ok(BrickInput {
        scene,
        sources: vec![source],
        label,
        warnings,
        loaded_whole,
    })
}

/// A volume manifest (`volume.json` or its directory) as one brick source, with the
/// checks, TFs and warnings of the single-process load ([`mdwt_setup::load_scene`]).
fn manifest_input(
    path: &std::path::Path,
    volume: &VolumeArgs,
    view: &ViewArgs,
) -> Result<BrickInput, CliError> {
    let options = crate::setup::options(volume, view)?;
    let scene = empty_scene(&options)?;
    let loaded = mdwt_io::manifest::open_volume_path(path)?;
    if options.dims.is_some() || options.scalar_type.is_some() || options.spacing.is_some() {
        return Err(CliError(format!(
            "{}: --dims, --type and --spacing apply to volume files; the manifest sets them",
            path.display()
        )));
    }
    let mut warnings = loaded.warnings;
    let mut tf_list = loaded.transfer_functions;
    for (i, spec) in options.tfs.iter().enumerate() {
        if i >= tf_list.len() {
            return Err(CliError(format!(
                "{}: more --tf than the {} channels of {}",
                view.tf[i],
                tf_list.len(),
                path.display()
            )));
        }
        let t = mdwt_setup::resolve_tf(spec, i, options.naming)?;
        warnings.extend(t.warnings);
        tf_list[i] = Some(t.tf);
    }
    let tfs = tf_list
        .into_iter()
        .enumerate()
        .map(|(i, t)| t.unwrap_or_else(|| mdwt_core::colormap::default_for_channel(i)))
        .collect();
    let layout = loaded.layout;
    let label = path.display().to_string();
    let source = BrickSource {
        label: label.clone(),
        rows: layout
            .channels
            .iter()
            .map(rows_of)
            .collect::<Result<_, _>>()?,
        whole: WholeVolume {
            dims: layout.dims,
            spacing: layout.placement.spacing,
            transform: layout.transform,
            value_ranges: Vec::new(),
        },
        tfs,
        macrocell: volume
            .macrocell
            .or(loaded.macrocell_size)
            .unwrap_or(crate::args::DEFAULT_MACROCELL),
        // As the single-process load: `--unit-distance` over the manifest's own.
        unit_distance: view.unit_distance.or(loaded.unit_distance).unwrap_or(1.0),
    };
    Ok(BrickInput {
        scene,
        sources: vec![source],
        label,
        warnings,
        loaded_whole: whole_files(
            loaded
                .loaded_whole
                .iter()
                .map(|(p, why)| (p.as_path(), why.as_str())),
        ),
    })
}

/// The volume instances of a loaded scene as brick sources (their channels in memory).
pub fn sources_of_scene(scene: &Scene, unit_distance: Option<f32>) -> Vec<BrickSource> {
    scene
        .instances
        .iter()
        .enumerate()
        .map(|(i, inst)| {
            let v = &inst.volume;
            BrickSource {
                label: format!("instance {i}"),
                rows: v
                    .channels()
                    .iter()
                    .map(|c| Box::new(ChannelRows(c.clone())) as Box<dyn VoxelRows>)
                    .collect(),
                whole: WholeVolume {
                    dims: v.dims(),
                    spacing: v.spacing(),
                    transform: inst.transform,
                    value_ranges: Vec::new(),
                },
                tfs: inst.transfer_functions.clone(),
                macrocell: inst
                    .macrocell_size
                    .unwrap_or(crate::args::DEFAULT_MACROCELL),
                unit_distance: inst.resolved_unit_distance(unit_distance, scene.unit_distance),
            }
        })
        .collect()
}

/// The reductions the layout needs, over the ranks that scan a volume together
/// ([`Alone`] for one process that scans it all).
pub trait Reduce {
    /// This rank.
    fn rank(&self) -> usize;
    /// Ranks scanning.
    fn ranks(&self) -> usize;
    /// Element-wise minimum over the ranks, in place.
    fn min_f64(&self, v: &mut [f64]);
    /// Element-wise sum over the ranks, in place.
    fn sum_u64(&self, v: &mut [u64]);
    /// Whether `ok` holds on every rank.
    fn all_ok(&self, ok: bool) -> bool {
        let mut v = [u64::from(!ok)];
        self.sum_u64(&mut v);
        v[0] == 0
    }
}

/// One process doing all the scanning.
pub struct Alone;

impl Reduce for Alone {
    fn rank(&self) -> usize {
        0
    }
    fn ranks(&self) -> usize {
        1
    }
    fn min_f64(&self, _: &mut [f64]) {}
    fn sum_u64(&self, _: &mut [u64]) {}
}

/// What the scan of a whole volume gives every rank.
pub struct Plan {
    /// The bricks, one per process.
    pub layout: BrickLayout,
    /// Non-finite voxels per channel (for the warnings).
    pub non_finite: Vec<u64>,
    /// Bytes of macrocell ranges and majorants per macrocell.
    pub accel_bytes_per_cell: u64,
}

/// Scans `source` together with the other ranks of `comm` (each its even share of
/// the macrocell layers, streamed), completes its value ranges, and splits it into
/// `parts` bricks balanced by the macrocells that hold medium under its TFs. Every
/// rank gets the same plan, or the same failure: `Err(None)` where another rank failed
/// (it has the message).
pub fn plan(
    source: &mut BrickSource,
    comm: &impl Reduce,
    parts: usize,
) -> Result<Plan, Option<CliError>> {
    let fail = |e: &dyn std::fmt::Display| CliError(format!("{}: {e}", source.label));
    let rows: Vec<&dyn VoxelRows> = source.rows.iter().map(|r| r.as_ref()).collect();
    let dims = source.whole.dims;
    let m = source.macrocell.max(1);
    let cd = UVec3::new(dims.x.div_ceil(m), dims.y.div_ceil(m), dims.z.div_ceil(m));
    let nc = rows.len();
    if source.tfs.len() != nc {
        return Err(Some(CliError(format!(
            "{}: {} transfer functions for {nc} channels",
            source.label,
            source.tfs.len()
        ))));
    }
    let scan = scan_slab(&rows, m, slab_cells(cd.z, comm.rank(), comm.ranks()));
    // Every rank takes part in the reductions below, or none does.
    let scan = match (comm.all_ok(scan.is_ok()), scan) {
        (true, Ok(scan)) => scan,
        (_, Err(e)) => return Err(Some(fail(&e))),
        (false, Ok(_)) => return Err(None),
    };
    let layer = (cd.x as usize) * (cd.y as usize);
    let cells = layer * cd.z as usize;
    // The whole volume's value ranges (the TFs' default domains) first: with them
    // every rank knows which of its slab's cells hold medium, and the grid's occupancy
    // is assembled as bits (disjoint slabs, so a sum is an or).
    let mut vr: Vec<f64> = scan
        .value_ranges
        .iter()
        .flat_map(|r| r.map_or([f64::INFINITY; 2], |r| [r.min, -r.max]))
        .collect();
    comm.min_f64(&mut vr);
    let mut non_finite = scan.non_finite.clone();
    comm.sum_u64(&mut non_finite);
    source.whole.value_ranges = vr
        .chunks_exact(2)
        .map(|r| {
            (r[0] <= -r[1]).then_some(mdwt_core::volume::ValueRange {
                min: r[0],
                max: -r[1],
            })
        })
        .collect();
    let baked: Vec<BakedTf> = source
        .tfs
        .iter()
        .zip(&source.whole.value_ranges)
        .map(|(tf, &r)| BakedTf::new(tf, r, source.unit_distance))
        .collect();
    let mut bits = vec![0u64; cells.div_ceil(64)];
    let base = scan.z_cells.start as usize * layer;
    for (i, occupied) in Occupancy::of_ranges(&scan.ranges, &baked)
        .into_iter()
        .enumerate()
    {
        if occupied {
            bits[(base + i) / 64] |= 1 << ((base + i) % 64);
        }
    }
    drop(scan);
    comm.sum_u64(&mut bits);
    let cells: Vec<bool> = (0..cells)
        .map(|c| bits[c / 64] >> (c % 64) & 1 == 1)
        .collect();
    let occupancy =
        Occupancy::new(cd, cells).ok_or_else(|| Some(fail(&"occupancy of the macrocell grid")))?;
    let layout = BrickLayout::split(&occupancy, dims, m, parts).map_err(|e| Some(fail(&e)))?;
    Ok(Plan {
        layout,
        non_finite,
        // Ranges ([f32; 2] per channel) and majorants (one per channel, sum and max).
        accel_bytes_per_cell: nc as u64 * 8 + (nc as u64 + 2) * 4,
    })
}

/// `mdwt info --distribute bricks --ranks P`: the layout of every instance of the
/// loaded `scene` over `ranks` processes and what each would hold, as text and JSON.
pub fn info_layout(
    scene: &Scene,
    ranks: usize,
    gradient_shading: bool,
) -> Result<(String, serde_json::Value), CliError> {
    use std::fmt::Write as _;
    let apron = mdwt_integrator::brick::apron(gradient_shading);
    let mut text = String::new();
    let mut json = Vec::new();
    let mut per_rank = vec![0u64; ranks];
    for (i, mut source) in sources_of_scene(scene, None).into_iter().enumerate() {
        let plan = plan(&mut source, &Alone, ranks)
            .map_err(|e| e.unwrap_or_else(|| CliError("the layout failed".into())))?;
        let dims = source.dims();
        let total = dims.as_u64vec3().element_product();
        let vb = source.voxel_bytes();
        let whole_bytes = source.data_bytes();
        let _ = writeln!(
            text,
            "bricks of instance {i} over {ranks} ranks ({} voxels, {} channel(s), {} of voxel data, macrocell {}, apron {apron}):",
            dims_text(dims),
            source.rows.len(),
            bytes_text(whole_bytes),
            source.macrocell
        );
        let occupied: u64 = plan.layout.bricks.iter().map(|b| b.occupied).sum();
        let mut bricks = Vec::new();
        for (r, b) in plan.layout.bricks.iter().enumerate() {
            let held = if b.is_empty() {
                0
            } else {
                b.data_voxels(dims, apron)
            };
            let bytes = held * vb
                + b.cells() * plan.accel_bytes_per_cell
                + if b.is_empty() {
                    0
                } else {
                    let (lo, hi) = b.data_box(dims, apron);
                    mdwt_integrator::brick::fine_bytes(hi - lo, source.rows.len(), source.macrocell)
                };
            per_rank[r] += bytes;
            let (lo, hi) = b.data_box(dims, apron);
            if b.is_empty() {
                let _ = writeln!(text, "  rank {r}: empty");
            } else {
                let _ = writeln!(
                    text,
                    "  rank {r}: voxels [{}, {}) ({:.1}% of the volume), held with apron [{}, {}); {} of {occupied} occupied macrocells; holds {}",
                    vec_text(b.voxels_lo),
                    vec_text(b.voxels_hi),
                    100.0 * b.voxels() as f64 / total as f64,
                    vec_text(lo),
                    vec_text(hi),
                    b.occupied,
                    bytes_text(bytes)
                );
            }
            bricks.push(serde_json::json!({
                "rank": r,
                "cells_lo": b.cells_lo.to_array(),
                "cells_hi": b.cells_hi.to_array(),
                "voxels_lo": b.voxels_lo.to_array(),
                "voxels_hi": b.voxels_hi.to_array(),
                "held_lo": lo.to_array(),
                "held_hi": hi.to_array(),
                "voxels": b.voxels(),
                "held_voxels": held,
                "occupied_cells": b.occupied,
                "bytes": bytes,
            }));
        }
        json.push(serde_json::json!({
            "instance": i,
            "dims": dims.to_array(),
            "macrocell": source.macrocell,
            "apron": apron,
            "data_bytes": whole_bytes,
            "occupied_cells": occupied,
            "bricks": bricks,
        }));
    }
    let worst = per_rank.iter().copied().max().unwrap_or(0);
    let _ = writeln!(
        text,
        "memory per rank (voxels with apron, macrocell ranges and majorants, fine majorants of bricks small enough for them; plus the image's sums and the surfaces, replicated): at most {}",
        bytes_text(worst)
    );
    Ok((
        text,
        serde_json::json!({
            "ranks": ranks,
            "instances": json,
            "bytes_per_rank": per_rank,
        }),
    ))
}

fn dims_text(d: UVec3) -> String {
    format!("{}x{}x{}", d.x, d.y, d.z)
}

fn vec_text(d: UVec3) -> String {
    format!("{},{},{}", d.x, d.y, d.z)
}

/// Bytes in binary units.
pub fn bytes_text(b: u64) -> String {
    let b = b as f64;
    if b >= (1u64 << 30) as f64 {
        format!("{:.2} GiB", b / (1u64 << 30) as f64)
    } else if b >= (1u64 << 20) as f64 {
        format!("{:.1} MiB", b / (1u64 << 20) as f64)
    } else if b >= 1024.0 {
        format!("{:.1} KiB", b / 1024.0)
    } else {
        format!("{b} B")
    }
}

/// This process's peak resident memory (`VmHWM`), where the system tells it.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// CPU seconds this process has used so far, all threads (`utime + stime` of
/// `/proc/self/stat`, in the kernel's 100 Hz ticks), where the system tells it.
pub fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) may hold spaces; the fields after it are plain.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: u64 = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    Some(ticks as f64 / 100.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdwt_io::raw::RawOptions;
    use mdwt_io::volume_file::{load_volume_file, open_volume_file};
    use mdwt_test_support::formats::{Elem, Nifti, write_nrrd};
    use std::path::Path;

    /// The bricks of `path` read by offset equal those cut from the whole-file load,
    /// for every brick of 3- and 4-way layouts, with the apron of plain and gradient
    /// shading.
    fn bricks_read_by_offset_as_whole(path: &Path) {
        let whole = load_volume_file(path, &RawOptions::default()).unwrap();
        let open = open_volume_file(path, &RawOptions::default()).unwrap();
        assert_eq!(open.loaded_whole, None);
        let offset_rows: Vec<Box<dyn VoxelRows>> =
            open.channels.iter().map(|c| rows_of(c).unwrap()).collect();
        assert!(
            open.channels
                .iter()
                .all(|c| matches!(c.voxels, ChannelVoxels::Stored { .. }))
        );
        let whole_rows: Vec<Box<dyn VoxelRows>> = whole
            .channels
            .iter()
            .map(|c| Box::new(ChannelRows(c.channel.clone())) as Box<dyn VoxelRows>)
            .collect();
        let dims = offset_rows[0].dims();
        let n = offset_rows.len();
        for parts in [3, 4] {
            let mut source = BrickSource {
                label: path.display().to_string(),
                // The layout's scan reads by offset too.
                rows: open.channels.iter().map(|c| rows_of(c).unwrap()).collect(),
                whole: WholeVolume {
                    dims,
                    spacing: glam::Vec3::ONE,
                    transform: glam::Affine3A::IDENTITY,
                    value_ranges: Vec::new(),
                },
                tfs: (0..n)
                    .map(mdwt_core::colormap::default_for_channel)
                    .collect(),
                macrocell: 4,
                unit_distance: 1.0,
            };
            let plan = plan(&mut source, &Alone, parts).unwrap();
            let nonempty = plan.layout.bricks.iter().filter(|b| !b.is_empty()).count();
            assert!(
                nonempty >= 2,
                "{parts} parts: {nonempty} bricks hold voxels"
            );
            for b in plan.layout.bricks.iter().filter(|b| !b.is_empty()) {
                for apron in [1, 2] {
                    let by_offset: Vec<&dyn VoxelRows> =
                        offset_rows.iter().map(|r| r.as_ref()).collect();
                    let loaded: Vec<&dyn VoxelRows> =
                        whole_rows.iter().map(|r| r.as_ref()).collect();
                    let a =
                        mdwt_integrator::brick::read_brick(&by_offset, b, apron, glam::Vec3::ONE)
                            .unwrap();
                    let w = mdwt_integrator::brick::read_brick(&loaded, b, apron, glam::Vec3::ONE)
                        .unwrap();
                    assert_eq!(a.dims(), w.dims());
                    for (x, y) in a.channels().iter().zip(w.channels()) {
                        assert_eq!(x.name(), y.name());
                        assert!(
                            x.data().to_le_bytes() == y.data().to_le_bytes(),
                            "{}: brick {b:?}, apron {apron}",
                            path.display()
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn nifti_and_nrrd_bricks_read_by_offset_equal_the_whole_load() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // A scaled big-endian 4-D NIfTI-1 (two float32 channels once scaled).
        let mut h = Nifti::new(&[23, 17, 14, 2], Elem::I16);
        h.big = true;
        h.scale = (0.25, 3.0);
        let p = h.write(d, "t.nii", &Elem::I16.values(23 * 17 * 14 * 2, true));
        bricks_read_by_offset_as_whole(&p);
        // A NIfTI-2 .hdr/.img pair of float64.
        let mut h = Nifti::new(&[19, 21, 13], Elem::F64);
        h.version = 2;
        h.pair = true;
        h.vox_offset = 8;
        let p = h.write(d, "p.hdr", &Elem::F64.values(19 * 21 * 13, false));
        bricks_read_by_offset_as_whole(&p);
        // NRRD with interleaved channels, big-endian uint16, detached after a byte skip.
        let mut data = vec![7u8; 5];
        data.extend(Elem::U16.values(3 * 18 * 15 * 16, true));
        std::fs::write(d.join("n.raw"), &data).unwrap();
        let f = [
            "type: ushort",
            "dimension: 4",
            "sizes: 3 18 15 16",
            "endian: big",
            "encoding: raw",
            "kinds: vector domain domain domain",
            "byte skip: 5",
            "data file: n.raw",
        ]
        .map(String::from);
        let p = write_nrrd(d, "n.nhdr", &f, None);
        bricks_read_by_offset_as_whole(&p);
    }
}
