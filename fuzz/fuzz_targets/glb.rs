//! glTF scenes as binary `.glb` containers (`mdwt_io::gltf_scene`): the chunk parser,
//! then everything the `.gltf` target covers, with buffer 0 in the BIN chunk.
//!
//! Checks: as the `gltf` target. Only the JSON chunk is held to
//! [`mdwt_fuzz::confined`]; the BIN chunk may hold any bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    // The JSON chunk, as far as the input has it, starts after the 12-byte header and
    // the 8-byte chunk header.
    let json_len = input
        .get(12..16)
        .map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    let json = input.get(20..).unwrap_or(&[]);
    if !mdwt_fuzz::confined(&json[..json_len.min(json.len())]) {
        return;
    }
    let dir = mdwt_fuzz::fixture_dir();
    let result = mdwt_io::load_gltf_from_slice(input, dir, true, "fuzz.glb");
    mdwt_fuzz::report("scene", &result);
    if let Ok(loaded) = result {
        mdwt_fuzz::check_scene(&loaded.scene);
    }
});
