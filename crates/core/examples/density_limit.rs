//! The raw cost of one density evaluation: a trilinear fetch of one channel
//! ([`Channel::sample`]) followed by its transfer-function lookup ([`BakedTf::sigma`]),
//! exactly what a tracker pays at each tentative collision. It is the floor under
//! every Woodcock method: a workload can do at most 1 / (this time) density
//! evaluations per second per thread, and the share of render time spent elsewhere is
//! traversal and bookkeeping.
//!
//! ```sh
//! cargo run --release -p mdwt-core --example density_limit            # all cases
//! cargo run --release -p mdwt-core --example density_limit -- --quick # fewer repeats
//! cargo run --release -p mdwt-core --example density_limit -- --hugepages --sizes 512
//! ```
//!
//! For uint8 and float32 channels, small (32³: 32 KiB / 128 KiB, cache-resident) and
//! large (512³: 128 MiB / 512 MiB, far beyond the caches), it times four access
//! patterns per thread:
//!
//! - `random`: independent uniformly random points in the box (throughput; the CPU
//!   overlaps several evaluations, as it can overlap independent rays);
//! - `random-dep`: the same, but each point depends on the previous result (latency;
//!   a single Woodcock chain, where the next position waits for the null test);
//! - `ray`: points marching along random rays with exponential steps of mean one voxel
//!   (the access pattern of tracking: neighbouring fetches share cache lines);
//! - `rng-only`: the random point generation alone, subtracted from the others in
//!   the `net` column.
//!
//! Each case runs on one thread, then on every core at once (each thread its own
//! points) to show whether the evaluations contend for memory bandwidth. Times are
//! thread CPU time (`/proc/thread-self/schedstat`), so that other processes on a
//! shared machine do not inflate them; the best of several repetitions is kept.

use glam::{UVec3, Vec3};
use mdwt_core::{BakedTf, Channel, Rng, TransferFunction, VoxelData};
use std::hint::black_box;
use std::time::Instant;

/// A smooth-ish, deterministic field in [0, 1]: value noise on a 4-voxel lattice, so
/// that values vary inside every stencil but a ray sees structure.
fn field(i: u32, j: u32, k: u32) -> f32 {
    let h = |a: u32, b: u32, c: u32| {
        let mut x =
            a.wrapping_mul(0x9e37_79b1) ^ b.wrapping_mul(0x85eb_ca77) ^ c.wrapping_mul(0xc2b2_ae3d);
        x ^= x >> 15;
        x = x.wrapping_mul(0x2c1b_3c6d);
        x ^= x >> 12;
        (x >> 8) as f32 / 16_777_216.0
    };
    let (a, b, c) = (i / 4, j / 4, k / 4);
    0.5 * h(a, b, c) + 0.5 * h(i, j, k)
}

/// A vector of `n` values from `values`, its memory advised to use transparent huge
/// pages before the first touch when `huge` (Linux `madvise(MADV_HUGEPAGE)`; the
/// kernel's `enabled` setting must be `madvise` or `always`).
fn filled<T>(n: usize, values: impl Iterator<Item = T>, huge: bool) -> Vec<T> {
    let mut v = Vec::with_capacity(n);
    if huge {
        let page = 4096usize;
        let start = (v.as_ptr() as usize).next_multiple_of(page);
        let end = (v.as_ptr() as usize + n * std::mem::size_of::<T>()) & !(page - 1);
        if end > start {
            // SAFETY: the range lies inside the vector's allocation; advice only.
            unsafe { libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE) };
        }
    }
    v.extend(values);
    v
}

fn make_channel(dims: UVec3, float: bool, huge: bool) -> Channel {
    let n = (dims.x * dims.y * dims.z) as usize;
    let values = (0..dims.z)
        .flat_map(|k| (0..dims.y).flat_map(move |j| (0..dims.x).map(move |i| field(i, j, k))));
    let data = if float {
        VoxelData::F32(filled(n, values, huge).into())
    } else {
        VoxelData::U8(filled(n, values.map(|v| (v * 255.0) as u8), huge).into())
    };
    Channel::new("bench", dims, data).expect("valid channel")
}

/// A TF with a zero stretch and a ramp, as the examples use.
fn make_tf(channel: &Channel) -> BakedTf {
    let tf = TransferFunction::new(
        vec![[0.0, 0.2, 0.4, 0.8], [1.0, 1.0, 0.9, 0.7]],
        vec![[0.0, 0.0], [0.3, 0.0], [1.0, 1.0]],
    );
    BakedTf::new(&tf, channel.range(), 1.0)
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Pattern {
    Random,
    RandomDependent,
    Ray,
    RngOnly,
}

impl Pattern {
    fn name(self) -> &'static str {
        match self {
            Pattern::Random => "random",
            Pattern::RandomDependent => "random-dep",
            Pattern::Ray => "ray",
            Pattern::RngOnly => "rng-only",
        }
    }
}

/// Runs `n` evaluations of `pattern` and returns a checksum (kept alive so nothing is
/// optimised away).
fn run(channel: &Channel, tf: &BakedTf, pattern: Pattern, n: u64, seed: u64) -> f32 {
    let dims = channel.dims().as_vec3();
    let mut rng = Rng::new(seed, 7);
    let mut acc = 0.0f32;
    match pattern {
        Pattern::Random => {
            for _ in 0..n {
                let q = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * dims;
                acc += tf.sigma(channel.sample(q));
            }
        }
        Pattern::RandomDependent => {
            let mut carry = 0.0f32;
            for _ in 0..n {
                // `carry` is 0 (σ ≥ 0 and tiny factor) but the compiler cannot know: the
                // next fetch address waits for this result.
                let q = Vec3::new(rng.next_f32() + carry, rng.next_f32(), rng.next_f32()) * dims;
                let s = tf.sigma(channel.sample(q));
                carry = (s * 1e-30).min(0.0);
                acc += s;
            }
        }
        Pattern::Ray => {
            let mut p = Vec3::ZERO;
            let mut d = Vec3::X;
            let mut left = 0u32;
            for _ in 0..n {
                if left == 0 {
                    p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * dims;
                    let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0;
                    d = u.normalize_or(Vec3::X);
                    left = 64;
                }
                p += d * rng.exponential();
                // Wrap into the box so every point is inside.
                p = (p / dims).fract() * dims;
                acc += tf.sigma(channel.sample(p));
                left -= 1;
            }
        }
        Pattern::RngOnly => {
            for _ in 0..n {
                let q = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * dims;
                acc += black_box(q).x;
            }
        }
    }
    acc
}

/// CPU time of the calling thread in seconds (`/proc/thread-self/schedstat`, in ns):
/// on a shared machine, time-slicing with other processes does not count, while
/// stalls on memory do. Falls back to wall-clock time elsewhere.
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns as f64 * 1e-9)
}

/// Runs `f` and returns its result and the seconds it took (thread CPU time where
/// available, else wall-clock).
fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let (c0, w0) = (thread_cpu_seconds(), Instant::now());
    let out = f();
    let wall = w0.elapsed().as_secs_f64();
    let cpu = match (c0, thread_cpu_seconds()) {
        (Some(a), Some(b)) => b - a,
        _ => wall,
    };
    (out, cpu)
}

/// Nanoseconds per evaluation per thread: the best of `repeats` runs, on `threads`
/// threads at once (each its own `n` evaluations; the slowest thread counts).
fn time(
    channel: &Channel,
    tf: &BakedTf,
    pattern: Pattern,
    n: u64,
    repeats: u32,
    threads: usize,
) -> f64 {
    let mut best = f64::INFINITY;
    for r in 0..repeats {
        let worst = std::thread::scope(|s| {
            let handles: Vec<_> = (0..threads)
                .map(|t| {
                    s.spawn(move || {
                        timed(|| run(channel, tf, pattern, n, r as u64 * 97 + t as u64))
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    let (sum, secs) = h.join().expect("benchmark thread");
                    black_box(sum);
                    secs
                })
                .fold(0.0f64, f64::max)
        });
        best = best.min(worst);
    }
    best * 1e9 / n as f64
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (mut n, mut repeats) = if quick {
        (2_000_000, 3)
    } else {
        (10_000_000, 5)
    };
    // `--n N --repeats R` for instruction counting under callgrind.
    for w in args.windows(2) {
        match w[0].as_str() {
            "--n" => n = w[1].parse().expect("--n takes a count"),
            "--repeats" => repeats = w[1].parse().expect("--repeats takes a count"),
            _ => {}
        }
    }
    // `--hugepages`: the voxels on transparent huge pages (2 MiB), so that random
    // fetches into a large volume miss the TLB far less.
    let huge = args.iter().any(|a| a == "--hugepages");
    let sizes: Vec<u32> = match args.iter().position(|a| a == "--sizes") {
        Some(i) => args[i + 1]
            .split(',')
            .map(|s| s.parse().expect("--sizes takes a list of edges"))
            .collect(),
        None => vec![32, 512],
    };
    println!(
        "density evaluation (Channel::sample + BakedTf::sigma), {n} evaluations per thread, best of {repeats}{}",
        if huge { ", voxels on huge pages" } else { "" }
    );
    println!(
        "{:<8} {:<5} {:<11} {:>9} {:>9} {:>12} {:>12}",
        "type", "size", "pattern", "ns/eval", "net ns", "Meval/s/thr", "ns @all-thr"
    );
    for (float, name) in [(false, "uint8"), (true, "float32")] {
        for &size in &sizes {
            let channel = make_channel(UVec3::splat(size), float, huge);
            let tf = make_tf(&channel);
            let rng_ns = time(&channel, &tf, Pattern::RngOnly, n, repeats, 1);
            for pattern in [
                Pattern::Random,
                Pattern::RandomDependent,
                Pattern::Ray,
                Pattern::RngOnly,
            ] {
                let one = time(&channel, &tf, pattern, n, repeats, 1);
                let all = time(&channel, &tf, pattern, n, repeats, threads);
                let net = if pattern == Pattern::RngOnly || pattern == Pattern::Ray {
                    // The ray pattern draws one exponential per step, not three uniforms:
                    // its own generator cost is not the rng-only row's, so no net figure.
                    f64::NAN
                } else {
                    one - rng_ns
                };
                println!(
                    "{:<8} {:<5} {:<11} {:>9.2} {:>9.2} {:>12.1} {:>12.2}",
                    name,
                    format!("{size}³"),
                    pattern.name(),
                    one,
                    net,
                    1e3 / one,
                    all
                );
            }
        }
    }
    println!("(ns @all-thr: per evaluation per thread with {threads} threads running at once)");
}
