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
//! terms stop where rays stop. Shadow rays are not modelled.
//!
//! The choice is made once, when a renderer prepares the volume, for the transfer
//! functions of that moment; a later TF change recomputes the majorants on the same
//! grid.

use crate::macrocell::{GridError, MacrocellGrid};
use crate::majorant::{SigmaMemo, summed};
use glam::UVec3;
use mdwt_core::BakedTf;

/// The macrocell edges (voxels) the choice is made among. The smallest equals the
/// fine cells: a grid of that size is its own fine level (and has no other).
pub const CANDIDATE_SIZES: [u32; 5] = [2, 4, 8, 16, 32];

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
    /// Every candidate's modelled cost.
    pub costs: Vec<SizeCost>,
}

/// The candidate size of least modelled cost (ties: the larger) for a volume whose
/// value ranges on small cells are `fine` (every candidate that is a multiple of their
/// size, that size included, is considered; none: `None`), under `tfs` (one per
/// channel) with voxels `voxel_length` world units long. Each candidate's majorants
/// are summed as they are computed, and only the chosen size's pooled ranges are kept.
pub fn choose_size(
    fine: &MacrocellGrid,
    tfs: &[BakedTf],
    voxel_length: f32,
) -> Result<Option<Choice>, GridError> {
    let mut best: Option<(u32, f64)> = None;
    let mut costs = Vec::new();
    let h = voxel_length as f64;
    // The volume's extent to within a fine cell.
    let extent = fine.cell_dims() * fine.size();
    let mut chosen: Option<MacrocellGrid> = None;
    for size in CANDIDATE_SIZES {
        if size < fine.size() || size % fine.size() != 0 {
            continue;
        }
        // The fine size is the fine ranges themselves: no copy of them.
        let pooled = match size / fine.size() {
            1 => None,
            factor => Some(fine.pooled(factor)?),
        };
        let cells = pooled.as_ref().unwrap_or(fine);
        let cost = size_cost(cells, tfs, extent, h);
        costs.push(cost);
        // A tie goes to the larger size (less memory, an empty volume's 32); a
        // non-finite total (absurd majorants) never wins over a finite one.
        let total = cost.total();
        if best.is_none_or(|(_, b)| total <= b || !b.is_finite()) {
            best = Some((size, total));
            chosen = pooled;
        }
    }
    let Some((size, _)) = best else {
        return Ok(None);
    };
    Ok(Some(Choice {
        size,
        pooled: chosen,
        costs,
    }))
}

/// The model's cost of the grid `cells` under `tfs`, in a volume `extent` voxels
/// wide (to within a fine cell) whose voxels are `h` world units long: the
/// majorants summed cell by cell as they are computed, without keeping them.
fn size_cost(cells: &MacrocellGrid, tfs: &[BakedTf], extent: UVec3, h: f64) -> SizeCost {
    let size = cells.size();
    // Voxels of the box of cells [lo, hi], partial last cells clipped.
    let voxels = |lo: UVec3, hi: UVec3| {
        let end = ((hi + 1) * size).min(extent);
        (end - (lo * size).min(end)).as_dvec3().element_product()
    };
    let n = cells.num_channels();
    let d = cells.cell_dims();
    let (mut collisions, mut lo, mut hi) = (0.0, UVec3::MAX, UVec3::ZERO);
    let mut memo = SigmaMemo::new(n);
    let mut per_channel = vec![0.0f32; n];
    for z in 0..d.z {
        for y in 0..d.y {
            for x in 0..d.x {
                let c = UVec3::new(x, y, z);
                let cell = cells.linear(c) as usize;
                // The summed majorant MajorantGrid::build computes, the same way.
                memo.cell_majorants(cells, cell, tfs, &mut per_channel);
                let sum = summed(&per_channel);
                if sum > 0.0 {
                    (lo, hi) = (lo.min(c), hi.max(c));
                }
                collisions += sum as f64 * voxels(c, c);
            }
        }
    }
    let occupied = if lo.x <= hi.x { voxels(lo, hi) } else { 0.0 };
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
        // Each candidate's summed majorants are those of a majorant grid at its size.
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
            assert_eq!(cost.collisions, collisions, "size {}", cost.size);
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
