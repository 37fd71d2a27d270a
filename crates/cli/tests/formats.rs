//! Volume files of every format through the `mdwt` program: the brain written by each
//! format's reference writer renders like the raw brain, files combine as channels,
//! `mdwt info` describes them, manifests pick arrays, PNGs carry straight alpha, and
//! every kind of bad file is one `error:` line naming it.

use crate::program::Run;
use crate::util::setup;
use std::path::{Path, PathBuf};

/// The committed fixtures (`scripts/make_format_fixtures.py`).
fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/formats")
}

fn fixture(rel: &str) -> String {
    fixtures().join(rel).display().to_string()
}

fn brain_raw() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/brain/t1_99x117x95_uint8.raw")
}

fn brain_tf() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/brain/t1.json")
        .display()
        .to_string()
}

const VIEW: [&str; 8] = [
    "--width", "48", "--height", "40", "--spp", "2", "--seed", "7",
];

fn render_exr(mdwt: &crate::program::Mdwt, input: &[&str], out: &str) -> Vec<u8> {
    let tf = brain_tf();
    let mut args = vec!["render"];
    args.extend_from_slice(input);
    args.extend_from_slice(&["--tf", &tf, "-o", out, "--quiet"]);
    args.extend_from_slice(&VIEW);
    mdwt.run(&args).assert_success();
    std::fs::read(mdwt.dir().join(out)).unwrap()
}

#[test]
fn the_brain_from_every_writer_renders_like_the_raw_brain() {
    let (_dir, mdwt) = setup();
    let raw = brain_raw().display().to_string();
    let reference = render_exr(&mdwt, &["--raw", &raw, "--spacing", "2,2,2"], "raw.exr");
    // The files place the brain in MNI space (a translation of the raw box): the
    // default camera frames it the same way, so the images agree exactly.
    for f in [
        "brain/t1.nii.gz",
        "brain/t1.nrrd",
        "brain/t1.vti",
        "brain/t1.tif",
    ] {
        let img = render_exr(&mdwt, &[&fixture(f)], "f.exr");
        assert!(
            img == reference,
            "{f} renders differently from the raw brain"
        );
    }
    // The legacy slab against the same slab cut from the raw file.
    let bytes = std::fs::read(brain_raw()).unwrap();
    let slice = 99 * 117;
    let slab = mdwt.dir().join("slab_99x117x24_uint8.raw");
    std::fs::write(&slab, &bytes[36 * slice..60 * slice]).unwrap();
    let reference = render_exr(
        &mdwt,
        &["--volume", "slab_99x117x24_uint8.raw", "--spacing", "2,2,2"],
        "slab.exr",
    );
    let img = render_exr(&mdwt, &[&fixture("brain/t1_slab.vtk")], "f.exr");
    assert!(img == reference, "the legacy slab renders differently");
}

#[test]
fn files_of_different_formats_are_channels_of_one_volume() {
    let (_dir, mdwt) = setup();
    let a = fixture("nifti/n1_float32.nii.gz");
    let b = fixture("nrrd/float32_gzip.nrrd");
    let c = fixture("vtk/appended_zlib_uint32.vti");
    let run = mdwt.run(["info", &a, &b, "--volume", &c]);
    run.assert_success();
    // 1 + 1 + 12 channels (9 scalar arrays and a 3-component one) on one 5x4x3 grid.
    assert!(
        run.stdout
            .contains("5 x 4 x 3 voxels, spacing 0.5 x 1.5 x 2, 14 channel(s)"),
        "{}",
        run.describe()
    );
    for needle in [
        "format: NIfTI-1 (gzip",
        "format: NRRD (gzip",
        "format: VTK XML image data (appended raw, zlib, UInt32 headers",
        "velocity[2]: float32",
        "int64: float64 (stored int64)",
    ] {
        assert!(
            run.stdout.contains(needle),
            "no `{needle}`:\n{}",
            run.describe()
        );
    }
    // The same placement: no warning. A file placed elsewhere gets one, and the
    // first file's placement is used.
    assert!(
        !run.stderr.contains("placement differs"),
        "{}",
        run.describe()
    );
    let d = fixture("nrrd/spacings.nrrd");
    let run = mdwt.run([
        "render", &a, &d, "-o", "o.png", "--width", "8", "--height", "8", "--spp", "1",
    ]);
    run.assert_success();
    assert!(
        run.stderr.contains("placement differs") && run.stderr.contains("spacings.nrrd"),
        "{}",
        run.describe()
    );
    // --tf pairs with channels across files; one too many is an error.
    let run = mdwt.run([
        "render", &a, &b, "--tf", "viridis", "--tf", "magma", "--tf", "inferno", "-o", "o.png",
    ]);
    run.assert_usage_error(&["inferno", "--tf", "2 channels"]);
    // Dims that differ: an error naming both files.
    let e = fixture("brain/t1.nrrd");
    mdwt.run(["render", &a, "--volume", &e])
        .assert_usage_error(&["t1.nrrd", "n1_float32.nii.gz", "99x117x95", "5x4x3"]);
}

#[test]
fn spacing_replaces_a_files_own_with_a_warning() {
    let (_dir, mdwt) = setup();
    let a = fixture("brain/t1.nii.gz");
    let run = mdwt.run(["info", &a, "--spacing", "1,1,1"]);
    run.assert_success();
    assert!(
        run.stdout
            .contains("99 x 117 x 95 voxels, spacing 1 x 1 x 1"),
        "{}",
        run.describe()
    );
    let run = mdwt.run([
        "render",
        &a,
        "--spacing",
        "1,1,1",
        "-o",
        "o.png",
        "--width",
        "8",
        "--height",
        "8",
        "--spp",
        "1",
    ]);
    run.assert_success();
    assert!(
        run.stderr
            .contains("spacing 1 x 1 x 1 replaces the file's 2 x 2 x 2"),
        "{}",
        run.describe()
    );
    // --dims and --type are for raw files.
    mdwt.run(["render", &a, "--dims", "2,2,2"])
        .assert_usage_error(&["t1.nii.gz", "--dims", "raw"]);
}

#[test]
fn info_shows_format_dims_type_spacing_placement_and_channels() {
    let (_dir, mdwt) = setup();
    let run = mdwt.run([
        "info",
        &fixture("brain/t1.nii.gz"),
        &fixture("nifti/n1_4d_uint8.nii.gz"),
    ]);
    run.assert_success();
    for needle in [
        "format: NIfTI-1 (gzip, little-endian)",
        "grid: 99 x 117 x 95 voxels, 1 channel(s)",
        "spacing: 2 x 2 x 2 mm",
        "placement: sform (code 2)",
        "first voxel centre at (-97.5, -133.5, -71.5) mm",
        "world box (-98.5, -134.5, -72.5) to (99.5, 99.5, 117.5)",
        "- t1: uint8, 0 .. 243, 0 non-finite",
        "grid: 5 x 4 x 3 voxels, 2 channel(s)",
        "- n1_4d_uint8[1]: uint8",
        "not one volume",
    ] {
        assert!(
            run.stdout.contains(needle),
            "no `{needle}`:\n{}",
            run.describe()
        );
    }
    let run = mdwt.run([
        "info",
        &fixture("nifti/n1_int16_scaled.nii"),
        &fixture("tiff/imagej_uint16_deflate.tif"),
    ]);
    run.assert_success();
    for needle in [
        "float32 (stored int16 scaled by 0.5 + 10)",
        "TIFF stack (3 pages, ImageJ)",
        "spacing: 0.5 x 1.5 x 2 micron",
        "none (the local box at the origin",
    ] {
        assert!(
            run.stdout.contains(needle),
            "no `{needle}`:\n{}",
            run.describe()
        );
    }
    // Point and cell data of one VTK file are two grids.
    let run = mdwt.run(["info", &fixture("vtk/point_and_cell.vti")]);
    run.assert_success();
    assert!(
        run.stdout.contains("grid: 5 x 4 x 3 voxels")
            && run.stdout.contains("grid: 4 x 3 x 2 voxels"),
        "{}",
        run.describe()
    );
}

#[test]
fn manifests_take_any_format_and_pick_arrays_and_components() {
    let (dir, mdwt) = setup();
    let vti = fixture("vtk/point_and_cell.vti");
    let nii = fixture("nifti/n1_4d_uint8.nii.gz");
    let write = |text: String| std::fs::write(dir.path().join("volume.json"), text).unwrap();
    write(format!(
        r#"{{ "channels": [ {{ "uri": "{vti}", "array": "pressure" }} ] }}"#
    ));
    let run = mdwt.run(["info", "volume.json"]);
    run.assert_success();
    assert!(
        run.stdout.contains("4 x 3 x 2 voxels"),
        "{}",
        run.describe()
    );
    write(format!(
        r#"{{ "channels": [ {{ "uri": "{nii}", "component": 1 }}, {{ "uri": "{nii}", "component": 0 }} ] }}"#
    ));
    let run = mdwt.run(["info", "volume.json"]);
    run.assert_success();
    assert!(
        run.stdout.contains("2 channel(s)") && run.stdout.contains("n1_4d_uint8[1]"),
        "{}",
        run.describe()
    );
    // Without a pick, a file with several channels is an error listing them.
    write(format!(r#"{{ "channels": [ {{ "uri": "{nii}" }} ] }}"#));
    mdwt.run(["info", "volume.json"]).assert_usage_error(&[
        "volume.json",
        "2 channels",
        "component",
    ]);
    write(format!(
        r#"{{ "channels": [ {{ "uri": "{vti}", "array": "nosuch" }} ] }}"#
    ));
    mdwt.run(["info", "volume.json"]).assert_usage_error(&[
        "point_and_cell.vti",
        "nosuch",
        "pressure",
    ]);
}

#[test]
fn png_stores_straight_alpha_and_rgb_over_other_backgrounds() {
    let (dir, mdwt) = setup();
    let nii = fixture("brain/t1.nii.gz");
    let tf = brain_tf();
    let common = [
        "--tf", &tf, "--width", "32", "--height", "32", "--spp", "4", "--quiet",
    ];
    let run = |extra: &[&str]| {
        let mut args = vec!["render", &nii];
        args.extend_from_slice(&common);
        args.extend_from_slice(extra);
        mdwt.run(&args).assert_success();
    };
    run(&["-o", "a.png"]);
    run(&["-o", "a.exr"]);
    let png = mdwt_io::read_png(&dir.path().join("a.png")).unwrap();
    let exr = mdwt_io::read_exr_rgba(&dir.path().join("a.exr")).unwrap();
    let mut partial = 0;
    for (p, e) in png.pixels.iter().zip(&exr.pixels) {
        let a = e[3].clamp(0.0, 1.0);
        assert!(
            (p[3] - a).abs() <= 0.5 / 255.0 + 1e-6,
            "alpha {} vs {a}",
            p[3]
        );
        if a > 0.05 && a < 0.95 {
            partial += 1;
            for c in 0..3 {
                let straight = (e[c] / e[3]).clamp(0.0, 1.0);
                // Quantised alpha and colour: compare through the compositing rule.
                assert!(
                    (p[c] * p[3] - straight * a).abs() <= 2.0 / 255.0,
                    "{p:?} vs {e:?}"
                );
            }
        }
    }
    assert!(
        partial > 20,
        "the test needs half-transparent pixels ({partial})"
    );
    // A white background: the PNG is the opaque picture over white, RGB.
    run(&["-o", "w.png", "--background", "1,1,1"]);
    run(&["-o", "w.exr", "--background", "1,1,1"]);
    let png = mdwt_io::read_png(&dir.path().join("w.png")).unwrap();
    let exr = mdwt_io::read_exr_rgba(&dir.path().join("w.exr")).unwrap();
    let bytes = std::fs::read(dir.path().join("w.png")).unwrap();
    assert_eq!(bytes[25], 2, "colour type RGB, no alpha");
    for (p, e) in png.pixels.iter().zip(&exr.pixels) {
        for c in 0..3 {
            assert!((p[c] - e[c].clamp(0.0, 1.0)).abs() <= 0.5 / 255.0 + 1e-6);
        }
    }
}

// ----- bad files: exit 2, one `error:` line naming the file ---------------------------

/// Copies a fixture into the test's directory (as `name`), changed by `edit`.
fn bad_copy(dir: &Path, rel: &str, name: &str, edit: impl FnOnce(&mut Vec<u8>)) -> String {
    let mut bytes = std::fs::read(fixtures().join(rel)).unwrap();
    edit(&mut bytes);
    std::fs::write(dir.join(name), bytes).unwrap();
    name.to_string()
}

fn render_fails(mdwt: &crate::program::Mdwt, file: &str, needles: &[&str]) -> Run {
    let run = mdwt.run([
        "render", file, "-o", "o.png", "--width", "8", "--height", "8", "--spp", "1",
    ]);
    let mut all = vec![file];
    all.extend_from_slice(needles);
    run.assert_usage_error(&all);
    run
}

/// The byte after the `_` that starts a VTK file's appended data.
fn appended_start(b: &[u8]) -> usize {
    b.windows(3).position(|w| w == b"  _").unwrap() + 3
}

fn gzip(data: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut z = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    z.write_all(data).unwrap();
    z.finish().unwrap()
}

#[test]
fn truncated_files_are_errors() {
    let (dir, mdwt) = setup();
    let d = dir.path();
    let cut = |n: usize| move |b: &mut Vec<u8>| b.truncate(b.len() - n);
    let f = bad_copy(d, "nifti/n1_float32.nii", "cut.nii", cut(10));
    render_fails(&mdwt, &f, &["truncated"]);
    let f = bad_copy(d, "brain/t1.nii.gz", "cut.nii.gz", cut(1000));
    render_fails(&mdwt, &f, &[]);
    let f = bad_copy(d, "nrrd/int16_raw.nrrd", "cut.nrrd", cut(3));
    render_fails(&mdwt, &f, &["truncated"]);
    let f = bad_copy(d, "vtk/appended_none_uint32.vti", "cut.vti", |b| {
        b.truncate(appended_start(b) + 50);
    });
    render_fails(&mdwt, &f, &["truncated"]);
    let f = bad_copy(d, "vtk/legacy_binary.vtk", "cut.vtk", cut(400));
    render_fails(&mdwt, &f, &["truncated"]);
    let f = bad_copy(d, "tiff/uint16.tif", "cut.tif", |b| b.truncate(b.len() / 2));
    render_fails(&mdwt, &f, &["TIFF"]);
}

#[test]
fn wrong_header_sizes_are_errors() {
    let (dir, mdwt) = setup();
    // sizeof_hdr 349: not a NIfTI header.
    let f = bad_copy(dir.path(), "nifti/n1_uint8.nii", "hdr.nii", |b| b[0] = 93);
    render_fails(&mdwt, &f, &["NIfTI"]);
    // bitpix that does not match the datatype.
    let f = bad_copy(dir.path(), "nifti/n1_uint8.nii", "bitpix.nii", |b| {
        b[72] = 16
    });
    render_fails(&mdwt, &f, &["bitpix"]);
    // A VTK header that promises more bytes than the array holds.
    let f = bad_copy(
        dir.path(),
        "vtk/appended_none_uint32.vti",
        "count.vti",
        |b| {
            // The first appended array (uint8, 60 bytes): its UInt32 count follows `_`.
            let at = appended_start(b);
            assert_eq!(b[at], 60);
            b[at] = 61;
        },
    );
    render_fails(&mdwt, &f, &["61 bytes"]);
}

#[test]
fn dims_that_do_not_fit_the_payload_are_errors() {
    let (dir, mdwt) = setup();
    let text = std::fs::read_to_string(fixtures().join("nrrd/detached_raw.nhdr")).unwrap();
    std::fs::copy(
        fixtures().join("nrrd/detached_raw.raw"),
        dir.path().join("detached_raw.raw"),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("big.nhdr"),
        text.replace("sizes: 5 4 3", "sizes: 5 4 300"),
    )
    .unwrap();
    render_fails(
        &mdwt,
        "big.nhdr",
        &["detached_raw.raw", "truncated file or wrong sizes"],
    );
    // NIfTI dims far beyond the file.
    let f = bad_copy(dir.path(), "nifti/n1_uint8.nii", "dims.nii", |b| {
        b[46] = 200
    });
    render_fails(&mdwt, &f, &["truncated file or wrong dimensions"]);
    // A VTK extent far beyond what the file holds: refused before the arrays are made.
    let f = bad_copy(
        dir.path(),
        "vtk/appended_zlib_uint32.vti",
        "extent.vti",
        |b| {
            let t = String::from_utf8_lossy(b).replace("0 4 0 3 0 2", "0 400 0 300 0 200");
            *b = t.into_bytes();
        },
    );
    render_fails(&mdwt, &f, &["can hold at most"]);
    // Dims whose product overflows.
    let f = bad_copy(dir.path(), "nrrd/uint8_raw.nrrd", "overflow.nrrd", |b| {
        let t = String::from_utf8_lossy(b)
            .replace("sizes: 5 4 3", "sizes: 4294967295 4294967295 4294967295");
        *b = t.into_bytes();
    });
    render_fails(&mdwt, &f, &["overflow"]);
}

#[test]
fn unknown_encodings_are_errors() {
    let (dir, mdwt) = setup();
    let f = bad_copy(dir.path(), "nrrd/float32_gzip.nrrd", "bz.nrrd", |b| {
        let t = String::from_utf8_lossy(b).replace("encoding: gzip", "encoding: bzip2");
        *b = t.into_bytes();
    });
    render_fails(&mdwt, &f, &["bzip2", "not supported"]);
    let f = bad_copy(dir.path(), "vtk/appended_lz4_uint64.vti", "lzma.vti", |b| {
        let t = String::from_utf8_lossy(b).replace("vtkLZ4DataCompressor", "vtkLZMADataCompressor");
        *b = t.into_bytes();
    });
    render_fails(&mdwt, &f, &["vtkLZMADataCompressor"]);
    let f = bad_copy(dir.path(), "nifti/n1_uint8.nii", "complex.nii", |b| {
        b[70] = 32;
        b[72] = 64;
    });
    render_fails(&mdwt, &f, &["complex64"]);
    std::fs::write(dir.path().join("junk.dat"), b"hello").unwrap();
    render_fails(&mdwt, "junk.dat", &["unknown volume format"]);
}

#[test]
fn compression_bombs_are_errors_not_allocations() {
    let (dir, mdwt) = setup();
    // A 2x2x2 NRRD whose gzip payload inflates to 50 MB.
    let bomb = gzip(&vec![0u8; 50 << 20]);
    let mut nrrd =
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\n\n".to_vec();
    nrrd.extend_from_slice(&bomb);
    std::fs::write(dir.path().join("bomb.nrrd"), nrrd).unwrap();
    render_fails(&mdwt, "bomb.nrrd", &["compression bomb"]);
    // A .nii.gz whose header says 5x4x3 but whose stream goes on for 50 MB.
    let mut nii = std::fs::read(fixtures().join("nifti/n1_uint8.nii")).unwrap();
    nii.resize(50 << 20, 0);
    std::fs::write(dir.path().join("bomb.nii.gz"), gzip(&nii)).unwrap();
    render_fails(&mdwt, "bomb.nii.gz", &["compression bomb"]);
    // A VTK block whose header says 60 bytes but which inflates to 50 MB.
    let f = bad_copy(
        dir.path(),
        "vtk/appended_zlib_uint32.vti",
        "bomb.vti",
        |b| {
            use std::io::Write;
            let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
            z.write_all(&vec![0u8; 50 << 20]).unwrap();
            let bomb = z.finish().unwrap();
            // [nb, bs, lbs, cs] of the first array: uint8, 60 bytes in one block.
            let at = appended_start(b);
            assert_eq!(&b[at..at + 12], &[1, 0, 0, 0, 64, 0, 0, 0, 60, 0, 0, 0]);
            let cs = u32::from_le_bytes(b[at + 12..at + 16].try_into().unwrap()) as usize;
            b[at + 12..at + 16].copy_from_slice(&(bomb.len() as u32).to_le_bytes());
            b.splice(at + 16..at + 16 + cs, bomb);
        },
    );
    render_fails(&mdwt, &f, &["compression bomb"]);
}

#[test]
fn detached_data_outside_the_header_folder_is_refused() {
    let (dir, mdwt) = setup();
    let sub = dir.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    std::fs::copy(
        fixtures().join("nrrd/detached_raw.raw"),
        dir.path().join("secret.raw"),
    )
    .unwrap();
    let text = std::fs::read_to_string(fixtures().join("nrrd/detached_raw.nhdr")).unwrap();
    for (name, data) in [
        ("up.nhdr", "../secret.raw"),
        ("abs.nhdr", dir.path().join("secret.raw").to_str().unwrap()),
    ] {
        std::fs::write(
            sub.join(name),
            text.replace("data file: detached_raw.raw", &format!("data file: {data}")),
        )
        .unwrap();
        render_fails(
            &mdwt,
            &format!("sub/{name}"),
            &["outside the header's folder"],
        );
    }
    // A symbolic link inside the folder that leads out of it.
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(dir.path().join("secret.raw"), sub.join("link.raw")).unwrap();
        std::fs::write(
            sub.join("link.nhdr"),
            text.replace("data file: detached_raw.raw", "data file: link.raw"),
        )
        .unwrap();
        render_fails(&mdwt, "sub/link.nhdr", &["outside the header's folder"]);
    }
}

/// A NIfTI file as an `MDWT_volume` channel: the node places the file's own frame, so
/// under an identity node the scene renders exactly what `mdwt render FILE` renders
/// (the file's sform is kept, not dropped).
#[test]
fn a_gltf_node_places_a_nifti_in_its_own_frame() {
    let (_dir, mdwt) = setup();
    let nii = fixtures().join("brain/t1.nii.gz");
    let local = mdwt.dir().join("t1.nii.gz");
    std::fs::copy(&nii, &local).unwrap();
    let tf = std::fs::read_to_string(brain_tf()).unwrap();
    let scene = format!(
        r#"{{ "asset": {{ "version": "2.0" }}, "extensionsUsed": ["MDWT_volume"],
             "scene": 0, "scenes": [{{ "nodes": [0] }}],
             "nodes": [{{ "extensions": {{ "MDWT_volume": {{
                 "channels": [{{ "uri": "t1.nii.gz", "transfer_function": {tf} }}] }} }} }}] }}"#
    );
    std::fs::write(mdwt.dir().join("scene.gltf"), scene).unwrap();
    // A fixed camera on the MNI-placed brain (centre (0.5, −17.5, 22.5) mm): a volume
    // left at the raw box's place would be out of this view.
    let camera = "300,-17.5,22.5,0.5,-17.5,22.5,0,0,1,40";
    let direct = render_exr(&mdwt, &["t1.nii.gz", "--camera", camera], "direct.exr");
    let mut args = vec![
        "render",
        "scene.gltf",
        "-o",
        "scene.exr",
        "--quiet",
        "--camera",
        camera,
    ];
    args.extend_from_slice(&VIEW);
    mdwt.run(&args).assert_success();
    let via_scene = std::fs::read(mdwt.dir().join("scene.exr")).unwrap();
    assert!(
        via_scene == direct,
        "the glTF node dropped the file's placement"
    );
}
