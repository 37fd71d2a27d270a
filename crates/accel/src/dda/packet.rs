//! [`Dda`]s of [`LANES`] rays stepped together, lane by lane in vector registers.
//!
//! A scalar DDA step picks its axis with two data-dependent branches, which a
//! predictor gets wrong often (64 % of the brain render's mispredictions were there,
//! BENCHMARKS.md). Here every lane computes the three candidate updates and keeps the
//! chosen one by selects: more arithmetic, no branch, and one instruction for all
//! lanes. Each lane does exactly the scalar step's arithmetic, so lane `i` yields
//! bit for bit the segments `Dda` `i` would (tested below).
//!
//! [`DdaPacket::walk_free`] goes further: it keeps stepping, charging each lane's
//! exponential clocks the optical depth of the cells it crosses, until some lane's
//! clock runs out in its cell, so a tracker leaves the vector loop only where a
//! tentative collision lies. The kernels are chosen at run time: AVX-512VL (the
//! 256-bit operations with 32 registers), AVX2, else a lane-by-lane loop.

use super::Dda;
#[cfg(doc)]
use crate::MajorantGrid;

/// Rays per packet: one 256-bit register of `f32`.
pub const LANES: usize = 8;

/// A lane mask, bit `i` for lane `i`.
pub type Mask = u32;

/// Every lane.
pub const ALL: Mask = (1 << LANES) - 1;

/// The struct-of-arrays state of [`LANES`] [`Dda`]s (see the scalar fields).
#[derive(Clone, Debug)]
pub struct DdaPacket {
    t_next: [[f32; LANES]; 3],
    face: [[f32; LANES]; 3],
    face_step: [[f32; LANES]; 3],
    origin: [[f32; LANES]; 3],
    inv_dir: [[f32; LANES]; 3],
    cell: [[i32; LANES]; 3],
    step: [[i32; LANES]; 3],
    stop: [[i32; LANES]; 3],
    stride: [[i32; LANES]; 3],
    linear: [i32; LANES],
    t: [f32; LANES],
    t_end: [f32; LANES],
}

/// One step of every lane: lane `i` is in `cell[i]` for `t ∈ [t0[i], t1[i]]` when bit
/// `i` of `live` is set; other lanes had already ended (their values mean nothing).
#[derive(Clone, Copy, Debug, Default)]
pub struct PacketSegments {
    /// Lanes that yielded a segment.
    pub live: Mask,
    /// Linear cell index per lane.
    pub cell: [u32; LANES],
    /// Entry parameter per lane.
    pub t0: [f32; LANES],
    /// Exit parameter per lane.
    pub t1: [f32; LANES],
}

impl DdaPacket {
    /// The packet of `lanes` (lane `i` continues `lanes[i]` from where it is).
    pub fn new(lanes: &[Dda; LANES]) -> Self {
        let mut p = Self::ended();
        for (l, d) in lanes.iter().enumerate() {
            p.set(l, d);
        }
        p
    }

    /// A packet whose every lane has ended (see [`set`](Self::set)).
    pub fn ended() -> Self {
        let (f, i) = ([[0.0; LANES]; 3], [[0; LANES]; 3]);
        Self {
            t_next: f,
            face: f,
            face_step: f,
            origin: f,
            inv_dir: f,
            cell: i,
            step: i,
            stop: i,
            stride: i,
            linear: [0; LANES],
            // t = t_end: nothing left to walk.
            t: [0.0; LANES],
            t_end: [0.0; LANES],
        }
    }

    /// Makes lane `l` (below [`LANES`]) continue the walk `d` from where it is.
    #[inline]
    pub fn set(&mut self, l: usize, d: &Dda) {
        for a in 0..3 {
            self.t_next[a][l] = d.t_next[a];
            self.face[a][l] = d.face[a];
            self.face_step[a][l] = d.face_step[a];
            self.origin[a][l] = d.origin[a];
            self.inv_dir[a][l] = d.inv_dir[a];
            self.cell[a][l] = d.cell[a];
            self.step[a][l] = d.step[a];
            self.stop[a][l] = d.stop[a];
            self.stride[a][l] = d.stride[a];
        }
        self.linear[l] = d.linear;
        self.t[l] = d.t;
        self.t_end[l] = d.t_end;
    }

    /// Steps every lane once, as [`Dda::next`] does; a lane whose walk has ended
    /// stays ended (its bit clear in `live`).
    #[inline]
    pub fn step(&mut self) -> PacketSegments {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.step_avx2() };
        }
        self.step_lanes()
    }

    /// [`step`](Self::step) lane by lane, where AVX2 is missing.
    #[inline(always)]
    fn step_lanes(&mut self) -> PacketSegments {
        let mut out = PacketSegments::default();
        for i in 0..LANES {
            let (tx, ty, tz) = (self.t_next[0][i], self.t_next[1][i], self.t_next[2][i]);
            // The scalar step's branches as selects: x if it is strictly nearest, else
            // y if nearer than z (and not beaten by x), else z.
            let x_lt_y = tx < ty;
            let on = [x_lt_y & (tx < tz), !x_lt_y & (ty < tz), false];
            let on = [on[0], on[1], !(on[0] | on[1])];
            let tn = if on[0] {
                tx
            } else if on[1] {
                ty
            } else {
                tz
            };
            let t0 = self.t[i];
            let t_end = self.t_end[i];
            let t1 = if tn < t_end { tn } else { t_end };
            let t1 = if t1 > t0 { t1 } else { t0 };
            let alive = t0 < t_end;
            out.live |= (alive as Mask) << i;
            out.cell[i] = self.linear[i] as u32;
            out.t0[i] = t0;
            out.t1[i] = t1;
            let mut left = false;
            let mut stride = 0;
            for (a, &on) in on.iter().enumerate() {
                let moved = alive & on;
                let cell = self.cell[a][i] + self.step[a][i];
                let face = self.face[a][i] + self.face_step[a][i];
                let next = (face - self.origin[a][i]) * self.inv_dir[a][i];
                self.cell[a][i] = if moved { cell } else { self.cell[a][i] };
                self.face[a][i] = if moved { face } else { self.face[a][i] };
                self.t_next[a][i] = if moved { next } else { self.t_next[a][i] };
                stride += if moved { self.stride[a][i] } else { 0 };
                left |= moved & (cell == self.stop[a][i]);
            }
            self.linear[i] += stride;
            self.t[i] = if alive { t1 } else { t0 };
            self.t_end[i] = if left { t1 } else { t_end };
        }
        out
    }
}

/// Where [`DdaPacket::walk_free`] stopped: the last step's segments, and the lanes in
/// whose segment a clock runs out (`pending`, their clocks not charged for it) and
/// the lanes still walking (`active`, `pending` among them).
#[derive(Clone, Copy, Debug, Default)]
pub struct Crossing {
    /// The last step's segments.
    pub segments: PacketSegments,
    /// Lanes with a clock running out in their segment.
    pub pending: Mask,
    /// Lanes whose walk goes on.
    pub active: Mask,
}

impl DdaPacket {
    /// Steps the `active` lanes through cells in which none of their `N` clocks runs
    /// out, charging each clock `k` of lane `i` the optical depth `(t1 − t0) · m`
    /// crossed (`m` the `k`-th of the cell's `N` majorants in `values`, cell by cell
    /// as [`MajorantGrid::per_channel`] holds them, times
    /// `scale[i]`), until a lane's clock would run out in its segment or every walk has
    /// ended; lanes whose walk ends leave `active`. Each lane's arithmetic is the
    /// scalar free crossing's. `values` must hold every cell the lanes visit (a cell
    /// beyond it reads the last one: no walk over its own grid goes there).
    #[inline]
    pub fn walk_free<const N: usize>(
        &mut self,
        values: &[f32],
        scale: &[f32; LANES],
        clocks: &mut [[f32; LANES]; N],
        active: Mask,
    ) -> Crossing {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512vl") {
                // SAFETY: the CPU has AVX-512VL (and so AVX2).
                return unsafe { self.walk_free_avx512::<N>(values, scale, clocks, active) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2.
                return unsafe { self.walk_free_avx2::<N>(values, scale, clocks, active) };
            }
        }
        self.walk_free_lanes::<N>(values, scale, clocks, active)
    }

    /// [`walk_free`](Self::walk_free) lane by lane, where AVX2 is missing.
    fn walk_free_lanes<const N: usize>(
        &mut self,
        values: &[f32],
        scale: &[f32; LANES],
        clocks: &mut [[f32; LANES]; N],
        mut active: Mask,
    ) -> Crossing {
        loop {
            let segments = self.step_lanes();
            active &= segments.live;
            let mut pending = 0;
            for i in (0..LANES).filter(|&i| active & (1 << i) != 0) {
                let cell = (segments.cell[i] as usize * N).min(values.len().saturating_sub(N));
                let len = segments.t1[i] - segments.t0[i];
                let depth: [f32; N] = std::array::from_fn(|k| {
                    len * (values.get(cell + k).unwrap_or(&0.0) * scale[i])
                });
                if (0..N).all(|k| clocks[k][i] >= depth[k]) {
                    for k in 0..N {
                        clocks[k][i] -= depth[k];
                    }
                } else {
                    pending |= 1 << i;
                }
            }
            if pending != 0 || active == 0 {
                return Crossing {
                    segments,
                    pending,
                    active,
                };
            }
        }
    }
}

/// The AVX kernels of [`DdaPacket::step`] and [`DdaPacket::walk_free`] under the
/// target features `$features`: compiled twice, for AVX2 and for AVX-512VL (the same
/// 256-bit operations, with 32 vector registers to keep the walks' state in instead
/// of 16), so each walk inlines its own step.
macro_rules! packet_kernels {
    ($step:ident, $walk:ident, $features:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        #[inline]
        fn $step(&mut self) -> PacketSegments {
            use std::arch::x86_64::*;
            // SAFETY (every unaligned load and store below): each array holds LANES = 8
            // values of 4 bytes, one 256-bit register.
            let ld = |a: &[f32; LANES]| unsafe { _mm256_loadu_ps(a.as_ptr()) };
            let ldi = |a: &[i32; LANES]| unsafe { _mm256_loadu_si256(a.as_ptr().cast()) };
            let st = |a: &mut [f32; LANES], v| unsafe { _mm256_storeu_ps(a.as_mut_ptr(), v) };
            let sti =
                |a: &mut [i32; LANES], v| unsafe { _mm256_storeu_si256(a.as_mut_ptr().cast(), v) };
            let lt = |a, b| _mm256_cmp_ps::<_CMP_LT_OQ>(a, b);
            let (tx, ty, tz) = (
                ld(&self.t_next[0]),
                ld(&self.t_next[1]),
                ld(&self.t_next[2]),
            );
            let x_lt_y = lt(tx, ty);
            let on_x = _mm256_and_ps(x_lt_y, lt(tx, tz));
            let on_y = _mm256_andnot_ps(x_lt_y, lt(ty, tz));
            let on_z = _mm256_andnot_ps(
                _mm256_or_ps(on_x, on_y),
                _mm256_castsi256_ps(_mm256_set1_epi32(-1)),
            );
            let tn = _mm256_blendv_ps(_mm256_blendv_ps(tz, ty, on_y), tx, on_x);
            let (t0, t_end) = (ld(&self.t), ld(&self.t_end));
            let t1 = _mm256_blendv_ps(t_end, tn, lt(tn, t_end));
            let t1 = _mm256_blendv_ps(t0, t1, lt(t0, t1));
            let alive = lt(t0, t_end);
            let mut out = PacketSegments {
                live: _mm256_movemask_ps(alive) as Mask,
                ..PacketSegments::default()
            };
            let linear = ldi(&self.linear);
            sti(bytemuck_u32(&mut out.cell), linear);
            st(&mut out.t0, t0);
            st(&mut out.t1, t1);
            let mut stride = _mm256_setzero_si256();
            let mut left = _mm256_setzero_si256();
            for (a, on) in [on_x, on_y, on_z].into_iter().enumerate() {
                let moved = _mm256_castps_si256(_mm256_and_ps(alive, on));
                let old = ldi(&self.cell[a]);
                let cell = _mm256_add_epi32(old, ldi(&self.step[a]));
                sti(&mut self.cell[a], _mm256_blendv_epi8(old, cell, moved));
                let old = ld(&self.face[a]);
                let face = _mm256_add_ps(old, ld(&self.face_step[a]));
                let next = _mm256_mul_ps(
                    _mm256_sub_ps(face, ld(&self.origin[a])),
                    ld(&self.inv_dir[a]),
                );
                let m = _mm256_castsi256_ps(moved);
                st(&mut self.face[a], _mm256_blendv_ps(old, face, m));
                let old = ld(&self.t_next[a]);
                st(&mut self.t_next[a], _mm256_blendv_ps(old, next, m));
                stride = _mm256_add_epi32(stride, _mm256_and_si256(moved, ldi(&self.stride[a])));
                left = _mm256_or_si256(
                    left,
                    _mm256_and_si256(moved, _mm256_cmpeq_epi32(cell, ldi(&self.stop[a]))),
                );
            }
            sti(&mut self.linear, _mm256_add_epi32(linear, stride));
            st(&mut self.t, _mm256_blendv_ps(t0, t1, alive));
            st(
                &mut self.t_end,
                _mm256_blendv_ps(t_end, t1, _mm256_castsi256_ps(left)),
            );
            out
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        #[inline]
        fn $walk<const N: usize>(
            &mut self,
            values: &[f32],
            scales: &[f32; LANES],
            clocks: &mut [[f32; LANES]; N],
            mut active: Mask,
        ) -> Crossing {
            use std::arch::x86_64::*;
            // SAFETY: as in `step_avx2`.
            let ld = |a: &[f32; LANES]| unsafe { _mm256_loadu_ps(a.as_ptr()) };
            let scale = ld(scales);
            if values.len() < N {
                return Crossing::default();
            }
            // The last cell of `values`: a lane's cell is clamped to it, so that a broken
            // promise reads inside (inactive lanes read a cell too, and are masked).
            let last = u32::try_from(values.len() / N - 1).unwrap_or(u32::MAX);
            loop {
                let segments = self.$step();
                active &= segments.live;
                if active == 0 {
                    return Crossing {
                        segments,
                        pending: 0,
                        active,
                    };
                }
                let len = _mm256_sub_ps(ld(&segments.t1), ld(&segments.t0));
                let on = lane_mask(active);
                let mut free = on;
                // The lanes' majorants, one register per channel.
                let maj: [__m256; N] = if N == 4 {
                    // Four channels: each lane's majorants are one 16-byte row, so four
                    // row loads per half and a 4 × 4 transpose replace four gathers
                    // (on Zen 3 the gathers were 40 % of this walk, and lane by lane
                    // loads as below took 40 % more samples than this).
                    let row = |i: usize| {
                        let c = segments.cell[i].min(last) as usize * 4;
                        // SAFETY: `c + 3 < values.len()` by the clamp.
                        unsafe { _mm_loadu_ps(values.as_ptr().add(c)) }
                    };
                    let a0 = _mm256_set_m128(row(4), row(0));
                    let a1 = _mm256_set_m128(row(5), row(1));
                    let a2 = _mm256_set_m128(row(6), row(2));
                    let a3 = _mm256_set_m128(row(7), row(3));
                    let (t0, t1) = (_mm256_unpacklo_ps(a0, a1), _mm256_unpackhi_ps(a0, a1));
                    let (t2, t3) = (_mm256_unpacklo_ps(a2, a3), _mm256_unpackhi_ps(a2, a3));
                    let m = [
                        _mm256_shuffle_ps::<0b01_00_01_00>(t0, t2),
                        _mm256_shuffle_ps::<0b11_10_11_10>(t0, t2),
                        _mm256_shuffle_ps::<0b01_00_01_00>(t1, t3),
                        _mm256_shuffle_ps::<0b11_10_11_10>(t1, t3),
                    ];
                    std::array::from_fn(|k| m[k])
                } else {
                    // Fewer or more channels: lane by lane loads into registers (on
                    // Zen 3, a third fewer profile samples in this walk than with a
                    // gather per channel, on one channel and on three).
                    let base: [usize; LANES] =
                        std::array::from_fn(|i| segments.cell[i].min(last) as usize * N);
                    let mut m = [_mm256_setzero_ps(); N];
                    for (k, m) in m.iter_mut().enumerate() {
                        // SAFETY: `base[i] + k < values.len()` by the clamp.
                        let v = |i: usize| unsafe { *values.get_unchecked(base[i] + k) };
                        *m = _mm256_set_ps(v(7), v(6), v(5), v(4), v(3), v(2), v(1), v(0));
                    }
                    m
                };
                let mut depth = [_mm256_setzero_ps(); N];
                for (k, d) in depth.iter_mut().enumerate() {
                    *d = _mm256_mul_ps(len, _mm256_mul_ps(maj[k], scale));
                    let c = ld(&clocks[k]);
                    free = _mm256_and_ps(free, _mm256_cmp_ps::<_CMP_GE_OQ>(c, *d));
                }
                // The lanes that are free are charged; pending ones stop in this segment.
                let pending = active & !(_mm256_movemask_ps(free) as Mask);
                for (k, d) in depth.iter().enumerate() {
                    let c = ld(&clocks[k]);
                    let charged = _mm256_blendv_ps(c, _mm256_sub_ps(c, *d), free);
                    // SAFETY: as above.
                    unsafe { _mm256_storeu_ps(clocks[k].as_mut_ptr(), charged) };
                }
                if pending == 0 {
                    continue;
                }
                return Crossing {
                    segments,
                    pending,
                    active,
                };
            }
        }
    };
}

impl DdaPacket {
    packet_kernels!(step_avx2, walk_free_avx2, "avx2");
    packet_kernels!(step_avx512, walk_free_avx512, "avx2,avx512f,avx512vl");
}

/// Lane mask bits as a vector mask (all ones in the lanes whose bit is set).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn lane_mask(m: Mask) -> std::arch::x86_64::__m256 {
    use std::arch::x86_64::*;
    let bits = _mm256_set_epi32(128, 64, 32, 16, 8, 4, 2, 1);
    let on = _mm256_and_si256(_mm256_set1_epi32(m as i32), bits);
    _mm256_castsi256_ps(_mm256_cmpeq_epi32(on, bits))
}

/// The cell indices as the `i32` lanes they are computed in.
#[cfg(target_arch = "x86_64")]
fn bytemuck_u32(a: &mut [u32; LANES]) -> &mut [i32; LANES] {
    // SAFETY: u32 and i32 have the same size and alignment, and every bit pattern is
    // valid for both.
    unsafe { &mut *(a as *mut [u32; LANES]).cast::<[i32; LANES]>() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MajorantGrid;
    use glam::{UVec3, Vec3};
    use proptest::prelude::*;

    /// Steps a packet until every lane ends and compares each lane's segments with its
    /// scalar DDA's, bit for bit.
    fn same_as_scalar(lanes: [Dda; LANES]) {
        same_as_scalar_by(lanes.clone(), DdaPacket::step);
        same_as_scalar_by(lanes, DdaPacket::step_lanes);
    }

    fn same_as_scalar_by(lanes: [Dda; LANES], step: fn(&mut DdaPacket) -> PacketSegments) {
        let mut packet = DdaPacket::new(&lanes);
        let mut got: [Vec<(u32, u32, u32)>; LANES] = Default::default();
        for _ in 0..10_000 {
            let s = step(&mut packet);
            if s.live == 0 {
                break;
            }
            for (i, g) in got.iter_mut().enumerate() {
                if s.live & (1 << i) != 0 {
                    g.push((s.cell[i], s.t0[i].to_bits(), s.t1[i].to_bits()));
                }
            }
        }
        for (i, lane) in lanes.into_iter().enumerate() {
            let want: Vec<_> = lane
                .map(|s| (s.cell, s.t0.to_bits(), s.t1.to_bits()))
                .collect();
            assert_eq!(got[i], want, "lane {i}");
        }
    }

    fn dda(o: Vec3, d: Vec3, cells: UVec3, m: f32) -> Dda {
        let bx = mdwt_core::Aabb::new(Vec3::ZERO, cells.as_vec3() * m);
        let (t0, t1) = bx
            .intersect(&mdwt_core::Ray::new(o, d), 0.0, 100.0)
            .unwrap_or((0.0, 0.0));
        Dda::new(o, d, t0, t1, cells, m)
    }

    /// The scalar DDA's degenerate rays, two ordinary directions filling the packet.
    #[test]
    fn degenerate_lanes_match_their_scalar_walks() {
        use crate::dda::tests::{DEGENERATE_CELLS, DEGENERATE_DIRS, DEGENERATE_ORIGINS};
        let mut dirs = [Vec3::new(0.3, -0.2, 0.9); LANES];
        dirs[..DEGENERATE_DIRS.len()].copy_from_slice(&DEGENERATE_DIRS);
        dirs[LANES - 1] = Vec3::X;
        for o in DEGENERATE_ORIGINS {
            same_as_scalar(std::array::from_fn(|i| {
                dda(o, dirs[i], DEGENERATE_CELLS, 1.0)
            }));
        }
    }

    /// The AVX free walks and the lane-by-lane one stop at the same steps with the same
    /// lanes pending and active and the same clocks, bit for bit, over grids with empty
    /// cells, and a pending lane's segment is the scalar DDA's.
    #[test]
    fn free_walks_agree_lane_by_lane() {
        type Kernel<const N: usize> =
            fn(&mut DdaPacket, &[f32], &[f32; LANES], &mut [[f32; LANES]; N], Mask) -> Crossing;
        fn walks<const N: usize>(seed: u64) {
            let mut kernels: Vec<Kernel<N>> = vec![DdaPacket::walk_free::<N>];
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2.
                    kernels.push(|p, v, s, c, a| unsafe { p.walk_free_avx2::<N>(v, s, c, a) });
                }
                if std::arch::is_x86_feature_detected!("avx512vl") {
                    // SAFETY: the CPU has AVX-512VL.
                    kernels.push(|p, v, s, c, a| unsafe { p.walk_free_avx512::<N>(v, s, c, a) });
                }
            }
            for kernel in kernels {
                walks_by::<N>(seed, kernel);
            }
        }
        fn walks_by<const N: usize>(seed: u64, kernel: Kernel<N>) {
            let mut r = mdwt_core::Rng::new(seed, N as u64);
            let cells = UVec3::new(7, 5, 6);
            let count = (cells.x * cells.y * cells.z) as usize * N;
            let values: Vec<f32> = (0..count)
                .map(|_| {
                    let v = r.next_f32();
                    if v < 0.4 { 0.0 } else { v * 3.0 }
                })
                .collect();
            let grid = MajorantGrid::from_per_channel(N, values);
            for _ in 0..40 {
                let lanes: [Dda; LANES] = std::array::from_fn(|_| {
                    let o = Vec3::new(r.next_f32() * 30.0 - 8.0, r.next_f32() * 20.0 - 5.0, -3.0);
                    let t = Vec3::new(
                        r.next_f32() * 14.0,
                        r.next_f32() * 10.0,
                        r.next_f32() * 12.0,
                    );
                    dda(o, (t - o).normalize(), cells, 2.0)
                });
                let scale: [f32; LANES] = std::array::from_fn(|_| 0.5 + r.next_f32());
                let clocks: [[f32; LANES]; N] =
                    std::array::from_fn(|_| std::array::from_fn(|_| r.next_f32() * 4.0));
                let (mut a, mut b) = (DdaPacket::new(&lanes), DdaPacket::new(&lanes));
                let (mut ca, mut cb) = (clocks, clocks);
                let (mut active_a, mut active_b) = (ALL, ALL);
                for _ in 0..200 {
                    let x = kernel(&mut a, grid.per_channel(), &scale, &mut ca, active_a);
                    let y = b.walk_free_lanes::<N>(grid.per_channel(), &scale, &mut cb, active_b);
                    assert_eq!((x.pending, x.active), (y.pending, y.active));
                    for i in (0..LANES).filter(|&i| x.active & (1 << i) != 0) {
                        let (s, t) = (x.segments, y.segments);
                        assert_eq!(
                            (s.cell[i], s.t0[i].to_bits()),
                            (t.cell[i], t.t0[i].to_bits())
                        );
                        assert_eq!(s.t1[i].to_bits(), t.t1[i].to_bits());
                    }
                    assert_eq!(
                        ca.map(|c| c.map(f32::to_bits)),
                        cb.map(|c| c.map(f32::to_bits))
                    );
                    if x.active == 0 {
                        break;
                    }
                    // A pending lane's clocks run out: give them a fresh draw, as a
                    // tracker would after its collisions, and walk on.
                    for i in (0..LANES).filter(|&i| x.pending & (1 << i) != 0) {
                        for k in 0..N {
                            let fresh = r.next_f32() * 4.0;
                            (ca[k][i], cb[k][i]) = (fresh, fresh);
                        }
                    }
                    (active_a, active_b) = (x.active, y.active);
                }
            }
        }
        walks::<1>(1);
        walks::<2>(2);
        walks::<3>(3);
        walks::<4>(4);
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]
        #[test]
        fn lanes_match_their_scalar_walks(
            o in proptest::array::uniform8((-20.0f32..40.0, -20.0f32..40.0, -20.0f32..40.0)),
            d in proptest::array::uniform8((-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0)),
            zero in proptest::array::uniform8(0usize..6),
            cx in 1u32..9, cy in 1u32..9, cz in 1u32..9, m in 1u32..5,
        ) {
            let cells = UVec3::new(cx, cy, cz);
            same_as_scalar(std::array::from_fn(|i| {
                let mut dir = Vec3::new(d[i].0, d[i].1, d[i].2);
                if zero[i] < 3 {
                    dir[zero[i]] = 0.0;
                }
                dir = if dir.length() > 1e-3 { dir } else { Vec3::X };
                dda(Vec3::new(o[i].0, o[i].1, o[i].2), dir, cells, m as f32)
            }));
        }
    }
}
