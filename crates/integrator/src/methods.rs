//! The trackers of SPEC section 4, each a small composition over [`crate::track`].
//!
//! Every tracker finds the first real collision of a grid-space ray with one volume
//! instance inside `[t0, t1)`, or reports that the ray passed through. They differ in
//! how they walk the channels, and (for the blends) in which medium they track.

use crate::medium::{MAX_CHANNELS, VolumeMedium};
use crate::settings::Method;
use crate::track::{Counters, Event, is_real, sample_segments, track_segment};
use glam::Vec3;
use mdwt_core::{Ray, Rng};

/// A real collision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter (world distance).
    pub t: f32,
    /// The channel collided with (for the mix blend: the densest channel there).
    pub channel: usize,
    /// Emitted colour `c` at the collision, before shading.
    pub color: Vec3,
    /// Index of the volume instance collided with (set by the caller that walks
    /// several instances; 0 from a single tracker).
    pub instance: usize,
}

/// Everything a tracker reads and writes besides the medium.
pub struct Walk<'a> {
    /// The ray in the medium's grid space.
    pub ray: &'a Ray,
    /// Start of the interval.
    pub t0: f32,
    /// End of the interval (exclusive).
    pub t1: f32,
    /// The sample's random numbers.
    pub rng: &'a mut Rng,
    /// Work counters.
    pub counters: &'a mut Counters,
}

/// The first real collision in `[walk.t0, walk.t1)` by `method`.
#[inline]
pub fn track(method: Method, medium: &VolumeMedium, walk: Walk<'_>) -> Option<Hit> {
    match method {
        Method::Ndda => ndda(medium, walk),
        Method::OneDda => one_dda(medium, walk),
        Method::OneDdaClocks => one_dda_clocks(medium, walk),
        Method::Cumulative => cumulative(medium, walk),
        Method::BlendMax => blend(medium, walk, false),
        Method::BlendMix => blend(medium, walk, true),
        // Marchers integrate whole rays (see `crate::march`); they find no collision.
        Method::RmDensity | Method::RmMax | Method::RmMix => None,
    }
}

#[inline(always)]
fn channel_hit(medium: &VolumeMedium, n: usize, t: f32, ray: &Ray) -> Hit {
    Hit {
        t,
        instance: 0,
        channel: n,
        color: medium.color(n, ray.at(t)),
    }
}

/// Tentative collision with channel `n` at `t` under its majorant `m`.
#[inline(always)]
fn test_channel(
    medium: &VolumeMedium,
    n: usize,
    ray: &Ray,
    t: f32,
    m: f32,
    rng: &mut Rng,
    c: &mut Counters,
) -> Event {
    c.density_samples += 1;
    is_real(medium.sigma(n, ray.at(t)), m, rng, c)
}

/// Method #1: independent Woodcock tracking per channel, each over its own majorant
/// grid, the nearest real collision winning. Once a channel collided at `t*`, later
/// channels only need to search `[t0, t*)`.
fn ndda(medium: &VolumeMedium, w: Walk<'_>) -> Option<Hit> {
    let maj = medium.majorants();
    let mut best = None;
    let mut t_far = w.t1;
    for n in 0..medium.num_channels() {
        let segments = medium.dda(w.ray, w.t0, t_far);
        let found = sample_segments(
            segments,
            |cell| maj.channel(cell, n),
            w.rng,
            |t, _, m, rng| test_channel(medium, n, w.ray, t, m, rng, w.counters),
        );
        if let Some(t) = found {
            t_far = t;
            best = Some(n);
        }
    }
    best.map(|n| channel_hit(medium, n, t_far, w.ray))
}

/// Method #2: one DDA over the multi-majorant grid; in each cell the channels are
/// tracked in turn over `[t0, t_near)`, `t_near` shrinking to each real collision.
fn one_dda(medium: &VolumeMedium, w: Walk<'_>) -> Option<Hit> {
    let n = medium.num_channels();
    let mut tau = [0.0f32; MAX_CHANNELS];
    for t in &mut tau[..n] {
        *t = w.rng.exponential();
    }
    for seg in medium.dda(w.ray, w.t0, w.t1) {
        let maj = medium.majorants().channels(seg.cell);
        let mut t_near = seg.t1;
        let mut hit = None;
        for k in 0..n {
            let found = track_segment(&mut tau[k], seg.t0, t_near, maj[k], w.rng, |t, rng| {
                test_channel(medium, k, w.ray, t, maj[k], rng, w.counters)
            });
            if let Some(t) = found {
                t_near = t;
                hit = Some(k);
            }
        }
        if let Some(k) = hit {
            return Some(channel_hit(medium, k, t_near, w.ray));
        }
    }
    None
}

/// Method #2 with clocks: all N exponential clocks in flight at once; the nearest is
/// advanced, only its channel tested, only its clock redrawn. At a cell boundary each
/// clock's remaining time is converted back to optical depth and rescaled to the next
/// cell's majorant.
fn one_dda_clocks(medium: &VolumeMedium, w: Walk<'_>) -> Option<Hit> {
    let n = medium.num_channels();
    let mut tau = [0.0f32; MAX_CHANNELS];
    for t in &mut tau[..n] {
        *t = w.rng.exponential();
    }
    let mut clock = [f32::INFINITY; MAX_CHANNELS];
    for seg in medium.dda(w.ray, w.t0, w.t1) {
        let maj = medium.majorants().channels(seg.cell);
        for k in 0..n {
            clock[k] = if maj[k] > 0.0 {
                seg.t0 + tau[k] / maj[k]
            } else {
                f32::INFINITY
            };
        }
        loop {
            let (k, t) = clock[..n]
                .iter()
                .enumerate()
                .fold(
                    (0, f32::INFINITY),
                    |best, (k, &t)| {
                        if t < best.1 { (k, t) } else { best }
                    },
                );
            if t >= seg.t1 {
                break;
            }
            if test_channel(medium, k, w.ray, t, maj[k], w.rng, w.counters) == Event::Stop {
                return Some(channel_hit(medium, k, t, w.ray));
            }
            clock[k] = t + w.rng.exponential() / maj[k];
        }
        for k in 0..n {
            if maj[k] > 0.0 {
                tau[k] = ((clock[k] - seg.t1) * maj[k]).max(0.0);
            }
        }
    }
    None
}

/// Method #3: Woodcock tracking of the summed majorant; at a tentative collision the
/// threshold `ξ·Σ majorant` is reduced by each channel's `σ_n` in turn, and the channel
/// that takes it below zero is the one collided with (none: a null collision).
fn cumulative(medium: &VolumeMedium, w: Walk<'_>) -> Option<Hit> {
    let maj = medium.majorants();
    let n = medium.num_channels();
    let mut hit = 0;
    let counters = w.counters;
    let found = sample_segments(
        medium.dda(w.ray, w.t0, w.t1),
        |cell| maj.sum(cell),
        w.rng,
        |t, _, m, rng| {
            let q = w.ray.at(t);
            let mut threshold = rng.next_f32() * m;
            for k in 0..n {
                counters.density_samples += 1;
                let s = medium.sigma(k, q);
                if s > threshold {
                    hit = k;
                    return Event::Stop;
                }
                threshold -= s;
            }
            counters.null_collisions += 1;
            Event::Null
        },
    );
    found.map(|t| channel_hit(medium, hit, t, w.ray))
}

/// Woodcock tracking of a blended medium with `σ = max_m σ_m`, over the max majorant.
/// The max blend emits the colour of the densest channel; the mix blend emits
/// `Σ σ_m c_m / max_m σ_m`.
fn blend(medium: &VolumeMedium, w: Walk<'_>, mix: bool) -> Option<Hit> {
    let maj = medium.majorants();
    let n = medium.num_channels();
    let mut sigma = [0.0f32; MAX_CHANNELS];
    let mut densest = 0;
    let counters = w.counters;
    let found = sample_segments(
        medium.dda(w.ray, w.t0, w.t1),
        |cell| maj.max(cell),
        w.rng,
        |t, _, m, rng| {
            let q = w.ray.at(t);
            let mut max = 0.0f32;
            for (k, s) in sigma[..n].iter_mut().enumerate() {
                *s = medium.sigma(k, q);
                if *s > max {
                    max = *s;
                    densest = k;
                }
            }
            counters.density_samples += n as u64;
            is_real(max, m, rng, counters)
        },
    )?;
    let q = w.ray.at(found);
    let color = if mix {
        let max = sigma[densest];
        // Channels without medium here take no part (and a non-finite stencil, whose
        // colour is meaningless, has σ = 0).
        let weighted = (0..n)
            .filter(|&k| sigma[k] > 0.0)
            .map(|k| medium.color(k, q) * sigma[k]);
        weighted.sum::<Vec3>() / max
    } else {
        medium.color(densest, q)
    };
    Some(Hit {
        instance: 0,
        t: found,
        channel: densest,
        color,
    })
}
