//! `mdwt._mdwt`, the extension module of the `mdwt` Python package: a front end of
//! mdwt beside the command line and the C library, over `mdwt-setup` (which loads and
//! configures a render exactly as `mdwt render` does) and `mdwt-integrator`'s
//! `Renderer`. It holds no rendering logic: it turns Python arguments into options,
//! lends numpy arrays to the renderer without copying them (`arrays`), renders with
//! the GIL released and Ctrl-C honoured (`renderer`), and turns errors and panics into
//! the exceptions of `mdwt._errors` (`errors`).

mod arrays;
mod errors;
mod options;
mod renderer;

use mdwt_core::Image;
use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray3, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use renderer::PyRenderer;
use std::path::PathBuf;

/// Renders `source` with `settings` and returns the picture: a `(height, width, 4)`
/// float32 array (see `Renderer` for the arguments).
#[pyfunction]
#[pyo3(signature = (source, **settings))]
fn render<'py>(
    py: Python<'py>,
    source: &Bound<'py, PyAny>,
    settings: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyArray3<f32>>> {
    let r = Bound::new(
        py,
        errors::guard(py, || PyRenderer::create(py, source, settings))?,
    )?;
    r.call_method0("render")?
        .cast_into::<PyArray3<f32>>()
        .map_err(Into::into)
}

/// An `(H, W, 4)` float array-like as an image.
fn image_of(py: Python<'_>, rgba: &Bound<'_, PyAny>) -> PyResult<Image> {
    let np = py.import("numpy")?;
    let a = np.call_method1("ascontiguousarray", (rgba, "float32"))?;
    let a = a
        .cast_into::<numpy::PyArray3<f32>>()
        .map_err(|_| errors::input(py, "image: an (height, width, 4) float array is needed"))?;
    let shape = a.shape().to_vec();
    if shape[2] != 4 || shape[0] == 0 || shape[1] == 0 {
        return Err(errors::input(
            py,
            format!("image: an (height, width, 4) array is needed, got shape {shape:?}"),
        ));
    }
    let (h, w) = (
        u32::try_from(shape[0]).map_err(|_| errors::input(py, "image: too tall"))?,
        u32::try_from(shape[1]).map_err(|_| errors::input(py, "image: too wide"))?,
    );
    let values = a
        .to_vec()
        .map_err(|e| errors::internal(py, e.to_string()))?;
    let mut image = Image::new(w, h);
    for (p, v) in image.pixels.iter_mut().zip(values.chunks_exact(4)) {
        *p = [v[0], v[1], v[2], v[3]];
    }
    Ok(image)
}

/// PNG bytes of a picture as `mdwt render` writes `.png` files (SPEC section 6): with
/// `alpha`, 8-bit straight alpha; without, the opaque RGB estimate.
#[pyfunction]
#[pyo3(signature = (image, alpha = true))]
fn to_png<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    alpha: bool,
) -> PyResult<Bound<'py, PyBytes>> {
    errors::guard(py, || {
        let img = image_of(py, image)?;
        let bytes = if alpha {
            mdwt_io::png_file::straight_alpha_8bit(&img)
        } else {
            img.to_8bit(false)
        };
        let colour = if alpha {
            image::ExtendedColorType::Rgba8
        } else {
            image::ExtendedColorType::Rgb8
        };
        let mut out = Vec::new();
        image::ImageEncoder::write_image(
            image::codecs::png::PngEncoder::new(&mut out),
            &bytes,
            img.width,
            img.height,
            colour,
        )
        .map_err(|e| errors::internal(py, format!("PNG: {e}")))?;
        Ok(PyBytes::new(py, &out))
    })
}

/// Writes a picture to `path` (`.png` or `.exr`) exactly as `mdwt render` does.
#[pyfunction]
#[pyo3(signature = (image, path, alpha = true))]
fn save(py: Python<'_>, image: &Bound<'_, PyAny>, path: PathBuf, alpha: bool) -> PyResult<()> {
    errors::guard(py, || {
        let img = image_of(py, image)?;
        py.detach(|| mdwt_io::write_image(&path, &img, alpha))
            .map_err(|e| errors::io(py, &e))
    })
}

/// Reads the RGBA of an EXR file (as `mdwt render -o x.exr` writes it): a
/// `(height, width, 4)` float32 array.
#[pyfunction]
fn read_exr<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyArray3<f32>>> {
    errors::guard(py, || {
        let img = py
            .detach(|| mdwt_io::read_exr_rgba(&path))
            .map_err(|e| errors::io(py, &e))?;
        let (w, h) = (img.width as usize, img.height as usize);
        let flat: Vec<f32> = img.pixels.iter().flatten().copied().collect();
        let a = Array3::from_shape_vec((h, w, 4), flat)
            .map_err(|e| errors::internal(py, e.to_string()))?;
        Ok(a.into_pyarray(py))
    })
}

/// The built-in colour maps (`tfs=` takes their names).
#[pyfunction]
fn colormaps() -> Vec<&'static str> {
    mdwt_core::colormap::NAMES.to_vec()
}

/// The names of the rendering methods (`method=`).
#[pyfunction]
fn methods() -> Vec<&'static str> {
    mdwt_integrator::Method::ALL
        .iter()
        .map(|m| m.name())
        .collect()
}

/// Panics inside the guard every entry point runs in: the tests check that this
/// arrives as `mdwt.InternalError`, not as a crash or PyO3's `PanicException`.
#[pyfunction]
fn _check_panics_are_caught(py: Python<'_>) -> PyResult<()> {
    errors::guard(py, || -> PyResult<()> {
        panic!("deliberate panic of _check_panics_are_caught")
    })
}

#[pymodule]
fn _mdwt(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRenderer>()?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(to_png, m)?)?;
    m.add_function(wrap_pyfunction!(save, m)?)?;
    m.add_function(wrap_pyfunction!(read_exr, m)?)?;
    m.add_function(wrap_pyfunction!(colormaps, m)?)?;
    m.add_function(wrap_pyfunction!(methods, m)?)?;
    m.add_function(wrap_pyfunction!(_check_panics_are_caught, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
