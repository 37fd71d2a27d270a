//! What the end-to-end tests share: the program under test in a fresh directory, the
//! small input files they write and the images they read back.

use crate::program::Mdwt;
use glam::UVec3;
use mdwt_core::{Image, ScalarType};
use mdwt_test_support::fixtures::{raw_name, temp_dir, write_raw_file};
use std::path::Path;

/// The program under test: the `mdwt` binary of this package.
pub const BIN: &str = env!("CARGO_BIN_EXE_mdwt");

/// A fresh temporary directory and the program, run inside it.
pub fn setup() -> (tempfile::TempDir, Mdwt) {
    let dir = temp_dir();
    let mdwt = Mdwt::new(BIN, dir.path());
    (dir, mdwt)
}

/// Writes `bytes` as a raw file named by its layout (`<stem>_<X>x<Y>x<Z>_<type>.raw`)
/// and returns that file name, relative to `dir`.
pub fn write_named_raw(
    dir: &Path,
    stem: &str,
    dims: [u32; 3],
    ty: ScalarType,
    bytes: &[u8],
) -> String {
    let name = raw_name(stem, UVec3::from_array(dims), ty);
    write_raw_file(dir, &name, bytes);
    name
}

/// Writes `text` to `dir/name` and returns `name`.
pub fn write_text(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).unwrap();
    }
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
    name.to_string()
}

/// `n` float32 values rising smoothly from 0 to 1 with a bump in the middle, so that a
/// ramp TF gives a visible, non-uniform medium.
pub fn smooth_values(dims: [u32; 3]) -> Vec<f32> {
    let [x, y, z] = dims;
    let mut v = Vec::with_capacity((x * y * z) as usize);
    for k in 0..z {
        for j in 0..y {
            for i in 0..x {
                let p = |a: u32, n: u32| (a as f32 + 0.5) / n as f32 - 0.5;
                let r2 = p(i, x).powi(2) + p(j, y).powi(2) + p(k, z).powi(2);
                v.push((-r2 * 8.0).exp());
            }
        }
    }
    v
}

/// A native TF file: constant `rgb` colour, opacity ramp from 0 to `alpha` over
/// `domain`.
pub fn write_tf(dir: &Path, name: &str, domain: [f64; 2], rgb: [f32; 3], alpha: f32) -> String {
    let [r, g, b] = rgb;
    write_text(
        dir,
        name,
        &format!(
            r#"{{ "domain": [{}, {}], "color": [[0, {r}, {g}, {b}]], "opacity": [[0, 0], [1, {alpha}]] }}"#,
            domain[0], domain[1]
        ),
    )
}

/// Reads back a PNG the program wrote.
pub fn read_png(path: &Path) -> Image {
    mdwt_io::read_png(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}
