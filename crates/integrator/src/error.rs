//! Why a scene cannot be rendered.

use crate::settings::SettingsError;
use mdwt_accel::GridError;
use mdwt_core::TfError;
use mdwt_core::camera::CameraError;
use mdwt_core::light::LightError;
use mdwt_core::memory::OutOfMemory;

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
    /// A render setting is out of range.
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// A light of the scene cannot be used.
    #[error("light {index}: {source}")]
    Light {
        /// Index of the light in the scene.
        index: usize,
        /// What is wrong.
        source: LightError,
    },
    /// The scene's ambient term is out of range.
    #[error("scene ambient {0} must be finite and non-negative")]
    SceneAmbient(f32),
    /// An instance index past the scene's instances.
    #[error("no instance {instance} (the scene has {count})")]
    NoInstance {
        /// Index asked for.
        instance: usize,
        /// Instances in the scene.
        count: usize,
    },
    /// A channel index past an instance's channels.
    #[error("instance {instance} has no channel {channel} (it has {channels})")]
    NoChannel {
        /// Instance index.
        instance: usize,
        /// Channel asked for.
        channel: usize,
        /// Channels of the instance.
        channels: usize,
    },
    /// A volume instance cannot be prepared for tracking.
    #[error("instance {instance}: {source}")]
    Medium {
        /// Instance index.
        instance: usize,
        /// What is wrong.
        source: MediumError,
    },
    /// The accumulation buffers do not fit in memory.
    #[error(transparent)]
    Memory(#[from] OutOfMemory),
    /// A ray-marching step so small that a ray would take unbounded time.
    #[error(
        "ray-marching step {step} needs up to {steps:.3e} steps per ray across the scene (diagonal {diagonal}); at most {max:e}"
    )]
    StepTooSmall {
        /// The step.
        step: f32,
        /// Steps along the scene's diagonal.
        steps: f64,
        /// The scene's diagonal in world units.
        diagonal: f32,
        /// The limit.
        max: f64,
    },
    /// A caller's buffer does not match the image size.
    #[error("buffer holds {got} values; the image needs {expected}")]
    BufferSize {
        /// Values the image needs.
        expected: usize,
        /// Values the buffer holds.
        got: usize,
    },
    /// The thread pool could not be created.
    #[error("cannot start {threads} render threads: {message}")]
    Threads {
        /// Threads requested.
        threads: usize,
        /// The system's reason.
        message: String,
    },
    /// A render split across processes cannot go on (SPEC section 9).
    #[error(transparent)]
    Distributed(#[from] crate::render::DistributedError),
}

/// Why a volume instance cannot be prepared for tracking.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MediumError {
    /// Not one transfer function per channel.
    #[error("{tfs} transfer functions for {channels} channels (one per channel)")]
    TfCount {
        /// Transfer functions given.
        tfs: usize,
        /// Channels of the volume.
        channels: usize,
    },
    /// A transfer function breaks a rule of SPEC section 2.
    #[error("transfer function of channel {channel}: {source}")]
    TransferFunction {
        /// Channel index.
        channel: usize,
        /// What is wrong.
        source: TfError,
    },
    /// More channels than the trackers keep clocks for.
    #[error("{channels} channels; at most {max} are supported")]
    TooManyChannels {
        /// Channels of the volume.
        channels: usize,
        /// The limit.
        max: usize,
    },
    /// A unit distance that is not positive and finite.
    #[error("unit distance {0} must be positive and finite")]
    UnitDistance(f32),
    /// A placement rays cannot be traced through.
    #[error("cannot place the volume: {0}")]
    Placement(&'static str),
    /// Macrocell ranges built for another volume.
    #[error("the macrocell grid was built for another volume")]
    ForeignCells,
    /// A medium too dense to track in bounded time.
    #[error(
        "medium too dense to track (optical depth up to {per_voxel:.3e} per voxel, at most {max:e}); raise the unit distance or lower opacity_scale"
    )]
    TooDense {
        /// Largest optical depth per voxel.
        per_voxel: f32,
        /// The limit.
        max: f32,
    },
    /// The macrocell grid cannot be built.
    #[error(transparent)]
    Grid(#[from] GridError),
    /// The majorants do not fit in memory.
    #[error(transparent)]
    Memory(#[from] OutOfMemory),
}
