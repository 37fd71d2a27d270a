//! `mdwt-test-support`: what the tests of the mdwt crates share (the integrator's
//! statistical tests in `crates/integrator/tests`, the command line's end-to-end tests
//! in `crates/cli/tests`). It is not published.
//!
//! The renderer is checked against things it does not share code with.
//! [`reference`](mod@reference) integrates the rendering equation of SPEC section 4 by
//! fine-step quadrature in `f64`, re-implementing trilinear sampling (SPEC section 1)
//! and reading transfer functions only through their exact piecewise-linear
//! definitions, so a bug in `mdwt-core`'s sampling or baked tables shows up as a
//! disagreement instead of being copied into the expected image. [`stats`] turns "the
//! Monte Carlo estimate converges to the reference" into assertions that fail on real
//! bias but not on noise, [`estimate`] holds a render's per-pixel means and standard
//! errors for them, and [`fixtures`] builds the small volumes, transfer functions and
//! raw files the tests share, and [`formats`] small NIfTI and NRRD files.
//!
//! Only `mdwt-core`'s data types, `glam` and `tempfile` are used here, so the support
//! code does not depend on the crates it tests.

#![warn(missing_docs)]

pub mod estimate;
pub mod fixtures;
pub mod formats;
pub mod reference;
pub mod stats;

pub use reference::{Blend, ReferenceSettings, reference_image, reference_pixel, reference_ray};
pub use stats::Welford;
