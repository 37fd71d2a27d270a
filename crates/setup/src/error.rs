//! Why a source or the options cannot be turned into a scene and settings.

use mdwt_io::IoError;

/// A failure of [`load`](crate::load) or the option parsers. Its message names the file
/// or option it is about, as the caller's [`Naming`](crate::Naming) writes options.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// A file could not be read, or holds something mdwt cannot use.
    #[error(transparent)]
    Io(#[from] IoError),
    /// An option, or a combination of options and sources, that cannot be used.
    #[error("{0}")]
    Usage(String),
}

impl SetupError {
    /// The file error at the root of this one, if any (through errors about a file a
    /// scene refers to), e.g. to tell a missing file from a bad one.
    pub fn io_root(&self) -> Option<&IoError> {
        let mut e = match self {
            SetupError::Io(e) => e,
            SetupError::Usage(_) => return None,
        };
        while let IoError::InScene { source, .. } = e {
            e = source;
        }
        Some(e)
    }
}
