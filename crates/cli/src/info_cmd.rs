//! `mdwt info`: volumes, channels, value ranges, grids and their memory (the paper's
//! Table 1 for this volume).

use crate::CliError;
use std::fmt::Write as _;

/// `writeln!` into the report string (writing to a `String` cannot fail).
macro_rules! outln {
    ($o:ident, $($arg:tt)*) => {
        let _ = writeln!($o, $($arg)*);
    };
}
use crate::args::InfoArgs;
use crate::input;
use glam::UVec3;
use mdwt_core::Aabb;
use mdwt_integrator::{FINE_BUDGET, FINE_CELL, VolumeMedium};
use mdwt_io::volume_file::{Placement, VolumeFile, channel_label, type_text};
use serde_json::{Value, json};

pub fn run(a: InfoArgs) -> Result<(), CliError> {
    let mut o = String::new();
    let mut json_files = Vec::new();
    let files = input::volume_files(&a.volume);
    let described = a
        .volume
        .scene
        .as_ref()
        .is_some_and(|p| input::is_gltf(p) || input::is_manifest(p));
    let input = if described || files.is_empty() {
        input::load(&a.volume, &a.tf)?
    } else {
        // Volume files: each file on its own first, then the volume they make.
        let start = std::time::Instant::now();
        let loaded = input::read_files(&a.volume, &files)?;
        for f in &loaded {
            file_section(&mut o, f);
            json_files.push(file_json(f));
        }
        let mut warnings = Vec::new();
        match input::scene_from_files(&a.volume, &loaded, &a.tf, &mut warnings) {
            Ok((scene, label)) => input::finish(scene, label, warnings, &a.volume, start),
            Err(CliError(e)) if loaded.len() > 1 || loaded[0].channels.len() > 1 => {
                if a.json {
                    let doc = json!({ "files": json_files, "error": e });
                    crate::print_stdout(&(serde_json::to_string_pretty(&doc)? + "\n"));
                } else {
                    outln!(o, "not one volume: {e}");
                    crate::print_stdout(&o);
                }
                return Ok(());
            }
            Err(e) => return Err(e),
        }
    };
    let sc = &input.scene;
    let layout = match (&a.distribute, a.ranks) {
        (Some(mode), Some(ranks)) => match crate::distribute::Mode::parse(mode)? {
            crate::distribute::Mode::Bricks => Some(crate::distribute::info_layout(
                sc,
                ranks as usize,
                a.gradient_shading,
            )?),
            crate::distribute::Mode::Samples => {
                return Err(CliError(
                    "--distribute: info describes the bricks layout (samples mode holds the whole scene on every rank)".into(),
                ));
            }
        },
        _ => None,
    };
    let reports = sc
        .instances
        .iter()
        .enumerate()
        .map(|(i, inst)| {
            instance_report(inst, sc)
                .map_err(|e| CliError(format!("{}: instance {i}: {e}", input.label)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    if a.json {
        let triangles: usize = sc.meshes.iter().map(|m| m.triangles.len()).sum();
        let doc = json!({
            "source": input.label,
            "files": json_files,
            "scene": {
                "instances": sc.instances.len(),
                "meshes": sc.meshes.len(),
                "triangles": triangles,
                "lights": sc.lights.len(),
                "camera": sc.camera.is_some(),
            },
            "instances": reports.iter().map(InstanceReport::json).collect::<Vec<_>>(),
            "warnings": input.warnings,
        });
        let mut doc = doc;
        if let (Some((_, layout)), Some(map)) = (&layout, doc.as_object_mut()) {
            map.insert("distribute".into(), layout.clone());
        }
        crate::print_stdout(&(serde_json::to_string_pretty(&doc)? + "\n"));
        return Ok(());
    }
    outln!(o, "source: {}", input.label);
    let triangles: usize = sc.meshes.iter().map(|m| m.triangles.len()).sum();
    outln!(
        o,
        "scene: {} volume instance(s), {} mesh(es) with {triangles} triangles, {} light(s), {}",
        sc.instances.len(),
        sc.meshes.len(),
        sc.lights.len(),
        if sc.camera.is_some() {
            "a camera"
        } else {
            "no camera (renders frame the bounds)"
        }
    );
    for (i, r) in reports.iter().enumerate() {
        r.text(&mut o, i);
    }
    if let Some((text, _)) = &layout {
        o.push_str(text);
    }
    crate::print_stdout(&o);
    Ok(())
}

/// What `mdwt info` says of one volume instance, computed once for the text and the
/// JSON forms.
struct InstanceReport {
    dims: UVec3,
    spacing: glam::Vec3,
    channels: Vec<ChannelRow>,
    macrocell: u32,
    /// Whether the renderer chose the macrocell size (nobody set one).
    chosen: bool,
    fine: Option<FineReport>,
    cell_dims: UVec3,
    cells: usize,
    empty: usize,
    base: usize,
    ranges: usize,
    multi: usize,
    single: usize,
}

/// The fine majorant level of an instance.
struct FineReport {
    size: u32,
    cell_dims: UVec3,
    ranges: usize,
    majorants: usize,
}

/// One channel's line in the instance table.
struct ChannelRow {
    name: String,
    scalar_type: &'static str,
    range: Option<(f64, f64)>,
    non_finite: u64,
}

/// Builds the medium of `inst` (as a render would) and reads its statistics.
fn instance_report(
    inst: &mdwt_core::VolumeInstance,
    scene: &mdwt_core::Scene,
) -> Result<InstanceReport, mdwt_integrator::MediumError> {
    let v = &inst.volume;
    let unit = inst.resolved_unit_distance(None, scene.unit_distance);
    let tfs = &inst.transfer_functions;
    let medium =
        VolumeMedium::with_size(v.clone(), inst.transform, tfs, unit, inst.macrocell_size)?;
    let grid = medium.cells();
    let macrocell = grid.size();
    // Nobody set a size, and the fine level it is chosen from fits.
    let chosen = inst.macrocell_size.is_none() && VolumeMedium::fine_fits(v);
    let cells = grid.num_cells();
    let empty = (0..cells as u32)
        .filter(|&c| medium.majorants().sum(c) == 0.0)
        .count();
    Ok(InstanceReport {
        dims: v.dims(),
        spacing: v.spacing(),
        channels: v
            .channels()
            .iter()
            .map(|c| ChannelRow {
                name: c.name().to_string(),
                scalar_type: c.data().scalar_type().name(),
                range: c.range().map(|r| (r.min, r.max)),
                non_finite: c.non_finite(),
            })
            .collect(),
        macrocell,
        chosen,
        fine: medium.fine_cell().map(|size| FineReport {
            size,
            cell_dims: v.dims().map(|d| d.div_ceil(size)),
            ranges: medium.fine_bytes() - medium.fine_majorant_bytes(),
            majorants: medium.fine_majorant_bytes(),
        }),
        cell_dims: grid.cell_dims(),
        cells,
        empty,
        base: v.data_bytes(),
        ranges: grid.bytes(),
        multi: medium.majorants().per_channel_bytes(),
        single: medium.majorants().single_bytes(),
    })
}

impl InstanceReport {
    fn text(&self, o: &mut String, i: usize) {
        let (d, s) = (self.dims, self.spacing);
        outln!(
            o,
            "instance {i}: {} x {} x {} voxels, spacing {} x {} x {}, {} channel(s)",
            d.x,
            d.y,
            d.z,
            s.x,
            s.y,
            s.z,
            self.channels.len()
        );
        outln!(
            o,
            "  {:<3} {:<16} {:<8} {:>14} {:>14} {:>11}",
            "#",
            "name",
            "type",
            "min",
            "max",
            "non-finite"
        );
        for (n, c) in self.channels.iter().enumerate() {
            let (lo, hi) = c
                .range
                .map_or(("-".into(), "-".into()), |(a, b)| (fmt_num(a), fmt_num(b)));
            outln!(
                o,
                "  {:<3} {:<16} {:<8} {:>14} {:>14} {:>11}",
                n,
                c.name,
                c.scalar_type,
                lo,
                hi,
                c.non_finite
            );
        }
        let (cd, count, empty) = (self.cell_dims, self.cells, self.empty);
        outln!(
            o,
            "  macrocells: {} voxels per edge{}, grid {} x {} x {} = {count} cells, {empty} empty under the TFs ({:.1}%)",
            self.macrocell,
            if self.chosen {
                " (chosen for this volume)"
            } else {
                ""
            },
            cd.x,
            cd.y,
            cd.z,
            100.0 * empty as f64 / count as f64
        );
        match &self.fine {
            Some(f) => {
                outln!(
                    o,
                    "  fine level: {} voxels per edge, grid {} x {} x {}, {} MiB ({} bytes of ranges, {} of majorants)",
                    f.size,
                    f.cell_dims.x,
                    f.cell_dims.y,
                    f.cell_dims.z,
                    mib(f.ranges + f.majorants),
                    f.ranges,
                    f.majorants
                );
            }
            None => {
                outln!(
                    o,
                    "  fine level: none (macrocells of {FINE_CELL} voxels or less, or over the {} MiB budget)",
                    FINE_BUDGET >> 20
                );
            }
        }
        let n = self.channels.len();
        let (base, ranges) = (self.base, self.ranges);
        outln!(
            o,
            "  memory (MiB)                         base  macrocells   majorants       total"
        );
        for (label, maj) in [
            (
                format!("multiple ({n} x {} x {} x {})", cd.x, cd.y, cd.z),
                self.multi,
            ),
            (
                format!("cumulative (1 x {} x {} x {})", cd.x, cd.y, cd.z),
                self.single,
            ),
        ] {
            outln!(
                o,
                "  {label:<30} {:>10} {:>11} {:>11} {:>11}",
                mib(base),
                mib(ranges),
                mib(maj),
                mib(base + ranges + maj)
            );
        }
        outln!(
            o,
            "  bytes: base {base}, macrocells {ranges} ({n} min/max pairs per cell), majorants {} (multiple) / {} (cumulative)",
            self.multi,
            self.single
        );
    }

    fn json(&self) -> Value {
        json!({
            "dims": self.dims.to_array(),
            "spacing": self.spacing.to_array(),
            "channels": self.channels.iter().map(|c| json!({
                "name": c.name,
                "type": c.scalar_type,
                "min": c.range.map(|r| r.0),
                "max": c.range.map(|r| r.1),
                "non_finite": c.non_finite,
            })).collect::<Vec<_>>(),
            "macrocell": self.macrocell,
            "macrocell_chosen": self.chosen,
            "macrocell_grid": self.cell_dims.to_array(),
            "fine_level": self.fine.as_ref().map(|f| json!({
                "size": f.size,
                "grid": f.cell_dims.to_array(),
                "bytes": { "ranges": f.ranges, "majorants": f.majorants },
            })),
            "macrocells": self.cells,
            "empty_macrocells": self.empty,
            "bytes": {
                "voxels": self.base,
                "macrocells": self.ranges,
                "majorants_per_channel": self.multi,
                "majorants_single": self.single,
            },
        })
    }
}

/// One volume file as JSON: format, encoding, grids with spacing and placement,
/// channels.
fn file_json(f: &VolumeFile) -> Value {
    json!({
        "path": f.path.display().to_string(),
        "format": f.format.name(),
        "encoding": f.encoding,
        "units": f.units,
        "channels": f.channels.iter().map(|c| {
            let d = c.channel.dims();
            let p = &c.placement;
            let world = Aabb::new(glam::Vec3::ZERO, d.as_vec3() * p.spacing)
                .transformed(&p.local_to_world());
            json!({
                "name": channel_label(c),
                "type": type_text(c),
                "dims": d.to_array(),
                "spacing": p.spacing.to_array(),
                "spacing_in_file": p.spacing_in_file,
                "placement": p.source,
                "first_voxel_centre": p.frame.map(|f| f.origin.to_array()),
                "axes": p.frame.map(|f| [f.axes.x_axis.to_array(), f.axes.y_axis.to_array(), f.axes.z_axis.to_array()]),
                "world_box": [world.min.to_array(), world.max.to_array()],
                "min": c.channel.range().map(|r| r.min),
                "max": c.channel.range().map(|r| r.max),
                "non_finite": c.channel.non_finite(),
            })
        }).collect::<Vec<_>>(),
        "warnings": f.warnings,
    })
}

/// What one volume file holds: format, dims, types, spacing, placement, channels.
fn file_section(o: &mut String, f: &VolumeFile) {
    outln!(o, "file: {}", f.path.display());
    outln!(o, "  format: {} ({})", f.format.name(), f.encoding);
    let unit = f
        .units
        .as_deref()
        .map(|u| format!(" {u}"))
        .unwrap_or_default();
    // Channels on the same grid share one description (VTK point and cell data do not).
    let mut grids: Vec<(UVec3, &Placement)> = Vec::new();
    for c in &f.channels {
        let g = (c.channel.dims(), &c.placement);
        if !grids.iter().any(|(d, p)| *d == g.0 && **p == *g.1) {
            grids.push(g);
        }
    }
    for (d, p) in grids {
        let n = f
            .channels
            .iter()
            .filter(|c| c.channel.dims() == d && c.placement == *p)
            .count();
        outln!(
            o,
            "  grid: {} x {} x {} voxels, {n} channel(s)",
            d.x,
            d.y,
            d.z
        );
        let s = p.spacing;
        outln!(
            o,
            "    spacing: {} x {} x {}{unit}{}",
            s.x,
            s.y,
            s.z,
            if p.spacing_in_file {
                ""
            } else {
                " (not in the file)"
            }
        );
        match p.frame {
            Some(fr) => {
                let (a, og) = (fr.axes, fr.origin);
                outln!(o, "    placement: {}", p.source);
                outln!(
                    o,
                    "      first voxel centre at ({}, {}, {}){unit}",
                    og.x,
                    og.y,
                    og.z
                );
                outln!(
                    o,
                    "      axes i ({:.6}, {:.6}, {:.6}), j ({:.6}, {:.6}, {:.6}), k ({:.6}, {:.6}, {:.6})",
                    a.x_axis.x,
                    a.x_axis.y,
                    a.x_axis.z,
                    a.y_axis.x,
                    a.y_axis.y,
                    a.y_axis.z,
                    a.z_axis.x,
                    a.z_axis.y,
                    a.z_axis.z
                );
                let t = p.local_to_world();
                let b = Aabb::new(glam::Vec3::ZERO, d.as_vec3() * s).transformed(&t);
                outln!(
                    o,
                    "      world box ({}, {}, {}) to ({}, {}, {})",
                    b.min.x,
                    b.min.y,
                    b.min.z,
                    b.max.x,
                    b.max.y,
                    b.max.z
                );
            }
            None => {
                outln!(o, "    placement: {}", p.source);
            }
        }
    }
    outln!(o, "  channels:");
    for c in &f.channels {
        let (lo, hi) = c.channel.range().map_or(("-".into(), "-".into()), |r| {
            (fmt_num(r.min), fmt_num(r.max))
        });
        outln!(
            o,
            "  - {}: {}, {} .. {}, {} non-finite",
            channel_label(c),
            type_text(c),
            lo,
            hi,
            c.channel.non_finite()
        );
    }
    for w in &f.warnings {
        outln!(o, "  note: {w}");
    }
}

fn mib(bytes: usize) -> String {
    format!("{:.3}", bytes as f64 / (1024.0 * 1024.0))
}

fn fmt_num(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        format!("{x:.0}")
    } else {
        format!("{x:.6}")
    }
}
