//! Test support code of mdwt: reference solutions and fixtures shared by the end-to-end
//! and statistical tests of this package.
//!
//! The renderer is checked against things it does not share code with.
//! [`reference`](mod@reference) integrates the rendering equation of SPEC section 4 by
//! fine-step quadrature in `f64`, re-implementing trilinear sampling (SPEC section 1) and reading transfer
//! functions only through their exact piecewise-linear definitions, so a bug in
//! `mdwt-core`'s sampling or baked tables shows up as a disagreement instead of being
//! copied into the expected image. [`stats`] turns "the Monte Carlo estimate converges
//! to the reference" into assertions that fail on real bias but not on noise, and
//! [`fixtures`] builds the small volumes, transfer functions and raw files the tests
//! share.
//!
//! [`cli`] runs the `mdwt` program itself for the end-to-end tests and checks the
//! command line's contract (exit status, one `error:` line, no panic).
//!
//! Only `mdwt-core`, `glam` and `tempfile` are used here, so the support code does not
//! depend on the crates it tests.

#![warn(missing_docs)]

pub mod cli;
pub mod estimate;
pub mod fixtures;
pub mod reference;
pub mod stats;

pub use reference::{Blend, ReferenceSettings, reference_image, reference_pixel, reference_ray};
pub use stats::{Welford, assert_within_se};
