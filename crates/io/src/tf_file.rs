//! Transfer-function files (SPEC section 2): mdwt's native JSON, ParaView colour-map
//! exports, and built-in colour maps named on the command line.
//!
//! Every loader returns a [`TfLoad`]: the validated TF plus warnings about anything
//! that could only be approximated, for the caller to print.

use crate::error::{IoError, Result};
use mdwt_core::TransferFunction;
use serde::Deserialize;
use serde_json::Value;
use std::path::Path;

/// A loaded, validated transfer function and what the loader had to approximate.
#[derive(Clone, Debug, PartialEq)]
pub struct TfLoad {
    /// The transfer function; `validate()` has passed.
    pub tf: TransferFunction,
    /// One line per approximation, each starting with the origin.
    pub warnings: Vec<String>,
}

/// Parses TF JSON text: a native TF object, or a ParaView export (an array whose first
/// object holds `RGBPoints`). `origin` (usually the file name) starts every message.
pub fn parse_tf_json(text: &str, origin: &str) -> Result<TfLoad> {
    // Parsing to a `Value` first tells the formats apart and reports syntax errors with
    // their position; native TFs are then parsed from the text again, so that a wrong
    // field is reported with its line too.
    let value: Value = serde_json::from_str(text).map_err(|e| json_error(origin, e))?;
    if is_paraview(&value) {
        let (tf, warnings) = paraview_tf(&value, origin)?;
        return checked(tf, warnings, origin);
    }
    let tf = serde_json::from_str(text).map_err(|e| json_error(origin, e))?;
    checked(tf, Vec::new(), origin)
}

/// The TF of a JSON value already parsed elsewhere (an inline TF of a scene), in either
/// format of [`parse_tf_json`]. Errors carry no line numbers.
pub fn tf_from_value(value: &Value, origin: &str) -> Result<TfLoad> {
    if is_paraview(value) {
        let (tf, warnings) = paraview_tf(value, origin)?;
        return checked(tf, warnings, origin);
    }
    let tf = TransferFunction::deserialize(value).map_err(|e| json_error(origin, e))?;
    checked(tf, Vec::new(), origin)
}

/// Reads and parses a TF file; messages name the file.
pub fn load_tf(path: &Path) -> Result<TfLoad> {
    let text = read_json_text(path, "a transfer function")?;
    parse_tf_json(&text, &path.display().to_string())
}

/// Largest TF or volume description read, in bytes. Real ones are kilobytes; the
/// limit keeps a wrong path (`--tf /dev/zero`, a volume given as a TF) from reading
/// without end.
pub const MAX_JSON_BYTES: u64 = 16 << 20;

/// The text of a small JSON file (`what` it should be, for the message), refused past
/// [`MAX_JSON_BYTES`] instead of read to the end.
pub(crate) fn read_json_text(path: &Path, what: &str) -> Result<String> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|e| IoError::file(path, e))?;
    let mut text = String::new();
    file.take(MAX_JSON_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| IoError::file(path, e))?;
    if text.len() as u64 > MAX_JSON_BYTES {
        return Err(IoError::Invalid {
            origin: path.display().to_string(),
            problem: format!(
                "is larger than {} MiB, too large for {what}",
                MAX_JSON_BYTES >> 20
            ),
        });
    }
    Ok(text)
}

/// The TF of a `--tf` argument: the file of that name if it exists, else a built-in
/// colour map of that name (`viridis`, `magma`, …), else an error naming both options.
pub fn tf_from_arg(arg: &str) -> Result<TfLoad> {
    let path = Path::new(arg);
    // A file wins over a map of the same name: the user made it on purpose.
    if !path.exists() {
        return match mdwt_core::colormap::transfer_function(arg) {
            Some(tf) => Ok(TfLoad {
                tf,
                warnings: Vec::new(),
            }),
            None => Err(IoError::NoSuchTf {
                arg: arg.to_string(),
            }),
        };
    }
    load_tf(path)
}

/// The native JSON of a TF, one control point per line (`serde_json`'s pretty printer
/// would put every number on a line of its own).
pub fn tf_to_json(tf: &TransferFunction) -> String {
    // serde_json prints the shortest text that reads back as the same f32 / f64, and
    // cannot fail on numbers and strings.
    fn json<T: serde::Serialize + ?Sized>(v: &T) -> String {
        serde_json::to_string(v).unwrap_or_default()
    }
    fn row<T: serde::Serialize>(values: &[T]) -> String {
        let items: Vec<String> = values.iter().map(json).collect();
        format!("[{}]", items.join(", "))
    }
    let list = |rows: Vec<String>| format!("[\n    {}\n  ]", rows.join(",\n    "));
    let mut fields = Vec::new();
    if let Some(name) = &tf.name {
        fields.push(format!("\"name\": {}", json(name)));
    }
    if let Some(domain) = &tf.domain {
        fields.push(format!("\"domain\": {}", row(domain)));
    }
    fields.push(format!("\"opacity_scale\": {}", json(&tf.opacity_scale)));
    fields.push(format!(
        "\"color\": {}",
        list(tf.color.iter().map(|p| row(p)).collect())
    ));
    fields.push(format!(
        "\"opacity\": {}",
        list(tf.opacity.iter().map(|p| row(p)).collect())
    ));
    if let Some(shading) = &tf.shading {
        fields.push(format!("\"shading\": {}", json(shading)));
    }
    format!("{{\n  {}\n}}\n", fields.join(",\n  "))
}

fn json_error(origin: &str, source: serde_json::Error) -> IoError {
    IoError::Json {
        origin: origin.to_string(),
        what: if source.is_data() {
            "not a transfer function"
        } else {
            "invalid JSON"
        },
        line: source.line(),
        column: source.column(),
        source,
    }
}

fn checked(tf: TransferFunction, warnings: Vec<String>, origin: &str) -> Result<TfLoad> {
    tf.validate().map_err(|source| IoError::Tf {
        origin: origin.to_string(),
        source,
    })?;
    Ok(TfLoad { tf, warnings })
}

/// ParaView writes an array of presets; a lone preset object is accepted as well.
fn is_paraview(value: &Value) -> bool {
    match value {
        Value::Array(_) => true,
        Value::Object(o) => o.contains_key("RGBPoints"),
        _ => false,
    }
}

/// Opacity segments with a sharpness strictly between VTK's linear and step cases are
/// curves: they are sampled this densely and thinned to linear pieces that stay within
/// [`CURVE_TOLERANCE`] of every sample.
const CURVE_SAMPLES: usize = 256;
/// Largest opacity error of the thinned pieces at the samples.
const CURVE_TOLERANCE: f64 = 1e-3;

fn paraview_tf(value: &Value, origin: &str) -> Result<(TransferFunction, Vec<String>)> {
    let bad = |problem: String| IoError::ParaView {
        origin: origin.to_string(),
        problem,
    };
    let preset = match value {
        Value::Array(items) => items
            .first()
            .ok_or_else(|| bad("the array is empty".into()))?,
        v => v,
    };
    let preset = preset
        .as_object()
        .ok_or_else(|| bad("the first element is not an object".into()))?;
    let quads = |key: &str| -> Result<Option<Vec<[f64; 4]>>> {
        let Some(v) = preset.get(key) else {
            return Ok(None);
        };
        let numbers = v
            .as_array()
            .and_then(|a| a.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>())
            .ok_or_else(|| bad(format!("`{key}` is not an array of numbers")))?;
        if numbers.is_empty() || numbers.len() % 4 != 0 {
            return Err(bad(format!(
                "`{key}` holds {} numbers, not a positive multiple of 4",
                numbers.len()
            )));
        }
        Ok(Some(
            numbers
                .chunks_exact(4)
                .map(|c| [c[0], c[1], c[2], c[3]])
                .collect(),
        ))
    };
    let rgb = quads("RGBPoints")?.ok_or_else(|| {
        bad(if preset.contains_key("IndexedColors") {
            "indexed (categorical) colour maps are not supported".into()
        } else {
            "it has no `RGBPoints`".into()
        })
    })?;
    let points = quads("Points")?;

    let xs = rgb.iter().chain(points.iter().flatten()).map(|q| q[0]);
    let (d0, d1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    // JSON numbers are finite, so this is the only way to have no range.
    if d0 >= d1 {
        return Err(bad(format!(
            "its control points span no range of values ([{d0}, {d1}])"
        )));
    }
    let norm = |x: f64| (((x - d0) / (d1 - d0)) as f32).clamp(0.0, 1.0);

    let mut warnings = Vec::new();
    let color = rgb
        .iter()
        .map(|q| [norm(q[0]), q[1] as f32, q[2] as f32, q[3] as f32])
        .collect();
    if let Some(space) = preset.get("ColorSpace").and_then(Value::as_str) {
        if !space.eq_ignore_ascii_case("RGB") {
            warnings.push(format!(
                "{origin}: ColorSpace `{space}` is approximated by interpolating in RGB"
            ));
        }
    }
    let opacity = match points {
        None => vec![[0.0, 0.0], [1.0, 1.0]],
        Some(points) => {
            let (opacity, curves) = opacity_points(&points, norm);
            if curves > 0 {
                warnings.push(format!(
                    "{origin}: {curves} opacity segment(s) with sharpness between 0 and 1 \
                     are curves, approximated to within {CURVE_TOLERANCE} by linear pieces"
                ));
            }
            opacity
        }
    };
    let mut tf = TransferFunction::new(color, opacity).with_domain(d0, d1);
    tf.name = preset
        .get("Name")
        .and_then(Value::as_str)
        .map(str::to_string);
    Ok((tf, warnings))
}

/// Piecewise-linear opacity points of ParaView `(x, a, midpoint, sharpness)` nodes,
/// plus the number of segments that had to be approximated. VTK's midpoint remaps the
/// segment linearly, so sharpness 0 (linear) and 1 (step) are exact with one extra
/// point; only the Hermite curves in between are approximated.
fn opacity_points(points: &[[f64; 4]], norm: impl Fn(f64) -> f32) -> (Vec<[f32; 2]>, usize) {
    let mut out = Vec::new();
    let mut curves = 0;
    for (i, p) in points.iter().enumerate() {
        let [x1, y1, midpoint, sharpness] = *p;
        out.push([norm(x1), y1 as f32]);
        let Some(&[x2, y2, ..]) = points.get(i + 1) else {
            break;
        };
        if x2 <= x1 {
            continue;
        }
        // VTK clamps the midpoint away from the ends the same way.
        let m = midpoint.clamp(1e-5, 1.0 - 1e-5);
        let xm = x1 + m * (x2 - x1);
        if sharpness > 0.99 {
            out.push([norm(xm), y1 as f32]);
            out.push([norm(xm), y2 as f32]);
        } else if sharpness < 0.01 {
            if midpoint != 0.5 {
                out.push([norm(xm), (0.5 * (y1 + y2)) as f32]);
            }
        } else {
            curves += 1;
            for (s, y) in curve_points(m, sharpness, y1, y2) {
                out.push([norm(x1 + s * (x2 - x1)), y as f32]);
            }
        }
    }
    (out, curves)
}

/// Interior `(s, y)` points, `s` the fraction of the segment, of a piecewise-linear
/// approximation of a VTK opacity curve: dense samples (the midpoint among them),
/// thinned greedily to the longest chords within [`CURVE_TOLERANCE`].
fn curve_points(midpoint: f64, sharpness: f64, y1: f64, y2: f64) -> Vec<(f64, f64)> {
    let mut s: Vec<f64> = (0..=CURVE_SAMPLES)
        .map(|k| k as f64 / CURVE_SAMPLES as f64)
        .chain([midpoint])
        .collect();
    s.sort_by(f64::total_cmp);
    s.dedup();
    let p: Vec<(f64, f64)> = s
        .into_iter()
        .map(|s| (s, vtk_opacity(s, midpoint, sharpness, y1, y2)))
        .collect();
    let fits = |a: usize, b: usize| {
        let ((xa, ya), (xb, yb)) = (p[a], p[b]);
        p[a + 1..b].iter().all(|&(x, y)| {
            let chord = ya + (x - xa) / (xb - xa) * (yb - ya);
            (chord - y).abs() <= CURVE_TOLERANCE
        })
    };
    let mut out = Vec::new();
    let mut a = 0;
    while a + 1 < p.len() {
        let mut b = a + 1;
        while b + 1 < p.len() && fits(a, b + 1) {
            b += 1;
        }
        if b + 1 < p.len() {
            out.push(p[b]);
        }
        a = b;
    }
    out
}

/// VTK's `vtkPiecewiseFunction` value at fraction `s` of a segment from `y1` to `y2`
/// with a (clamped) midpoint and a sharpness in `[0.01, 0.99]`.
fn vtk_opacity(s: f64, midpoint: f64, sharpness: f64, y1: f64, y2: f64) -> f64 {
    let mut s = if s < midpoint {
        0.5 * s / midpoint
    } else {
        0.5 + 0.5 * (s - midpoint) / (1.0 - midpoint)
    };
    let e = 1.0 + 10.0 * sharpness;
    if s < 0.5 {
        s = 0.5 * (2.0 * s).powf(e);
    } else if s > 0.5 {
        s = 1.0 - 0.5 * (2.0 * (1.0 - s)).powf(e);
    }
    let (ss, sss) = (s * s, s * s * s);
    let h1 = 2.0 * sss - 3.0 * ss + 1.0;
    let h2 = -2.0 * sss + 3.0 * ss;
    let h3 = sss - 2.0 * ss + s;
    let h4 = sss - ss;
    let t = (1.0 - sharpness) * (y2 - y1);
    let y = h1 * y1 + h2 * y2 + h3 * t + h4 * t;
    y.clamp(y1.min(y2), y1.max(y2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdwt_core::TfError;

    const NATIVE: &str = r#"{ "domain": [0.0, 255.0],
  "opacity_scale": 2.0,
  "color":   [[0.0, 0.1, 0.1, 0.8], [1.0, 1.0, 0.9, 0.2]],
  "opacity": [[0.0, 0.0], [0.3, 0.0], [1.0, 0.8]] }"#;

    #[test]
    fn native_json_loads_and_round_trips() {
        let load = parse_tf_json(NATIVE, "a.json").unwrap();
        assert!(load.warnings.is_empty());
        let tf = &load.tf;
        assert_eq!(tf.domain, Some([0.0, 255.0]));
        assert_eq!(tf.opacity_scale, 2.0);
        assert_eq!(tf.color[1], [1.0, 1.0, 0.9, 0.2]);
        assert_eq!(tf.opacity.len(), 3);
        let text = tf_to_json(tf);
        assert_eq!(&parse_tf_json(&text, "b.json").unwrap().tf, tf);
        assert!(text.contains("\n    [0.3, 0.0],\n"), "{text}");

        let mut named = tf.clone();
        named.name = Some("quote \" and \\".into());
        named.domain = None;
        assert_eq!(parse_tf_json(&tf_to_json(&named), "c").unwrap().tf, named);

        // Found by the `tf` fuzz target: the shading parameters were dropped.
        let mut shaded = tf.clone();
        shaded.shading = Some(mdwt_core::Shading {
            diffuse: 0.5,
            specular: 0.125,
            shininess: 8.0,
        });
        let text = tf_to_json(&shaded);
        assert_eq!(parse_tf_json(&text, "d").unwrap().tf, shaded, "{text}");

        // Found by the round-trip proptest: a domain end that needs 17 digits read back
        // one ulp off before serde_json parsed correctly rounded (`float_roundtrip`).
        let mut wide = tf.clone();
        wide.domain = Some([-7.8921223341580135e28, 2.9786839551490067e29]);
        assert_eq!(parse_tf_json(&tf_to_json(&wide), "w").unwrap().tf, wide);

        let minimal = r#"{"color": [[0, 1, 1, 1]], "opacity": [[0, 0.5]]}"#;
        let tf = parse_tf_json(minimal, "m").unwrap().tf;
        assert_eq!((tf.domain, tf.opacity_scale), (None, 1.0));
    }

    #[test]
    fn malformed_json_reports_line_and_column() {
        let text = "{\n  \"color\": [[0, 1, 1, 1]],\n  \"opacity\": [[0, 0.5]\n}";
        let e = parse_tf_json(text, "bad.json").unwrap_err();
        match &e {
            IoError::Json {
                line, what, origin, ..
            } => {
                assert_eq!(
                    (*line, *what, origin.as_str()),
                    (4, "invalid JSON", "bad.json")
                );
            }
            other => panic!("{other}"),
        }
        let msg = e.to_string();
        assert!(
            msg.starts_with("bad.json: invalid JSON: ") && msg.contains("line 4"),
            "{msg}"
        );

        let text = "{\n  \"colour\": [[0, 1, 1, 1]],\n  \"opacity\": [[0, 0.5]]\n}";
        let e = parse_tf_json(text, "typo.json").unwrap_err();
        assert!(
            matches!(
                e,
                IoError::Json {
                    line: 2,
                    what: "not a transfer function",
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("colour"));
        let e = parse_tf_json(r#"{"opacity": [[0, 0.5]]}"#, "x").unwrap_err();
        assert!(e.to_string().contains("missing field `color`"), "{e}");
        assert!(parse_tf_json("", "empty").is_err());
        assert!(parse_tf_json("42", "num").is_err());
    }

    #[test]
    fn invalid_values_are_errors_not_clamped() {
        let out = r#"{"color": [[0, 1.5, 1, 1]], "opacity": [[0, 0.5]]}"#;
        let e = parse_tf_json(out, "out.json").unwrap_err();
        assert!(
            matches!(
                &e,
                IoError::Tf {
                    source: TfError::OutOfUnit { .. },
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().starts_with("out.json: "), "{e}");
        let unsorted = r#"{"color": [[0, 1, 1, 1]], "opacity": [[0.5, 0.5], [0.2, 0]]}"#;
        let e = parse_tf_json(unsorted, "u.json").unwrap_err();
        assert!(
            matches!(
                e,
                IoError::Tf {
                    source: TfError::Unsorted(..),
                    ..
                }
            ),
            "{e}"
        );
        let domain = r#"{"domain": [3, 3], "color": [[0, 1, 1, 1]], "opacity": [[0, 0.5]]}"#;
        assert!(matches!(
            parse_tf_json(domain, "d"),
            Err(IoError::Tf {
                source: TfError::BadDomain(..),
                ..
            })
        ));
        let empty = r#"{"color": [], "opacity": [[0, 0.5]]}"#;
        assert!(parse_tf_json(empty, "e").is_err());
    }

    #[test]
    fn paraview_export_loads_in_data_units() {
        let text = r#"[{
            "ColorSpace": "RGB", "Name": "mine", "NanColor": [1, 1, 0],
            "RGBPoints": [10, 0, 0, 1,  20, 0, 1, 0,  30, 1, 0, 0],
            "Points": [0, 0, 0.5, 0,  30, 0.9, 0.5, 0]
        }]"#;
        let load = parse_tf_json(text, "pv.json").unwrap();
        assert!(load.warnings.is_empty(), "{:?}", load.warnings);
        let tf = load.tf;
        assert_eq!(tf.name.as_deref(), Some("mine"));
        assert_eq!(tf.domain, Some([0.0, 30.0]));
        let xs: Vec<f32> = tf.color.iter().map(|c| c[0]).collect();
        assert_eq!(xs, [1.0 / 3.0, 2.0 / 3.0, 1.0]);
        assert_eq!(tf.opacity, vec![[0.0, 0.0], [1.0, 0.9]]);

        // Without `Points` the opacity is a linear ramp over the colour range.
        let text = r#"[{"RGBPoints": [-1, 0, 0, 0,  1, 1, 1, 1]}]"#;
        let tf = parse_tf_json(text, "pv").unwrap().tf;
        assert_eq!(tf.domain, Some([-1.0, 1.0]));
        assert_eq!(tf.opacity, vec![[0.0, 0.0], [1.0, 1.0]]);
    }

    #[test]
    fn paraview_midpoints_and_sharpness() {
        let pv = |points: &str| {
            let text =
                format!(r#"[{{"RGBPoints": [0, 0, 0, 0,  100, 1, 1, 1], "Points": {points}}}]"#);
            parse_tf_json(&text, "pv.json").unwrap()
        };
        // Linear with a moved midpoint is two exact linear pieces.
        let load = pv("[0, 0, 0.25, 0,  100, 1, 0.5, 0]");
        assert!(load.warnings.is_empty());
        assert_eq!(load.tf.opacity, vec![[0.0, 0.0], [0.25, 0.5], [1.0, 1.0]]);
        // Sharpness 1 is a step at the midpoint.
        let load = pv("[0, 0.2, 0.75, 1,  100, 0.6, 0.5, 0]");
        assert!(load.warnings.is_empty());
        assert_eq!(load.tf.opacity_at(0.74), 0.2f32 as f64);
        assert_eq!(load.tf.opacity_at(0.75), 0.6f32 as f64);
        // Anything in between is a curve: approximated, with a warning.
        let load = pv("[0, 0, 0.3, 0.5,  100, 1, 0.5, 0]");
        assert_eq!(load.warnings.len(), 1);
        assert!(
            load.warnings[0].starts_with("pv.json: 1 opacity segment"),
            "{:?}",
            load.warnings
        );
        for k in 0..=100 {
            let s = k as f64 / 100.0;
            let exact = vtk_opacity(s, 0.3, 0.5, 0.0, 1.0);
            let approx = load.tf.opacity_at(s);
            assert!((exact - approx).abs() < 2e-3, "s={s}: {exact} vs {approx}");
        }
        assert!(load.tf.opacity.len() < 100, "{}", load.tf.opacity.len());
    }

    #[test]
    fn paraview_oddities_are_errors_or_warnings() {
        let lab = r#"[{"ColorSpace": "Diverging", "RGBPoints": [0, 0, 0, 1,  1, 1, 0, 0]}]"#;
        let load = parse_tf_json(lab, "cw.json").unwrap();
        assert_eq!(load.warnings.len(), 1);
        assert!(load.warnings[0].contains("Diverging"));
        for (text, needle) in [
            ("[]", "empty"),
            ("[3]", "not an object"),
            (r#"[{"Points": [0, 0, 0.5, 0]}]"#, "no `RGBPoints`"),
            (r#"[{"IndexedColors": [1, 0, 0]}]"#, "indexed"),
            (r#"[{"RGBPoints": [0, 0, 0]}]"#, "multiple of 4"),
            (r#"[{"RGBPoints": "red"}]"#, "not an array of numbers"),
            (r#"[{"RGBPoints": [5, 0, 0, 0,  5, 1, 1, 1]}]"#, "no range"),
        ] {
            let e = parse_tf_json(text, "pv.json").unwrap_err();
            assert!(matches!(e, IoError::ParaView { .. }), "{text}: {e}");
            let msg = e.to_string();
            assert!(
                msg.starts_with("pv.json: not a ParaView") && msg.contains(needle),
                "{msg}"
            );
        }
        let colour = r#"[{"RGBPoints": [0, 0, 0, 2,  1, 1, 1, 1]}]"#;
        assert!(matches!(
            parse_tf_json(colour, "c"),
            Err(IoError::Tf { .. })
        ));
    }

    #[test]
    fn inline_values_load_like_text() {
        let v: Value = serde_json::from_str(NATIVE).unwrap();
        assert_eq!(
            tf_from_value(&v, "scene").unwrap(),
            parse_tf_json(NATIVE, "scene").unwrap()
        );
        let v: Value = serde_json::from_str(r#"{"color": 1}"#).unwrap();
        assert!(matches!(
            tf_from_value(&v, "scene"),
            Err(IoError::Json { .. })
        ));
    }

    #[test]
    fn args_name_files_or_built_in_maps() {
        let load = tf_from_arg("viridis").unwrap();
        assert_eq!(
            load.tf,
            mdwt_core::colormap::transfer_function("viridis").unwrap()
        );
        let e = tf_from_arg("no-such-map").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("no-such-map: no such") && msg.contains("magma"),
            "{msg}"
        );

        let dir = tempfile::TempDir::new().unwrap();
        let path = dir.path().join("t.json");
        std::fs::write(&path, NATIVE).unwrap();
        let load = tf_from_arg(path.to_str().unwrap()).unwrap();
        assert_eq!(load.tf.domain, Some([0.0, 255.0]));
        assert_eq!(load_tf(&path).unwrap(), load);
        let e = load_tf(&dir.path().join("gone.json")).unwrap_err();
        assert!(matches!(e, IoError::File { .. }) && e.to_string().contains("gone.json"));
        // A wrong path must not be read without end.
        if Path::new("/dev/zero").exists() {
            let msg = load_tf(Path::new("/dev/zero")).unwrap_err().to_string();
            assert_eq!(
                msg,
                "/dev/zero: is larger than 16 MiB, too large for a transfer function"
            );
        }
        std::fs::File::create(&path)
            .unwrap()
            .set_len(MAX_JSON_BYTES)
            .unwrap();
        assert!(matches!(load_tf(&path), Err(IoError::Json { .. })));
        std::fs::write(&path, "{").unwrap();
        let e = load_tf(&path).unwrap_err();
        assert!(
            e.to_string()
                .starts_with(&format!("{}: invalid JSON", path.display())),
            "{e}"
        );
    }

    mod prop {
        use super::*;
        use proptest::prelude::*;

        /// Sorted `x` in `[0, 1]` with values in `[0, 1]`, `N` numbers per point.
        fn points<const N: usize>() -> impl Strategy<Value = Vec<[f32; N]>> {
            proptest::collection::vec(proptest::array::uniform::<_, N>(0.0f32..=1.0), 1..6)
                .prop_map(|mut v| {
                    v.sort_by(|a, b| a[0].total_cmp(&b[0]));
                    v
                })
        }

        fn tf() -> impl Strategy<Value = TransferFunction> {
            (
                points::<4>(),
                points::<2>(),
                proptest::option::of((-1e30f64..1e30, 1e-6f64..1e30)),
                0.0f32..1e6,
                proptest::option::of("\\PC{0,12}"),
                proptest::option::of(proptest::array::uniform3(0.0f32..100.0)),
            )
                .prop_map(|(color, opacity, domain, scale, name, shading)| {
                    TransferFunction {
                        name,
                        domain: domain
                            .map(|(d0, w)| [d0, d0 + w])
                            .filter(|[d0, d1]| d0 < d1),
                        opacity_scale: scale,
                        color,
                        opacity,
                        shading: shading.map(|[diffuse, specular, shininess]| mdwt_core::Shading {
                            diffuse,
                            specular,
                            shininess,
                        }),
                    }
                })
        }

        proptest! {
            /// The native JSON of any valid TF reads back as the same TF.
            #[test]
            fn native_json_round_trips(tf in tf()) {
                tf.validate().unwrap();
                let text = tf_to_json(&tf);
                let load = parse_tf_json(&text, "p.json").unwrap();
                prop_assert_eq!(&load.tf, &tf, "{}", text);
                prop_assert!(load.warnings.is_empty());
            }

            /// Any text is a TF or an error; what parses validates, and the inline
            /// (`Value`) path agrees with the text path.
            #[test]
            fn any_text_is_a_tf_or_an_error(text in "\\PC{0,80}") {
                let parsed = parse_tf_json(&text, "p.json");
                if let Ok(load) = &parsed {
                    prop_assert!(load.tf.validate().is_ok());
                }
                // A `Value` keeps the last of duplicate keys, which the text parser
                // refuses (found by the `tf` fuzz target): compare on the value's own
                // text, which has none.
                if let Ok(v) = serde_json::from_str::<Value>(&text) {
                    let canonical = parse_tf_json(&v.to_string(), "p.json");
                    prop_assert_eq!(tf_from_value(&v, "p.json").ok(), canonical.ok());
                }
            }
        }
    }
}
