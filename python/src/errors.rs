//! Rust errors and panics as the exceptions of `mdwt._errors`.
//!
//! | Python | when |
//! | --- | --- |
//! | `mdwt.InputError` (`ValueError`) | a source, option or transfer function mdwt cannot use |
//! | `mdwt.NotFoundError` (`FileNotFoundError`) | a file that does not exist |
//! | `mdwt.FileError` (`OSError`) | any other failure to read or write a file |
//! | `mdwt.RenderError` (`ValueError`) | a scene or setting the renderer refuses |
//! | `mdwt.OutOfMemoryError` (`MemoryError`) | an allocation refused before it was made |
//! | `mdwt.InternalError` (`RuntimeError`) | a bug: a panic caught before it reached Python |
//!
//! All derive from `mdwt.Error`.

use mdwt_integrator::{MediumError, RenderError};
use mdwt_io::IoError;
use mdwt_setup::SetupError;
use pyo3::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind};

/// An exception of class `name` (of `mdwt._errors`) with `args`.
fn raise<'py, A: pyo3::call::PyCallArgs<'py>>(py: Python<'py>, name: &str, args: A) -> PyErr {
    match exception(py, name, args) {
        Ok(e) => PyErr::from_value(e),
        // The package is broken (mdwt._errors missing): say so rather than lose the
        // message.
        Err(e) => e,
    }
}

fn exception<'py, A: pyo3::call::PyCallArgs<'py>>(
    py: Python<'py>,
    name: &str,
    args: A,
) -> PyResult<Bound<'py, PyAny>> {
    py.import("mdwt._errors")?.getattr(name)?.call1(args)
}

/// `mdwt.InputError(message)`.
pub fn input(py: Python<'_>, message: impl Into<String>) -> PyErr {
    raise(py, "InputError", (message.into(),))
}

/// `mdwt.InternalError(message)`.
pub fn internal(py: Python<'_>, message: impl Into<String>) -> PyErr {
    raise(py, "InternalError", (message.into(),))
}

/// The exception of a file error.
pub fn io(py: Python<'_>, e: &IoError) -> PyErr {
    io_with_message(py, e, e.to_string())
}

fn io_with_message(py: Python<'_>, root: &IoError, message: String) -> PyErr {
    match root {
        IoError::File { path, source } => {
            let errno = source.raw_os_error();
            let class = if source.kind() == std::io::ErrorKind::NotFound {
                "NotFoundError"
            } else {
                "FileError"
            };
            // OSError(errno, strerror) sets `errno`; `filename` is set after, so that
            // the message (which names the file already) is not repeated.
            let made = match errno {
                Some(n) => exception(py, class, (n, message)),
                None => exception(py, class, (message,)),
            }
            .and_then(|e| {
                e.setattr("filename", path.display().to_string())?;
                Ok(e)
            });
            match made {
                Ok(e) => PyErr::from_value(e),
                Err(e) => e,
            }
        }
        IoError::TooLarge { .. } => raise(py, "OutOfMemoryError", (message,)),
        IoError::InScene { source, .. } => io_with_message(py, source, message),
        _ => input(py, message),
    }
}

/// The exception of a setup error (loading or options).
pub fn setup(py: Python<'_>, e: &SetupError) -> PyErr {
    match e {
        SetupError::Usage(m) => input(py, m.clone()),
        SetupError::Io(io_err) => io(py, io_err),
    }
}

/// The exception of a render error, its message prefixed with `context` where given.
pub fn render(py: Python<'_>, e: &RenderError, context: Option<&str>) -> PyErr {
    let message = match context {
        Some(c) => format!("{c}: {e}"),
        None => e.to_string(),
    };
    let memory = matches!(
        e,
        RenderError::Memory(_)
            | RenderError::Medium {
                source: MediumError::Memory(_),
                ..
            }
    );
    if memory {
        raise(py, "OutOfMemoryError", (message,))
    } else {
        raise(py, "RenderError", (message,))
    }
}

/// Runs `f`, turning a panic into `mdwt.InternalError` so that none reaches Python
/// (PyO3 would raise its `PanicException`, a `BaseException` that `except Exception`
/// does not catch).
pub fn guard<T>(py: Python<'_>, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => Err(internal(py, panic_message(payload.as_ref()))),
    }
}

/// What a caught panic said.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    let what = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    format!("internal error (a bug in mdwt, please report it): {what}")
}
