//! Plots of error against render time, and where a curve crosses an error level.

use std::fmt::Write as _;

/// A labelled line of `(seconds, rmse, flip)` points, ordered by time.
pub type Series = (String, Vec<(f64, f64, f64)>);

/// The time at which a series of `(seconds, rmse, flip)` points, ordered by time, first
/// falls to an RMSE of `target`, interpolated log-linearly between its neighbours;
/// `None` when it never does.
pub fn crossing_time(series: &[(f64, f64, f64)], target: f64) -> Option<f64> {
    let first = series.first()?;
    if first.1 <= target {
        return Some(first.0);
    }
    series.windows(2).find(|w| w[1].1 <= target).map(|w| {
        let (t0, e0, t1, e1) = (w[0].0.ln(), w[0].1.ln(), w[1].0.ln(), w[1].1.ln());
        let f = (target.ln() - e0) / (e1 - e0);
        (t0 + f * (t1 - t0)).exp()
    })
}

/// An SVG of RMSE and FLIP against render time, log–log, one line per series.
pub fn error_plot(title: &str, series: &[Series]) -> String {
    const W: f64 = 420.0;
    const H: f64 = 300.0;
    const M: f64 = 50.0;
    let colours = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd"];
    let all: Vec<&(f64, f64, f64)> = series.iter().flat_map(|(_, v)| v).collect();
    let range = |f: &dyn Fn(&(f64, f64, f64)) -> f64| {
        let lo = all
            .iter()
            .map(|p| f(p))
            .filter(|v| *v > 0.0)
            .fold(f64::INFINITY, f64::min);
        let hi = all.iter().map(|p| f(p)).fold(0.0, f64::max);
        (
            lo.log10().floor(),
            hi.log10().ceil().max(lo.log10().floor() + 1.0),
        )
    };
    let (tx0, tx1) = range(&|p| p.0);
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
        2.0 * W,
        H + 30.0
    );
    for (panel, (metric, pick)) in [("RMSE", 1usize), ("FLIP (mean)", 2usize)]
        .into_iter()
        .enumerate()
    {
        let ox = panel as f64 * W;
        let get = |p: &(f64, f64, f64)| if pick == 1 { p.1 } else { p.2 };
        let (ey0, ey1) = range(&get);
        let x = |t: f64| ox + M + (t.log10() - tx0) / (tx1 - tx0) * (W - 1.5 * M);
        let y = |e: f64| H - M + 20.0 - (e.max(1e-12).log10() - ey0) / (ey1 - ey0) * (H - 1.5 * M);
        let _ = writeln!(
            svg,
            "<text x=\"{}\" y=\"16\" font-size=\"13\">{title}: {metric} vs render time (s), log-log</text>",
            ox + M
        );
        let _ = writeln!(
            svg,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#444\"/>",
            ox + M,
            y(10f64.powf(ey1)),
            W - 1.5 * M,
            y(10f64.powf(ey0)) - y(10f64.powf(ey1))
        );
        for d in (tx0 as i32)..=(tx1 as i32) {
            let v = 10f64.powi(d);
            let _ = writeln!(
                svg,
                "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">1e{d}</text>",
                x(v),
                y(10f64.powf(ey0)) + 14.0
            );
        }
        for d in (ey0 as i32)..=(ey1 as i32) {
            let v = 10f64.powi(d);
            let _ = writeln!(
                svg,
                "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">1e{d}</text>",
                ox + M - 4.0,
                y(v) + 4.0
            );
        }
        for (i, (label, pts)) in series.iter().enumerate() {
            let c = colours[i % colours.len()];
            let path: Vec<String> = pts
                .iter()
                .map(|p| format!("{:.1},{:.1}", x(p.0), y(get(p))))
                .collect();
            let _ = writeln!(
                svg,
                "<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"1.5\" points=\"{}\"/>",
                path.join(" ")
            );
            for p in pts {
                let _ = writeln!(
                    svg,
                    "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"2.5\" fill=\"{c}\"/>",
                    x(p.0),
                    y(get(p))
                );
            }
            let _ = writeln!(
                svg,
                "<text x=\"{}\" y=\"{}\" fill=\"{c}\">{label}</text>",
                ox + W - 1.5 * M + M - 60.0,
                40.0 + 14.0 * i as f64
            );
        }
    }
    svg + "</svg>\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_interpolates_log_linearly() {
        let s = [(1.0, 0.1, 0.0), (100.0, 0.001, 0.0)];
        // Halfway down in log error is halfway along in log time.
        let t = crossing_time(&s, 0.01).unwrap();
        assert!((t - 10.0).abs() < 1e-9, "{t}");
        assert_eq!(crossing_time(&s, 0.5), Some(1.0));
        assert_eq!(crossing_time(&s, 1e-4), None);
        assert_eq!(crossing_time(&[], 1.0), None);
    }

    #[test]
    fn plot_has_a_line_and_a_label_per_series_in_both_panels() {
        let series: Vec<Series> = vec![
            ("1dda".into(), vec![(0.01, 0.1, 0.2), (0.1, 0.03, 0.1)]),
            ("rm-mix".into(), vec![(0.05, 0.05, 0.15)]),
        ];
        let svg = error_plot("demo", &series);
        assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
        assert!(svg.ends_with("</svg>\n"));
        assert_eq!(svg.matches("<polyline").count(), 4);
        assert_eq!(svg.matches("<circle").count(), 6);
        assert_eq!(svg.matches(">rm-mix</text>").count(), 2);
        assert!(svg.contains("demo: RMSE vs render time (s), log-log"));
        assert!(svg.contains("demo: FLIP (mean) vs render time (s), log-log"));
        assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
    }
}
