//! Why a benchmark report failed.

use mdwt_integrator::RenderError;
use std::path::PathBuf;

/// Errors of the reports: a scene that cannot be rendered, a file that cannot be
/// written. Each message begins with the scene or file it is about.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A scene could not be rendered with the settings asked for.
    #[error("{scene}: {source}")]
    Render {
        /// The scene's name or label.
        scene: String,
        /// What is wrong.
        source: RenderError,
    },
    /// The output directory or a text file in it could not be written.
    #[error("{}: {source}", path.display())]
    Write {
        /// The directory or file.
        path: PathBuf,
        /// What the file system said.
        source: std::io::Error,
    },
    /// An image could not be written (the message names the file).
    #[error(transparent)]
    Image(#[from] mdwt_io::IoError),
}

impl BenchError {
    /// A closure for `map_err` that names the scene of a render error.
    pub(crate) fn render(scene: &str) -> impl Fn(RenderError) -> Self + '_ {
        move |source| BenchError::Render {
            scene: scene.to_string(),
            source,
        }
    }
}
