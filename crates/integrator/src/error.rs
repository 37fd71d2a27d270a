//! Why a scene cannot be rendered.

use mdwt_core::TfError;
use mdwt_core::camera::CameraError;

/// Errors raised while preparing a render.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The camera is degenerate.
    #[error("camera: {0}")]
    Camera(#[from] CameraError),
    /// A transfer function breaks a rule of SPEC section 2.
    #[error("transfer function of instance {instance} channel {channel}: {source}")]
    TransferFunction {
        /// Instance index.
        instance: usize,
        /// Channel index.
        channel: usize,
        /// What is wrong.
        source: TfError,
    },
    /// More transfer functions than channels.
    #[error("instance {instance} has {tfs} transfer functions but only {channels} channels")]
    TooManyTfs {
        /// Instance index.
        instance: usize,
        /// Transfer functions given.
        tfs: usize,
        /// Channels in the volume.
        channels: usize,
    },
    /// A volume has more channels than the trackers keep clocks for.
    #[error("instance {instance} has {channels} channels; at most {max} are supported")]
    TooManyChannels {
        /// Instance index.
        instance: usize,
        /// Channels in the volume.
        channels: usize,
        /// The limit.
        max: usize,
    },
    /// A render setting is out of range.
    #[error("{0}")]
    Settings(String),
    /// The thread pool could not be created.
    #[error("cannot start {threads} render threads: {message}")]
    Threads {
        /// Threads requested.
        threads: usize,
        /// The system's reason.
        message: String,
    },
}
