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
