//! 3D-DDA (Amanatides–Woo) through a macrocell grid.

use glam::{IVec3, UVec3, Vec3};

pub mod packet;

/// One step of a traversal: the ray is inside macrocell `cell` (linear index) for
/// `t ∈ [t0, t1]`. Consecutive segments share endpoints, so they tile the traversed
/// interval without gaps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Linear cell index `x + X·(y + Y·z)` of the macrocell grid.
    pub cell: u32,
    /// Entry parameter.
    pub t0: f32,
    /// Exit parameter.
    pub t1: f32,
}

/// A DDA over a grid of `cells` macrocells of edge `cell_size`, in the coordinates of
/// the grid (voxel units: the grid box is `[0, cells·cell_size]`, clipped by the
/// caller's `[t_begin, t_end]`). The ray direction need not be normalised: `t` is the
/// caller's parameter, shared with every other space the ray is traced in.
///
/// A step costs a three-way comparison, one multiply-add and a few integer
/// additions: the linear cell index moves by a precomputed stride, the next face
/// crossing is recomputed from the face coordinate (kept exactly, as a multiple of the
/// cell size) so long rays do not drift, and leaving the grid on an axis is a
/// comparison with a precomputed stop index.
#[derive(Clone, Debug)]
pub struct Dda {
    /// Parameter at which the ray leaves the current cell through each axis' face
    /// (∞ on an axis the ray is parallel to).
    t_next: Vec3,
    /// Grid coordinate of the face the ray leaves through next on each axis.
    face: Vec3,
    /// `±cell_size` (0 when parallel): the face coordinate's step.
    face_step: Vec3,
    origin: Vec3,
    inv_dir: Vec3,
    cell: IVec3,
    step: IVec3,
    /// The cell index on each axis at which the ray has left the grid.
    stop: IVec3,
    /// Linear index of `cell`, and its change per step on each axis.
    linear: i32,
    stride: IVec3,
    t: f32,
    t_end: f32,
}

impl Dda {
    /// Starts a traversal of the interval `[t_begin, t_end]` of `origin + t·dir`.
    /// The interval should lie inside the grid box; points that rounding puts just
    /// outside are clamped into the boundary cells.
    #[inline]
    pub fn new(
        origin: Vec3,
        dir: Vec3,
        t_begin: f32,
        t_end: f32,
        cells: UVec3,
        cell_size: f32,
    ) -> Self {
        let cells = cells.as_ivec3();
        let inv_dir = dir.recip();
        let p = origin + dir * t_begin;
        // Truncation is floor for the non-negative values left after `max` (and maps
        // NaN to 0): no call to a library `floor` on targets without SSE4.1.
        let cell = (p / cell_size).max(Vec3::ZERO).as_ivec3().min(cells - 1);
        let step = IVec3::new(sign(dir.x), sign(dir.y), sign(dir.z));
        let up = step.cmpgt(IVec3::ZERO);
        let face = (cell + IVec3::select(up, IVec3::ONE, IVec3::ZERO)).as_vec3() * cell_size;
        let face_step = step.as_vec3() * cell_size;
        let t_next = Vec3::select(
            step.cmpeq(IVec3::ZERO),
            Vec3::INFINITY,
            (face - origin) * inv_dir,
        );
        let stop = IVec3::select(up, cells, IVec3::splat(-1));
        let stride = IVec3::new(1, cells.x, cells.x * cells.y) * step;
        Self {
            t_next,
            face,
            face_step,
            origin,
            inv_dir,
            linear: cell.x + cells.x * (cell.y + cells.y * cell.z),
            cell,
            step,
            stop,
            stride,
            t: t_begin,
            t_end,
        }
    }

    /// A traversal that has ended: it yields nothing (an empty lane of a packet).
    pub fn ended() -> Self {
        Self::new(Vec3::ZERO, Vec3::X, 0.0, 0.0, UVec3::ONE, 1.0)
    }

    /// The cell the traversal is in.
    pub fn cell(&self) -> UVec3 {
        self.cell.as_uvec3()
    }
}

#[inline(always)]
fn sign(x: f32) -> i32 {
    (x > 0.0) as i32 - (x < 0.0) as i32
}

/// Steps the traversal over the face of one axis (`x`, `y` or `z`).
macro_rules! step_axis {
    ($s:ident, $a:ident) => {{
        let t0 = $s.t;
        // `min(t_end).max(t0)` by comparisons: the same values (a NaN crossing gives
        // t_end), without the NaN-propagation sequences of f32::min/max.
        let tn = $s.t_next.$a;
        let t1 = if tn < $s.t_end { tn } else { $s.t_end };
        let t1 = if t1 > t0 { t1 } else { t0 };
        let cell = $s.linear as u32;
        $s.t = t1;
        $s.cell.$a += $s.step.$a;
        $s.linear += $s.stride.$a;
        $s.face.$a += $s.face_step.$a;
        $s.t_next.$a = ($s.face.$a - $s.origin.$a) * $s.inv_dir.$a;
        if $s.cell.$a == $s.stop.$a {
            // Left the grid: this is the last segment.
            $s.t_end = t1;
        }
        Some(Segment { cell, t0, t1 })
    }};
}

impl Iterator for Dda {
    type Item = Segment;

    #[inline(always)]
    fn next(&mut self) -> Option<Segment> {
        if self.t >= self.t_end {
            return None;
        }
        let tn = self.t_next;
        if tn.x < tn.y {
            if tn.x < tn.z {
                step_axis!(self, x)
            } else {
                step_axis!(self, z)
            }
        } else if tn.y < tn.z {
            step_axis!(self, y)
        } else {
            step_axis!(self, z)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The cells a ray visits found without a DDA: every face crossing of every axis,
    /// sorted, and the cell of each interval's midpoint.
    fn brute_force(
        o: Vec3,
        d: Vec3,
        t0: f32,
        t1: f32,
        cells: UVec3,
        m: f32,
    ) -> Vec<(UVec3, f64, f64)> {
        let (o64, d64) = (o.as_dvec3(), d.as_dvec3());
        let mut ts = vec![t0 as f64, t1 as f64];
        for axis in 0..3 {
            if d64[axis] == 0.0 {
                continue;
            }
            for k in 0..=cells[axis] {
                let t = (k as f64 * m as f64 - o64[axis]) / d64[axis];
                if t > t0 as f64 && t < t1 as f64 {
                    ts.push(t);
                }
            }
        }
        ts.sort_by(f64::total_cmp);
        let mut out: Vec<(UVec3, f64, f64)> = Vec::new();
        for w in ts.windows(2) {
            if w[1] - w[0] < 1e-9 {
                continue;
            }
            let p = o64 + d64 * ((w[0] + w[1]) * 0.5);
            let c = (p / m as f64)
                .floor()
                .as_ivec3()
                .clamp(IVec3::ZERO, cells.as_ivec3() - 1)
                .as_uvec3();
            match out.last_mut() {
                Some(last) if last.0 == c => last.2 = w[1],
                _ => out.push((c, w[0], w[1])),
            }
        }
        out
    }

    fn run(o: Vec3, d: Vec3, cells: UVec3, m: f32) {
        let bx = mdwt_core::Aabb::new(Vec3::ZERO, cells.as_vec3() * m);
        let Some((t0, t1)) = bx.intersect(&mdwt_core::Ray::new(o, d), 0.0, f32::INFINITY) else {
            return;
        };
        let segs: Vec<Segment> = Dda::new(o, d, t0, t1, cells, m).collect();
        // Tiling: no gaps, no overlaps, covers [t0, t1].
        assert_eq!(segs.first().map(|s| s.t0), Some(t0));
        assert_eq!(segs.last().map(|s| s.t1), Some(t1));
        for w in segs.windows(2) {
            assert_eq!(w[0].t1, w[1].t0);
        }
        // Same cells and intervals as the brute-force walk, ignoring slivers that
        // rounding may assign to either neighbour at an edge or corner crossing.
        let scale = (t1 - t0).abs().max(1.0) as f64;
        let tol = 1e-4 * scale;
        let mut merged: Vec<(UVec3, f64, f64)> = Vec::new();
        for s in &segs {
            if ((s.t1 - s.t0) as f64) < tol {
                continue;
            }
            let c = UVec3::new(
                s.cell % cells.x,
                (s.cell / cells.x) % cells.y,
                s.cell / (cells.x * cells.y),
            );
            match merged.last_mut() {
                Some(last) if last.0 == c => last.2 = s.t1 as f64,
                _ => merged.push((c, s.t0 as f64, s.t1 as f64)),
            }
        }
        let reference: Vec<_> = brute_force(o, d, t0, t1, cells, m)
            .into_iter()
            .filter(|s| s.2 - s.1 >= tol)
            .collect();
        assert_eq!(
            merged.len(),
            reference.len(),
            "dda {merged:?}\nbrute {reference:?}"
        );
        for (a, b) in merged.iter().zip(&reference) {
            assert_eq!(a.0, b.0);
            assert!(
                (a.1 - b.1).abs() < 2.0 * tol && (a.2 - b.2).abs() < 2.0 * tol,
                "{a:?} vs {b:?}"
            );
        }
    }

    #[test]
    fn axis_aligned_ray_visits_a_row() {
        let segs: Vec<_> = Dda::new(
            Vec3::new(-1.0, 0.5, 0.5),
            Vec3::X,
            1.0,
            5.0,
            UVec3::new(4, 1, 1),
            1.0,
        )
        .collect();
        let cells: Vec<u32> = segs.iter().map(|s| s.cell).collect();
        assert_eq!(cells, vec![0, 1, 2, 3]);
        assert_eq!(segs[2].t0, 3.0);
        assert_eq!(segs[2].t1, 4.0);
    }

    /// The grid of the degenerate rays below (and of the packet's tests).
    pub(super) const DEGENERATE_CELLS: UVec3 = UVec3::new(4, 3, 5);

    /// Directions with denormal or zero components: infinite reciprocals, and NaN
    /// crossings where a face passes through the origin.
    pub(super) const DEGENERATE_DIRS: [Vec3; 6] = {
        let tiny = f32::from_bits(1);
        [
            Vec3::new(1.0, tiny, 0.0),
            Vec3::new(-1.0, -tiny, tiny),
            Vec3::new(tiny, tiny, 1.0),
            Vec3::new(1.0, 1.0, 1.0),
            Vec3::new(-1.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, -1.0),
        ]
    };

    /// Origins inside, at corners and on faces of [`DEGENERATE_CELLS`].
    pub(super) const DEGENERATE_ORIGINS: [Vec3; 4] = [
        Vec3::new(2.0, 2.0, 2.0),
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(4.0, 3.0, 5.0),
        Vec3::new(1.0, 1.5, 2.0),
    ];

    /// Degenerate directions, origins on faces and rays through edges and corners:
    /// every walk ends, within one step per cell crossed on each axis, and tiles its
    /// interval.
    #[test]
    fn degenerate_rays_end_and_tile_their_interval() {
        let cells = DEGENERATE_CELLS;
        for d in DEGENERATE_DIRS {
            for o in DEGENERATE_ORIGINS {
                let bx = mdwt_core::Aabb::new(Vec3::ZERO, cells.as_vec3());
                let ray = mdwt_core::Ray::new(o, d);
                // A grazing ray can get an unbounded slab interval: walk a bounded one.
                let (t0, t1) = bx.intersect(&ray, 0.0, 100.0).unwrap_or((0.0, 0.0));
                let segs: Vec<Segment> = Dda::new(o, d, t0, t1, cells, 1.0).take(64).collect();
                assert!(segs.len() <= 13, "{o} {d}: {} segments", segs.len());
                for w in segs.windows(2) {
                    assert_eq!(w[0].t1, w[1].t0, "{o} {d}");
                }
                assert!(segs.iter().all(|s| s.cell < 60 && s.t0 <= s.t1), "{o} {d}");
                // (A ray on a far face heading out leaves at once, whatever the slab
                // test made of its grazing axes.)
                if let (Some(first), Some(last)) = (segs.first(), segs.last()) {
                    assert!(first.t0 == t0 && last.t1 <= t1, "{o} {d}: {segs:?}");
                }
            }
        }
    }

    #[test]
    fn negative_directions_and_diagonals() {
        run(
            Vec3::new(9.0, 7.5, 3.3),
            Vec3::new(-1.0, -0.7, 0.1),
            UVec3::new(8, 8, 4),
            1.0,
        );
        run(
            Vec3::new(-2.0, -2.0, -2.0),
            Vec3::ONE,
            UVec3::new(3, 3, 3),
            2.0,
        );
        run(
            Vec3::new(0.5, 0.5, 0.5),
            Vec3::new(0.0, 0.0, 1.0),
            UVec3::new(1, 1, 5),
            1.0,
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]
        #[test]
        fn dda_matches_brute_force(
            ox in -20.0f32..40.0, oy in -20.0f32..40.0, oz in -20.0f32..40.0,
            dx in -1.0f32..1.0, dy in -1.0f32..1.0, dz in -1.0f32..1.0,
            scale in 0.1f32..5.0,
            cx in 1u32..9, cy in 1u32..9, cz in 1u32..9, m in 1u32..5,
            axis_zero in 0usize..4,
        ) {
            let mut d = Vec3::new(dx, dy, dz);
            if axis_zero < 3 { d[axis_zero] = 0.0; }
            prop_assume!(d.length() > 1e-3);
            // Unnormalised directions must work: instances are traced that way.
            run(Vec3::new(ox, oy, oz), d * scale, UVec3::new(cx, cy, cz), m as f32);
        }

        #[test]
        fn rays_starting_inside_tile_their_interval(
            ox in 0.0f32..16.0, oy in 0.0f32..16.0, oz in 0.0f32..16.0,
            dx in -1.0f32..1.0, dy in -1.0f32..1.0, dz in -1.0f32..1.0,
        ) {
            prop_assume!(Vec3::new(dx, dy, dz).length() > 1e-3);
            run(Vec3::new(ox, oy, oz), Vec3::new(dx, dy, dz), UVec3::new(4, 4, 4), 4.0);
        }
    }
}
