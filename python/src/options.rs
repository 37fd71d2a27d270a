//! Keyword arguments → [`mdwt_setup::Options`], and the source argument → a
//! [`mdwt_setup::Source`]: the same options `mdwt render`'s flags give.

use crate::arrays;
use crate::errors;
use glam::Vec3;
use mdwt_core::{Camera, Exposure, Light, TransferFunction};
use mdwt_setup::{Naming, Options, Source, TfSpec};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::PathBuf;
use std::time::Duration;

/// The keyword arguments `render` and `Renderer` take, in the order of the docs.
pub const KEYWORDS: [&str; 27] = [
    "spacing",
    "dims",
    "dtype",
    "tfs",
    "macrocell",
    "width",
    "height",
    "spp",
    "method",
    "seed",
    "camera",
    "lights",
    "ambient",
    "shadows",
    "shadow_estimator",
    "gradient_shading",
    "background",
    "exposure",
    "unit_distance",
    "step",
    "threads",
    "aovs",
    "copy",
    "time_limit",
    // Accepted for symmetry with the command line's flags.
    "no_shadows",
    "tf",
    "light",
];

/// What the keyword arguments ask for.
pub struct Parsed {
    /// The options, as `mdwt render`'s flags would give them.
    pub options: Options,
    /// Copy arrays instead of borrowing them.
    pub copy: bool,
    /// Stop `render` after this long (at least one sample per pixel is taken).
    pub time_limit: Option<Duration>,
}

/// Parses the keyword arguments of `render` and `Renderer`.
pub fn parse(py: Python<'_>, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Parsed> {
    let mut o = Options::with_naming(Naming::Keywords);
    let mut copy = false;
    let mut time_limit = None;
    let Some(kwargs) = kwargs else {
        return Ok(Parsed {
            options: o,
            copy,
            time_limit,
        });
    };
    for (key, value) in kwargs.iter() {
        let key: String = key.extract()?;
        if value.is_none() {
            // `None` leaves an option at its default, as an absent flag does.
            if !KEYWORDS.contains(&key.as_str()) {
                return Err(unknown(py, &key));
            }
            continue;
        }
        let v = &value;
        match key.as_str() {
            "spacing" => o.spacing = Some(vec3(py, v, &key)?),
            "dims" => {
                let d = numbers::<u32>(py, v, &key, 3)?;
                o.dims = Some(glam::UVec3::new(d[0], d[1], d[2]));
            }
            "dtype" => {
                // Anything numpy takes as a dtype: its name is the SPEC name.
                let np = py.import("numpy")?;
                let name: String = match v.cast::<PyString>() {
                    Ok(s) => s.to_str()?.to_string(),
                    Err(_) => np.call_method1("dtype", (v,))?.str()?.to_str()?.to_string(),
                };
                o.scalar_type = Some(
                    mdwt_setup::parse_scalar_type(&name, Naming::Keywords)
                        .map_err(|e| errors::setup(py, &e))?,
                );
            }
            "tfs" | "tf" => o.tfs = tf_list(py, v)?,
            "macrocell" => o.macrocell = Some(positive_int(py, v, &key)?),
            "width" => o.width = Some(image_side(py, v, &key)?),
            "height" => o.height = Some(image_side(py, v, &key)?),
            "spp" => o.spp = positive_int(py, v, &key)?,
            "method" => {
                o.method = mdwt_setup::parse_method(&text(py, v, &key)?, Naming::Keywords)
                    .map_err(|e| errors::setup(py, &e))?
            }
            "seed" => o.seed = number(py, v, &key)?,
            "camera" => o.camera = Some(camera(py, v)?),
            "lights" | "light" => o.lights = lights(py, v)?,
            "ambient" => o.ambient = Some(number(py, v, &key)?),
            "shadows" => o.shadows = flag(py, v, &key)?,
            "no_shadows" => o.shadows = !flag(py, v, &key)?,
            "shadow_estimator" => {
                o.shadow_estimator =
                    mdwt_setup::parse_shadow_estimator(&text(py, v, &key)?, Naming::Keywords)
                        .map_err(|e| errors::setup(py, &e))?
            }
            "gradient_shading" => o.gradient_shading = flag(py, v, &key)?,
            "background" => o.background = Some(vec3(py, v, &key)?),
            "exposure" => o.exposure = Some(exposure(py, v)?),
            "unit_distance" => o.unit_distance = Some(number(py, v, &key)?),
            "step" => o.step = Some(number(py, v, &key)?),
            "threads" => o.threads = Some(positive_int::<u32>(py, v, &key)? as usize),
            "aovs" => {
                let names: Vec<String> = v
                    .extract()
                    .map_err(|_| errors::input(py, "aovs: a list of layer names is needed"))?;
                o.aovs = mdwt_setup::parse_aovs(&names, Naming::Keywords)
                    .map_err(|e| errors::setup(py, &e))?;
            }
            "copy" => copy = flag(py, v, &key)?,
            "time_limit" => {
                let t: f64 = number(py, v, &key)?;
                if !(t.is_finite() && t > 0.0) {
                    return Err(errors::input(
                        py,
                        format!("time_limit: {t} must be a positive number of seconds"),
                    ));
                }
                time_limit = Duration::try_from_secs_f64(t).ok();
            }
            _ => return Err(unknown(py, &key)),
        }
    }
    Ok(Parsed {
        options: o,
        copy,
        time_limit,
    })
}

fn unknown(_py: Python<'_>, key: &str) -> PyErr {
    pyo3::exceptions::PyTypeError::new_err(format!(
        "unexpected keyword argument `{key}` (accepted: {})",
        KEYWORDS[..KEYWORDS.len() - 3].join(", ")
    ))
}

fn bad(py: Python<'_>, key: &str, what: &str) -> PyErr {
    errors::input(py, format!("{key}: {what}"))
}

fn number<'py, T: FromPyObjectOwned<'py>>(
    py: Python<'py>,
    v: &Bound<'py, PyAny>,
    key: &str,
) -> PyResult<T> {
    v.extract::<T>()
        .map_err(|_| bad(py, key, &format!("a number is needed, got {}", repr(v))))
}

fn positive_int<'py, T>(py: Python<'py>, v: &Bound<'py, PyAny>, key: &str) -> PyResult<T>
where
    T: FromPyObjectOwned<'py> + PartialOrd + Default,
{
    let n: T = v.extract().map_err(|_| {
        bad(
            py,
            key,
            &format!("a positive whole number is needed, got {}", repr(v)),
        )
    })?;
    if n <= T::default() {
        return Err(bad(
            py,
            key,
            &format!("a positive whole number is needed, got {}", repr(v)),
        ));
    }
    Ok(n)
}

/// A side of the image, within what the command line accepts.
fn image_side(py: Python<'_>, v: &Bound<'_, PyAny>, key: &str) -> PyResult<u32> {
    let n: u32 = positive_int(py, v, key)?;
    if n > 16384 {
        return Err(bad(py, key, &format!("{n} is more than 16384 pixels")));
    }
    Ok(n)
}

fn flag(py: Python<'_>, v: &Bound<'_, PyAny>, key: &str) -> PyResult<bool> {
    v.extract::<bool>().map_err(|_| {
        bad(
            py,
            key,
            &format!("True or False is needed, got {}", repr(v)),
        )
    })
}

fn text(py: Python<'_>, v: &Bound<'_, PyAny>, key: &str) -> PyResult<String> {
    v.extract::<String>()
        .map_err(|_| bad(py, key, &format!("a name is needed, got {}", repr(v))))
}

fn repr(v: &Bound<'_, PyAny>) -> String {
    v.repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// `n` numbers from any sequence (tuple, list, numpy array).
pub fn numbers<'py, T: FromPyObjectOwned<'py>>(
    py: Python<'py>,
    v: &Bound<'py, PyAny>,
    key: &str,
    n: usize,
) -> PyResult<Vec<T>> {
    let err = || bad(py, key, &format!("{n} numbers are needed, got {}", repr(v)));
    if v.is_instance_of::<PyString>() {
        return Err(err());
    }
    let items: Vec<T> = v
        .try_iter()
        .map_err(|_| err())?
        .map(|x| x.and_then(|x| x.extract::<T>().map_err(Into::into)))
        .collect::<PyResult<_>>()
        .map_err(|_| err())?;
    if items.len() != n {
        return Err(err());
    }
    Ok(items)
}

/// Three finite numbers.
pub fn vec3(py: Python<'_>, v: &Bound<'_, PyAny>, key: &str) -> PyResult<Vec3> {
    let x = numbers::<f32>(py, v, key, 3)?;
    let v3 = Vec3::new(x[0], x[1], x[2]);
    if !v3.is_finite() {
        return Err(bad(py, key, "the numbers must be finite"));
    }
    Ok(v3)
}

/// `(eye, target, up, fovy_degrees)`, as `--camera` takes them.
pub fn camera(py: Python<'_>, v: &Bound<'_, PyAny>) -> PyResult<Camera> {
    let err = || {
        bad(
            py,
            "camera",
            &format!("(eye, target, up, fovy_degrees) is needed, got {}", repr(v)),
        )
    };
    let parts: Vec<Bound<'_, PyAny>> = v
        .try_iter()
        .map_err(|_| err())?
        .collect::<PyResult<_>>()
        .map_err(|_| err())?;
    if parts.len() != 4 {
        return Err(err());
    }
    let fovy: f32 = parts[3].extract().map_err(|_| err())?;
    Ok(Camera::look_at(
        vec3(py, &parts[0], "camera eye")?,
        vec3(py, &parts[1], "camera target")?,
        vec3(py, &parts[2], "camera up")?,
        fovy,
    ))
}

/// `[(direction, intensity), …]`: directional lights as `--light` makes them; the
/// intensity is a number (white) or an RGB triple, 1 when left out.
pub fn lights(py: Python<'_>, v: &Bound<'_, PyAny>) -> PyResult<Vec<Light>> {
    let err = |item: &Bound<'_, PyAny>| {
        bad(
            py,
            "lights",
            &format!(
                "each light is (direction, intensity) or a direction, got {}",
                repr(item)
            ),
        )
    };
    let mut out = Vec::new();
    for (i, item) in v.try_iter().map_err(|_| err(v))?.enumerate() {
        let item = item?;
        let parts: Vec<Bound<'_, PyAny>> = item
            .try_iter()
            .map_err(|_| err(&item))?
            .collect::<PyResult<_>>()?;
        let first_is_number = parts.first().is_some_and(|p| p.extract::<f32>().is_ok());
        let direction = format!("lights[{i}] direction");
        let (direction, e) = match parts.len() {
            3 if first_is_number => (vec3(py, &item, &direction)?, Vec3::ONE),
            1 => (vec3(py, &parts[0], &direction)?, Vec3::ONE),
            2 => {
                let e = match parts[1].extract::<f32>() {
                    Ok(k) => Vec3::splat(k),
                    Err(_) => vec3(py, &parts[1], &format!("lights[{i}] intensity"))?,
                };
                (vec3(py, &parts[0], &direction)?, e)
            }
            _ => return Err(err(&item)),
        };
        out.push(Light::directional(direction, e));
    }
    Ok(out)
}

/// A number of stops or `"auto"`.
pub fn exposure(py: Python<'_>, v: &Bound<'_, PyAny>) -> PyResult<Exposure> {
    let e = match v.extract::<f32>() {
        Ok(ev) => Exposure::Ev(ev),
        Err(_) => Exposure::parse(&text(py, v, "exposure")?)
            .map_err(|e| bad(py, "exposure", &e.to_string()))?,
    };
    e.validate()
        .map_err(|e| bad(py, "exposure", &e.to_string()))?;
    Ok(e)
}

/// One TF per channel: a path or colour-map name, or a dict (or list: a ParaView
/// export) in the JSON form; a single one stands for a list of one.
pub fn tf_list(py: Python<'_>, v: &Bound<'_, PyAny>) -> PyResult<Vec<TfSpec>> {
    let single = v.is_instance_of::<PyString>()
        || v.is_instance_of::<PyDict>()
        || py
            .import("os")?
            .getattr("PathLike")
            .and_then(|t| v.is_instance(&t))?;
    if single {
        return Ok(vec![tf_spec(py, v)?]);
    }
    let items = v.try_iter().map_err(|_| {
        bad(
            py,
            "tfs",
            "a list of paths, colour-map names or dicts is needed",
        )
    })?;
    items.map(|t| tf_spec(py, &t?)).collect()
}

/// One transfer function argument.
pub fn tf_spec(py: Python<'_>, v: &Bound<'_, PyAny>) -> PyResult<TfSpec> {
    if v.is_instance_of::<PyDict>() || v.is_instance_of::<pyo3::types::PyList>() {
        let text: String = py
            .import("json")?
            .call_method1("dumps", (v,))
            .and_then(|s| s.extract())
            .map_err(|e| bad(py, "tfs", &format!("not JSON-serialisable: {e}")))?;
        return Ok(TfSpec::Json(text));
    }
    let path = py.import("os")?.call_method1("fspath", (v,)).map_err(|_| {
        bad(
            py,
            "tfs",
            &format!(
                "a path, a colour-map name or a dict is needed, got {}",
                repr(v)
            ),
        )
    })?;
    Ok(TfSpec::Arg(path.extract()?))
}

/// A TF argument resolved now (for `set_transfer_function`).
pub fn tf_now(py: Python<'_>, v: &Bound<'_, PyAny>, index: usize) -> PyResult<TransferFunction> {
    let spec = tf_spec(py, v)?;
    let loaded = mdwt_setup::resolve_tf(&spec, index, Naming::Keywords)
        .map_err(|e| errors::setup(py, &e))?;
    Ok(loaded.tf)
}

/// The source argument: a path (str or `os.PathLike`) or a list of them, one 3-D
/// array indexed `[z, y, x]` or a list of them (one per channel), or a 4-D array whose
/// first axis is the channels. Returns the source and, for arrays, which were copied.
pub fn source(py: Python<'_>, v: &Bound<'_, PyAny>, copy: bool) -> PyResult<(Source, Vec<bool>)> {
    let os = py.import("os")?;
    let path_like = os.getattr("PathLike")?;
    let is_path = |x: &Bound<'_, PyAny>| -> PyResult<bool> {
        Ok(x.is_instance_of::<PyString>() || x.is_instance(&path_like)?)
    };
    let to_path = |x: &Bound<'_, PyAny>| -> PyResult<PathBuf> {
        os.call_method1("fspath", (x,))?.extract::<PathBuf>()
    };
    if is_path(v)? {
        let s = Source::from_paths(vec![to_path(v)?], Naming::Keywords)
            .map_err(|e| errors::setup(py, &e))?;
        return Ok((s, Vec::new()));
    }
    let mut arrays: Vec<Bound<'_, PyAny>> = Vec::new();
    if let Ok(a) = v.cast::<numpy::PyUntypedArray>() {
        use numpy::PyUntypedArrayMethods;
        match a.ndim() {
            3 => arrays.push(v.clone()),
            4 => {
                for c in v.try_iter()? {
                    arrays.push(c?);
                }
            }
            n => {
                return Err(errors::input(
                    py,
                    format!(
                        "source: a 3-D array indexed [z, y, x] (one channel) or a 4-D array \
                         [channel, z, y, x] is needed, got {n} dimensions"
                    ),
                ));
            }
        }
    } else {
        let items: Vec<Bound<'_, PyAny>> = v
            .try_iter()
            .map_err(|_| {
                errors::input(
                    py,
                    format!(
                        "source: a path, a list of paths or a list of 3-D arrays is needed, \
                         got {}",
                        repr(v)
                    ),
                )
            })?
            .collect::<PyResult<_>>()?;
        if items.is_empty() {
            return Err(errors::input(py, "source: the list is empty"));
        }
        let paths = items
            .iter()
            .map(&is_path)
            .collect::<PyResult<Vec<bool>>>()?;
        if paths.iter().all(|p| *p) {
            let list = items.iter().map(to_path).collect::<PyResult<Vec<_>>>()?;
            let s =
                Source::from_paths(list, Naming::Keywords).map_err(|e| errors::setup(py, &e))?;
            return Ok((s, Vec::new()));
        }
        if paths.iter().any(|p| *p) {
            return Err(errors::input(
                py,
                "source: give either paths or arrays, not both",
            ));
        }
        arrays = items;
    }
    let mut channels = Vec::new();
    let mut copied = Vec::new();
    for (i, a) in arrays.iter().enumerate() {
        let lent = arrays::channel(py, a, i, copy)?;
        channels.push(lent.channel);
        copied.push(lent.copied);
    }
    Ok((
        Source::Channels {
            label: "arrays".into(),
            channels,
        },
        copied,
    ))
}
