//! The directory a report writes into.

use crate::BenchError;
use mdwt_core::Image;
use std::path::{Path, PathBuf};

/// An output directory, created when the report starts.
pub(crate) struct OutDir(PathBuf);

impl OutDir {
    /// Creates `dir` (and its parents) if needed.
    pub fn create(dir: &Path) -> Result<Self, BenchError> {
        std::fs::create_dir_all(dir).map_err(|source| BenchError::Write {
            path: dir.to_path_buf(),
            source,
        })?;
        Ok(Self(dir.to_path_buf()))
    }

    /// Writes `text` to the file `name`.
    pub fn text(&self, name: &str, text: &str) -> Result<(), BenchError> {
        let path = self.0.join(name);
        std::fs::write(&path, text).map_err(|source| BenchError::Write { path, source })
    }

    /// Writes `image` as an RGB PNG (alpha dropped: the pictures are for reading) to
    /// the file `name`.
    pub fn png(&self, name: &str, image: &Image) -> Result<(), BenchError> {
        mdwt_io::write_png(&self.0.join(name), image, false)?;
        Ok(())
    }
}
