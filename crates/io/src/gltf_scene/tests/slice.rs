//! Scenes from bytes in memory (`load_gltf_from_slice`): the same loader as for files.

use super::*;

#[test]
fn slices_load_like_files() {
    for glb in [false, true] {
        let mut f = Fixture::new();
        let path = if glb {
            f.write_glb()
        } else {
            f.write_embedded()
        };
        let bytes = std::fs::read(&path).unwrap();
        let from_file = load_gltf_scene(&path).unwrap();
        let base = path.parent().unwrap();
        let from_slice = load_gltf_from_slice(&bytes, base, glb, "mem.gltf").unwrap();
        assert_eq!(from_slice.warnings, from_file.warnings);
        let (a, b) = (&from_slice.scene, &from_file.scene);
        assert_eq!(a.meshes[0].positions, b.meshes[0].positions);
        assert_eq!(a.instances[0].transform, b.instances[0].transform);
        assert_eq!(
            a.instances[0].transfer_functions,
            b.instances[0].transfer_functions
        );
        assert_eq!((a.camera, &a.lights), (b.camera, &b.lights));
        // Messages start with the origin given; URIs resolve against the base given.
        let e = load_gltf_from_slice(&bytes[..bytes.len() / 2], base, glb, "mem.gltf")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("mem.gltf: "), "{e}");
        let elsewhere = tempfile::tempdir().unwrap();
        let e = load_gltf_from_slice(&bytes, elsewhere.path(), glb, "mem.gltf")
            .unwrap_err()
            .to_string();
        assert!(e.contains("dens_2x3x4_float32.raw"), "{e}");
    }
}

/// Found by the `gltf` fuzz target: gltf-json's validation indexed the accessors with
/// a primitive's POSITION unchecked and panicked (caught, but a panic nonetheless, and
/// an abort in a host built with `panic = "abort"`).
#[test]
fn a_position_accessor_past_the_end_is_an_error_not_a_panic() {
    let mut f = Fixture::new();
    f.doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(7);
    let path = f.write_embedded();
    let bytes = std::fs::read(&path).unwrap();
    let base = path.parent().unwrap();
    // A panic would be caught and reported as "the glTF document could not be read".
    let e = load_gltf_from_slice(&bytes, base, false, "p.gltf")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "p.gltf: mesh 0 primitive 0: POSITION accessor 7 does not exist (the file has 3 accessors)"
    );
}

mod prop {
    use super::super::container::{decode_base64, percent_decode, split_glb};
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Base64 of any bytes decodes back to them; percent decoding never grows the
        /// text; any bytes split as a GLB container or give an error.
        #[test]
        fn containers_and_uris(bytes in proptest::collection::vec(any::<u8>(), 0..200),
                               text in "\\PC{0,40}") {
            prop_assert_eq!(decode_base64(&base64(&bytes)), Some(bytes.clone()));
            let _ = decode_base64(&text);
            prop_assert!(percent_decode(&text).len() <= text.len());
            if let Ok((json, bin)) = split_glb(&bytes, "p.glb") {
                prop_assert!(json.len() + bin.map_or(0, <[u8]>::len) <= bytes.len());
            }
            let mut glb = b"glTF\x02\0\0\0".to_vec();
            glb.extend_from_slice(&((bytes.len() + 12) as u32).to_le_bytes());
            glb.extend_from_slice(&bytes);
            let _ = split_glb(&glb, "p.glb");
            let _ = load_gltf_from_slice(&glb, Path::new("."), true, "p.glb");
            let _ = load_gltf_from_slice(text.as_bytes(), Path::new("."), false, "p.gltf");
        }
    }
}

/// Found while writing the fuzz targets (and confirmed by the `gltf` target's
/// `-malloc_limit_mb=2048` on a hand-made input): a 48 KB one-bit PNG of 20000 × 20000
/// pixels asked for 6.4 GB as f32 RGBA. The size is now checked from the header, so this
/// PNG, with no pixel data at all, is refused before anything is decoded.
#[test]
fn huge_textures_are_refused_from_their_header() {
    let mut png = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
    let ihdr = [20000u32.to_be_bytes(), 20000u32.to_be_bytes()].concat();
    png.extend_from_slice(&ihdr);
    png.extend_from_slice(&[1, 0, 0, 0, 0]);
    let crc = crc32(&png[12..]);
    png.extend_from_slice(&crc.to_be_bytes());
    for kind in [b"IDAT", b"IEND"] {
        png.extend_from_slice(&[0; 4]);
        png.extend_from_slice(kind);
        png.extend_from_slice(&crc32(kind).to_be_bytes());
    }
    let mut f = Fixture::new();
    f.doc["images"] = json!([{ "uri": format!("data:image/png;base64,{}", base64(&png)) }]);
    f.doc["textures"] = json!([{ "source": 0 }]);
    f.doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": 0 });
    let e = load_gltf_scene(&f.write_embedded())
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("image 0: `data:image/png;base64,…` is a 20000x20000 image; textures of more than 67108864 texels (8192x8192) are not loaded"),
        "{e}"
    );
}

/// CRC-32 (IEEE) of PNG chunks.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Found by the `gltf` fuzz target: gltf's `Image::source` unwrapped a missing `uri`
/// (or the `mimeType` of an image in a buffer view) and panicked.
#[test]
fn images_without_a_source_are_errors_not_panics() {
    for (image, problem) in [
        (json!({}), "has neither a uri nor a bufferView"),
        (
            json!({ "bufferView": 0 }),
            "has a bufferView but no mimeType",
        ),
    ] {
        let mut f = Fixture::new();
        f.doc["images"] = json!([image]);
        f.doc["textures"] = json!([{ "source": 0 }]);
        f.doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": 0 });
        let path = f.write_embedded();
        let bytes = std::fs::read(&path).unwrap();
        let e = load_gltf_from_slice(&bytes, path.parent().unwrap(), false, "i.gltf")
            .unwrap_err()
            .to_string();
        assert_eq!(e, format!("i.gltf: image 0: {problem}"));
    }
}
