//! The ray-marching baselines of SPEC section 4: fixed steps on a jittered lattice,
//! `α = 1 − exp(−σΔ)` per step, front-to-back compositing, early termination, and
//! empty-space skipping over macrocells whose majorant is zero, so the baseline is a
//! fair competitor and not a strawman.

use crate::medium::{MediumPoint, VolumeMedium};
use crate::settings::Blend;
use crate::tracking::Counters;
use glam::Vec3;
use mdwt_core::{Ray, Rng};

/// Ray-marching parameters.
#[derive(Clone, Copy, Debug)]
pub struct MarchParams {
    /// Which blend the medium is.
    pub blend: Blend,
    /// Step length in world units.
    pub step: f32,
    /// Stop once accumulated alpha reaches this.
    pub termination: f32,
}

/// The composited result of a marched ray (premultiplied colour and alpha).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Marched {
    /// `Σ T·α·c` over the steps.
    pub color: Vec3,
    /// Accumulated alpha `1 − T`.
    pub alpha: f32,
    /// Steps composited.
    pub steps: u32,
    /// Ray parameter of the step with the largest compositing weight, where a lit
    /// marcher traces its one shadow ray (∞ when nothing was composited).
    pub t_peak: f32,
    /// That largest weight.
    w_peak: f32,
}

/// The medium at one point, summed over every channel (and instance) there.
#[derive(Clone, Copy, Default)]
struct Point {
    sigma_sum: f32,
    sigma_color: Vec3,
    sigma_max: f32,
    color_max: Vec3,
}

impl Point {
    #[inline(always)]
    fn add_medium(&mut self, medium: &MediumPoint<'_>, counters: &mut Counters) {
        for n in 0..medium.num_channels() {
            counters.density_samples += 1;
            let s = medium.sigma(n);
            if s > 0.0 {
                let c = medium.color(n);
                self.sigma_sum += s;
                self.sigma_color += s * c;
                if s > self.sigma_max {
                    self.sigma_max = s;
                    self.color_max = c;
                }
            }
        }
    }

    /// Extinction and colour of the blended medium.
    #[inline(always)]
    fn blended(&self, blend: Blend) -> (f32, Vec3) {
        match blend {
            Blend::Density if self.sigma_sum > 0.0 => {
                (self.sigma_sum, self.sigma_color / self.sigma_sum)
            }
            Blend::Max => (self.sigma_max, self.color_max),
            Blend::Mix if self.sigma_max > 0.0 => {
                (self.sigma_max, self.sigma_color / self.sigma_max)
            }
            _ => (0.0, Vec3::ZERO),
        }
    }
}

impl Marched {
    /// Nothing composited yet.
    fn new() -> Self {
        Self {
            t_peak: f32::INFINITY,
            ..Default::default()
        }
    }

    /// Composites the step at `t`; returns true once the ray may terminate.
    #[inline(always)]
    fn composite(&mut self, t: f32, point: &Point, p: &MarchParams) -> bool {
        self.steps += 1;
        let (sigma, color) = point.blended(p.blend);
        if sigma > 0.0 {
            let a = 1.0 - (-sigma * p.step).exp();
            let w = (1.0 - self.alpha) * a;
            self.color += w * color;
            self.alpha += w;
            if w > self.w_peak {
                self.w_peak = w;
                self.t_peak = t;
            }
        }
        self.alpha >= p.termination
    }
}

/// Marches a world ray through all `media`. Sample `k` sits at
/// `t_begin + (k + ξ)·Δ` with one jitter `ξ` per ray, where `t_begin` is where the ray
/// enters the first volume; skipping empty cells never moves the lattice.
pub fn march(
    media: &[VolumeMedium],
    ray: &Ray,
    t_max: f32,
    p: &MarchParams,
    rng: &mut Rng,
    counters: &mut Counters,
) -> Marched {
    let jitter = rng.next_f32();
    let mut out = Marched::new();
    if let [medium] = media {
        march_one(medium, ray, t_max, p, jitter, &mut out, counters);
        return out;
    }
    // Several instances: step over the union of their intervals and sum every
    // instance holding the point; an empty macrocell costs a lookup, not a fetch.
    let (mut t_begin, mut t_end) = (f32::INFINITY, f32::NEG_INFINITY);
    for m in media {
        if let Some(r) = m.ray(ray, 0.0, t_max) {
            t_begin = t_begin.min(r.t0);
            t_end = t_end.max(r.t1);
        }
    }
    // The lattice index is an integer: an `f32` counter stops counting at 2^24.
    let mut k = 0u64;
    loop {
        let t = t_begin + (k as f32 + jitter) * p.step;
        if t >= t_end {
            break;
        }
        let x = ray.at(t);
        let mut point = Point::default();
        for m in media {
            if let Some(here) = m.point(x, ray.dir, p.blend) {
                point.add_medium(&here, counters);
            }
        }
        if out.composite(t, &point, p) {
            break;
        }
        k += 1;
    }
    out
}

fn march_one(
    medium: &VolumeMedium,
    ray: &Ray,
    t_max: f32,
    p: &MarchParams,
    jitter: f32,
    out: &mut Marched,
    counters: &mut Counters,
) {
    let Some(r) = medium.ray(ray, 0.0, t_max) else {
        return;
    };
    let t_begin = r.t0;
    let mut k_next = 0u64;
    for seg in r.segments(r.blend_of(p.blend), r.t1) {
        if seg.majorant <= 0.0 {
            continue;
        }
        // First lattice index in this segment (a negative or huge `f32` saturates);
        // never revisit one already marched.
        let first = ((seg.t0 - t_begin) / p.step - jitter).ceil() as u64;
        let mut k = first.max(k_next);
        loop {
            let t = t_begin + (k as f32 + jitter) * p.step;
            if t >= seg.t1 {
                break;
            }
            let mut point = Point::default();
            point.add_medium(&r.at(t), counters);
            if out.composite(t, &point, p) {
                return;
            }
            k += 1;
        }
        k_next = k;
    }
}

/// Transmittance along a world ray over `[0, t_max)` by marching the blended medium on
/// a lattice of the same step, jittered by `jitter`: `exp(−Σ σ_k Δ)`. This is the one
/// shadow ray a lit marcher traces (SPEC section 4).
pub fn march_transmittance(
    media: &[VolumeMedium],
    ray: &Ray,
    t_max: f32,
    p: &MarchParams,
    jitter: f32,
    counters: &mut Counters,
) -> f32 {
    let mut depth = 0.0f32;
    for m in media {
        let Some(r) = m.ray(ray, 0.0, t_max) else {
            continue;
        };
        let (t_begin, t_end) = (r.t0, r.t1);
        let mut k = 0u64;
        loop {
            let t = t_begin + (k as f32 + jitter) * p.step;
            if t >= t_end || depth > 16.0 {
                break;
            }
            if let Some(here) = r.occupied_at(t, p.blend) {
                depth += here.blended_sigma(p.blend, counters) * p.step;
            }
            k += 1;
        }
    }
    (-depth).exp()
}
