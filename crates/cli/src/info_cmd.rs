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
use mdwt_integrator::VolumeMedium;

pub fn run(a: InfoArgs) -> Result<(), CliError> {
    let mut o = String::new();
    let input = input::load(&a.volume, &a.tf)?;
    outln!(o, "source: {}", input.label);
    let sc = &input.scene;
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
    for (i, inst) in input.scene.instances.iter().enumerate() {
        let v = &inst.volume;
        let d = v.dims();
        let s = v.spacing();
        outln!(
            o,
            "instance {i}: {} x {} x {} voxels, spacing {} x {} x {}, {} channel(s)",
            d.x,
            d.y,
            d.z,
            s.x,
            s.y,
            s.z,
            v.num_channels()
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
        for (n, c) in v.channels().iter().enumerate() {
            let (lo, hi) = c.range().map_or(("-".into(), "-".into()), |r| {
                (fmt_num(r.min), fmt_num(r.max))
            });
            outln!(
                o,
                "  {:<3} {:<16} {:<8} {:>14} {:>14} {:>11}",
                n,
                c.name(),
                c.data().scalar_type().name(),
                lo,
                hi,
                c.non_finite()
            );
        }
        let size = inst.macrocell_size.unwrap_or(a.volume.macrocell);
        let unit = input.scene.unit_distance.unwrap_or(1.0);
        let medium = VolumeMedium::new(
            v.clone(),
            inst.transform,
            &inst.transfer_functions,
            unit,
            size,
        );
        let cells = medium.cells();
        let cd = cells.cell_dims();
        let count = cells.num_cells();
        let empty = (0..count as u32)
            .filter(|&c| medium.majorants().sum(c) == 0.0)
            .count();
        outln!(
            o,
            "  macrocells: {size} voxels per edge, grid {} x {} x {} = {count} cells, {empty} empty under the TFs ({:.1}%)",
            cd.x,
            cd.y,
            cd.z,
            100.0 * empty as f64 / count as f64
        );
        let n = v.num_channels();
        let base = v.data_bytes();
        let ranges = cells.bytes();
        let multi = medium.majorants().per_channel_bytes();
        let single = medium.majorants().single_bytes();
        outln!(
            o,
            "  memory (MiB)                         base  macrocells   majorants       total"
        );
        for (label, maj) in [
            (
                format!("multiple ({n} x {} x {} x {})", cd.x, cd.y, cd.z),
                multi,
            ),
            (
                format!("cumulative (1 x {} x {} x {})", cd.x, cd.y, cd.z),
                single,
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
            "  bytes: base {base}, macrocells {ranges} ({n} min/max pairs per cell), majorants {multi} (multiple) / {single} (cumulative)"
        );
    }
    crate::print_stdout(&o);
    Ok(())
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
