//! VTK XML image data (`mdwt_io::vtk::xml`, `.vti`): ascii, base64 binary and appended
//! (raw or base64) arrays, uncompressed, zlib or LZ4, 32- and 64-bit headers, both byte
//! orders, point and cell data. Input: the file's bytes, loaded as `fuzz.vti` of the
//! fixture directory.
//!
//! Checks: [`mdwt_fuzz::load_both`] (memory and file agree; the file is consistent and
//! renders).
#![no_main]

use libfuzzer_sys::fuzz_target;
use mdwt_fuzz::Reader;

const VTI: Reader = Reader {
    from_bytes: mdwt_io::vtk::xml::load_from_bytes,
    from_path: mdwt_io::vtk::xml::load,
};

fuzz_target!(|input: &[u8]| {
    let _ = mdwt_fuzz::load_both(&VTI, "fuzz.vti", input);
});
