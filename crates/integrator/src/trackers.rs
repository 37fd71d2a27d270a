//! The Woodcock trackers of SPEC section 4, each a small composition over
//! [`crate::tracking`]: majorant segments from the medium, the free-flight loop, and a
//! collision callback.
//!
//! Every tracker finds the first real collision of a ray with one volume instance
//! inside the ray's interval, or reports that the ray passed through. They differ in
//! which majorants they walk and how they visit the channels, and (for the blends) in
//! which medium they track. None of them knows how the medium generates its segments.

use crate::medium::{MAX_CHANNELS, MediumRay};
use crate::settings::Blend;
use crate::tracking::{Counters, Event, sample_t_maj, track_segment};
use glam::Vec3;
use mdwt_accel::DdaPacket;
use mdwt_accel::dda::packet::{LANES, Mask};
use mdwt_core::Rng;

/// A real collision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter (world distance).
    pub t: f32,
    /// The channel collided with (for the mix blend: the densest channel there).
    pub channel: usize,
    /// Emitted colour `c` at the collision, before shading.
    pub color: Vec3,
    /// Index of the volume instance collided with.
    pub instance: usize,
}

/// The Monte Carlo methods of SPEC section 4 (the ray marchers are not trackers: see
/// [`crate::march`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Tracker {
    /// Method #1: independent tracking per channel, nearest real collision wins.
    Ndda,
    /// Method #2: channels tracked in turn over each segment.
    OneDda,
    /// Method #2 with N exponential clocks in flight.
    OneDdaClocks,
    /// Method #3: tracking of the summed majorant, channel picked at the collision.
    Cumulative,
    /// Tracking of the max blend.
    BlendMax,
    /// Tracking of the mix blend.
    BlendMix,
}

impl Tracker {
    /// The first real collision along `ray` in its interval, attributed to `instance`.
    #[inline]
    pub fn first_collision(
        self,
        ray: &MediumRay<'_>,
        instance: usize,
        rng: &mut Rng,
        counters: &mut Counters,
    ) -> Option<Hit> {
        let hit = match self {
            Tracker::Ndda => ndda(ray, rng, counters),
            // Compile-time channel counts for the common cases: the clocks stay in
            // registers and a segment's majorants are read with one bounds check.
            Tracker::OneDda => match ray.num_channels() {
                1 => one_dda_n::<1>(ray, rng, counters),
                2 => one_dda_n::<2>(ray, rng, counters),
                3 => one_dda_n::<3>(ray, rng, counters),
                4 => one_dda_n::<4>(ray, rng, counters),
                _ => one_dda(ray, rng, counters),
            },
            Tracker::OneDdaClocks => one_dda_clocks(ray, rng, counters),
            Tracker::Cumulative => cumulative(ray, rng, counters),
            Tracker::BlendMax => blend(ray, rng, counters, false),
            Tracker::BlendMix => blend(ray, rng, counters, true),
        };
        hit.map(|h| Hit { instance, ..h })
    }
}

#[inline(always)]
fn channel_hit(ray: &MediumRay<'_>, n: usize, t: f32) -> Hit {
    Hit {
        t,
        instance: 0,
        channel: n,
        color: ray.color(n, t),
    }
}

/// Tentative collision with channel `n` at `t` under its majorant `m`: real with
/// probability `σ/m`, the density evaluated only where the medium's fine majorant
/// cannot settle it. The trackers first prefetch the voxels of the following
/// tentative collision, so that its fetch overlaps this one.
#[inline(always)]
pub(crate) fn test_channel(
    ray: &MediumRay<'_>,
    n: usize,
    t: f32,
    m: f32,
    rng: &mut Rng,
    c: &mut Counters,
) -> Event {
    // The null-collision test, the threshold `ξ·m` drawn first (see `is_real`).
    let threshold = rng.next_f32() * m;
    if ray.sigma_exceeds(n, t, threshold, c) {
        Event::Stop
    } else {
        c.null_collisions += 1;
        Event::Null
    }
}

/// Method #1: independent Woodcock tracking per channel, each over its own majorants,
/// the nearest real collision winning. Once a channel collided at `t*`, later channels
/// only need to search `[t0, t*)`.
fn ndda(ray: &MediumRay<'_>, rng: &mut Rng, counters: &mut Counters) -> Option<Hit> {
    let mut best = None;
    let mut t_far = ray.t1;
    for n in 0..ray.num_channels() {
        let found = sample_t_maj(
            ray.segments(ray.one_channel(n), t_far),
            rng,
            |t, next, m, rng| {
                ray.prefetch(n, next);
                test_channel(ray, n, t, m, rng, counters)
            },
        );
        if let Some(t) = found {
            t_far = t;
            best = Some(n);
        }
    }
    best.map(|n| channel_hit(ray, n, t_far))
}

/// Method #2: one walk over the per-channel majorants; in each segment the channels are
/// tracked in turn over `[t0, t_near)`, `t_near` shrinking to each real collision, and
/// the segment ends with the nearest.
fn one_dda(ray: &MediumRay<'_>, rng: &mut Rng, counters: &mut Counters) -> Option<Hit> {
    let n = ray.num_channels();
    let mut tau = [0.0f32; MAX_CHANNELS];
    for t in &mut tau[..n] {
        *t = rng.exponential();
    }
    for seg in ray.segments(ray.per_channel(), ray.t1) {
        let maj = seg.majorant;
        let (t0, t1) = (seg.t0, seg.t1);
        if let Some((k, t)) =
            nearest_in_segment(ray, t0, t1, &mut tau[..n], |k| maj.get(k), rng, counters)
        {
            return Some(channel_hit(ray, k, t));
        }
    }
    None
}

/// One segment of method #2: the channels tracked in turn over `[t0, t_near)` under
/// their majorants `maj(k)`, each clock in `tau` carried on, `t_near` shrinking to each
/// real collision found; the nearest `(channel, t)`, or `None` when the walk goes on.
#[inline(always)]
fn nearest_in_segment(
    ray: &MediumRay<'_>,
    t0: f32,
    t1: f32,
    tau: &mut [f32],
    maj: impl Fn(usize) -> f32,
    rng: &mut Rng,
    counters: &mut Counters,
) -> Option<(usize, f32)> {
    let mut t_near = t1;
    let mut hit = None;
    if tau.len() > 1 {
        prefetch_first(ray, t0, t1, tau, &maj);
    }
    for (k, tau) in tau.iter_mut().enumerate() {
        let m = maj(k);
        let found = track_segment(tau, t0, t_near, m, rng, |t, next, rng| {
            ray.prefetch(k, next);
            test_channel(ray, k, t, m, rng, counters)
        });
        if let Some(t) = found {
            t_near = t;
            hit = Some(k);
        }
    }
    hit.map(|k| (k, t_near))
}

/// Asks memory for the first tentative collision in `[t0, t1)` of every channel whose
/// clock in `tau` runs out there (on a medium that prefetches), before any is tested:
/// on a large volume the channels' fetches then overlap instead of each waiting on the
/// one before it. (Doing the same across a packet's lanes that collide at one step
/// was measured 9 % slower, on one channel as on four.)
#[inline(always)]
fn prefetch_first(ray: &MediumRay<'_>, t0: f32, t1: f32, tau: &[f32], maj: impl Fn(usize) -> f32) {
    if ray.prefetches() {
        for (k, &tau) in tau.iter().enumerate() {
            let m = maj(k);
            if m > 0.0 && tau < (t1 - t0) * m {
                ray.prefetch(k, t0 + tau / m);
            }
        }
    }
}

/// [`one_dda`] for a medium of `N` channels known at compile time: the same random
/// numbers, decisions and result; a segment with every majorant zero costs one pass
/// over `N` registers.
fn one_dda_n<const N: usize>(
    ray: &MediumRay<'_>,
    rng: &mut Rng,
    counters: &mut Counters,
) -> Option<Hit> {
    let mut tau = [0.0f32; N];
    for t in &mut tau {
        *t = rng.exponential();
    }
    let mut segments = ray.segments(ray.per_channel(), ray.t1);
    while let Some(seg) = if N == 1 {
        segments.cross_free_inline(&mut tau)
    } else {
        segments.cross_free(&mut tau)
    } {
        let maj = seg.majorant;
        if let Some((k, t)) =
            nearest_in_segment(ray, seg.t0, seg.t1, &mut tau, |k| maj[k], rng, counters)
        {
            return Some(channel_hit(ray, k, t));
        }
    }
    None
}

/// [`one_dda_n`] for [`LANES`] rays of one medium of `N` channels at once, lane `i`
/// walking `rays[i]` (none: no walk, no hit) with `rngs[i]`: the DDA steps and the free
/// crossings of all lanes go together, branch-free (see [`DdaPacket`]), and a lane
/// whose clocks run out in a segment is tracked there alone, as the scalar tracker
/// would. Every lane draws the same random numbers, makes the same decisions and
/// returns the same hit as `one_dda_n` on its ray; the counters are the sum over the
/// lanes. (A ray of another channel count, which no caller passes, is left out.)
pub(crate) fn one_dda_packet<const N: usize>(
    rays: &[Option<MediumRay<'_>>; LANES],
    rngs: &mut [Rng; LANES],
    counters: &mut Counters,
) -> [Option<Hit>; LANES] {
    let mut hits = [None; LANES];
    let mut tau = [[0.0f32; LANES]; N];
    let mut scale = [0.0f32; LANES];
    let mut active: Mask = 0;
    let mut grid = None;
    let mut packet = DdaPacket::ended();
    for (i, ray) in rays.iter().enumerate() {
        let Some(ray) = ray.as_ref().filter(|r| r.num_channels() == N) else {
            continue;
        };
        for tau in &mut tau {
            tau[i] = rngs[i].exponential();
        }
        let (dda, kind) = ray.segments(ray.per_channel(), ray.t1).into_parts();
        let (g, s) = kind.parts();
        grid = Some(g);
        active |= 1 << i;
        packet.set(i, &dda);
        scale[i] = s;
    }
    let Some(grid) = grid else {
        return hits;
    };
    while active != 0 {
        let crossing = packet.walk_free::<N>(grid.per_channel(), &scale, &mut tau, active);
        active = crossing.active;
        let (s, mut pending) = (crossing.segments, crossing.pending);
        while pending != 0 {
            let i = pending.trailing_zeros() as usize;
            pending &= pending - 1;
            let Some(ray) = &rays[i] else { continue };
            let maj = grid.channels(s.cell[i]);
            let mut clocks: [f32; N] = std::array::from_fn(|k| tau[k][i]);
            let found = nearest_in_segment(
                ray,
                s.t0[i],
                s.t1[i],
                &mut clocks,
                |k| maj[k] * scale[i],
                &mut rngs[i],
                counters,
            );
            for (tau, c) in tau.iter_mut().zip(clocks) {
                tau[i] = c;
            }
            if let Some((k, t)) = found {
                hits[i] = Some(channel_hit(ray, k, t));
                active &= !(1 << i);
            }
        }
    }
    hits
}

/// Method #2 with clocks: all N exponential clocks in flight at once; the nearest is
/// advanced, only its channel tested, only its clock redrawn. At a segment boundary each
/// clock's remaining time is converted back to optical depth and rescaled to the next
/// segment's majorant.
fn one_dda_clocks(ray: &MediumRay<'_>, rng: &mut Rng, counters: &mut Counters) -> Option<Hit> {
    let n = ray.num_channels();
    let mut tau = [0.0f32; MAX_CHANNELS];
    for t in &mut tau[..n] {
        *t = rng.exponential();
    }
    let mut clock = [f32::INFINITY; MAX_CHANNELS];
    for seg in ray.segments(ray.per_channel(), ray.t1) {
        let maj = seg.majorant;
        for k in 0..n {
            clock[k] = if maj.get(k) > 0.0 {
                seg.t0 + tau[k] / maj.get(k)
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
            if test_channel(ray, k, t, maj.get(k), rng, counters) == Event::Stop {
                return Some(channel_hit(ray, k, t));
            }
            clock[k] = t + rng.exponential() / maj.get(k);
        }
        for k in 0..n {
            if maj.get(k) > 0.0 {
                tau[k] = ((clock[k] - seg.t1) * maj.get(k)).max(0.0);
            }
        }
    }
    None
}

/// Method #3: Woodcock tracking of the summed majorant; at a tentative collision the
/// threshold `ξ·Σ majorant` is reduced by each channel's `σ_n` in turn, and the channel
/// that takes it below zero is the one collided with (none: a null collision).
fn cumulative(ray: &MediumRay<'_>, rng: &mut Rng, counters: &mut Counters) -> Option<Hit> {
    let n = ray.num_channels();
    let mut hit = 0;
    let found = sample_t_maj(
        ray.segments(ray.blend_in_cell(Blend::Density), ray.t1),
        rng,
        |t, next, m, rng| {
            let mut threshold = rng.next_f32() * m.m;
            ray.prefetch_in(next, m.cell);
            // Σ σ_k ≤ Σ fine majorants: where that sum is at most the threshold, no
            // channel takes it below zero (the same random number, the same decision).
            if ray.fine_rules_out(Blend::Density, t, threshold) {
                counters.null_collisions += 1;
                return Event::Null;
            }
            // A channel whose majorant is 0 here has σ = 0: it takes nothing off the
            // threshold and is not fetched.
            let (point, nonzero) = (ray.at(t), ray.nonzero_channels(t, m.cell));
            for k in (0..n).filter(|&k| nonzero & 1u64 << k != 0) {
                counters.density_samples += 1;
                let s = point.sigma(k);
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
    found.map(|t| channel_hit(ray, hit, t))
}

/// Woodcock tracking of a blended medium with `σ = max_m σ_m`, over the max majorant.
/// The max blend emits the colour of the densest channel; the mix blend emits
/// `Σ σ_m c_m / max_m σ_m`.
fn blend(ray: &MediumRay<'_>, rng: &mut Rng, counters: &mut Counters, mix: bool) -> Option<Hit> {
    let n = ray.num_channels();
    let mut sigma = [0.0f32; MAX_CHANNELS];
    let mut densest = 0;
    let which = if mix { Blend::Mix } else { Blend::Max };
    let segments = ray.segments(ray.blend_in_cell(Blend::Max), ray.t1);
    let found = sample_t_maj(segments, rng, |t, next, m, rng| {
        // The null-collision test, the threshold `ξ·m` drawn first (see `is_real`):
        // the fine majorant settles most null collisions without a fetch.
        let threshold = rng.next_f32() * m.m;
        ray.prefetch_in(next, m.cell);
        if !ray.fine_rules_out(which, t, threshold) {
            // Channels whose majorant is 0 here have σ = 0 and are not fetched.
            let (point, nonzero) = (ray.at(t), ray.nonzero_channels(t, m.cell));
            let mut max = 0.0f32;
            for (k, s) in sigma[..n].iter_mut().enumerate() {
                *s = 0.0;
                if nonzero & 1u64 << k != 0 {
                    counters.density_samples += 1;
                    *s = point.sigma(k);
                }
                if *s > max {
                    max = *s;
                    densest = k;
                }
            }
            if threshold < max {
                return Event::Stop;
            }
        }
        counters.null_collisions += 1;
        Event::Null
    })?;
    let point = ray.at(found);
    let color = if mix {
        let max = sigma[densest];
        // Channels without medium here take no part (and a non-finite stencil, whose
        // colour is meaningless, has σ = 0).
        let weighted = (0..n)
            .filter(|&k| sigma[k] > 0.0)
            .map(|k| point.color(k) * sigma[k]);
        weighted.sum::<Vec3>() / max
    } else {
        point.color(densest)
    };
    Some(Hit {
        instance: 0,
        t: found,
        channel: densest,
        color,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::medium::{MediumRay, VolumeMedium};
    use crate::settings::ShadowEstimator;
    use glam::{Affine3A, UVec3};
    use mdwt_core::{Channel, Ray, TransferFunction, Volume, VoxelData};
    use std::sync::Arc;

    /// Prefetching is a hint to the CPU: with it on, every tracker and shadow
    /// estimator gives the same hits, transmittances, counts and random numbers left.
    #[test]
    fn prefetching_changes_no_result() {
        use crate::transmittance;
        let d = UVec3::new(19, 23, 11);
        let n = (d.x * d.y * d.z) as usize;
        let mut rng = Rng::new(5, 5);
        let chans = (0..3)
            .map(|_| {
                let v: Vec<f32> = (0..n).map(|_| rng.next_f32()).collect();
                Arc::new(Channel::new("c", d, VoxelData::from(v)).unwrap())
            })
            .collect();
        let volume = Arc::new(Volume::new(d, glam::Vec3::ONE, chans).unwrap());
        let tf = TransferFunction::new(vec![[0.0, 1.0, 0.5, 0.2]], vec![[0.0, 0.0], [1.0, 0.4]])
            .with_domain(0.0, 1.0);
        let mut plain = VolumeMedium::new(
            volume,
            Affine3A::IDENTITY,
            &[tf.clone(), tf.clone(), tf],
            1.0,
            4,
        )
        .unwrap();
        plain.set_prefetch(false);
        let mut fetching = plain.clone();
        fetching.set_prefetch(true);
        let trackers = [
            Tracker::Ndda,
            Tracker::OneDda,
            Tracker::OneDdaClocks,
            Tracker::Cumulative,
            Tracker::BlendMax,
            Tracker::BlendMix,
        ];
        for_ray_pairs(&plain, &fetching, d, 17, |i, a, b| {
            for tracker in trackers {
                let [along_a, along_b] = same_hit(tracker, a, b, i);
                assert_eq!(along_a, along_b);
            }
            for estimator in [ShadowEstimator::Delta, ShadowEstimator::Ratio] {
                for blend in [Blend::Density, Blend::Max, Blend::Mix] {
                    let (mut ra, mut rb) = (Rng::new(4, i), Rng::new(4, i));
                    let (mut ca, mut cb) = (Counters::default(), Counters::default());
                    let ta = transmittance::through(estimator, a, blend, 1.0, &mut ra, &mut ca);
                    let tb = transmittance::through(estimator, b, blend, 1.0, &mut rb, &mut cb);
                    assert_eq!(ta.to_bits(), tb.to_bits());
                    assert_eq!((ca, ra.next_u32()), (cb, rb.next_u32()));
                }
            }
        });
    }

    /// The same with more channels than a `u32` has bits (a channel mask of the skip
    /// once was one): 40 channels, each 0 but in its own slab of `z`.
    #[test]
    fn the_skip_holds_for_many_channels() {
        let d = UVec3::new(5, 4, 40);
        let volume = zoned_volume(d, 40, Rng::new(9, 2), |i| i / (d.x * d.y));
        let tf = TransferFunction::new(vec![[0.0, 1.0, 0.5, 0.2]], vec![[0.0, 0.0], [1.0, 1.0]])
            .with_domain(0.0, 1.0);
        let fine = VolumeMedium::new(volume, Affine3A::IDENTITY, &vec![tf; 40], 1.0, 4).unwrap();
        let mut coarse = fine.clone();
        coarse.drop_fine();
        let mut hits = 0;
        for_ray_pairs(&fine, &coarse, d, 31, |i, a, b| {
            for tracker in [Tracker::Cumulative, Tracker::BlendMax, Tracker::BlendMix] {
                let [(ca, ra), (cb, rb)] = same_hit(tracker, a, b, i);
                assert_eq!((ca.null_collisions, ra), (cb.null_collisions, rb));
                hits += (cb.density_samples > 0) as u32;
            }
        });
        assert!(hits > 100, "{hits} walks evaluated a channel");
    }

    /// A `dims`-voxel volume of `count` channels, channel `k` random (from `rng`) at
    /// the voxels of linear index `i` with `zone(i) == k` and 0 everywhere else.
    fn zoned_volume(
        dims: UVec3,
        count: u32,
        mut rng: Rng,
        zone: impl Fn(u32) -> u32,
    ) -> Arc<Volume> {
        let n = dims.x * dims.y * dims.z;
        let chans = (0..count)
            .map(|k| {
                let v: Vec<f32> = (0..n)
                    .map(|i| if zone(i) == k { rng.next_f32() } else { 0.0 })
                    .collect();
                Arc::new(Channel::new("c", dims, VoxelData::from(v)).unwrap())
            })
            .collect();
        Arc::new(Volume::new(dims, glam::Vec3::ONE, chans).unwrap())
    }

    /// `tracker` along walks `a` and `b` of ray `i` from the same random numbers:
    /// asserts that they find the same hit, and returns each walk's counters and the
    /// next random number of its stream.
    fn same_hit(
        tracker: Tracker,
        a: &MediumRay<'_>,
        b: &MediumRay<'_>,
        i: u64,
    ) -> [(Counters, u32); 2] {
        let (mut ra, mut rb) = (Rng::new(3, i), Rng::new(3, i));
        let (mut ca, mut cb) = (Counters::default(), Counters::default());
        assert_eq!(
            tracker.first_collision(a, 0, &mut ra, &mut ca),
            tracker.first_collision(b, 0, &mut rb, &mut cb),
            "{tracker:?}, ray {i}"
        );
        [(ca, ra.next_u32()), (cb, rb.next_u32())]
    }

    /// The walks through media `a` and `b` of one `dims`-voxel volume of 300 rays from
    /// stream `seed`, each from a point before the grid's `z = 0` face (and around
    /// it) to a point of its far face: `f(i, walk in a, walk in b)` for ray `i` when
    /// it enters.
    fn for_ray_pairs(
        a: &VolumeMedium,
        b: &VolumeMedium,
        dims: UVec3,
        seed: u64,
        mut f: impl FnMut(u64, &MediumRay<'_>, &MediumRay<'_>),
    ) {
        let d = dims.as_vec3();
        for i in 0..300u64 {
            let mut r = Rng::new(seed, i);
            let (x, y) = (r.next_f32() * 2.0 - 0.5, r.next_f32() * 2.0 - 0.5);
            let o = glam::Vec3::new(x * d.x, y * d.y, -4.0);
            let target = glam::Vec3::new(r.next_f32() * d.x, r.next_f32() * d.y, d.z);
            let ray = Ray::new(o, (target - o).normalize());
            if let (Some(wa), Some(wb)) = (
                a.ray(&ray, 0.0, f32::INFINITY),
                b.ray(&ray, 0.0, f32::INFINITY),
            ) {
                f(i, &wa, &wb);
            }
        }
    }

    /// Ratio tracking, and the trackers and delta tracking that evaluate several
    /// channels at a point (the cumulative method, the max and mix blends), fetch
    /// only the channels whose majorant is not 0 there: the fine level's where the
    /// medium has one, else the macrocell's. Either way the skipped channels are
    /// exactly 0 there, so without a fine level the hits, estimates, random numbers
    /// left and null collisions are those with it, bit for bit; and the macrocells
    /// alone already spare fetches.
    #[test]
    fn evaluations_skip_the_channels_a_macrocell_proves_empty() {
        use crate::transmittance;
        // Three channels, each dense in its own third of x and 0 elsewhere.
        let d = UVec3::new(24, 13, 11);
        let volume = zoned_volume(d, 3, Rng::new(8, 1), |i| (i % d.x) / 8);
        let tf = TransferFunction::new(vec![[0.0, 1.0, 0.5, 0.2]], vec![[0.0, 0.0], [1.0, 0.5]])
            .with_domain(0.0, 1.0);
        let fine = VolumeMedium::new(
            volume,
            Affine3A::IDENTITY,
            &[tf.clone(), tf.clone(), tf],
            1.0,
            4,
        )
        .unwrap();
        assert!(
            fine.fine_level().is_some(),
            "the test needs a medium with a fine level"
        );
        let mut coarse = fine.clone();
        coarse.drop_fine();
        coarse.set_prefetch(true);
        let (mut tentative, mut fetched, mut estimates) = (0, 0, 0);
        for_ray_pairs(&fine, &coarse, d, 23, |i, a, b| {
            for tracker in [Tracker::Cumulative, Tracker::BlendMax, Tracker::BlendMix] {
                let [(ca, ra), (cb, rb)] = same_hit(tracker, a, b, i);
                assert_eq!((ca.null_collisions, ra), (cb.null_collisions, rb));
            }
            for (estimator, blend) in [
                (ShadowEstimator::Ratio, Blend::Density),
                (ShadowEstimator::Ratio, Blend::Max),
                (ShadowEstimator::Ratio, Blend::Mix),
                (ShadowEstimator::Delta, Blend::Max),
            ] {
                let (mut ra, mut rb) = (Rng::new(4, i), Rng::new(4, i));
                let (mut ca, mut cb) = (Counters::default(), Counters::default());
                let ta = transmittance::through(estimator, a, blend, 1.0, &mut ra, &mut ca);
                let tb = transmittance::through(estimator, b, blend, 1.0, &mut rb, &mut cb);
                assert_eq!(
                    ta.to_bits(),
                    tb.to_bits(),
                    "ray {i}, {estimator:?}, {blend:?}"
                );
                assert_eq!(ra.next_u32(), rb.next_u32());
                assert_eq!(ca.null_collisions, cb.null_collisions);
                if estimator == ShadowEstimator::Ratio {
                    tentative += cb.null_collisions;
                    fetched += cb.density_samples;
                    estimates += 1;
                }
            }
        });
        // A macrocell of 4 voxels holds at most two of the channels (its own third and,
        // through the apron, a neighbouring one), so at most two of the three are
        // fetched at a tentative collision: the null ones, and at most one per
        // estimate that Russian roulette ends.
        assert!(tentative > 1000, "{tentative} null collisions");
        assert!(
            fetched <= 2 * (tentative + estimates),
            "{fetched} fetches for {tentative} null collisions in {estimates} estimates"
        );
    }

    /// A 21×17×13 volume of `channels` uint8 channels, a third of the voxels 0 and the
    /// rest random (stream `stream`), with a ramp TF for each: empty and dense cells
    /// side by side.
    fn sparse_u8_volume(channels: usize, stream: u64) -> (Arc<Volume>, Vec<TransferFunction>) {
        let d = UVec3::new(21, 17, 13);
        let n = (d.x * d.y * d.z) as usize;
        let mut rng = Rng::new(channels as u64, stream);
        let chans = (0..channels)
            .map(|_| {
                let v: Vec<u8> = (0..n)
                    .map(|_| {
                        let x = rng.next_u32();
                        if x % 3 == 0 { 0 } else { x as u8 }
                    })
                    .collect();
                Arc::new(Channel::new("c", d, VoxelData::U8(v.into())).unwrap())
            })
            .collect();
        let volume = Arc::new(Volume::new(d, glam::Vec3::ONE, chans).unwrap());
        let tf = TransferFunction::new(vec![[0.0, 1.0, 0.5, 0.2]], vec![[0.0, 0.0], [1.0, 0.3]])
            .with_domain(0.0, 255.0);
        (volume, vec![tf; channels])
    }

    /// The compile-time channel counts give exactly the general 1-DDA's walk: the same
    /// hits, the same random numbers left, the same counts.
    #[test]
    fn one_dda_for_n_channels_is_the_general_one_dda() {
        for channels in 1..=4usize {
            let (volume, tfs) = sparse_u8_volume(channels, 1);
            let medium = VolumeMedium::new(volume, Affine3A::IDENTITY, &tfs, 1.0, 4).unwrap();
            for i in 0..400u64 {
                let mut r = Rng::new(99, i);
                let o =
                    glam::Vec3::new(r.next_f32() * 40.0 - 10.0, r.next_f32() * 30.0 - 6.0, -5.0);
                let target = glam::Vec3::new(
                    r.next_f32() * 21.0,
                    r.next_f32() * 17.0,
                    r.next_f32() * 13.0,
                );
                let ray = Ray::new(o, (target - o).normalize());
                let Some(mr) = medium.ray(&ray, 0.0, f32::INFINITY) else {
                    continue;
                };
                let (mut ra, mut rb) = (Rng::new(7, i), Rng::new(7, i));
                let (mut ca, mut cb) = (Counters::default(), Counters::default());
                let a = one_dda(&mr, &mut ra, &mut ca);
                let b = match channels {
                    1 => one_dda_n::<1>(&mr, &mut rb, &mut cb),
                    2 => one_dda_n::<2>(&mr, &mut rb, &mut cb),
                    3 => one_dda_n::<3>(&mr, &mut rb, &mut cb),
                    _ => one_dda_n::<4>(&mr, &mut rb, &mut cb),
                };
                assert_eq!(a, b, "{channels} channels, ray {i}");
                assert_eq!(ca, cb);
                assert_eq!(ra.next_u32(), rb.next_u32());
            }
        }
    }

    /// A packet walks each lane exactly as `one_dda_n` walks its ray alone: the same
    /// hits, the same random numbers left, the same counts in sum; with lanes that have
    /// no ray, rays that miss, a scaled placement (a density scale per ray) and grids
    /// with and without a fine level.
    #[test]
    fn packets_walk_each_lane_as_one_dda_does() {
        fn packet<const N: usize>(medium: &VolumeMedium, seed: u64) {
            let mut found = 0;
            for p in 0..60u64 {
                let mut rays = [None; LANES];
                let mut r = Rng::new(seed, p);
                for (l, ray) in rays.iter_mut().enumerate() {
                    if (p + l as u64) % 7 == 3 {
                        continue;
                    }
                    let o = Vec3::new(r.next_f32() * 60.0 - 15.0, r.next_f32() * 40.0 - 8.0, -9.0);
                    let target = Vec3::new(
                        r.next_f32() * 24.0,
                        r.next_f32() * 20.0,
                        r.next_f32() * 13.0,
                    );
                    let dir = if l == 5 {
                        Vec3::Z
                    } else {
                        (target - o).normalize()
                    };
                    *ray = medium.ray(&Ray::new(o, dir), 0.0, f32::INFINITY);
                }
                let mut rngs: [Rng; LANES] = std::array::from_fn(|l| Rng::new(p, l as u64));
                let mut counters = Counters::default();
                let hits = one_dda_packet::<N>(&rays, &mut rngs, &mut counters);
                found += hits.iter().flatten().count();
                let mut alone = Counters::default();
                for l in 0..LANES {
                    let mut rng = Rng::new(p, l as u64);
                    let hit = rays[l].and_then(|ray| one_dda_n::<N>(&ray, &mut rng, &mut alone));
                    assert_eq!(hits[l], hit, "{N} channels, packet {p}, lane {l}");
                    assert_eq!(rngs[l].next_u32(), rng.next_u32(), "packet {p}, lane {l}");
                }
                assert_eq!(counters, alone, "packet {p}");
            }
            assert!(found > 50, "{N} channels: {found} hits");
        }
        for channels in 1..=4usize {
            let (volume, tfs) = sparse_u8_volume(channels, 2);
            let placements = [
                Affine3A::IDENTITY,
                Affine3A::from_scale(Vec3::new(1.1, 0.8, 1.3)),
            ];
            for (k, placement) in placements.into_iter().enumerate() {
                for cell in [2, 8] {
                    let medium =
                        VolumeMedium::new(volume.clone(), placement, &tfs, 1.0, cell).unwrap();
                    let seed = (channels * 10 + k) as u64 + cell as u64 * 100;
                    match channels {
                        1 => packet::<1>(&medium, seed),
                        2 => packet::<2>(&medium, seed),
                        3 => packet::<3>(&medium, seed),
                        _ => packet::<4>(&medium, seed),
                    }
                }
            }
        }
    }
}
