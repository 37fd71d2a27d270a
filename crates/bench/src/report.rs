//! The `methods` and `shadows` reports: a Markdown table to print and the same
//! figures as CSV.

use crate::BenchError;
use crate::experiments::{self, MethodTiming, ShadowEfficiency};
use crate::output::OutDir;
use glam::Vec3;
use mdwt_core::{Light, Scene};
use mdwt_integrator::{Method, RenderSettings};
use std::fmt::Write as _;
use std::path::Path;

/// Times each of `methods` on `scene` (labelled `label` in messages and the table)
/// at `settings`, fastest of `repeat`; writes `methods.csv` into `out` and returns the
/// Markdown table of BENCHMARKS.md's "Speed of every method".
pub fn methods(
    label: &str,
    scene: &Scene,
    settings: &RenderSettings,
    methods: &[Method],
    repeat: u32,
    out: &Path,
) -> Result<String, BenchError> {
    let out = OutDir::create(out)?;
    let timings = experiments::time_methods(scene, settings, methods, repeat)
        .map_err(BenchError::render(label))?;
    out.text("methods.csv", &methods_csv(&timings))?;
    Ok(methods_table(label, settings, repeat, &timings))
}

/// The macrocell edge of the table's heading: the one every instance has, else the
/// list; "chosen" when the renderer chose it.
fn macrocell_label(settings: &RenderSettings, timings: &[MethodTiming]) -> String {
    let sizes = timings.first().map_or(&[][..], |t| &t.macrocell_sizes[..]);
    let sizes = match sizes {
        [first, rest @ ..] if rest.iter().all(|s| s == first) => first.to_string(),
        _ => format!("{sizes:?}"),
    };
    if settings.macrocell_size.is_none() {
        format!("{sizes} (chosen)")
    } else {
        sizes
    }
}

fn methods_table(
    label: &str,
    settings: &RenderSettings,
    repeat: u32,
    timings: &[MethodTiming],
) -> String {
    let mut table = format!(
        "scene: {} at {}x{}, {} spp, macrocell {}, {} threads, fastest of {}\n\n",
        label,
        settings.width,
        settings.height,
        settings.spp,
        macrocell_label(settings, timings),
        settings
            .threads
            .map_or("all".to_string(), |t| t.to_string()),
        repeat
    );
    table += "| method | s/spp | density samples / camera sample | null collisions / camera sample | accel bytes |\n";
    table += "| --- | ---: | ---: | ---: | ---: |\n";
    for t in timings {
        let per = t.seconds / t.spp as f64;
        let _ = writeln!(
            table,
            "| `{}` | {per:.4} | {:.1} | {:.1} | {} |",
            t.method, t.density_per_sample, t.null_per_sample, t.accel_bytes
        );
    }
    table
}

fn methods_csv(timings: &[MethodTiming]) -> String {
    let mut csv = String::from(
        "method,spp,seconds,seconds_per_spp,density_per_sample,null_per_sample,accel_bytes\n",
    );
    for t in timings {
        let per = t.seconds / t.spp as f64;
        let _ = writeln!(
            csv,
            "{},{},{:.6},{per:.6},{:.3},{:.3},{}",
            t.method, t.spp, t.seconds, t.density_per_sample, t.null_per_sample, t.accel_bytes
        );
    }
    csv
}

/// The light of the `shadows` report for a scene that has none: directional, from one
/// side.
fn side_light() -> Light {
    Light::directional(Vec3::new(-1.0, -1.0, -0.5), Vec3::splat(1.5))
}

/// Delta versus ratio tracking on each named scene at `settings` (a scene without
/// lights is lit from one side), fastest of `repeat`; writes `shadows.csv` into `out`
/// and returns the Markdown table of BENCHMARKS.md's shadow-ray section.
pub fn shadows(
    scenes: Vec<(String, Scene)>,
    settings: &RenderSettings,
    repeat: u32,
    out: &Path,
) -> Result<String, BenchError> {
    let out = OutDir::create(out)?;
    let mut csv = String::from("scene,estimator,spp,seconds,variance,efficiency\n");
    let mut table =
        String::from("| scene | estimator | s/spp | variance | efficiency 1/(var·s/spp) |\n");
    table += "| --- | --- | ---: | ---: | ---: |\n";
    for (name, mut scene) in scenes {
        if scene.lights.is_empty() {
            scene.lights = vec![side_light()];
        }
        let results = experiments::shadow_efficiency(&scene, settings, repeat)
            .map_err(BenchError::render(&name))?;
        for r in &results {
            shadow_rows(&name, settings.spp, r, &mut table, &mut csv);
        }
    }
    out.text("shadows.csv", &csv)?;
    Ok(table)
}

fn shadow_rows(name: &str, spp: u32, r: &ShadowEfficiency, table: &mut String, csv: &mut String) {
    let per = r.seconds / spp as f64;
    let _ = writeln!(
        table,
        "| {name} | {} | {per:.4} | {:.5} | {:.0} |",
        r.estimator.name(),
        r.variance,
        r.efficiency
    );
    let _ = writeln!(
        csv,
        "{name},{},{},{:.6},{:.6},{:.3}",
        r.estimator.name(),
        spp,
        r.seconds,
        r.variance,
        r.efficiency
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdwt_integrator::ShadowEstimator;

    #[test]
    fn method_rows_give_seconds_per_spp() {
        let timings = [MethodTiming {
            method: Method::OneDda,
            spp: 4,
            seconds: 0.5,
            density_per_sample: 5.04,
            null_per_sample: 4.66,
            accel_bytes: 1024,
            macrocell_sizes: vec![16],
        }];
        let settings = RenderSettings {
            width: 16,
            height: 8,
            spp: 4,
            threads: Some(2),
            ..RenderSettings::default()
        };
        let table = methods_table("demo", &settings, 3, &timings);
        assert!(table.starts_with("scene: demo at 16x8, 4 spp, macrocell 16 (chosen), "));
        assert!(table.contains(", 2 threads, fastest of 3\n\n| method |"));
        assert!(
            table.ends_with("| `1dda` | 0.1250 | 5.0 | 4.7 | 1024 |\n"),
            "{table}"
        );
        let csv = methods_csv(&timings);
        assert_eq!(
            csv.lines().nth(1),
            Some("1dda,4,0.500000,0.125000,5.040,4.660,1024")
        );
    }

    #[test]
    fn shadow_rows_match_the_header() {
        let r = ShadowEfficiency {
            estimator: ShadowEstimator::Ratio,
            seconds: 2.0,
            variance: 0.25,
            efficiency: 32.0,
        };
        let (mut table, mut csv) = (String::new(), String::new());
        shadow_rows("brain", 16, &r, &mut table, &mut csv);
        assert_eq!(table, "| brain | ratio | 0.1250 | 0.25000 | 32 |\n");
        assert_eq!(csv, "brain,ratio,16,2.000000,0.250000,32.000\n");
    }
}
