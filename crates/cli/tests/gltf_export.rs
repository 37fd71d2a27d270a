//! `mdwt render` on glTF as exporters write it (SPEC section 3): the scene Blender's own
//! exporter wrote (examples/scenes/blender) renders at its camera's 16:10 aspect and
//! well exposed with no flags, its smooth sphere smooth; orthographic cameras cast
//! parallel rays; spot cones and ranges end where `KHR_lights_punctual` says.

use crate::program::Mdwt;
use crate::util::{read_png, setup, write_named_raw, write_text};
use mdwt_core::{Image, ScalarType};
use mdwt_test_support::fixtures::raw_bytes_f32;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

fn blender_scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenes/blender/scene.gltf")
}

fn read_exr(path: &Path) -> Image {
    mdwt_io::read_exr_rgba(path).unwrap_or_else(|e| panic!("{e}"))
}

/// Renders `scene` into `dir/out` with `flags`, checking success; returns the output.
fn render(mdwt: &Mdwt, scene: &Path, out: &str, flags: &[&str]) -> PathBuf {
    let out = mdwt.dir().join(out);
    let mut args = vec![
        "render".to_string(),
        scene.display().to_string(),
        "-o".into(),
        out.display().to_string(),
    ];
    args.extend(flags.iter().map(|s| s.to_string()));
    mdwt.run(&args).assert_success();
    out
}

/// Mean of the RGB values, and the fraction of pixels with a channel at 255.
fn brightness(im: &Image) -> (f64, f64) {
    let n = im.pixels.len() as f64;
    let mean = im
        .pixels
        .iter()
        .map(|p| (p[0] + p[1] + p[2]) as f64 / 3.0)
        .sum::<f64>()
        / n;
    let clipped = im
        .pixels
        .iter()
        .filter(|p| p[..3].iter().any(|&c| c >= 254.5 / 255.0))
        .count() as f64
        / n;
    (mean, clipped)
}

/// The Blender scene, as Blender wrote it, renders with no flags at its camera's
/// aspect ratio (Blender's 640×400 render resolution: `aspectRatio` 1.6, so SPEC's
/// 512 pixels wide make 512×320) and well exposed although its lights are 2049 lux
/// and 10870 cd; with exposure 0 the same lights blow it out. `--width 640` gives the
/// Blender resolution.
#[test]
fn the_blender_scene_renders_at_16_10_and_well_exposed_with_no_flags() {
    let (_dir, mdwt) = setup();
    let scene = blender_scene();
    assert!(scene.is_file(), "{} is missing", scene.display());
    let out = mdwt.dir().join("x.png");
    let run = mdwt.run([
        "render".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    run.assert_success();
    // Every extension Blender used is read: nothing to warn about.
    assert!(!run.stderr.contains("warning"), "{}", run.describe());
    assert!(run.stderr.contains("512x320"), "{}", run.describe());
    let im = read_png(&out);
    assert_eq!((im.width, im.height), (512, 320));
    let (mean, clipped) = brightness(&im);
    assert!(
        (0.15..0.7).contains(&mean) && clipped < 0.05,
        "auto exposure: mean {mean:.3}, {:.1}% clipped",
        clipped * 100.0
    );

    // The lights as given (EV 0): almost everything they reach is white.
    let blown = read_png(&render(
        &mdwt,
        &scene,
        "ev0.png",
        &["--exposure", "0", "--spp", "1", "--quiet"],
    ));
    let (mean0, clipped0) = brightness(&blown);
    assert!(
        mean0 > 0.8 && clipped0 > 0.8,
        "EV 0: mean {mean0:.3}, {:.1}% clipped",
        clipped0 * 100.0
    );
    // One size given: the other follows the camera.
    let wide = read_png(&render(
        &mdwt,
        &scene,
        "w.png",
        &["--width", "640", "--spp", "1", "--quiet"],
    ));
    assert_eq!((wide.width, wide.height), (640, 400));
    let tall = read_png(&render(
        &mdwt,
        &scene,
        "h.png",
        &["--height", "50", "--spp", "1", "--quiet"],
    ));
    assert_eq!((tall.width, tall.height), (80, 50));
}

/// A copy of the Blender scene in `dir` without its volume (so that surfaces alone,
/// deterministic, are compared), with `edit` applied to its JSON.
fn blender_copy(dir: &Path, name: &str, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let src = blender_scene();
    let mut doc: Value = serde_json::from_str(&std::fs::read_to_string(&src).unwrap()).unwrap();
    std::fs::copy(src.with_file_name("scene.bin"), dir.join("scene.bin")).unwrap();
    for node in doc["nodes"].as_array_mut().unwrap() {
        if let Some(ext) = node.get_mut("extensions").and_then(Value::as_object_mut) {
            ext.remove("MDWT_volume");
        }
    }
    edit(&mut doc);
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_string(&doc).unwrap()).unwrap();
    path
}

/// The number of runs of three horizontally adjacent sphere pixels (`mask`) whose
/// brightness bends by more than `step`: `|l₀ − 2l₁ + l₂|`, which is small where
/// shading varies smoothly however steep its slope, and the height of the step where
/// a facet edge crosses the run.
fn sphere_kinks(im: &Image, mask: &[bool], step: f32) -> usize {
    let w = im.width as usize;
    let lum = |i: usize| {
        let p = im.pixels[i];
        p[0] + p[1] + p[2]
    };
    (1..im.pixels.len() - 1)
        .filter(|&i| i % w != 0 && (i + 1) % w != 0 && mask[i - 1] && mask[i] && mask[i + 1])
        .filter(|&i| (lum(i - 1) - 2.0 * lum(i) + lum(i + 1)).abs() > step)
        .count()
}

/// Smooth shading from `NORMAL`: Blender's smooth-shaded UV sphere shows no facet
/// edges, and the same sphere without its normals (the geometric normal) does.
#[test]
fn smooth_normals_shade_the_sphere_smoothly() {
    let (dir, mdwt) = setup();
    let smooth = blender_copy(dir.path(), "smooth.gltf", |_| {});
    let faceted = blender_copy(dir.path(), "faceted.gltf", |doc| {
        let sphere = doc["meshes"]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .find(|m| m["name"] == "Sphere")
            .unwrap();
        sphere["primitives"][0]["attributes"]
            .as_object_mut()
            .unwrap()
            .remove("NORMAL");
    });
    // No shadows: the sphere's own shadow terminator is a sharp edge in both.
    let flags = ["--spp", "4", "--no-shadows", "--quiet", "--width", "320"];
    let a = read_exr(&render(&mdwt, &smooth, "smooth.exr", &flags));
    let b = read_exr(&render(&mdwt, &faceted, "faceted.exr", &flags));
    // The sphere: red in both (and nothing else is).
    let red = |p: [f32; 4]| p[0] > 0.05 && p[0] > 2.0 * p[1] && p[0] > 2.0 * p[2];
    let mask: Vec<bool> = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| red(*p) && red(*q))
        .collect();
    let (w, h) = (a.width as usize, a.height as usize);
    // Its inside: 2 pixels clear of the silhouette, whose pixels mix in the ground.
    let inside: Vec<bool> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            (x >= 2 && y >= 2 && x + 2 < w && y + 2 < h)
                && (y - 2..=y + 2).all(|j| (x - 2..=x + 2).all(|k| mask[j * w + k]))
        })
        .collect();
    let pixels = inside.iter().filter(|&&m| m).count();
    assert!(pixels > 1000, "the sphere covers only {pixels} pixels");
    // Away from the sphere (and its silhouette's mixed pixels), the same surfaces
    // with the same normals: the same values.
    let near_red = |x: usize, y: usize| {
        (y.saturating_sub(1)..(y + 2).min(h)).any(|j| {
            (x.saturating_sub(1)..(x + 2).min(w))
                .any(|i| red(a.pixels[j * w + i]) || red(b.pixels[j * w + i]))
        })
    };
    for y in 0..h {
        for x in 0..w {
            if !near_red(x, y) {
                let i = y * w + x;
                assert_eq!(a.pixels[i], b.pixels[i], "pixel ({x}, {y}) off the sphere");
            }
        }
    }
    let differ = inside
        .iter()
        .zip(a.pixels.iter().zip(&b.pixels))
        .filter(|(m, (p, q))| **m && (p[0] - q[0]).abs() > 0.01)
        .count();
    assert!(
        differ > pixels / 4,
        "smooth and faceted differ on only {differ} of {pixels} sphere pixels"
    );
    // Measured: 32 and 801 such runs among the 3517 inside pixels.
    let (js, jf) = (
        sphere_kinks(&a, &inside, 0.06),
        sphere_kinks(&b, &inside, 0.06),
    );
    assert!(
        jf > 100 && js * 10 < jf,
        "brightness kinks: smooth {js}, faceted {jf} (of {pixels} sphere pixels)"
    );
}

/// Writes a 4×4×4 volume of constant value 1 (spacing 0.5: the box [0, 2]³) and
/// returns its file name.
fn constant_volume(dir: &Path) -> String {
    write_named_raw(
        dir,
        "one",
        [4, 4, 4],
        ScalarType::F32,
        &raw_bytes_f32(&[1.0; 64]),
    )
}

/// A scene of the constant box centred at `centre` (TF: white, α = 0.5 everywhere,
/// so σ = 0.5 per unit) and an orthographic camera at `eye` looking down −Z with
/// half height `ymag` and `xmag = ymag`, no lights.
fn ortho_box_scene(dir: &Path, name: &str, centre: [f32; 3], eye_z: f32, ymag: f32) -> PathBuf {
    let raw = constant_volume(dir);
    let doc = json!({
        "asset": { "version": "2.0" },
        "extensionsUsed": ["MDWT_volume"],
        "scene": 0,
        "scenes": [{ "nodes": [0, 1] }],
        "nodes": [
            { "name": "box", "translation": [centre[0] - 1.0, centre[1] - 1.0, centre[2] - 1.0],
              "extensions": { "MDWT_volume": { "spacing": [0.5, 0.5, 0.5], "channels": [
                  { "uri": raw, "transfer_function": { "domain": [0, 2],
                    "color": [[0, 1, 1, 1]], "opacity": [[0, 0.5]] } } ] } } },
            { "name": "camera", "camera": 0, "translation": [0.0, 0.0, eye_z] } ],
        "cameras": [{ "type": "orthographic", "orthographic":
            { "xmag": ymag, "ymag": ymag, "znear": 0.01, "zfar": 100.0 } }]
    });
    let path = dir.join(name);
    write_text(dir, name, &serde_json::to_string(&doc).unwrap());
    path
}

/// Orthographic cameras cast parallel rays (SPEC section 3): a box seen along its
/// axis covers exactly its own width in pixels whatever its distance, and every ray
/// through it crosses the same thickness 2, so its alpha is `1 − e^{−σ·2}` with
/// `σ = 0.5` over the whole footprint (a perspective ray off the axis would cross
/// more).
#[test]
fn orthographic_cameras_cast_parallel_rays() {
    let (dir, mdwt) = setup();
    let (w, spp) = (64usize, 64u32);
    let spp_arg = spp.to_string();
    let flags = ["--spp", spp_arg.as_str(), "--width", "64", "--quiet"];
    let tau: f64 = 0.5 * 2.0;
    let want = 1.0 - (-tau).exp();
    for (name, centre, eye_z) in [
        ("near.gltf", [0.0, 0.0, 0.0], 5.0),
        ("far.gltf", [0.0, 0.0, -40.0], 5.0),
        ("close.gltf", [0.0, 0.0, 0.0], 1.25),
    ] {
        // 4 × 4 units across 64 × 64 pixels: the box's x, y ∈ [−1, 1] are exactly
        // pixels 16..48, at 45 units from the eye as at 0.25.
        let scene = ortho_box_scene(dir.path(), name, centre, eye_z, 2.0);
        let im = read_exr(&render(&mdwt, &scene, &name.replace("gltf", "exr"), &flags));
        assert_eq!((im.width, im.height), (64, 64), "{name}: the square aspect");
        let mut sum = 0.0;
        for py in 0..w {
            for px in 0..w {
                let a = im.pixels[py * w + px][3] as f64;
                let inside = (16..48).contains(&px) && (16..48).contains(&py);
                if inside {
                    assert!(
                        a > 0.0,
                        "{name}: pixel ({px}, {py}) inside the box is empty"
                    );
                    sum += a;
                } else {
                    assert_eq!(a, 0.0, "{name}: pixel ({px}, {py}) outside the box");
                }
            }
        }
        // Each sample collides (alpha 1) or not (0): a Bernoulli mean over 32² pixels.
        let n = (32 * 32) as f64 * spp as f64;
        let mean = sum / (32.0 * 32.0);
        let se = (want * (1.0 - want) / n).sqrt();
        assert!(
            (mean - want).abs() < 4.0 * se,
            "{name}: mean alpha {mean:.4}, expected {want:.4} ± {se:.4}"
        );
    }
}

/// A ground quad (albedo 1, 40 × 40 at y = 0, normal +Y), the given light, an
/// orthographic camera looking straight down on it (20 × 20 units on 80 × 80
/// pixels: pixel centre `(px, py)` is the ground point `x = (px + ½)/4 − 10`,
/// `z = (py + ½)/4 − 10`), no ambient, exposure 0.
fn lit_ground(dir: &Path, name: &str, light: Value, light_node: Value) -> PathBuf {
    let h = 20.0f32;
    let pos: Vec<f32> = vec![-h, 0.0, -h, h, 0.0, -h, h, 0.0, h, -h, 0.0, h];
    let mut bin: Vec<u8> = pos.iter().flat_map(|x| x.to_le_bytes()).collect();
    for i in [0u16, 2, 1, 0, 3, 2] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    std::fs::write(dir.join(format!("{name}.bin")), &bin).unwrap();
    let mut light_node = light_node;
    light_node["extensions"] = json!({ "KHR_lights_punctual": { "light": 0 } });
    // Camera above the origin looking down −Y, with −Z (far side) at the image top.
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let doc = json!({
        "asset": { "version": "2.0" },
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": { "KHR_lights_punctual": { "lights": [light] } },
        "extras": { "mdwt": { "ambient": 0, "exposure": 0 } },
        "scene": 0,
        "scenes": [{ "nodes": [0, 1, 2] }],
        "nodes": [
            { "name": "ground", "mesh": 0 },
            { "name": "camera", "camera": 0, "translation": [0.0, 30.0, 0.0],
              "rotation": [-s, 0.0, 0.0, s] },
            light_node ],
        "cameras": [{ "type": "orthographic", "orthographic":
            { "xmag": 10.0, "ymag": 10.0, "znear": 0.01, "zfar": 100.0 } }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1,
                                       "material": 0 }] }],
        "materials": [{ "pbrMetallicRoughness": { "baseColorFactor": [1, 1, 1, 1] } }],
        "buffers": [{ "uri": format!("{name}.bin"), "byteLength": bin.len() }],
        "bufferViews": [{ "buffer": 0, "byteOffset": 0, "byteLength": 48 },
                        { "buffer": 0, "byteOffset": 48, "byteLength": 12 }],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
              "min": [-h, 0.0, -h], "max": [h, 0.0, h] },
            { "bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR" } ]
    });
    write_text(
        dir,
        &format!("{name}.gltf"),
        &serde_json::to_string(&doc).unwrap(),
    );
    dir.join(format!("{name}.gltf"))
}

/// The ground point under pixel centre `(px, py)` of [`lit_ground`]'s camera.
fn ground_point(px: usize, py: usize) -> (f64, f64) {
    (
        (px as f64 + 0.5) / 4.0 - 10.0,
        (py as f64 + 0.5) / 4.0 - 10.0,
    )
}

/// Spot cones and ranges end where `KHR_lights_punctual` says: a spot 4 units above the
/// ground pointing down lights a disc of radius `4·tan(outer)`, at full intensity
/// inside `4·tan(inner)`; a point light with a range lights the disc where the
/// distance is below the range; in between, the extension's falloffs.
#[test]
fn spot_cones_and_ranges_end_where_the_extension_says() {
    let (dir, mdwt) = setup();
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let (inner, outer) = (0.3f64, 0.6f64);
    let spot = lit_ground(
        dir.path(),
        "spot",
        json!({ "type": "spot", "intensity": 16.0,
                "spot": { "innerConeAngle": inner, "outerConeAngle": outer } }),
        // −Z turned to −Y: pointing down.
        json!({ "name": "spot", "translation": [0.0, 4.0, 0.0], "rotation": [-s, 0.0, 0.0, s] }),
    );
    let range = 6.0f64;
    let point = lit_ground(
        dir.path(),
        "point",
        json!({ "type": "point", "intensity": 16.0, "range": range }),
        json!({ "name": "bulb", "translation": [0.0, 4.0, 0.0] }),
    );
    let flags = ["--spp", "8", "--width", "80", "--quiet"];
    // The closed forms at a ground point a horizontal distance r from under the light.
    let spot_e = |r: f64| {
        let d2 = 16.0 + r * r;
        let cos = 4.0 / d2.sqrt();
        let scale = 1.0 / (inner.cos() - outer.cos()).max(0.001);
        let t = ((cos - outer.cos()) * scale).clamp(0.0, 1.0);
        16.0 / d2 * t * t * cos
    };
    let point_e = |r: f64| {
        let d2 = 16.0 + r * r;
        let window = (1.0 - (d2.sqrt() / range).powi(4)).clamp(0.0, 1.0);
        16.0 / d2 * window * (4.0 / d2.sqrt())
    };
    // EV −1 halves every light, exactly (a power of two).
    let ev0 = read_exr(&render(&mdwt, &point, "ev0.exr", &flags));
    let mut half_flags = flags.to_vec();
    half_flags.extend(["--exposure", "-1"]);
    let ev1 = read_exr(&render(&mdwt, &point, "ev-1.exr", &half_flags));
    for (a, b) in ev0.pixels.iter().zip(&ev1.pixels) {
        assert_eq!(a[0] * 0.5, b[0]);
    }
    for (scene, e, edge) in [
        (&spot, &spot_e as &dyn Fn(f64) -> f64, 4.0 * outer.tan()),
        (&point, &point_e, (range * range - 16.0).sqrt()),
    ] {
        let im = read_exr(&render(&mdwt, scene, "lit.exr", &flags));
        assert_eq!((im.width, im.height), (80, 80));
        let (mut lit, mut checked) = (0, 0);
        for py in 0..80 {
            for px in 0..80 {
                let (x, z) = ground_point(px, py);
                let r = (x * x + z * z).sqrt();
                let got = im.pixels[py * 80 + px][0] as f64;
                // A pixel spans 0.25 units: its samples see r ± 0.18.
                if r > edge + 0.2 {
                    assert_eq!(got, 0.0, "{}: ({px}, {py}) at r = {r:.2}", scene.display());
                    continue;
                }
                if r < edge - 0.2 {
                    lit += 1;
                    assert!(got > 0.0, "{}: ({px}, {py}) at r = {r:.2}", scene.display());
                }
                // Jitter averages the falloff over the pixel: compare with the range
                // of the closed form over the pixel's extent.
                let lo = e(r + 0.18).min(e((r - 0.18).max(0.0)));
                let hi = e(r + 0.18).max(e((r - 0.18).max(0.0))).max(e(r));
                assert!(
                    got >= lo * (1.0 - 1e-4) - 1e-6 && got <= hi * (1.0 + 1e-4) + 1e-6,
                    "{}: ({px}, {py}) at r = {r:.2}: {got} not in [{lo}, {hi}]",
                    scene.display()
                );
                checked += 1;
            }
        }
        assert!(
            lit > 100 && checked > lit,
            "{}: {lit} lit pixels",
            scene.display()
        );
    }
}

/// `--exposure` takes `auto` or a number of stops; anything else is one `error:` line
/// naming the flag. Lights given by `--light` are used as given, not auto-exposed.
#[test]
fn exposure_flag_values_and_command_line_lights() {
    let (_dir, mdwt) = setup();
    for (bad, needle) in [("bright", "`bright`"), ("100", "64"), ("nan", "finite")] {
        mdwt.run(["render", "--exposure", bad, "-o", "x.png"])
            .assert_usage_error(&["--exposure", needle]);
    }
    let scene = blender_scene();
    let flags = [
        "--light",
        "0,-1,-1,4",
        "--spp",
        "1",
        "--width",
        "64",
        "--quiet",
    ];
    let given = read_png(&render(&mdwt, &scene, "given.png", &flags));
    let mut auto = flags.to_vec();
    auto.extend(["--exposure", "auto"]);
    let auto = read_png(&render(&mdwt, &scene, "auto.png", &auto));
    let (mean_given, _) = brightness(&given);
    let (mean_auto, _) = brightness(&auto);
    assert!(
        mean_given > 1.5 * mean_auto,
        "a light of 4 used as given ({mean_given:.3}) is brighter than auto-exposed to 1 \
         ({mean_auto:.3})"
    );
}
