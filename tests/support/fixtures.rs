//! Fixture builders: small volumes, transfer functions, scenes and raw files.
//!
//! Fixture transfer functions put their control points at multiples of `1/1024` in `x`
//! (here only 0 and 1), because the renderer bakes TF tables with
//! [`mdwt_core::tf::TABLE_INTERVALS`]` = 1024` intervals and reproduces such points
//! exactly: then the baked table and the exact definition the reference uses agree up
//! to `f32` rounding, and a test tolerance never has to absorb table error.

use glam::{Affine3A, UVec3, Vec3};
use mdwt_core::{
    Channel, Rng, ScalarType, Scene, TransferFunction, Volume, VolumeInstance, VoxelData,
};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A single-channel `float32` volume whose every voxel holds `value`.
pub fn homogeneous_volume(dims: UVec3, spacing: Vec3, value: f32) -> Volume {
    let n = (dims.x * dims.y * dims.z) as usize;
    let channel = Channel::new("homogeneous", dims, VoxelData::F32(vec![value; n].into()))
        .expect("homogeneous fixture channel");
    Volume::new(dims, spacing, vec![Arc::new(channel)]).expect("homogeneous fixture volume")
}

/// A volume of unit spacing with `channels` smooth-ish random `float32` fields, each
/// rescaled to span exactly `[0, 1]` (so its default TF domain is `[0, 1]`, as the
/// fixture TFs' explicit one).
///
/// Each field is a sum of a few random Gaussian blobs plus a little white noise: smooth
/// enough that a ray sees structure at several scales, noisy enough that trilinear
/// interpolation and macrocell bounds are exercised voxel by voxel. Deterministic in
/// `seed`; channels use different random streams.
pub fn random_volume(dims: UVec3, channels: usize, seed: u64) -> Volume {
    let chans = (0..channels)
        .map(|c| {
            let values = random_field(dims, &mut Rng::new(seed, c as u64 + 1));
            let ch = Channel::new(format!("random{c}"), dims, VoxelData::F32(values.into()))
                .expect("random fixture channel");
            Arc::new(ch)
        })
        .collect();
    Volume::new(dims, Vec3::ONE, chans).expect("random fixture volume")
}

fn random_field(dims: UVec3, rng: &mut Rng) -> Vec<f32> {
    const BLOBS: usize = 4;
    const NOISE: f32 = 0.05;
    let size = dims.as_vec3();
    let scale = size.max_element();
    let blobs: Vec<(Vec3, f32, f32)> = (0..BLOBS)
        .map(|_| {
            let centre = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * size;
            let width = (0.12 + 0.25 * rng.next_f32()) * scale;
            let amplitude = 0.3 + 0.7 * rng.next_f32();
            (centre, 1.0 / (2.0 * width * width), amplitude)
        })
        .collect();
    let mut values = Vec::with_capacity((dims.x * dims.y * dims.z) as usize);
    for k in 0..dims.z {
        for j in 0..dims.y {
            for i in 0..dims.x {
                let p = Vec3::new(i as f32, j as f32, k as f32) + 0.5;
                let smooth: f32 = blobs
                    .iter()
                    .map(|&(c, inv, a)| a * (-(p - c).length_squared() * inv).exp())
                    .sum();
                values.push(smooth + NOISE * rng.next_f32());
            }
        }
    }
    let (lo, hi) = values
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if hi > lo {
        // `(v − lo) / (hi − lo)` is exactly 0 at the minimum and exactly 1 at the
        // maximum in IEEE arithmetic, so the range really is [0, 1].
        for v in &mut values {
            *v = (*v - lo) / (hi - lo);
        }
    } else {
        values.fill(0.5);
    }
    values
}

fn checked(tf: TransferFunction) -> TransferFunction {
    // A bad fixture should fail where it is built, not as a wrong image later.
    tf.validate().expect("fixture transfer function is valid");
    tf
}

/// Constant colour, opacity ramp `[[0, 0], [1, alpha]]`, domain `[0, 1]`: `α(f) =
/// alpha · clamp(f, 0, 1)`.
pub fn linear_tf(color: [f32; 3], alpha: f32) -> TransferFunction {
    let [r, g, b] = color;
    checked(
        TransferFunction::new(vec![[0.0, r, g, b]], vec![[0.0, 0.0], [1.0, alpha]])
            .with_domain(0.0, 1.0),
    )
}

/// Constant colour and constant opacity `alpha` (whatever the value), domain `[0, 1]`.
pub fn constant_tf(color: [f32; 3], alpha: f32) -> TransferFunction {
    let [r, g, b] = color;
    checked(TransferFunction::new(vec![[0.0, r, g, b]], vec![[0.0, alpha]]).with_domain(0.0, 1.0))
}

/// Colour ramp from `c0` at `x = 0` to `c1` at `x = 1`, opacity ramp `[[0, 0], [1,
/// alpha]]`, domain `[0, 1]`: for tests where the colour must vary along a ray.
pub fn ramp_tf(c0: [f32; 3], c1: [f32; 3], alpha: f32) -> TransferFunction {
    checked(
        TransferFunction::new(
            vec![[0.0, c0[0], c0[1], c0[2]], [1.0, c1[0], c1[1], c1[2]]],
            vec![[0.0, 0.0], [1.0, alpha]],
        )
        .with_domain(0.0, 1.0),
    )
}

/// A scene of one instance of `volume` placed by `transform`.
pub fn scene_with(
    volume: Volume,
    transfer_functions: Vec<TransferFunction>,
    transform: Affine3A,
) -> Scene {
    Scene {
        instances: vec![instance(Arc::new(volume), transfer_functions, transform)],
        ..Default::default()
    }
}

/// A volume instance placed by `transform`, with the render settings' macrocell size.
pub fn instance(
    volume: Arc<Volume>,
    transfer_functions: Vec<TransferFunction>,
    transform: Affine3A,
) -> VolumeInstance {
    assert_eq!(
        volume.num_channels(),
        transfer_functions.len(),
        "one transfer function per channel"
    );
    VolumeInstance {
        transform,
        ..VolumeInstance::new(volume, transfer_functions)
    }
}

/// A fresh temporary directory, removed when the guard drops.
pub fn temp_dir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("mdwt-test-")
        .tempdir()
        .expect("create a temporary directory")
}

/// Writes `bytes` to `dir/name` and returns the path.
pub fn write_raw_file(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
    path
}

/// The SPEC section 1 raw file name that carries its layout:
/// `<stem>_<X>x<Y>x<Z>_<type>.raw`.
pub fn raw_name(stem: &str, dims: UVec3, ty: ScalarType) -> String {
    format!("{stem}_{}x{}x{}_{}.raw", dims.x, dims.y, dims.z, ty.name())
}

/// Raw `float32` file contents (little-endian, no header) of `values`.
pub fn raw_bytes_f32(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Raw `uint8` file contents of `values`.
pub fn raw_bytes_u8(values: &[u8]) -> Vec<u8> {
    values.to_vec()
}

/// The `float32` values of channel `c` of a fixture volume; panics for other types.
pub fn f32_values(volume: &Volume, c: usize) -> Vec<f32> {
    match volume.channels()[c].data() {
        VoxelData::F32(v) => v.to_vec(),
        other => panic!("fixture channel is {:?}", other.scalar_type()),
    }
}

/// A volume of `float32` `channels` (x fastest, named `c0`, `c1`, …) on `dims` with
/// `spacing`.
pub fn f32_volume(dims: UVec3, spacing: Vec3, channels: Vec<Vec<f32>>) -> Volume {
    let chans = channels
        .into_iter()
        .enumerate()
        .map(|(c, v)| {
            Arc::new(
                Channel::new(format!("c{c}"), dims, VoxelData::F32(v.into())).expect("channel"),
            )
        })
        .collect();
    Volume::new(dims, spacing, chans).expect("test volume")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_volume_is_deterministic_and_spans_the_unit_interval() {
        let a = random_volume(UVec3::new(9, 7, 5), 2, 42);
        let b = random_volume(UVec3::new(9, 7, 5), 2, 42);
        let c = random_volume(UVec3::new(9, 7, 5), 2, 43);
        for ch in 0..2 {
            assert_eq!(a.channels()[ch].data(), b.channels()[ch].data());
            assert_ne!(a.channels()[ch].data(), c.channels()[ch].data());
            let r = a.channels()[ch].range().unwrap();
            assert_eq!((r.min, r.max), (0.0, 1.0));
        }
        assert_ne!(a.channels()[0].data(), a.channels()[1].data());
    }

    #[test]
    fn transfer_functions_mean_what_they_say() {
        let l = linear_tf([0.1, 0.2, 0.3], 0.5);
        assert_eq!(l.opacity_at(0.0), 0.0);
        assert_eq!(l.opacity_at(1.0), 0.5);
        assert_eq!(
            l.color_at(0.7),
            [0.1f32 as f64, 0.2f32 as f64, 0.3f32 as f64]
        );
        let c = constant_tf([1.0, 0.0, 0.0], 0.25);
        assert_eq!(c.opacity_at(0.0), 0.25);
        assert_eq!(c.opacity_at(1.0), 0.25);
        let r = ramp_tf([0.0; 3], [1.0; 3], 1.0);
        assert_eq!(r.color_at(0.5), [0.5; 3]);
    }

    #[test]
    fn raw_files_are_little_endian_and_named_by_layout() {
        assert_eq!(
            raw_bytes_f32(&[1.0, -2.0]),
            vec![0, 0, 0x80, 0x3f, 0, 0, 0, 0xc0]
        );
        assert_eq!(raw_bytes_u8(&[7, 9]), vec![7, 9]);
        assert_eq!(
            raw_name("baryon", UVec3::new(4, 5, 6), ScalarType::F32),
            "baryon_4x5x6_float32.raw"
        );
        let v = f32_volume(
            UVec3::new(2, 1, 1),
            Vec3::ONE,
            vec![vec![1.0, 2.0], vec![3.0, 4.0]],
        );
        assert_eq!(f32_values(&v, 1), vec![3.0, 4.0]);
        assert_eq!(v.channels()[0].name(), "c0");
        let dir = temp_dir();
        let p = write_raw_file(dir.path(), "x.raw", &[1, 2, 3]);
        assert_eq!(std::fs::read(p).unwrap(), vec![1, 2, 3]);
    }
}
