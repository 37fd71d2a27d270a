//! `mdwt render` and `mdwt info` on glTF scenes (SPEC sections 3 and 7), run as a user
//! would: a glTF scene of one identity-placed instance renders the very same bytes as
//! the same volume given by `--raw`/`--tf`; bad scene files fail with one `error:`
//! line; scenes without a camera are framed; the example scenes of the repository
//! render.

use crate::program::{Mdwt, Run};
use crate::util::{read_png, setup, smooth_values, write_named_raw, write_text};
use mdwt_core::ScalarType;
use mdwt_test_support::fixtures::{raw_bytes_f32, raw_bytes_u8};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// The bytes of a `.glb` file: the 12-byte header, the JSON chunk (padded with spaces)
/// and, when given, the BIN chunk (padded with zeros), as glTF 2.0 lays them out.
fn glb_bytes(json: &Value, bin: Option<&[u8]>) -> Vec<u8> {
    let mut text = serde_json::to_vec(json).unwrap();
    while text.len() % 4 != 0 {
        text.push(b' ');
    }
    let mut chunks = Vec::new();
    chunks.extend_from_slice(&(text.len() as u32).to_le_bytes());
    chunks.extend_from_slice(b"JSON");
    chunks.extend_from_slice(&text);
    if let Some(bin) = bin {
        let mut bin = bin.to_vec();
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        chunks.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        chunks.extend_from_slice(b"BIN\0");
        chunks.extend_from_slice(&bin);
    }
    let mut out = Vec::with_capacity(12 + chunks.len());
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(12 + chunks.len() as u32).to_le_bytes());
    out.extend_from_slice(&chunks);
    out
}

fn write_json(dir: &Path, name: &str, doc: &Value) -> String {
    write_text(dir, name, &serde_json::to_string_pretty(doc).unwrap())
}

/// The TFs of the two channels, as JSON: colour ramps, so that a Woodcock sample's
/// colour depends continuously on where it collides and a small change of the medium
/// (a transform a little off the identity, say) shows in the image, not only in which
/// samples collide.
fn density_tf() -> Value {
    json!({ "domain": [0, 1], "color": [[0, 0.9, 0.3, 0.1], [1, 1.0, 0.9, 0.2]],
            "opacity": [[0, 0], [1, 0.8]] })
}

fn temperature_tf() -> Value {
    json!({ "domain": [0, 255], "color": [[0, 0.1, 0.4, 0.9], [1, 0.6, 1.0, 0.4]],
            "opacity": [[0, 0], [0.25, 0.1], [1, 0.6]] })
}

/// A two-channel volume (float32 density, uint8 temperature, 12×10×8) with a TF file
/// for each channel, written into `dir`.
struct Volume2 {
    density: String,
    temperature: String,
    density_tf: String,
    temperature_tf: String,
}

fn write_volume2(dir: &Path) -> Volume2 {
    let dims = [12, 10, 8];
    let values = smooth_values(dims);
    let density = write_named_raw(
        dir,
        "density",
        dims,
        ScalarType::F32,
        &raw_bytes_f32(&values),
    );
    let bytes: Vec<u8> = values.iter().rev().map(|v| (v * 255.0) as u8).collect();
    let temperature = write_named_raw(
        dir,
        "temperature",
        dims,
        ScalarType::U8,
        &raw_bytes_u8(&bytes),
    );
    Volume2 {
        density,
        temperature,
        density_tf: write_json(dir, "density.json", &density_tf()),
        temperature_tf: write_json(dir, "temperature.json", &temperature_tf()),
    }
}

/// A glTF document of `nodes` (all roots of scene 0) and `extra` top-level members.
fn gltf_doc(nodes: Vec<Value>, extra: Value) -> Value {
    let roots: Vec<usize> = (0..nodes.len()).collect();
    let mut doc = json!({
        "asset": { "version": "2.0", "generator": "mdwt tests/cli_gltf.rs" },
        "extensionsUsed": ["MDWT_volume"],
        "scene": 0,
        "scenes": [{ "nodes": roots }],
        "nodes": nodes,
    });
    if let (Value::Object(d), Value::Object(e)) = (&mut doc, extra) {
        d.extend(e);
    }
    doc
}

/// A node placing the volume of `v`: channel 0's TF by file, channel 1's inline (the
/// same TF as the file `v.temperature_tf`), no transform.
fn volume_node(v: &Volume2) -> Value {
    json!({
        "name": "volume",
        "extensions": { "MDWT_volume": {
            "channels": [
                { "uri": v.density, "transfer_function": v.density_tf },
                { "uri": v.temperature,
                  "transfer_function": temperature_tf() } ] } }
    })
}

const CAMERA: &str = "20,14,26,6,5,4,0,1,0,30";

/// Flags shared by both sides of the raw/glTF comparison: everything but the input.
fn view_flags(output: &str, camera: Option<&str>, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = [
        "render", "-o", output, "--width", "24", "--height", "16", "--spp", "3", "--seed", "11",
        "--quiet",
    ]
    .map(String::from)
    .to_vec();
    if let Some(c) = camera {
        args.extend(["--camera".to_string(), c.to_string()]);
    }
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

fn bytes(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Test 1: a glTF scene holding one instance (no node transform) of a raw volume renders
/// byte-identical PNGs to `--raw ... --tf ...` for the same volume, TFs, camera, size,
/// spp and seed, with several methods and flags; the `.glb` form of the same scene too.
/// The scene has a camera of its own, which `--camera` overrides: without the flag the
/// image differs (so the comparison is not vacuous). PNGs round to 8 bits, which hides
/// small differences (a node translation of 1e-4 leaves every PNG here unchanged), so
/// 32-bit float EXRs are compared as well, for a tracker and a marcher; they do catch
/// such a translation.
#[test]
fn gltf_instance_renders_the_same_bytes_as_raw_flags() {
    let (dir, mdwt) = setup();
    let d = dir.path();
    let v = write_volume2(d);
    // A camera of the file's own, elsewhere than --camera.
    let camera = json!({ "name": "cam", "camera": 0, "translation": [6.0, 5.0, 40.0] });
    let doc = gltf_doc(
        vec![volume_node(&v), camera],
        json!({ "cameras": [{ "type": "perspective",
                             "perspective": { "yfov": 0.4, "znear": 0.1 } }] }),
    );
    write_json(d, "scene.gltf", &doc);
    std::fs::write(d.join("scene.glb"), glb_bytes(&doc, None)).unwrap();
    let raw_input: Vec<String> = [
        "--raw",
        &v.density,
        "--raw",
        &v.temperature,
        "--tf",
        &v.density_tf,
        "--tf",
        &v.temperature_tf,
    ]
    .map(String::from)
    .to_vec();

    let cases: [&[&str]; 4] = [
        &[],
        &["--method", "ndda", "--background", "0.2,0.1,0.3"],
        &[
            "--method",
            "cumulative",
            "--macrocell",
            "3",
            "--unit-distance",
            "2",
        ],
        &["--method", "rm-density"],
    ];
    for (i, extra) in cases.iter().enumerate() {
        let (raw, gltf, glb) = (
            format!("raw{i}.png"),
            format!("gltf{i}.png"),
            format!("glb{i}.png"),
        );
        let mut args = view_flags(&raw, Some(CAMERA), extra);
        args.extend(raw_input.iter().cloned());
        mdwt.run(&args).assert_success();
        let mut args = view_flags(&gltf, Some(CAMERA), extra);
        args.insert(1, "scene.gltf".into());
        let run = mdwt.run(&args);
        run.assert_success();
        assert!(run.stderr.is_empty(), "no warnings:\n{}", run.describe());
        let mut args = view_flags(&glb, Some(CAMERA), extra);
        args.insert(1, "scene.glb".into());
        mdwt.run(&args).assert_success();
        let want = bytes(d, &raw);
        assert!(
            bytes(d, &gltf) == want,
            "case {extra:?}: the glTF scene renders other bytes than --raw/--tf"
        );
        assert!(
            bytes(d, &glb) == want,
            "case {extra:?}: the .glb scene renders other bytes than --raw/--tf"
        );
        let im = read_png(&d.join(&raw));
        if extra.contains(&"--background") {
            // SPEC section 6: over a background that is not black, the PNG is opaque RGB.
            assert!(
                im.pixels.iter().all(|p| p[3] == 1.0),
                "case {extra:?}: no alpha"
            );
        } else {
            assert!(
                im.pixels.iter().any(|p| p[3] > 0.0) && im.pixels.iter().any(|p| p[3] == 0.0),
                "case {extra:?}: the view should show medium and background"
            );
        }
    }
    // 32-bit float EXRs, where 8-bit rounding cannot hide a small difference.
    for method in ["1dda", "rm-density"] {
        let extra = ["--method", method];
        let mut args = view_flags("raw.exr", Some(CAMERA), &extra);
        args.extend(raw_input.iter().cloned());
        mdwt.run(&args).assert_success();
        let mut args = view_flags("gltf.exr", Some(CAMERA), &extra);
        args.insert(1, "scene.gltf".into());
        mdwt.run(&args).assert_success();
        assert!(
            bytes(d, "gltf.exr") == bytes(d, "raw.exr"),
            "{method}: the glTF scene renders another EXR than --raw/--tf"
        );
    }
    // Without --camera the file's camera is used: another image.
    let mut args = view_flags("own.png", None, &[]);
    args.insert(1, "scene.gltf".into());
    mdwt.run(&args).assert_success();
    assert!(
        bytes(d, "own.png") != bytes(d, "raw0.png"),
        "the scene's camera should give another view than --camera"
    );
}

/// A valid one-instance scene over the volume of [`write_volume2`], for edits.
fn base_doc(v: &Volume2) -> Value {
    gltf_doc(vec![volume_node(v)], json!({}))
}

/// Writes `doc` as `name` in the directory of `mdwt`, runs `render` on it and returns
/// the run.
fn render_doc(mdwt: &Mdwt, name: &str, doc: &Value) -> Run {
    write_json(mdwt.dir(), name, doc);
    render_file(mdwt, name)
}

/// Asserts the one-line usage error of `run` (see [`Run::assert_usage_error`]) and
/// returns that line, printing it for `--nocapture` readers.
fn fails(run: Run, needles: &[&str]) -> String {
    let line = run.assert_usage_error(needles).to_string();
    eprintln!("{line}");
    line
}

fn render_file(mdwt: &Mdwt, name: &str) -> Run {
    mdwt.run([
        "render", name, "-o", "out.png", "--width", "8", "--height", "8", "--spp", "1",
    ])
}

/// Test 6a: bad glTF inputs fail with exit status 2 and exactly one `error:` line that
/// names the file (or the URI) and the problem, without a panic: a truncated `.glb`, a
/// `.glb` whose magic is wrong, JSON that does not parse, a missing raw file, a
/// channel without a uri, `dims`
/// that disagree with the raw file, no channels, an unknown required extension, a
/// channel with a bad TF, a bad voxel type.
#[test]
fn bad_gltf_scenes_are_one_line_errors() {
    let (dir, mdwt) = setup();
    let d = dir.path();
    let v = write_volume2(d);
    let doc = base_doc(&v);
    // The valid scene renders, so each failure below is the edit's.
    render_doc(&mdwt, "ok.gltf", &doc).assert_success();

    // Truncated .glb files: cut inside the header, inside a chunk header, inside the
    // JSON chunk.
    let glb = glb_bytes(&doc, Some(&[1, 2, 3, 4, 5, 6, 7, 8]));
    std::fs::write(d.join("whole.glb"), &glb).unwrap();
    render_file(&mdwt, "whole.glb").assert_success();
    for cut in [7, 16, glb.len() / 2, glb.len() - 3] {
        std::fs::write(d.join("cut.glb"), &glb[..cut]).unwrap();
        fails(render_file(&mdwt, "cut.glb"), &["cut.glb", "truncated"]);
    }
    let mut magic = glb.clone();
    magic[..4].copy_from_slice(b"gLTF");
    std::fs::write(d.join("magic.glb"), &magic).unwrap();
    fails(render_file(&mdwt, "magic.glb"), &["magic.glb", "glTF"]);

    // JSON that does not parse, and JSON that is not glTF.
    write_text(
        d,
        "bad.gltf",
        "{ \"asset\": { \"version\": \"2.0\" }, \"nodes\": [ ",
    );
    fails(render_file(&mdwt, "bad.gltf"), &["bad.gltf", "JSON"]);
    write_text(d, "array.gltf", "[1, 2, 3]");
    fails(render_file(&mdwt, "array.gltf"), &["array.gltf"]);

    let edit = |f: &dyn Fn(&mut Value)| {
        let mut doc = base_doc(&v);
        f(&mut doc);
        doc
    };
    let channels = "/nodes/0/extensions/MDWT_volume/channels";

    // A raw file that does not exist: the message names the scene, the node and the URI.
    let missing = edit(&|d| {
        *d.pointer_mut(&format!("{channels}/1/uri")).unwrap() = json!("gone_12x10x8_uint8.raw");
    });
    fails(
        render_doc(&mdwt, "missing.gltf", &missing),
        &["missing.gltf", "node 0 'volume'", "gone_12x10x8_uint8.raw"],
    );

    // A channel without a uri at all.
    let no_uri = edit(&|d| {
        d.pointer_mut(&format!("{channels}/0"))
            .unwrap()
            .as_object_mut()
            .unwrap()
            .remove("uri");
    });
    fails(
        render_doc(&mdwt, "no-uri.gltf", &no_uri),
        &["no-uri.gltf", "node 0", "uri"],
    );

    // `dims` that disagree with the file name: explicit dims win (SPEC section 1), so
    // the file is too short for them, and the message gives both sizes.
    let dims = edit(&|d| {
        d["nodes"][0]["extensions"]["MDWT_volume"]["dims"] = json!([12, 10, 9]);
    });
    let line = fails(
        render_doc(&mdwt, "dims.gltf", &dims),
        &["dims.gltf", &v.density, "bytes"],
    );
    assert!(
        line.contains(&(12 * 10 * 8 * 4).to_string())
            && line.contains(&(12 * 10 * 9 * 4).to_string()),
        "both sizes: {line}"
    );

    // A volume without channels.
    let none = edit(&|d| {
        *d.pointer_mut(channels).unwrap() = json!([]);
    });
    fails(
        render_doc(&mdwt, "none.gltf", &none),
        &["none.gltf", "channel"],
    );

    // A required extension mdwt does not know.
    let required = edit(&|d| {
        d["extensionsRequired"] = json!(["MDWT_volume", "EXT_made_up_extension"]);
    });
    fails(
        render_doc(&mdwt, "required.gltf", &required),
        &["required.gltf", "EXT_made_up_extension"],
    );

    // An inline TF breaking SPEC section 2, and an unknown voxel type.
    let tf = edit(&|d| {
        *d.pointer_mut(&format!("{channels}/1/transfer_function/opacity"))
            .unwrap() = json!([[0, 0], [1, 1.5]]);
    });
    fails(render_doc(&mdwt, "tf.gltf", &tf), &["tf.gltf", "node 0"]);
    let ty = edit(&|d| {
        d.pointer_mut(&format!("{channels}/0")).unwrap()["type"] = json!("float17");
    });
    fails(
        render_doc(&mdwt, "type.gltf", &ty),
        &["type.gltf", "float17"],
    );

    // A scene file that does not exist.
    fails(render_file(&mdwt, "nowhere.gltf"), &["nowhere.gltf"]);
}

/// Test 6b: `mdwt info` lists the instances of a glTF scene (two instances of one
/// volume, one translated and scaled, a ground plane in an embedded buffer, and a
/// camera).
#[test]
fn info_lists_the_instances_of_a_gltf_scene() {
    let (dir, mdwt) = setup();
    let v = write_volume2(dir.path());
    let mut second = volume_node(&v);
    second["name"] = json!("second");
    second["translation"] = json!([20.0, 0.0, 0.0]);
    second["scale"] = json!([0.5, 2.0, 1.0]);
    let doc = gltf_doc(
        vec![
            volume_node(&v),
            second,
            json!({ "camera": 0, "translation": [10.0, 5.0, 60.0] }),
            json!({ "name": "ground", "mesh": 0 }),
        ],
        plane_members(30.0),
    );
    let mut doc = doc;
    doc["cameras"] = json!([{ "type": "perspective",
                              "perspective": { "yfov": 0.5, "znear": 0.1 } }]);
    write_json(dir.path(), "two.gltf", &doc);
    let run = mdwt.run(["info", "two.gltf"]);
    run.assert_success();
    let out = &run.stdout;
    for needle in [
        "two.gltf",
        "2 volume instance(s), 1 mesh(es) with 2 triangles, 0 light(s), a camera",
        "instance 0: 12 x 10 x 8 voxels",
        "instance 1: 12 x 10 x 8 voxels",
        "a camera",
        "density",
        "temperature",
    ] {
        assert!(
            out.contains(needle),
            "`{needle}` missing:\n{}",
            run.describe()
        );
    }
}

/// Test 6c: a scene without a camera is framed (SPEC: `None` frames the scene bounds):
/// the render succeeds and the image centre shows the medium, here of an instance
/// placed far from the origin by translation and scale, so a camera that ignored the
/// placement would see nothing there.
#[test]
fn a_scene_without_a_camera_is_framed() {
    let (dir, mdwt) = setup();
    let v = write_volume2(dir.path());
    let mut node = volume_node(&v);
    node["translation"] = json!([300.0, -120.0, 45.0]);
    node["scale"] = json!([3.0, 3.0, 3.0]);
    let doc = gltf_doc(vec![node], json!({}));
    write_json(dir.path(), "framed.gltf", &doc);
    mdwt.run([
        "render",
        "framed.gltf",
        "-o",
        "framed.png",
        "--width",
        "16",
        "--height",
        "12",
        "--spp",
        "4",
        "--quiet",
    ])
    .assert_success();
    let im = read_png(&dir.path().join("framed.png"));
    assert_eq!((im.width, im.height), (16, 12));
    let centre = im.pixels[(6 * 16 + 8) as usize];
    assert!(
        centre[3] > 0.0,
        "the image centre shows no medium: {centre:?}"
    );
    assert!(
        im.pixels.iter().any(|p| p[3] == 0.0),
        "a framed single instance leaves some background"
    );
}

/// Standard base64 with padding, for `data:` URIs.
fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(ABC[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// The top-level members of a glTF file holding one mesh: a square of side `2h` at
/// y = 0 in an embedded (base64) buffer, as `scripts/make_example_scenes.py` writes
/// its ground planes.
fn plane_members(h: f32) -> Value {
    let mut data = Vec::new();
    for p in [[-h, 0.0, -h], [h, 0.0, -h], [h, 0.0, h], [-h, 0.0, h]] {
        p.iter().for_each(|c| data.extend(c.to_le_bytes()));
    }
    for i in [0u16, 2, 1, 0, 3, 2] {
        data.extend(i.to_le_bytes());
    }
    json!({
        "buffers": [{ "byteLength": data.len(),
                      "uri": format!("data:application/octet-stream;base64,{}", base64(&data)) }],
        "bufferViews": [{ "buffer": 0, "byteOffset": 0, "byteLength": 48 },
                        { "buffer": 0, "byteOffset": 48, "byteLength": 12 }],
        "accessors": [{ "bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                        "min": [-h, 0.0, -h], "max": [h, 0.0, h] },
                      { "bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR" }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1 }] }],
    })
}

/// Test 6d: a scene of surfaces only, without a camera, is framed too: the default
/// camera frames `Scene::bounds()`, which covers meshes as well as volume instances.
#[test]
fn a_mesh_only_scene_without_a_camera_is_framed() {
    let (dir, mdwt) = setup();
    let doc = gltf_doc(
        // Tilted 30° about X: the default view looks along −Z, which would see an
        // untilted ground plane exactly edge-on.
        vec![json!({ "name": "ground", "mesh": 0, "rotation": [0.258819, 0.0, 0.0, 0.965926] })],
        plane_members(5.0),
    );
    write_json(dir.path(), "plane.gltf", &doc);
    mdwt.run([
        "render",
        "plane.gltf",
        "-o",
        "plane.png",
        "--width",
        "16",
        "--height",
        "12",
        "--spp",
        "1",
        "--quiet",
    ])
    .assert_success();
    let im = read_png(&dir.path().join("plane.png"));
    let centre = im.pixels[(6 * 16 + 8) as usize];
    assert_eq!(
        centre[3], 1.0,
        "the image centre should show the plane: {centre:?}"
    );
}

/// The repository's example scenes (SPEC section 3 in use: rotated, scaled and
/// overlapping instances, an untextured ground plane in an embedded buffer, lights,
/// cameras, `extras.mdwt`).
fn example_scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/scenes")
        .join(name)
}

/// Test 7: the three example scenes render at a tiny size with one sample per pixel,
/// with their own camera, and show something other than the background.
#[test]
fn example_scenes_render() {
    let (dir, mdwt) = setup();
    for name in ["brain-on-plane.gltf", "overlap.gltf", "instances.gltf"] {
        let scene = example_scene(name);
        assert!(scene.is_file(), "{} is missing", scene.display());
        let out = dir.path().join(name.replace(".gltf", ".png"));
        let run = mdwt.run([
            "render".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            out.as_os_str(),
            "--width".as_ref(),
            "24".as_ref(),
            "--height".as_ref(),
            "16".as_ref(),
            "--spp".as_ref(),
            "1".as_ref(),
            "--quiet".as_ref(),
        ]);
        run.assert_success();
        assert!(run.stderr.is_empty(), "{}", run.describe());
        let im = read_png(&out);
        assert_eq!((im.width, im.height), (24, 16), "{name}");
        assert!(
            im.pixels.iter().any(|p| p[3] > 0.0),
            "{name}: nothing but background"
        );
    }
}
