//! The built-in demo scene: a procedural three-channel volume, so that the first
//! command a new user types makes a picture (SPEC section 7).
//!
//! Channel 0 is a banded spherical shell (warm colours), channel 1 a handful of
//! Gaussian blobs (blue), channel 2 a helical tube (green). The helix pierces the shell
//! and two blobs straddle it, so channels overlap and density blending shows.

use crate::camera::Camera;
use crate::scene::Scene;
use crate::tf::TransferFunction;
use crate::volume::{Channel, Volume, VoxelData};
use glam::{UVec3, Vec3};
use std::f32::consts::TAU;
use std::sync::Arc;

/// Edge length of the demo grid in voxels.
pub const DEMO_SIZE: u32 = 64;

const BLOBS: [([f32; 3], f32); 6] = [
    ([0.0, 0.0, 0.0], 0.28),
    ([0.45, 0.35, 0.1], 0.12),
    ([-0.5, -0.2, 0.3], 0.15),
    ([0.1, -0.55, -0.35], 0.13),
    ([-0.25, 0.5, -0.45], 0.11),
    ([0.62, -0.1, -0.3], 0.1),
];

fn shell(p: Vec3) -> f32 {
    // Latitude bands on a sphere: the gaps between them show what lies inside.
    let r = p.length();
    let latitude = (p.z / r.max(1e-6)).asin();
    let bands = (0.5 + 0.5 * (9.0 * latitude).cos()).powi(2);
    (-((r - 0.72) / 0.06).powi(2)).exp() * bands
}

fn blobs(p: Vec3) -> f32 {
    BLOBS
        .iter()
        .map(|&(c, s)| (-(p - Vec3::from_array(c)).length_squared() / (2.0 * s * s)).exp())
        .sum::<f32>()
        .min(1.0)
}

fn helix(p: Vec3) -> f32 {
    // Distance to the helix (0.38 cos 2πz·1.5, 0.38 sin 2πz·1.5, z), sampled densely.
    let mut d2 = f32::INFINITY;
    for i in 0..=256 {
        let z = -0.95 + 1.9 * i as f32 / 256.0;
        let a = 1.5 * TAU * z;
        let c = Vec3::new(0.38 * a.cos(), 0.38 * a.sin(), z);
        d2 = d2.min((p - c).length_squared());
    }
    (-d2 / (2.0 * 0.055 * 0.055)).exp()
}

/// The demo volume: `DEMO_SIZE³` voxels of `float32`, values in `[0, 1]`.
pub fn demo_volume() -> Volume {
    let n = DEMO_SIZE;
    let dims = UVec3::splat(n);
    type Field = fn(Vec3) -> f32;
    let fields: [(&str, Field); 3] = [("shell", shell), ("blobs", blobs), ("helix", helix)];
    let channels = fields
        .iter()
        .map(|&(name, f)| {
            let mut v = Vec::with_capacity((n * n * n) as usize);
            for k in 0..n {
                for j in 0..n {
                    for i in 0..n {
                        let p = (UVec3::new(i, j, k).as_vec3() + 0.5) / n as f32 * 2.0 - 1.0;
                        v.push(f(p));
                    }
                }
            }
            Arc::new(Channel::new(name, dims, VoxelData::from(v)).expect("demo grid"))
        })
        .collect();
    Volume::new(dims, Vec3::ONE, channels).expect("demo volume")
}

/// Transfer functions of the demo channels: warm shell, blue blobs, green helix.
pub fn demo_transfer_functions() -> Vec<TransferFunction> {
    let ramp = |lo: f32, a: f32| vec![[0.0, 0.0], [lo, 0.0], [1.0, a]];
    vec![
        TransferFunction::new(
            vec![[0.0, 0.6, 0.05, 0.02], [1.0, 1.0, 0.75, 0.2]],
            ramp(0.25, 0.6),
        )
        .with_domain(0.0, 1.0),
        TransferFunction::new(
            vec![[0.0, 0.05, 0.15, 0.6], [1.0, 0.35, 0.75, 1.0]],
            ramp(0.3, 0.35),
        )
        .with_domain(0.0, 1.0),
        TransferFunction::new(
            vec![[0.0, 0.05, 0.45, 0.1], [1.0, 0.55, 1.0, 0.45]],
            ramp(0.25, 0.8),
        )
        .with_domain(0.0, 1.0),
    ]
}

/// The demo scene, with an oblique camera that shows all three channels.
pub fn demo_scene() -> Scene {
    let volume = Arc::new(demo_volume());
    let bounds = volume.bounds();
    let mut scene = Scene::from_volume(volume, demo_transfer_functions());
    // Close enough that the shell fills most of a square image.
    let view = Vec3::new(0.55, 0.45, 1.0).normalize();
    let c = bounds.center();
    let eye = c + view * 2.1 * bounds.extent().x;
    scene.camera = Some(Camera::look_at(eye, c, Vec3::Y, 30.0));
    scene
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demo_channels_have_structure_and_overlap() {
        let v = demo_volume();
        assert_eq!(v.num_channels(), 3);
        let mut overlap = 0;
        for idx in 0..(DEMO_SIZE.pow(3) as usize) {
            let vals: Vec<f64> = v.channels().iter().map(|c| c.data().get(idx)).collect();
            if vals.iter().filter(|&&x| x > 0.4).count() >= 2 {
                overlap += 1;
            }
        }
        for c in v.channels() {
            let r = c.range().unwrap();
            assert!(r.min < 0.05 && r.max > 0.9, "{}: {:?}", c.name(), r);
        }
        assert!(overlap > 50, "{overlap}");
    }
}
