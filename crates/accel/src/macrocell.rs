//! Per-macrocell value ranges of every channel of a volume.

use glam::UVec3;
use mdwt_core::Volume;
use mdwt_core::memory::{self, OutOfMemory};
use rayon::prelude::*;

/// Why a macrocell grid cannot be built.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum GridError {
    /// More cells than a 32-bit cell index can name (a tiny macrocell on a huge
    /// volume).
    #[error(
        "a macrocell grid of {x}x{y}x{z} cells (macrocell size {size}) has more than 2^32 cells; use a larger macrocell size"
    )]
    TooManyCells {
        /// Cells along x.
        x: u32,
        /// Cells along y.
        y: u32,
        /// Cells along z.
        z: u32,
        /// The macrocell edge in voxels.
        size: u32,
    },
    /// The machine cannot hold it.
    #[error(transparent)]
    Memory(#[from] OutOfMemory),
}

/// A coarse grid over a volume: macrocell `c` covers voxels `[c·M, (c+1)·M)` on each
/// axis (the last cell may be partial) and stores, per channel, the finite min/max of
/// every voxel a trilinear stencil at a point inside the cell can touch, that is the
/// voxels `[c·M − 1, (c+1)·M]` clamped to the grid (the one-voxel apron).
#[derive(Clone, Debug)]
pub struct MacrocellGrid {
    cell_dims: UVec3,
    size: u32,
    channels: usize,
    /// `[min, max]` per cell per channel, cell-major; an empty range is `[+inf, −inf]`.
    ranges: Vec<[f32; 2]>,
}

impl MacrocellGrid {
    /// Builds the ranges of `volume` for macrocells of `size³` voxels (`size` 0 counts
    /// as 1), in parallel over cells. Fails, before allocating, when the grid would
    /// have more cells than a `u32` can index or more bytes than the machine has.
    pub fn build(volume: &Volume, size: u32) -> Result<Self, GridError> {
        let size = size.max(1);
        let cell_dims = Self::cells_for(volume.dims(), size)?;
        let channels = volume.num_channels();
        let count = cell_dims.as_u64vec3().element_product();
        let what = || {
            format!(
                "macrocell grid of {}x{}x{} cells x {channels} channels",
                cell_dims.x, cell_dims.y, cell_dims.z
            )
        };
        let empty = [f32::INFINITY, f32::NEG_INFINITY];
        let mut ranges = memory::vec(what, count * channels as u64, empty)?;
        ranges
            .par_chunks_mut(channels)
            .enumerate()
            .for_each(|(cell, out)| {
                let c = unlinear(cell as u32, cell_dims);
                let lo = (c * size).saturating_sub(UVec3::ONE);
                let hi = (c + 1) * size;
                for (n, ch) in volume.channels().iter().enumerate() {
                    if let Some((a, b)) = ch.block_range(lo, hi) {
                        out[n] = [a, b];
                    }
                }
            });
        Ok(Self {
            cell_dims,
            size,
            channels,
            ranges,
        })
    }

    /// A grid from ranges computed elsewhere: `ranges` holds `[min, max]` per cell per
    /// channel, cell-major, for `cell_dims` cells of `size` voxels (a brick of a larger
    /// volume, whose cells start at an offset into its voxels). `None` when the length
    /// does not match.
    pub fn from_ranges(
        cell_dims: UVec3,
        size: u32,
        channels: usize,
        ranges: Vec<[f32; 2]>,
    ) -> Option<Self> {
        let count = cell_dims.as_u64vec3().element_product();
        (count <= u32::MAX as u64
            && size > 0
            && channels > 0
            && ranges.len() as u64 == count * channels as u64)
            .then_some(Self {
                cell_dims,
                size,
                channels,
                ranges,
            })
    }

    /// The cells per axis of a grid of `size`-voxel macrocells (`size ≥ 1`) over a
    /// `dims` volume, or an error when they are more than a `u32` cell index can name.
    pub fn cells_for(dims: UVec3, size: u32) -> Result<UVec3, GridError> {
        let size = size.max(1);
        let c = UVec3::new(
            dims.x.div_ceil(size),
            dims.y.div_ceil(size),
            dims.z.div_ceil(size),
        );
        if c.as_u64vec3().element_product() > u32::MAX as u64 {
            return Err(GridError::TooManyCells {
                x: c.x,
                y: c.y,
                z: c.z,
                size,
            });
        }
        Ok(c)
    }

    /// Cells per axis.
    pub fn cell_dims(&self) -> UVec3 {
        self.cell_dims
    }

    /// Number of cells.
    pub fn num_cells(&self) -> usize {
        self.ranges.len() / self.channels.max(1)
    }

    /// Macrocell edge length in voxels.
    pub fn size(&self) -> u32 {
        self.size
    }

    /// Number of channels.
    pub fn num_channels(&self) -> usize {
        self.channels
    }

    /// `[min, max]` of channel `n` in cell `cell` (linear index); `min > max` when
    /// the cell holds no finite value of that channel.
    #[inline]
    pub fn range(&self, cell: usize, n: usize) -> [f32; 2] {
        self.ranges[cell * self.channels + n]
    }

    /// Bytes of range storage (the paper's "macrocells" column).
    pub fn bytes(&self) -> usize {
        self.ranges.len() * std::mem::size_of::<[f32; 2]>()
    }

    /// Linear index of cell `c`.
    #[inline]
    pub fn linear(&self, c: UVec3) -> u32 {
        c.x + self.cell_dims.x * (c.y + self.cell_dims.y * c.z)
    }
}

fn unlinear(i: u32, d: UVec3) -> UVec3 {
    UVec3::new(i % d.x, (i / d.x) % d.y, i / (d.x * d.y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use mdwt_core::{Channel, VoxelData};
    use std::sync::Arc;

    #[test]
    fn ranges_include_the_apron() {
        // 8 voxels along x with value = index; macrocells of 4 voxels.
        let d = UVec3::new(8, 1, 1);
        let ch = Channel::new("x", d, VoxelData::U8((0..8).collect::<Vec<_>>().into())).unwrap();
        let v = Volume::new(d, Vec3::ONE, vec![Arc::new(ch)]).unwrap();
        let g = MacrocellGrid::build(&v, 4).unwrap();
        assert_eq!(g.cell_dims(), UVec3::new(2, 1, 1));
        assert_eq!(g.range(0, 0), [0.0, 4.0]);
        assert_eq!(g.range(1, 0), [3.0, 7.0]);
        assert_eq!(g.bytes(), 2 * 8);
    }

    #[test]
    fn grids_too_large_to_index_are_errors_not_wrapped_counts() {
        let big = UVec3::splat(2048);
        // 2048³ cells of one voxel: 8.6e9, past u32.
        assert!(matches!(
            MacrocellGrid::cells_for(big, 1),
            Err(GridError::TooManyCells { x: 2048, .. })
        ));
        assert_eq!(MacrocellGrid::cells_for(big, 8), Ok(UVec3::splat(256)));
        assert_eq!(
            MacrocellGrid::cells_for(UVec3::new(5, 1, 9), 0),
            Ok(UVec3::new(5, 1, 9))
        );
        let e = MacrocellGrid::cells_for(big, 1).unwrap_err().to_string();
        assert!(e.contains("use a larger macrocell size"), "{e}");
    }

    #[test]
    fn all_non_finite_cells_are_empty() {
        let d = UVec3::new(4, 1, 1);
        let v = vec![f32::NAN, f32::NAN, f32::NAN, 1.0];
        let ch = Channel::new("x", d, VoxelData::F32(v.into())).unwrap();
        let v = Volume::new(d, Vec3::ONE, vec![Arc::new(ch)]).unwrap();
        let g = MacrocellGrid::build(&v, 2).unwrap();
        let [a, b] = g.range(0, 0);
        assert!(a > b);
        assert_eq!(g.range(1, 0), [1.0, 1.0]);
    }
}
