//! `mdwt-bench` measures mdwt: the experiments of BENCHMARKS.md as library calls, and
//! the image metrics, tables and plots that report them. It sits at the top of mdwt's
//! layers beside the `mdwt` command (whose `mdwt bench` subcommand is its front end),
//! above `mdwt-integrator` (of which it uses only the crate-root API), `mdwt-io` (PNG
//! output) and `mdwt-core`. Nothing that renders depends on it.
//!
//! - [`experiments`]: the measurements: every method timed on a scene, timed renders
//!   of a configuration, the Nyquist marching step, shadow-estimator efficiency.
//! - [`metrics`]: image comparison, RMSE and LDR-FLIP.
//! - [`contact_sheet`] and [`plot`]: pictures of the results.
//! - [`methods()`], [`shadows()`] and [`quality()`]: the three reports of `mdwt bench`.
//!   Each runs its experiments, writes CSV, SVG and PNG files into a directory and
//!   returns the tables to print.

#![warn(missing_docs)]

mod error;
pub mod experiments;
pub mod metrics;
mod output;
pub mod plot;
mod quality;
mod report;
mod sheet;

pub use error::BenchError;
pub use quality::quality;
pub use report::{methods, shadows};
pub use sheet::contact_sheet;
