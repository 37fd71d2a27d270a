//! The integrator's statistical and closed-form tests, in one test binary (one link at
//! opt-level 3 instead of one per file). Each module is one subject; [`util`] holds what
//! they share, and `mdwt-test-support` the reference quadrature, the statistics and the
//! fixtures, none of which share code with the renderer.

mod util;

mod closed_form;
mod determinism;
mod distributed;
mod lighting;
mod live;
mod marchers;
mod robust;
mod scenes;
mod unbiased;
mod unit_distance;
