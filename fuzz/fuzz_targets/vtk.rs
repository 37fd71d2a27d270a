//! VTK legacy files (`mdwt_io::vtk::legacy`): `STRUCTURED_POINTS` in ASCII and BINARY,
//! point and cell data, scalars, vectors and field arrays. Input: the file's bytes,
//! loaded as `fuzz.vtk` of the fixture directory.
//!
//! Checks: [`mdwt_fuzz::load_both`] (memory and file agree; the file is consistent and
//! renders).
#![no_main]

use libfuzzer_sys::fuzz_target;
use mdwt_fuzz::Reader;

const VTK: Reader = Reader {
    from_bytes: mdwt_io::vtk::legacy::load_from_bytes,
    from_path: mdwt_io::vtk::legacy::load,
};

fuzz_target!(|input: &[u8]| {
    let _ = mdwt_fuzz::load_both(&VTK, "fuzz.vtk", input);
});
