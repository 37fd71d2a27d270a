//! End-to-end tests of the `mdwt` program, in one test binary. They run the real
//! binary of this package (`CARGO_BIN_EXE_mdwt`) as a user would, in temporary
//! directories: [`program`] runs it and checks the contract of SPEC section 7 (exit
//! status, one `error:` line, no panic), [`util`] writes the input files and reads the
//! images back.

mod program;
mod util;

mod distribute;
mod errors;
mod formats;
mod gltf;
mod gltf_export;
mod info;
mod lighting;
#[cfg(feature = "mpi")]
mod mpi;
mod render;
mod robust;
mod view;
