//! Choosing a volume's macrocell size when nobody else does: a cost model of the
//! traversal evaluated on the fine value ranges, for every candidate size at once.
//!
//! A tracker pays for two things the macrocell size trades against each other: DDA
//! steps (one per macrocell a ray crosses, fewer for larger cells) and tentative
//! collisions (one per unit of majorant optical depth, more for larger cells, whose
//! majorants are looser). Per unit of ray length through a region, for rays in every
//! direction, a grid of edge `S` voxels costs `1.5 / S` steps (1.5 is the mean of
//! `|d_x| + |d_y| + |d_z|` over unit directions) and `Σ_n M_n` tentative collisions.
//! Summed over the volume (steps over the occupied box, which is all a ray is walked
//! through), the model is
//!
//! `cost(S) = 1.5 · V_occupied(S) / S + COLLISION_COST · Σ_cells V_cell · Σ_n M_n(S) · h`
//!
//! with volumes in voxels (partial last cells clipped to the volume, to within a fine
//! cell) and `h` the world length of a voxel (majorants are per world unit). Of these
//! collisions, the `Σ M` of the fine cells are met at every size and cost a density
//! evaluation each (a grid of the fine size meets only those); the rest are rejected
//! by the fine pre-test without one. Only those differ between sizes, so the density
//! evaluations drop out of the comparison, and the model needs no transmittance: both
//! terms stop where rays stop. Shadow rays are not modelled. Only the fine cells'
//! majorants are computed; a coarser size's `M_n(S)` is the max of its fine cells'
//! (see [`choose_size`]), so the model costs one majorant pass, whose result the
//! medium keeps.
//!
//! The choice is made once, when a renderer prepares the volume, for the transfer
//! functions of that moment; a later TF change recomputes the majorants on the same
//! grid.

use crate::macrocell::{GridError, MacrocellGrid};
use crate::majorant::{MajorantGrid, summed};
use glam::UVec3;
use mdwt_core::BakedTf;

/// The macrocell edges (voxels) the choice is made among. The smallest equals the
/// fine cells: a grid of that size is its own fine level (and has no other).
pub const CANDIDATE_SIZES: [u32; 5] = [2, 4, 8, 16, 32];

// Each candidate doubles the one before, so the candidates a fine size divides each
// divide the next, and the size model pools each from the one before.
const _: () = {
    let mut i = 1;
    while i < CANDIDATE_SIZES.len() {
        assert!(CANDIDATE_SIZES[i] == 2 * CANDIDATE_SIZES[i - 1]);
        i += 1;
    }
};

/// The cost of one tentative collision in DDA steps, fitted to the render times at
/// every size of the two workloads of BENCHMARKS.md whose best sizes differ (the
/// Mitsuba blobs, best at 16: 5.3; the 3-channel brain, best at 2 or 4: 5.8) against
/// this model's own step and collision terms, one thread. Collisions that the fine
/// level passes, or that a 2-voxel grid meets, cost a density evaluation more, the
/// same at every size (`Σ M` of the fine cells), so they drop out of the comparison.
pub const COLLISION_COST: f64 = 5.5;

/// The modelled cost of one candidate size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SizeCost {
    /// Macrocell edge in voxels.
    pub size: u32,
    /// DDA steps, per unit of ray length, summed over the volume.
    pub steps: f64,
    /// Tentative collisions, likewise.
    pub collisions: f64,
}

impl SizeCost {
    /// The model's total, in DDA steps.
    pub fn total(&self) -> f64 {
        self.steps + COLLISION_COST * self.collisions
    }
}

/// What [`choose_size`] chose.
#[derive(Clone, Debug)]
pub struct Choice {
    /// The macrocell edge in voxels.
    pub size: u32,
    /// The macrocell ranges of that size, pooled from the fine ones (exactly what a
    /// build at that size reads); `None` when it is the fine size, whose ranges are
    /// the fine ones.
    pub pooled: Option<MacrocellGrid>,
    /// The fine cells' majorants under the TFs of the choice (exactly
    /// [`MajorantGrid::build`] of the fine ranges): the model needs them, and so does
    /// the medium (as its fine level, or as its grid at the fine size).
    pub fine_majorants: MajorantGrid,
    /// Every candidate's modelled cost.
    pub costs: Vec<SizeCost>,
}

/// The candidate size of least modelled cost (ties: the larger) for a volume whose
/// value ranges on small cells are `fine` (every candidate that is a multiple of their
/// size, that size included, is considered; none: `None`), under `tfs` (one per
/// channel) with voxels `voxel_length` world units long.
///
/// The fine cells' majorants are computed once; a coarser candidate's per-channel
/// majorants are modelled as the max of its fine cells' (pooled level by level).
/// That bounds the density as well, and is at most the majorant a grid of that size
/// computes from its pooled range (by one table bin at its ends: a wider range gets a
/// wider rounding pad), which is close enough to rank the sizes.
pub fn choose_size(
    fine: &MacrocellGrid,
    tfs: &[BakedTf],
    voxel_length: f32,
) -> Result<Option<Choice>, GridError> {
    let sizes: Vec<u32> = CANDIDATE_SIZES
        .into_iter()
        .filter(|&s| s >= fine.size() && s % fine.size() == 0)
        .collect();
    if sizes.is_empty() {
        return Ok(None);
    }
    let fine_majorants = MajorantGrid::build(fine, tfs)?;
    let h = voxel_length as f64;
    // The volume's extent to within a fine cell.
    let extent = fine.cell_dims() * fine.size();
    let n = fine.num_channels();
    let mut best: Option<(u32, f64)> = None;
    let mut costs = Vec::with_capacity(sizes.len());
    // The previous candidate's per-channel majorants: size, cells, values (`None`:
    // the fine majorants themselves).
    let mut level: (u32, UVec3, Option<Vec<f32>>) = (fine.size(), fine.cell_dims(), None);
    for size in sizes {
        if size != level.0 {
            // Pooled from the previous candidate (or the fine cells), whose size
            // divides this one: see CANDIDATE_SIZES.
            let from = level.2.as_deref().unwrap_or(fine_majorants.per_channel());
            let (dims, pooled) = pool_max(from, level.1, n, size / level.0);
            level = (size, dims, Some(pooled));
        }
        let cost = match &level.2 {
            None => size_cost(fine_majorants.sums(), level.1, size, extent, h),
            Some(m) => {
                // Each cell's sum as `MajorantGrid::build` sums its cells'.
                let sums: Vec<f32> = m.chunks_exact(n.max(1)).map(summed).collect();
                size_cost(&sums, level.1, size, extent, h)
            }
        };
        costs.push(cost);
        // A tie goes to the larger size (less memory, an empty volume's 32); a
        // non-finite total (absurd majorants) never wins over a finite one.
        let total = cost.total();
        if best.is_none_or(|(_, b)| total <= b || !b.is_finite()) {
            best = Some((size, total));
        }
    }
    let Some((size, _)) = best else {
        return Ok(None);
    };
    let pooled = match size / fine.size() {
        1 => None,
        factor => Some(fine.pooled(factor)?),
    };
    Ok(Some(Choice {
        size,
        pooled,
        fine_majorants,
        costs,
    }))
}

/// Per-channel majorants `m` of `dims` cells (`n` per cell, cell by cell) pooled by
/// `factor` per axis, each coarse value the max of its cells' (partial last cells
/// clipped): the coarse cells' dimensions and majorants.
fn pool_max(m: &[f32], dims: UVec3, n: usize, factor: u32) -> (UVec3, Vec<f32>) {
    let f = factor.max(1);
    let d = dims;
    let coarse = UVec3::new(d.x.div_ceil(f), d.y.div_ceil(f), d.z.div_ceil(f));
    let mut out = vec![0.0f32; coarse.as_u64vec3().element_product() as usize * n];
    // Each source cell, in order, maxed into the coarse cell holding it.
    let mut i = 0;
    for z in 0..d.z {
        for y in 0..d.y {
            let row = ((z / f * coarse.y + y / f) * coarse.x) as usize;
            for x in 0..d.x {
                let cell = row + (x / f) as usize;
                let src = &m[i * n..(i + 1) * n];
                for (o, &v) in out[cell * n..(cell + 1) * n].iter_mut().zip(src) {
                    *o = o.max(v);
                }
                i += 1;
            }
        }
    }
    (coarse, out)
}

/// The model's cost of a grid of `dims` cells of `size` voxels whose summed
/// majorants are `sums` (row by row), in a volume `extent` voxels wide (to within a
/// fine cell) whose voxels are `h` world units long.
fn size_cost(sums: &[f32], dims: UVec3, size: u32, extent: UVec3, h: f64) -> SizeCost {
    // Voxels of cells `lo..=hi` along one axis, the partial last cell clipped.
    let span = |lo: u32, hi: u32, e: u32| ((hi + 1) * size).min(e) - (lo * size).min(e);
    let xs: Vec<f64> = (0..dims.x).map(|x| span(x, x, extent.x) as f64).collect();
    let (mut collisions, mut lo, mut hi) = (0.0, UVec3::MAX, UVec3::ZERO);
    for (r, row) in sums.chunks(dims.x.max(1) as usize).enumerate() {
        let (y, z) = (r as u32 % dims.y.max(1), r as u32 / dims.y.max(1));
        let yz = span(y, y, extent.y) as f64 * span(z, z, extent.z) as f64;
        let mut along = 0.0;
        for (&m, &vx) in row.iter().zip(&xs) {
            along += m as f64 * vx;
        }
        collisions += along * yz;
        if let Some(first) = row.iter().position(|&m| m > 0.0) {
            let last = row.iter().rposition(|&m| m > 0.0).unwrap_or(first);
            lo = lo.min(UVec3::new(first as u32, y, z));
            hi = hi.max(UVec3::new(last as u32, y, z));
        }
    }
    let occupied = if lo.x <= hi.x {
        span(lo.x, hi.x, extent.x) as f64
            * span(lo.y, hi.y, extent.y) as f64
            * span(lo.z, hi.z, extent.z) as f64
    } else {
        0.0
    };
    SizeCost {
        size,
        steps: 1.5 * occupied / size as f64,
        collisions: collisions * h,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use mdwt_core::{Channel, TransferFunction, Volume, VoxelData};
    use std::sync::Arc;

    /// A 64³ volume: `inside` in a ball of radius `r` voxels around the centre, 0
    /// elsewhere.
    fn ball(r: f32, inside: u8) -> Volume {
        let d = UVec3::splat(64);
        let v: Vec<u8> = (0..64u32 * 64 * 64)
            .map(|i| {
                let p = Vec3::new((i % 64) as f32, (i / 64 % 64) as f32, (i / 4096) as f32);
                if (p - Vec3::splat(31.5)).length() < r {
                    inside
                } else {
                    0
                }
            })
            .collect();
        let ch = Channel::new("b", d, VoxelData::U8(v.into())).unwrap();
        Volume::new(d, Vec3::ONE, vec![Arc::new(ch)]).unwrap()
    }

    fn choose(volume: &Volume, opacity: f32) -> (u32, Vec<SizeCost>) {
        let tf = TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0]], vec![[0.0, 0.0], [1.0, 1.0]])
            .with_opacity_scale(opacity);
        let baked = BakedTf::new(&tf, volume.channels()[0].range(), 1.0);
        let fine = MacrocellGrid::build(volume, 2).unwrap();
        let choice = choose_size(&fine, std::slice::from_ref(&baked), 1.0)
            .unwrap()
            .unwrap();
        let cells = choice.pooled.as_ref().unwrap_or(&fine);
        assert_eq!(cells.size(), choice.size);
        assert_eq!(choice.pooled.is_none(), choice.size == fine.size());
        let built = MacrocellGrid::build(volume, cells.size()).unwrap();
        for c in 0..built.num_cells() {
            assert_eq!(cells.range(c, 0), built.range(c, 0));
        }
        // The fine size's modelled majorants are a majorant grid's at that size, and
        // are the ones handed on; a coarser size's lie between the fine cells' and
        // the grid's at its size.
        let at_fine = crate::MajorantGrid::build(&fine, std::slice::from_ref(&baked)).unwrap();
        assert_eq!(choice.fine_majorants.per_channel(), at_fine.per_channel());
        let fine_collisions = choice.costs[0].collisions;
        for cost in &choice.costs {
            let grid = MacrocellGrid::build(volume, cost.size).unwrap();
            let m = crate::MajorantGrid::build(&grid, std::slice::from_ref(&baked)).unwrap();
            let extent = fine.cell_dims() * fine.size();
            let mut collisions = 0.0;
            for c in 0..grid.num_cells() as u32 {
                let d = grid.cell_dims();
                let at = UVec3::new(c % d.x, (c / d.x) % d.y, c / (d.x * d.y));
                let end = ((at + 1) * cost.size).min(extent);
                let voxels = (end - (at * cost.size).min(end))
                    .as_dvec3()
                    .element_product();
                collisions += m.sum(c) as f64 * voxels;
            }
            if cost.size == fine.size() {
                // The same terms, summed in another order.
                assert!((cost.collisions - collisions).abs() <= 1e-12 * collisions);
            } else {
                assert!(cost.collisions <= collisions, "size {}", cost.size);
                assert!(cost.collisions >= fine_collisions, "size {}", cost.size);
            }
        }
        (choice.size, choice.costs)
    }

    #[test]
    fn thin_media_get_large_cells_and_dense_ones_small_cells() {
        let v = ball(20.0, 255);
        let (thin, costs) = choose(&v, 0.001);
        assert_eq!(thin, 32, "{costs:?}");
        let (dense, costs) = choose(&v, 5.0);
        assert_eq!(dense, 2, "{costs:?}");
        // Collisions never fall with the size: a cell's majorant bounds its parts'.
        for w in costs.windows(2) {
            assert!(w[0].size < w[1].size);
            assert!(w[0].collisions <= w[1].collisions);
        }
    }

    #[test]
    fn an_empty_volume_costs_nothing_and_takes_the_largest_candidate() {
        let (size, costs) = choose(&ball(20.0, 0), 1.0);
        assert!(costs.iter().all(|c| c.total() == 0.0));
        assert_eq!(size, 32);
    }

    #[test]
    fn only_multiples_of_the_fine_cell_are_candidates() {
        let v = ball(10.0, 100);
        let fine = MacrocellGrid::build(&v, 8).unwrap();
        let tf = TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0]], vec![[0.0, 0.0], [1.0, 1.0]]);
        let baked = BakedTf::new(&tf, v.channels()[0].range(), 1.0);
        let choice = choose_size(&fine, std::slice::from_ref(&baked), 1.0)
            .unwrap()
            .unwrap();
        let sizes: Vec<u32> = choice.costs.iter().map(|c| c.size).collect();
        assert_eq!(sizes, vec![8, 16, 32]);
        // Cells of 3 voxels divide no candidate.
        let odd = MacrocellGrid::build(&v, 3).unwrap();
        assert!(choose_size(&odd, &[baked], 1.0).unwrap().is_none());
    }
}
