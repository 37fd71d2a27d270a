//! Status codes, the thread-local last error, and the guard every entry point runs in.

use mdwt_integrator::{MediumError, RenderError};
use mdwt_io::IoError;
use mdwt_setup::SetupError;
use std::cell::RefCell;
use std::ffi::{CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// What a call did. Every function of the library returns one; on anything but
/// `MDWT_STATUS_OK` (and `MDWT_STATUS_ABORTED`), `mdwt_last_error()` says why.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MdwtStatus {
    /// Success.
    Ok = 0,
    /// A pass stopped early because `mdwt_renderer_abort` was called; the samples
    /// taken so far are kept and the renderer stays usable.
    Aborted = 1,
    /// A NULL pointer, a size that does not match, a value out of its enum, …: the
    /// caller broke the contract of the function.
    InvalidArgument = 2,
    /// A file that does not exist.
    NotFound = 3,
    /// Any other failure to read or write a file.
    Io = 4,
    /// A source, option or transfer function mdwt cannot use (bad file contents, an
    /// unknown method, a negative spacing, …); the message names the file or field.
    Input = 5,
    /// A scene or setting the renderer refuses (a degenerate camera, a medium too dense
    /// to track, an image too large, …).
    Render = 6,
    /// An allocation larger than the memory available, refused before it was made.
    OutOfMemory = 7,
    /// A bug in mdwt, caught at the boundary (please report it). A renderer that was in
    /// use may be unusable afterwards: free it.
    Internal = 8,
}

/// A failed call: its status and message.
pub(crate) struct Failure {
    pub status: MdwtStatus,
    pub message: String,
}

impl Failure {
    pub(crate) fn new(status: MdwtStatus, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
        }
    }

    pub(crate) fn invalid(message: impl Into<String>) -> Self {
        Self::new(MdwtStatus::InvalidArgument, message)
    }

    pub(crate) fn input(message: impl Into<String>) -> Self {
        Self::new(MdwtStatus::Input, message)
    }
}

impl From<SetupError> for Failure {
    fn from(e: SetupError) -> Self {
        let status = match e.io_root() {
            None => MdwtStatus::Input,
            Some(IoError::File { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
                MdwtStatus::NotFound
            }
            Some(IoError::File { .. }) => MdwtStatus::Io,
            Some(IoError::TooLarge { .. }) => MdwtStatus::OutOfMemory,
            Some(_) => MdwtStatus::Input,
        };
        Self::new(status, e.to_string())
    }
}

impl From<IoError> for Failure {
    fn from(e: IoError) -> Self {
        SetupError::Io(e).into()
    }
}

impl From<RenderError> for Failure {
    fn from(e: RenderError) -> Self {
        let memory = matches!(
            e,
            RenderError::Memory(_)
                | RenderError::Medium {
                    source: MediumError::Memory(_),
                    ..
                }
        );
        let status = if memory {
            MdwtStatus::OutOfMemory
        } else {
            MdwtStatus::Render
        };
        Self::new(status, e.to_string())
    }
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

fn set_last_error(message: &str) {
    // A message never holds NUL bytes, but a file name could: drop them.
    let text = CString::new(message.replace('\0', "")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = text);
}

/// The message of the last call on this thread that failed (UTF-8, one line, naming
/// the file or field it is about), or "" when none has. The pointer stays valid until
/// the next failing call on this thread; copy the text to keep it. Never NULL.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// Runs the body of an entry point: its failure is recorded for `mdwt_last_error` and
/// returned as a status, and a panic is caught here, before it could unwind into C.
pub(crate) fn entry(f: impl FnOnce() -> Result<MdwtStatus, Failure>) -> MdwtStatus {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(status)) => status,
        Ok(Err(failure)) => {
            set_last_error(&failure.message);
            failure.status
        }
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            set_last_error(&format!(
                "internal error (a bug in mdwt, please report it): {what}"
            ));
            MdwtStatus::Internal
        }
    }
}

/// Panics inside the guard: the tests check that this returns `MDWT_STATUS_INTERNAL`
/// instead of unwinding into the caller. Not part of the header.
/// cbindgen:ignore
#[doc(hidden)]
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_internal_check_panics() -> MdwtStatus {
    entry(|| panic!("deliberate panic of mdwt_internal_check_panics"))
}
