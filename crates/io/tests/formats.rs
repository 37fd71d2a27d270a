//! The volume readers on files written by each format's reference implementation
//! (nibabel, pynrrd, VTK, tifffile; `scripts/make_format_fixtures.py`): every fixture
//! loads to exactly the voxels the script wrote, in the type it promises, with the
//! voxel centres where the writing library puts them.

use glam::Vec3;
use mdwt_io::raw::RawOptions;
use mdwt_io::volume_file::{FileChannel, VolumeFile, load_volume_file, type_text};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/formats")
}

fn expected() -> Value {
    let text = std::fs::read_to_string(data_dir().join("expected.json")).expect("expected.json");
    serde_json::from_str(&text).expect("expected.json parses")
}

fn expected_value(v: &Value) -> f64 {
    match v {
        Value::Null => f64::NAN,
        Value::String(s) if s == "inf" => f64::INFINITY,
        Value::String(s) if s == "-inf" => f64::NEG_INFINITY,
        v => v.as_f64().expect("a number"),
    }
}

fn same(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= 1e-6 * b.abs().max(1e-30)
}

/// Checks one channel against its expected entry.
fn check_channel(file: &str, c: &FileChannel, e: &Value) {
    let ty = e["type"].as_str().unwrap();
    assert_eq!(
        c.channel.data().scalar_type().name(),
        ty,
        "{file}: `{}` type ({})",
        c.array,
        type_text(c)
    );
    let name = e["name"].as_str().unwrap();
    if !name.is_empty() {
        assert_eq!(c.array, name, "{file}");
    }
    let data = c.channel.data();
    if let Some(values) = e["values"].as_array() {
        assert_eq!(data.len(), values.len(), "{file}: `{}` length", c.array);
        for (i, v) in values.iter().enumerate() {
            let want = expected_value(v);
            let got = data.get(i);
            assert!(
                same(got, want),
                "{file}: `{}` voxel {i} is {got}, expected {want}",
                c.array
            );
        }
    }
    if let Some(raw) = e["raw"].as_str() {
        let bytes = std::fs::read(data_dir().join("brain").join(raw)).expect("brain raw");
        let (dx, dy) = (99usize, 117usize);
        let z0 = e["z_range"][0].as_u64().unwrap_or(0) as usize;
        let want = &bytes[z0 * dx * dy..z0 * dx * dy + data.len()];
        let got: Vec<u8> = (0..data.len()).map(|i| data.get(i) as u8).collect();
        assert!(
            got == want,
            "{file}: the brain's voxels differ from the raw file"
        );
    }
}

fn check_points(file: &str, c: &FileChannel, points: &Value) {
    let t = c.placement.local_to_world();
    let s = c.placement.spacing;
    for p in points.as_array().unwrap() {
        let n = Vec3::from_slice(
            &p[0]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap() as f32)
                .collect::<Vec<_>>(),
        );
        let w = Vec3::from_slice(
            &p[1]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap() as f32)
                .collect::<Vec<_>>(),
        );
        let got = t.transform_point3((n + 0.5) * s);
        assert!(
            (got - w).length() <= 1e-4 * w.length().max(1.0),
            "{file}: voxel {n} centre at {got}, the writer says {w}"
        );
    }
}

fn load(file: &str) -> VolumeFile {
    load_volume_file(&data_dir().join(file), &RawOptions::default())
        .unwrap_or_else(|e| panic!("{file}: {e}"))
}

#[test]
fn every_fixture_loads_to_the_values_and_places_its_writer_gave() {
    let all = expected();
    let fixtures = all["fixtures"].as_array().unwrap();
    assert!(fixtures.len() > 60, "{} fixtures", fixtures.len());
    for f in fixtures {
        let file = f["file"].as_str().unwrap();
        let v = load(file);
        assert_eq!(v.format.name(), f["format"].as_str().unwrap(), "{file}");
        let dims: Vec<u32> = f["dims"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d.as_u64().unwrap() as u32)
            .collect();
        let main: Vec<&FileChannel> = v
            .channels
            .iter()
            .filter(|c| c.channel.dims().to_array() == dims[..])
            .collect();
        let want = f["channels"].as_array().unwrap();
        assert_eq!(
            main.len(),
            want.len(),
            "{file}: channels {:?}",
            v.channels.iter().map(|c| &c.array).collect::<Vec<_>>()
        );
        for (c, e) in main.iter().zip(want) {
            check_channel(file, c, e);
            check_points(file, c, &f["points"]);
        }
        if let Some(units) = f["units"].as_str() {
            assert_eq!(v.units.as_deref(), Some(units), "{file}");
        }
        if let Some(in_file) = f["spacing_in_file"].as_bool() {
            assert_eq!(main[0].placement.spacing_in_file, in_file, "{file}");
        }
        if let Some(cell) = f.get("cell") {
            let cd: Vec<u32> = cell["dims"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| d.as_u64().unwrap() as u32)
                .collect();
            let cells: Vec<&FileChannel> = v
                .channels
                .iter()
                .filter(|c| c.channel.dims().to_array() == cd[..])
                .collect();
            let want = cell["channels"].as_array().unwrap();
            assert_eq!(cells.len(), want.len(), "{file}: cell channels");
            for (c, e) in cells.iter().zip(want) {
                check_channel(file, c, e);
                check_points(file, c, &cell["points"]);
            }
        }
    }
}

/// Every small fixture cut short at many lengths and with bytes flipped across its
/// header: loading may fail, but never panics or hangs.
#[test]
fn damaged_fixtures_are_errors_not_panics() {
    let all = expected();
    let dir = tempfile::tempdir().unwrap();
    let mut loads = 0;
    for f in all["fixtures"].as_array().unwrap() {
        let file = f["file"].as_str().unwrap();
        if file.starts_with("brain/") || file.ends_with(".nhdr") {
            continue;
        }
        let bytes = std::fs::read(data_dir().join(file)).unwrap();
        let name = Path::new(file).file_name().unwrap();
        let path = dir.path().join(name);
        let n = bytes.len();
        let mut variants: Vec<Vec<u8>> = (1..10).map(|k| bytes[..n * k / 10].to_vec()).collect();
        // A deterministic spread of flipped bytes over the first 600 bytes (the header).
        for k in 0..12usize {
            let mut b = bytes.clone();
            let at = (k * 7919) % n.min(600);
            b[at] ^= [0xff, 0x01, 0x80, 0x20][k % 4];
            variants.push(b);
        }
        for v in variants {
            std::fs::write(&path, &v).unwrap();
            let _ = load_volume_file(&path, &RawOptions::default());
            loads += 1;
        }
    }
    assert!(loads > 1000, "{loads}");
}
