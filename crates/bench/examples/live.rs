//! What a live host pays on a `Renderer` (issue 11's figures): a camera move, a TF
//! change, reading the pixels, and a progressive pass of one sample per pixel against
//! the per-sample time of one long pass.
//!
//! ```sh
//! cargo run --release -p mdwt-bench --example live -- [VOLUME_DIR] [REPEATS]
//! ```
//!
//! `VOLUME_DIR` defaults to `examples/brain` (a `volume.json` directory), rendered at
//! 512², 1dda, from the camera BENCHMARKS.md uses for the brain. Each figure is the best
//! of `REPEATS` (default 3) rounds, the rounds interleaved so that a noisy machine
//! affects both sides of a ratio alike.

use mdwt_core::glam::Vec3;
use mdwt_core::{Camera, Scene, TransferFunction};
use mdwt_integrator::{Method, RenderSettings, Renderer};
use std::error::Error;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// Samples per pixel of the long pass, and the number of one-sample passes.
const LONG: u32 = 64;

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().unwrap_or_else(|| "examples/brain".into()));
    let repeats: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(3);

    let loaded = mdwt_io::manifest::load_volume_path(&dir)?;
    let tfs = loaded
        .transfer_functions
        .into_iter()
        .map(|tf| tf.ok_or("every channel of the volume needs a TF"))
        .collect::<Result<Vec<TransferFunction>, _>>()?;
    let mut scene = Scene::from_volume(Arc::new(loaded.volume), tfs.clone());
    let target = Vec3::new(99.0, 117.0, 95.0);
    let camera = |eye: Vec3| Camera::look_at(eye, target, Vec3::Z, 30.0);
    scene.camera = Some(camera(Vec3::new(-260.0, 300.0, 230.0)));
    let settings = RenderSettings {
        width: 512,
        height: 512,
        spp: LONG,
        method: Method::OneDda,
        ..Default::default()
    };
    let start = Instant::now();
    let mut renderer = Renderer::new(&scene, settings)?;
    println!(
        "Renderer::new: {:.1} ms",
        start.elapsed().as_secs_f64() * 1e3
    );

    let mut pixels = vec![0.0f32; 512 * 512 * 4];
    let mut display = vec![0u32; 512 * 512];
    let mut best = Best::default();
    for _ in 0..repeats {
        // One long pass: the per-sample time a still render gets.
        renderer.reset();
        let t = Instant::now();
        renderer.render_pass(LONG);
        best.long_per_spp = best
            .long_per_spp
            .min(t.elapsed().as_secs_f64() / LONG as f64);

        // The same samples as passes of one, as a viewer takes them.
        renderer.reset();
        let t = Instant::now();
        for _ in 0..LONG {
            renderer.render_pass(1);
        }
        best.pass_of_one = best
            .pass_of_one
            .min(t.elapsed().as_secs_f64() / LONG as f64);

        // Reading the accumulation after a pass, as f32 and as display pixels.
        let t = Instant::now();
        renderer.image_into(&mut pixels)?;
        best.image_into = best.image_into.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        renderer.display_into(&mut display, &mut pixels)?;
        best.display_into = best.display_into.min(t.elapsed().as_secs_f64());

        // Camera moves: no rebuild, only the accumulation restarts.
        let t = Instant::now();
        for k in 0..100 {
            let a = k as f32 * 0.01;
            renderer.set_camera(camera(Vec3::new(-260.0 + a, 300.0, 230.0)))?;
        }
        best.camera = best.camera.min(t.elapsed().as_secs_f64() / 100.0);

        // A TF change: the majorants of that instance are recomputed from the ranges.
        let mut tf = tfs[0].clone();
        tf.opacity_scale *= 0.5;
        let t = Instant::now();
        renderer.set_transfer_function(0, 0, tf)?;
        best.tf = best.tf.min(t.elapsed().as_secs_f64());
        renderer.set_transfer_function(0, 0, tfs[0].clone())?;
    }
    println!("best of {repeats}, 512², 1dda, {} channels:", tfs.len());
    println!(
        "  per spp, one pass of {LONG}: {:.2} ms",
        best.long_per_spp * 1e3
    );
    println!(
        "  per spp, {LONG} passes of 1: {:.2} ms ({:.3}x)",
        best.pass_of_one * 1e3,
        best.pass_of_one / best.long_per_spp
    );
    println!("  set_camera: {:.2} µs", best.camera * 1e6);
    println!("  set_transfer_function: {:.1} µs", best.tf * 1e6);
    println!("  image_into: {:.2} ms", best.image_into * 1e3);
    println!("  display_into: {:.2} ms", best.display_into * 1e3);
    Ok(())
}

/// The fastest time seen of each figure, in seconds.
struct Best {
    long_per_spp: f64,
    pass_of_one: f64,
    image_into: f64,
    display_into: f64,
    camera: f64,
    tf: f64,
}

impl Default for Best {
    fn default() -> Self {
        Best {
            long_per_spp: f64::INFINITY,
            pass_of_one: f64::INFINITY,
            image_into: f64::INFINITY,
            display_into: f64::INFINITY,
            camera: f64::INFINITY,
            tf: f64::INFINITY,
        }
    }
}
