//! Fine majorants looked up at a point: a second, finer level of majorants that lets a
//! tracker reject most null collisions without evaluating a density.
//!
//! Trackers step the coarse macrocell grid (few cells per ray, cheap to traverse) and
//! test each tentative collision under the coarse majorant `M` against a threshold
//! `ξ·M`: the collision is real when `σ > ξ·M`. The fine majorant `m` of the small
//! cell holding the point bounds `σ` there, so `ξ·M ≥ m` already proves the collision
//! null, with the same random number and therefore the same decision: the density is
//! evaluated only where `ξ·M < m`, which for tight fine cells is close to where the
//! collision is real. Where `m = 0` the medium is empty at the point (a ratio-tracking
//! weight there is exactly 1).

use crate::macrocell::{GridError, MacrocellGrid};
use crate::majorant::MajorantGrid;
use glam::{UVec3, Vec3};
use mdwt_core::memory::OutOfMemory;
use mdwt_core::{BakedTf, Volume};
use std::sync::Arc;

/// Ranges and majorants of small cells (`size` voxels per edge), addressed by
/// grid-space point.
#[derive(Clone, Debug)]
pub struct FineMajorants {
    cells: Arc<MacrocellGrid>,
    majorants: MajorantGrid,
    inv_size: f32,
    max_cell: UVec3,
}

impl FineMajorants {
    /// Builds the value ranges of `volume` on cells of `size³` voxels and their
    /// majorants under `tfs` (one per channel). Fails before allocating when the grids
    /// would not fit.
    pub fn build(volume: &Volume, size: u32, tfs: &[BakedTf]) -> Result<Self, GridError> {
        let cells = Arc::new(MacrocellGrid::build(volume, size)?);
        Ok(Self::from_cells(cells, tfs)?)
    }

    /// The majorants under `tfs` of value ranges built beforehand (with
    /// [`MacrocellGrid::build`] at the fine cell size), so that instances of one volume
    /// share the ranges and read no voxel.
    pub fn from_cells(cells: Arc<MacrocellGrid>, tfs: &[BakedTf]) -> Result<Self, OutOfMemory> {
        let majorants = MajorantGrid::build(&cells, tfs)?;
        Ok(Self::with_majorants(cells, majorants))
    }

    /// The fine level of value ranges `cells` and their majorants computed beforehand
    /// ([`MajorantGrid::build`] of `cells`, as the size model computes them), so that
    /// nothing is computed twice. The caller vouches that `majorants` belong to
    /// `cells`.
    pub fn with_majorants(cells: Arc<MacrocellGrid>, majorants: MajorantGrid) -> Self {
        Self {
            inv_size: 1.0 / cells.size() as f32,
            max_cell: cells.cell_dims() - 1,
            cells,
            majorants,
        }
    }

    /// The fine value ranges (shareable between instances of the volume).
    pub fn cells(&self) -> &Arc<MacrocellGrid> {
        &self.cells
    }

    /// The bytes [`FineMajorants::build`] would hold for a `dims` volume of `channels`
    /// channels on cells of `size` voxels (ranges, then per-channel, summed and max
    /// majorants), to decide beforehand whether a fine level is worth its memory.
    pub fn bytes_for(dims: UVec3, channels: usize, size: u32) -> u64 {
        let size = size.max(1);
        let cells = (dims.x.div_ceil(size) as u64)
            * (dims.y.div_ceil(size) as u64)
            * (dims.z.div_ceil(size) as u64);
        cells * (8 * channels as u64 + 4 * (channels as u64 + 2))
    }

    /// Recomputes the majorants for new transfer functions from the cached ranges (no
    /// voxel is read). On an error nothing changes.
    pub fn set_transfer_functions(&mut self, tfs: &[BakedTf]) -> Result<(), OutOfMemory> {
        self.majorants = MajorantGrid::build(&self.cells, tfs)?;
        Ok(())
    }

    /// Linear index of the cell holding grid-space point `q`, clamped into the grid
    /// (a point just outside the box is sampled as at the box, in the edge cell).
    #[inline(always)]
    pub fn cell_at(&self, q: Vec3) -> u32 {
        // Truncation is floor for the non-negative values `max` leaves (NaN → 0).
        let c = (q * self.inv_size).max(Vec3::ZERO).as_uvec3();
        let c = UVec3::select(c.cmplt(self.max_cell), c, self.max_cell);
        self.cells.linear(c)
    }

    /// The majorants of the fine cells.
    #[inline(always)]
    pub fn majorants(&self) -> &MajorantGrid {
        &self.majorants
    }

    /// Bytes of ranges and majorants.
    pub fn bytes(&self) -> usize {
        self.cells.bytes() + self.majorants.bytes()
    }

    /// Bytes of the majorants alone (what an instance adds when it shares the ranges).
    pub fn majorant_bytes(&self) -> usize {
        self.majorants.bytes()
    }

    /// Cell edge in voxels.
    pub fn size(&self) -> u32 {
        self.cells.size()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdwt_core::{Channel, Rng, TransferFunction, VoxelData};
    use proptest::prelude::*;
    use std::sync::Arc;

    fn random_volume(rng: &mut Rng, dims: UVec3, channels: usize) -> Volume {
        let n = (dims.x * dims.y * dims.z) as usize;
        let chans = (0..channels)
            .map(|c| {
                let data = if c % 2 == 0 {
                    VoxelData::U8(
                        (0..n)
                            .map(|_| {
                                // Mostly empty, so that many fine cells have majorant 0.
                                if rng.next_f32() < 0.6 {
                                    0
                                } else {
                                    rng.next_u32() as u8
                                }
                            })
                            .collect::<Vec<_>>()
                            .into(),
                    )
                } else {
                    VoxelData::F32(
                        (0..n)
                            .map(|_| match rng.next_u32() % 30 {
                                0 => f32::NAN,
                                1 => f32::INFINITY,
                                _ => rng.next_f32() * 10.0 - 2.0,
                            })
                            .collect::<Vec<_>>()
                            .into(),
                    )
                };
                Arc::new(Channel::new("r", dims, data).unwrap())
            })
            .collect();
        Volume::new(dims, Vec3::ONE, chans).unwrap()
    }

    fn random_tf(rng: &mut Rng) -> TransferFunction {
        let k = 1 + (rng.next_u32() % 5) as usize;
        let mut xs: Vec<f32> = (0..k).map(|_| rng.next_f32()).collect();
        xs.sort_by(f32::total_cmp);
        let opacity = xs
            .iter()
            .map(|&x| {
                [
                    x,
                    if rng.next_f32() < 0.3 {
                        0.0
                    } else {
                        rng.next_f32()
                    },
                ]
            })
            .collect();
        TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0]], opacity)
            .with_opacity_scale(8.0 * rng.next_f32())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        /// At every point, inside the box, on cell faces and just outside, the fine
        /// majorant of the cell `cell_at` names bounds each channel's extinction, their
        /// sum and their max: the pre-test may reject a collision only where the
        /// density test would have.
        #[test]
        fn fine_majorants_bound_the_density_at_every_point(
            seed in any::<u64>(), dx in 1u32..14, dy in 1u32..14, dz in 1u32..14,
            size in 1u32..5, channels in 1usize..4, unit in 0.25f32..4.0,
        ) {
            let mut rng = Rng::new(seed, 5);
            let dims = UVec3::new(dx, dy, dz);
            let volume = random_volume(&mut rng, dims, channels);
            let tfs: Vec<BakedTf> = volume
                .channels()
                .iter()
                .map(|c| BakedTf::new(&random_tf(&mut rng), c.range(), unit))
                .collect();
            let fine = FineMajorants::build(&volume, size, &tfs).unwrap();
            prop_assert_eq!(fine.bytes() as u64, FineMajorants::bytes_for(dims, channels, size));
            let m = fine.majorants();
            let hi = dims.as_vec3();
            for s in 0..400 {
                let mut q = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * hi;
                let axis = (rng.next_u32() % 3) as usize;
                match s % 4 {
                    // On a cell face, or an ulp either side of it.
                    1 => q[axis] = ((q[axis] as u32 / size) * size) as f32,
                    2 => q[axis] = f32::from_bits((((q[axis] as u32 / size) * size) as f32).to_bits().saturating_sub(1)),
                    // Just outside the box.
                    3 => q[axis] = if rng.next_f32() < 0.5 { -1e-3 } else { hi[axis] + 1e-3 },
                    _ => {}
                }
                let cell = fine.cell_at(q);
                let (mut total, mut largest) = (0.0f32, 0.0f32);
                for (n, tf) in tfs.iter().enumerate() {
                    let sigma = tf.sigma(volume.channels()[n].sample(q));
                    prop_assert!(sigma <= m.channel(cell, n), "{q} ch {n}: {sigma} > {}", m.channel(cell, n));
                    total += sigma;
                    largest = largest.max(sigma);
                }
                prop_assert!(total <= m.sum(cell), "{q}: {total} > {}", m.sum(cell));
                prop_assert!(largest <= m.max(cell));
            }
        }
    }
}
