//! Embedding mdwt in a host program: build a two-channel volume in memory, create one
//! `Renderer`, then drive it as a live host would (an interactive viewer, a notebook
//! widget): move the camera, render progressive passes, read the pixels into the host's
//! own buffer, change a transfer function, with no `Renderer::new` in the loop. Run with
//! `cargo run --release -p mdwt-integrator --example embed`.

use mdwt_core::glam::{UVec3, Vec3};
use mdwt_core::{Camera, Channel, Scene, TransferFunction, Volume, VoxelData};
use mdwt_integrator::{Method, RenderSettings, Renderer};
use std::sync::Arc;
use std::time::Instant;

fn main() {
    // Two fields on a 48³ grid: a sphere and a slab that cuts through it.
    let n = 48u32;
    let dims = UVec3::splat(n);
    let field = |f: &dyn Fn(Vec3) -> f32| -> Arc<Channel> {
        let mut v = Vec::with_capacity((n * n * n) as usize);
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    v.push(f((UVec3::new(i, j, k).as_vec3() + 0.5) / n as f32 - 0.5));
                }
            }
        }
        Arc::new(Channel::new("field", dims, VoxelData::F32(v.into())).expect("grid matches dims"))
    };
    let sphere = field(&|p| (1.0 - p.length() / 0.4).max(0.0));
    let slab = field(&|p| (1.0 - (p.x + 0.3 * p.y).abs() / 0.08).max(0.0));
    let volume = Arc::new(Volume::new(dims, Vec3::ONE, vec![sphere, slab]).expect("valid volume"));

    // One TF per channel: colour and opacity over the channel's value range.
    let red = TransferFunction::new(
        vec![[0.0, 0.8, 0.1, 0.1], [1.0, 1.0, 0.8, 0.3]],
        vec![[0.0, 0.0], [1.0, 0.3]],
    );
    let blue = TransferFunction::new(vec![[0.0, 0.1, 0.3, 1.0]], vec![[0.0, 0.0], [1.0, 0.5]]);
    let mut scene = Scene::from_volume(volume.clone(), vec![red, blue]);
    let c = volume.bounds().center();
    scene.camera = Some(Camera::look_at(
        c + Vec3::new(40.0, 30.0, 90.0),
        c,
        Vec3::Y,
        35.0,
    ));

    let settings = RenderSettings {
        width: 160,
        height: 120,
        spp: 32,
        method: Method::OneDda,
        ..Default::default()
    };
    // Built once: the acceleration structures live as long as the renderer.
    let mut renderer = Renderer::new(&scene, settings).expect("scene and settings are valid");
    let mut pixels = vec![0.0f32; 160 * 120 * 4];

    // A live host loop: each frame moves the camera a little (no rebuild), renders a
    // few passes and reads the pixels into the host's own buffer (no allocation).
    for frame in 0..4 {
        let angle = frame as f32 * 0.3;
        let eye = c + Vec3::new(100.0 * angle.sin(), 30.0, 100.0 * angle.cos());
        let start = Instant::now();
        renderer
            .set_camera(Camera::look_at(eye, c, Vec3::Y, 35.0))
            .expect("a valid camera");
        let moved = start.elapsed();
        while renderer.samples_done() < 8 {
            renderer.render_pass(2);
            renderer
                .image_into(&mut pixels)
                .expect("buffer of the image size");
            // ...a host would hand `pixels` to its display here.
        }
        let covered = pixels.chunks_exact(4).filter(|p| p[3] > 0.5).count();
        println!(
            "frame {frame}: camera move {:.1} µs, {} spp, {covered} of {} pixels mostly opaque",
            moved.as_secs_f64() * 1e6,
            renderer.samples_done(),
            pixels.len() / 4
        );
    }

    // A TF change recomputes that instance's majorants from the cached ranges.
    let green = TransferFunction::new(vec![[0.0, 0.1, 0.9, 0.2]], vec![[0.0, 0.0], [1.0, 0.8]]);
    let start = Instant::now();
    renderer
        .set_transfer_function(0, 0, green)
        .expect("a valid TF");
    println!(
        "TF change: {:.1} µs (majorants only)",
        start.elapsed().as_secs_f64() * 1e6
    );
    renderer.render();
    renderer
        .image_into(&mut pixels)
        .expect("buffer of the image size");
    let centre = (60 * 160 + 80) * 4;
    let [r, g, b, a] = [0, 1, 2, 3].map(|k| pixels[centre + k]);
    println!("centre pixel after the TF change: rgba = ({r:.3}, {g:.3}, {b:.3}, {a:.3})");
    let s = renderer.stats();
    println!(
        "{} spp in {:.3} s, {} density samples, {} null collisions, {} bytes of acceleration data",
        s.spp, s.render_seconds, s.density_samples, s.null_collisions, s.accel_bytes
    );
}
