//! The `quality` report: error versus render time, 1dda at growing spp against the
//! marchers at coarsening steps (the paper's Figures 4–6), and the older blends against
//! the density blend (its Table 2).

use crate::BenchError;
use crate::experiments::{self, Rendered};
use crate::metrics::{DEFAULT_PPD, flip_error_map, flip_mean, rmse};
use crate::output::OutDir;
use crate::plot::{Series, crossing_time, error_plot};
use crate::sheet::contact_sheet;
use mdwt_core::image::heatmap;
use mdwt_core::{Image, Scene};
use mdwt_integrator::{Method, RenderSettings};
use std::fmt::Write as _;
use std::path::Path;

/// For each named scene at `settings`: a converged fine-step `rm-density` reference
/// (step Nyquist/8, `settings.spp` samples), 1dda at 1 to 256 spp and `rm-mix` and
/// `rm-density` at 1, 2, 4 and 8 times the Nyquist step (fastest of `repeat`), each
/// compared with the reference by RMSE and FLIP; then `rm-max` and `rm-mix`, converged,
/// against the reference. Writes `quality.csv`, `quality-summary.txt`, one SVG plot,
/// contact sheet and PNG per render and FLIP maps into `out`; `progress` receives a
/// line before each reference render. Returns the summary and Table 2 to print.
pub fn quality(
    scenes: &[(String, Scene)],
    settings: &RenderSettings,
    repeat: u32,
    out: &Path,
    progress: &mut dyn FnMut(&str),
) -> Result<String, BenchError> {
    let out = OutDir::create(out)?;
    let mut csv = String::from("scene,method,spp,step_factor,seconds,rmse,flip\n");
    let mut summary = String::new();
    let mut table2 = String::from(
        "| scene | blend | FLIP vs density blend | RMSE vs density blend |\n| --- | --- | ---: | ---: |\n",
    );
    for (name, scene) in scenes {
        let report = Scenario {
            name,
            scene,
            base: settings,
            repeat,
            out: &out,
        };
        report.run(progress, &mut csv, &mut summary, &mut table2)?;
    }
    let text = format!("{summary}\n{table2}");
    out.text("quality.csv", &csv)?;
    out.text("quality-summary.txt", &text)?;
    Ok(text)
}

/// One scene of the report.
struct Scenario<'a> {
    name: &'a str,
    scene: &'a Scene,
    base: &'a RenderSettings,
    repeat: u32,
    out: &'a OutDir,
}

impl Scenario<'_> {
    fn render(&self, settings: &RenderSettings, repeat: u32) -> Result<Rendered, BenchError> {
        experiments::render_timed(self.scene, settings, repeat)
            .map_err(BenchError::render(self.name))
    }

    fn run(
        &self,
        progress: &mut dyn FnMut(&str),
        csv: &mut String,
        summary: &mut String,
        table2: &mut String,
    ) -> Result<(), BenchError> {
        let (name, base) = (self.name, self.base);
        let nyquist =
            experiments::nyquist_step(self.scene, base).map_err(BenchError::render(name))?;
        progress(&format!(
            "{name}: reference (rm-density, step {:.4} = Nyquist/8, {} spp)",
            nyquist / 8.0,
            base.spp
        ));
        let fine = |method: Method| {
            let s = RenderSettings {
                method,
                step: Some(nyquist / 8.0),
                early_termination: 1.0,
                ..base.clone()
            };
            self.render(&s, 1)
        };
        let reference = fine(Method::RmDensity)?;
        self.out
            .png(&format!("{name}-reference.png"), &reference.image)?;

        let mut rows: Vec<(String, Rendered, Option<u32>)> = Vec::new();
        let mut spp = 1;
        while spp <= 256 {
            let s = RenderSettings {
                method: Method::OneDda,
                spp,
                ..base.clone()
            };
            rows.push(("1dda".into(), self.render(&s, self.repeat)?, None));
            spp *= 2;
        }
        for method in [Method::RmMix, Method::RmDensity] {
            for factor in [1u32, 2, 4, 8] {
                let s = RenderSettings {
                    method,
                    spp: 1,
                    step: Some(nyquist * factor as f32),
                    ..base.clone()
                };
                let r = self.render(&s, self.repeat)?;
                rows.push((method.name().into(), r, Some(factor)));
            }
        }
        let mut series: Vec<Series> = Vec::new();
        for (label, r, factor) in &rows {
            let e_rmse = rmse(&reference.image, &r.image);
            let e_flip = flip_mean(&reference.image, &r.image) as f64;
            let _ = writeln!(
                csv,
                "{name},{label},{},{},{:.6},{e_rmse:.6},{e_flip:.6}",
                r.spp,
                factor.map_or(String::new(), |f| f.to_string()),
                r.seconds
            );
            match series.iter_mut().find(|(l, _)| l == label) {
                Some((_, v)) => v.push((r.seconds, e_rmse, e_flip)),
                None => series.push((label.clone(), vec![(r.seconds, e_rmse, e_flip)])),
            }
            let file = match factor {
                Some(f) => format!("{name}-{label}-step{f}.png"),
                None => format!("{name}-{label}-{}spp.png", r.spp),
            };
            self.out.png(&file, &r.image)?;
        }
        summarise(name, &series, summary);
        self.out
            .text(&format!("{name}-quality.svg"), &error_plot(name, &series))?;
        let sheet: Vec<&Image> = std::iter::once(&reference.image)
            .chain(rows.iter().map(|(_, r, _)| &r.image))
            .collect();
        self.out.png(
            &format!("{name}-contact-sheet.png"),
            &contact_sheet(&sheet, 6, 2),
        )?;

        // Table 2: the older blends against the density blend, all converged.
        for (label, method) in [("max", Method::RmMax), ("mix", Method::RmMix)] {
            let r = fine(method)?;
            let f = flip_mean(&reference.image, &r.image);
            let e = rmse(&reference.image, &r.image);
            self.out
                .png(&format!("{name}-blend-{label}.png"), &r.image)?;
            let map = flip_error_map(&reference.image, &r.image, DEFAULT_PPD);
            self.out.png(
                &format!("{name}-blend-{label}-flip.png"),
                &heatmap(&map, r.image.width, r.image.height),
            )?;
            let _ = writeln!(table2, "| {name} | {label} | {f:.4} | {e:.4} |");
        }
        Ok(())
    }
}

/// The time 1dda needs to reach the RMSE rm-mix has at the Nyquist step, as a line of
/// the summary.
fn summarise(name: &str, series: &[Series], summary: &mut String) {
    let target = series
        .iter()
        .find(|(l, _)| l == "rm-mix")
        .map(|(_, v)| (v[0].0, v[0].1));
    let tracker = series.iter().find(|(l, _)| l == "1dda").map(|(_, v)| v);
    let (Some((t_rm, e_rm)), Some(tracker)) = (target, tracker) else {
        return;
    };
    let _ = match crossing_time(tracker, e_rm) {
        Some(t) => writeln!(
            summary,
            "{name}: rm-mix at Nyquist: RMSE {e_rm:.5} in {t_rm:.3} s; 1dda reaches that RMSE in {t:.3} s (ratio 1dda/rm-mix = {:.2})",
            t / t_rm
        ),
        None => writeln!(
            summary,
            "{name}: rm-mix at Nyquist: RMSE {e_rm:.5} in {t_rm:.3} s; 1dda does not reach it within 256 spp"
        ),
    };
}
