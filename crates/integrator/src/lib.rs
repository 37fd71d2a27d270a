//! `mdwt-integrator` is the top library layer of mdwt, above `mdwt-core` and
//! `mdwt-accel` (and beside `mdwt-io`, which it does not need): it turns a
//! [`Scene`](mdwt_core::Scene) into pixels. The front ends (the `mdwt` command, the
//! benchmarks, the bindings) drive it through [`Renderer`].
//!
//! - [`Renderer`]: prepares the acceleration structures of a scene, then accumulates
//!   samples progressively into a framebuffer, in parallel bands (rayon), each pixel's
//!   result independent of thread count and pass structure.
//! - [`RenderSettings`] and [`Method`]: what to render and how (SPEC sections 4, 7).
//! - [`VolumeMedium`]: one volume instance prepared for tracking (exposed for hosts
//!   that want its acceleration statistics, as `mdwt info` does).
//! - One image from several processes (SPEC section 9; the transport, MPI in the
//!   `mdwt` command, is the host's): [`SampleSet`] shares of every pixel's samples
//!   whose [`PixelSums`] add up, and [`BrickRenderer`], which tracks every sample
//!   through this process's [`brick`]s of each volume and meets the others through
//!   two reductions per pass ([`Collectives`]).
//!
//! Inside, one abstraction carries every tracker, in the shape of pbrt-v4's
//! `SampleT_maj`: the medium hands out majorant segments along a ray (`medium`), one
//! free-flight loop advances an exponential clock across them and calls back at each
//! tentative collision (`tracking`), and each method of the paper is a small
//! composition of the two (`trackers`, `transmittance`). The ray marchers (`march`) are
//! a different technique and sit beside them. `world` finds the first collision over
//! overlapping instances and surfaces; `shade` is the one lighting loop; `render` is
//! set-up, per-sample tracing and accumulation.
//!
//! A host program builds a [`Scene`](mdwt_core::Scene) (in code or with `mdwt-io`),
//! creates a [`Renderer`], calls [`Renderer::render`] (or [`Renderer::render_pass`]
//! repeatedly for progressive display) and reads [`Renderer::image`].

#![warn(missing_docs)]

pub mod brick;
mod error;
mod march;
mod medium;
mod render;
mod settings;
mod shade;
mod trackers;
mod tracking;
mod transmittance;
mod world;

pub use error::{MediumError, RenderError};
pub use medium::{
    ChosenCells, FALLBACK_MACROCELL, FINE_BUDGET, FINE_CELL, MAX_CHANNELS, MAX_DEPTH_PER_VOXEL,
    VolumeMedium,
};
pub use render::{
    AbortHandle, BrickMedium, BrickRenderer, Collectives, DistributedError, PassOutcome, PixelSums,
    RenderStats, Renderer, SampleResult, SampleSet, SumsError, SumsMerge, SumsPart, SumsPartMut,
    pass_samples,
};
pub use settings::{Aovs, Blend, Method, RenderSettings, SettingsError, ShadowEstimator};
pub use trackers::Hit;
