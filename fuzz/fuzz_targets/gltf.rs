//! glTF scenes as `.gltf` JSON (`mdwt_io::gltf_scene`), with embedded `data:` buffers
//! and images or files of the fixture directory ([`mdwt_fuzz::fixture_dir`]: raw
//! volumes, TF files, `tex.png`, `buf.bin`).
//!
//! Checks: a loaded scene satisfies [`mdwt_fuzz::check_scene`] (one valid TF per
//! channel, indices in range, camera and lights the renderer accepts, …).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    if !mdwt_fuzz::confined(input) {
        return;
    }
    let dir = mdwt_fuzz::fixture_dir();
    let result = mdwt_io::load_gltf_from_slice(input, dir, false, "fuzz.gltf");
    mdwt_fuzz::report("scene", &result);
    if let Ok(loaded) = result {
        mdwt_fuzz::check_scene(&loaded.scene);
    }
});
