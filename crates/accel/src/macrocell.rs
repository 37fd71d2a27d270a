//! Per-macrocell value ranges of every channel of a volume.

use glam::UVec3;
use mdwt_core::Volume;
use mdwt_core::memory::{self, OutOfMemory};
use mdwt_core::volume::Voxel;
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
    /// as 1), in parallel over slabs of cells, in one pass over the voxels (cells of 4
    /// voxels and more read their slabs' apron planes twice). Fails, before
    /// allocating, when the grid would have more cells than a `u32` can index or more
    /// bytes than the machine has.
    pub fn build(volume: &Volume, size: u32) -> Result<Self, GridError> {
        let size = size.max(1);
        let d = volume.dims();
        let cell_dims = Self::cells_for(d, size)?;
        let channels = volume.num_channels();
        let count = cell_dims.as_u64vec3().element_product() as usize;
        let per_slab = (cell_dims.x * cell_dims.y) as usize;
        let what = || {
            format!(
                "macrocell grid of {}x{}x{} cells x {channels} channels",
                cell_dims.x, cell_dims.y, cell_dims.z
            )
        };
        // The grid, and one channel's ranges again while the slabs are merged.
        memory::check(
            what,
            memory::bytes_of(count as u64 * (channels as u64 + 1), 8),
        )?;
        let empty = [f32::INFINITY, f32::NEG_INFINITY];
        let mut ranges = memory::vec(what, (count * channels) as u64, empty)?;
        // Enough tasks to balance the threads, few enough that the apron planes read
        // twice (two per task) stay a small fraction.
        let per_task = cell_dims
            .z
            .div_ceil(4 * rayon::current_num_threads() as u32)
            .max(1);
        let tasks = cell_dims.z.div_ceil(per_task);
        for (n, ch) in volume.channels().iter().enumerate() {
            let parts: Vec<Vec<[f32; 2]>> = (0..tasks)
                .into_par_iter()
                .map(|t| {
                    let (a, b) = (t * per_task, ((t + 1) * per_task).min(cell_dims.z));
                    let job = Slabs {
                        dims: d,
                        size,
                        cells: cell_dims,
                        cz0: a,
                        cz1: b,
                    };
                    mdwt_core::with_voxel_slice!(ch.data(), v => slab_ranges(v, job))
                })
                .collect();
            for (t, part) in parts.iter().enumerate() {
                let first = t * per_task as usize * per_slab;
                for (i, r) in part.iter().enumerate() {
                    ranges[(first + i) * channels + n] = *r;
                }
            }
        }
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

    /// The grid of macrocells `factor` times as large (`factor` 0 counts as 1), from
    /// these ranges alone: a coarse cell's range is the union of its cells' ranges.
    /// That is exactly what [`MacrocellGrid::build`] at the coarse size reads from the
    /// voxels, since the one-voxel aprons of the cells a coarse cell holds cover
    /// precisely its own apron, partial last cells included (`⌈⌈d/m⌉/f⌉ = ⌈d/(m·f)⌉`);
    /// no voxel is read. Fails, before allocating, as [`MacrocellGrid::build`] does.
    pub fn pooled(&self, factor: u32) -> Result<Self, GridError> {
        let f = factor.max(1);
        let size = self.size.checked_mul(f).ok_or(GridError::TooManyCells {
            x: self.cell_dims.x,
            y: self.cell_dims.y,
            z: self.cell_dims.z,
            size: u32::MAX,
        })?;
        let cell_dims = Self::cells_for(self.cell_dims, f)?;
        let n = self.channels;
        let count = cell_dims.as_u64vec3().element_product();
        let what = || {
            format!(
                "macrocell grid of {}x{}x{} cells x {n} channels",
                cell_dims.x, cell_dims.y, cell_dims.z
            )
        };
        let empty = [f32::INFINITY, f32::NEG_INFINITY];
        let mut ranges = memory::vec(what, count * n as u64, empty)?;
        let per_slab = (cell_dims.x * cell_dims.y) as usize * n;
        ranges
            .par_chunks_mut(per_slab.max(1))
            .enumerate()
            .for_each(|(cz, slab)| {
                let cz = cz as u32;
                let fine_z = cz * f..((cz + 1) * f).min(self.cell_dims.z);
                for z in fine_z {
                    for y in 0..self.cell_dims.y {
                        let cy = y / f;
                        for x in 0..self.cell_dims.x {
                            let fine = self.linear(UVec3::new(x, y, z)) as usize * n;
                            let coarse = ((x / f + cell_dims.x * cy) as usize) * n;
                            for k in 0..n {
                                let [lo, hi] = self.ranges[fine + k];
                                let o = &mut slab[coarse + k];
                                o[0] = if lo < o[0] { lo } else { o[0] };
                                o[1] = if hi > o[1] { hi } else { o[1] };
                            }
                        }
                    }
                }
            });
        Ok(Self {
            cell_dims,
            size,
            channels: n,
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

    /// The ranges as the earlier cell-by-cell build computed them (one
    /// [`Channel::block_range`](mdwt_core::Channel::block_range) per cell and
    /// channel, reading the one-voxel apron again for every neighbour): kept to
    /// test the one-pass build against.
    #[cfg(test)]
    fn build_per_cell(volume: &Volume, size: u32) -> Self {
        let size = size.max(1);
        let d = volume.dims();
        let cell_dims = UVec3::new(d.x.div_ceil(size), d.y.div_ceil(size), d.z.div_ceil(size));
        let channels = volume.num_channels();
        let count = (cell_dims.x * cell_dims.y * cell_dims.z) as usize;
        let mut ranges = vec![[f32::INFINITY, f32::NEG_INFINITY]; count * channels];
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
        Self {
            cell_dims,
            size,
            channels,
            ranges,
        }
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

/// A running finite min/max, written so that the compiler can keep it in registers
/// and vectorise the loops over a row (no NaN-propagating `f32::min`).
#[derive(Clone, Copy)]
struct Range {
    lo: f32,
    hi: f32,
}

impl Range {
    const EMPTY: Range = Range {
        lo: f32::INFINITY,
        hi: f32::NEG_INFINITY,
    };

    #[inline(always)]
    fn add<T: Voxel>(&mut self, x: T) {
        let x = x.to_f32();
        // Non-finite voxels carry no medium, so they take no part in ranges; for
        // integer types the test is constant-folded away.
        let ok = !T::FLOAT || x.is_finite();
        self.lo = if ok && x < self.lo { x } else { self.lo };
        self.hi = if ok && x > self.hi { x } else { self.hi };
    }

    #[inline(always)]
    fn merge(&mut self, o: Range) {
        self.lo = if o.lo < self.lo { o.lo } else { self.lo };
        self.hi = if o.hi > self.hi { o.hi } else { self.hi };
    }
}

/// One task of the build: the slabs of cells `cz ∈ [cz0, cz1)` of a grid of `cells`
/// macrocells of `size` voxels over `dims` voxels.
#[derive(Clone, Copy, Debug)]
struct Slabs {
    dims: UVec3,
    size: u32,
    cells: UVec3,
    cz0: u32,
    cz1: u32,
}

/// The ranges of the cells of `job`'s slabs (all `cx`, `cy`), one channel,
/// cell-major, each cell's apron included.
fn slab_ranges<T: Key>(v: &[T], job: Slabs) -> Vec<[f32; 2]> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        fn slab_ranges_avx2<T: Key>(v: &[T], job: Slabs) -> Vec<[f32; 2]> {
            slab_ranges_with(v, job)
        }
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { slab_ranges_avx2(v, job) };
    }
    slab_ranges_with(v, job)
}

/// [`slab_ranges`] for whichever instruction set the caller was compiled for: cells of
/// 4 voxels and more fold their rows ([`slab_ranges_folded`]), smaller ones sweep each
/// row once ([`slab_ranges_swept`]).
#[inline(always)]
fn slab_ranges_with<T: Key>(v: &[T], job: Slabs) -> Vec<[f32; 2]> {
    if job.size >= 4 {
        slab_ranges_folded(v, job)
    } else {
        slab_ranges_swept(v, job)
    }
}

/// [`slab_ranges`] by folding: for each row of cells, every voxel row of its apron
/// box (`(M + 2)²` rows, clipped at the grid's faces) is folded element by element
/// into one row of min and max keys, and each cell's range is then reduced from its
/// `M + 2` columns of that row. The fold is a vertical min and max, which vectorises
/// without shuffles, where reducing each cell of each row (as
/// [`slab_ranges_swept`] does) takes a horizontal reduction and scalar apron and
/// merge steps per cell and row: on 4 × 512³ `f32` the sweep ran at a quarter of the
/// memory's speed. The rows shared with the neighbouring row of cells are read again,
/// from cache (those of a row of cells are `(M + 2)²` rows of the grid, 200 KB for
/// 512 `f32` columns and `M` = 8); a slab's apron planes are read by its neighbours
/// too, `(M + 2) / M` of the data in all.
#[inline(always)]
fn slab_ranges_folded<T: Key>(v: &[T], job: Slabs) -> Vec<[f32; 2]> {
    let [nx, ny, nz] = job.dims.to_array().map(|n| n as usize);
    let (cxn, cyn) = (job.cells.x as usize, job.cells.y as usize);
    let (cz0, cz1) = (job.cz0 as usize, job.cz1 as usize);
    let m = job.size as usize;
    // The inclusive voxel span of cell `c` and its apron along an axis of `n` voxels.
    let span = |c: usize, n: usize| ((c * m).saturating_sub(1), ((c + 1) * m).min(n - 1));
    let mut out = Vec::with_capacity(cxn * cyn * (cz1 - cz0));
    let mut lo = vec![T::NONE_LO; nx];
    let mut hi = vec![T::NONE_HI; nx];
    // The neutral keys of non-finite voxels, hidden from the optimiser: knowing that
    // `min(l, NONE_LO)` is `l`, it turns the fold into masked stores of the finite
    // lanes, each of which the next row's load must wait for (2.5× slower).
    let (none_lo, none_hi) = std::hint::black_box((T::NONE_LO, T::NONE_HI));
    for cz in cz0..cz1 {
        let (z0, z1) = span(cz, nz);
        for cy in 0..cyn {
            let (y0, y1) = span(cy, ny);
            lo.fill(T::NONE_LO);
            hi.fill(T::NONE_HI);
            for z in z0..=z1 {
                for y in y0..=y1 {
                    let row = &v[(z * ny + y) * nx..][..nx];
                    for ((l, h), &x) in lo.iter_mut().zip(hi.iter_mut()).zip(row) {
                        let (kl, kh) = x.keys_or(none_lo, none_hi);
                        *l = (*l).min(kl);
                        *h = (*h).max(kh);
                    }
                }
            }
            for cx in 0..cxn {
                let (x0, x1) = span(cx, nx);
                let l = lo[x0..=x1].iter().fold(T::NONE_LO, |a, &b| a.min(b));
                let h = hi[x0..=x1].iter().fold(T::NONE_HI, |a, &b| a.max(b));
                let r = T::range(l, h);
                out.push([r.lo, r.hi]);
            }
        }
    }
    out
}

/// [`slab_ranges`] by sweeping each voxel row once (for small cells, whose apron
/// boxes hold several times their own voxels). Every voxel plane of the slabs and
/// their apron planes is swept row by row: a row's per-cell ranges (each cell's
/// `size` voxels, then the apron voxel on either side) are merged into the one or two
/// cell rows whose `y` apron holds the row, and each plane's cell ranges into the one
/// or two slabs whose `z` apron holds the plane. Only the apron planes at the ends of
/// `[cz0, cz1)` are read by a neighbouring call too.
#[inline(always)]
fn slab_ranges_swept<T: Key>(v: &[T], job: Slabs) -> Vec<[f32; 2]> {
    let Slabs {
        dims,
        size,
        cells,
        cz0,
        cz1,
    } = job;
    let (nx, ny) = (dims.x as usize, dims.y as usize);
    let (cxn, cyn) = (cells.x as usize, cells.y as usize);
    let per_slab = cxn * cyn;
    let m = size as usize;
    let (cz0, cz1) = (cz0 as usize, cz1 as usize);
    let z0 = (cz0 * m).saturating_sub(1);
    let z1 = (cz1 * m).min(dims.z as usize - 1);
    let mut out = vec![Range::EMPTY; per_slab * (cz1 - cz0)];
    let mut plane = vec![Range::EMPTY; per_slab];
    let mut row_ranges = vec![Range::EMPTY; cxn];
    for z in z0..=z1 {
        plane.fill(Range::EMPTY);
        for y in 0..ny {
            let row = &v[(z * ny + y) * nx..][..nx];
            // Each cell's own `size` voxels in one tight pass over the row...
            match m {
                2 => blocks::<T, 2>(row, &mut row_ranges),
                4 => blocks::<T, 4>(row, &mut row_ranges),
                8 => blocks::<T, 8>(row, &mut row_ranges),
                16 => blocks::<T, 16>(row, &mut row_ranges),
                _ => {
                    for (r, b) in row_ranges.iter_mut().zip(row.chunks(m)) {
                        *r = block(b);
                    }
                }
            }
            // ...then the apron voxel on either side of each cell.
            for (cx, r) in row_ranges.iter_mut().enumerate() {
                if cx > 0 {
                    r.add(row[cx * m - 1]);
                }
                if (cx + 1) * m < nx {
                    r.add(row[(cx + 1) * m]);
                }
            }
            // Cell rows whose apron [cy·M − 1, (cy+1)·M] holds y.
            let cy = y / m;
            let mut merge = |cy: usize| {
                for (o, r) in plane[cy * cxn..(cy + 1) * cxn].iter_mut().zip(&row_ranges) {
                    o.merge(*r);
                }
            };
            merge(cy);
            if y % m == 0 && cy > 0 {
                merge(cy - 1);
            }
            if y % m == m - 1 && cy + 1 < cyn {
                merge(cy + 1);
            }
        }
        // Slabs whose apron holds z, among those this call computes.
        let cz = z / m;
        let mut merge = |cz: usize| {
            if (cz0..cz1).contains(&cz) {
                let dst = &mut out[(cz - cz0) * per_slab..][..per_slab];
                for (o, p) in dst.iter_mut().zip(&plane) {
                    o.merge(*p);
                }
            }
        };
        merge(cz);
        if z % m == 0 && cz > 0 {
            merge(cz - 1);
        }
        if z % m == m - 1 {
            merge(cz + 1);
        }
    }
    out.into_iter().map(|r| [r.lo, r.hi]).collect()
}

/// Voxel values as keys that order like the values sampling sees (`to_f32`), with
/// non-finite values mapped to the neutral element of the min (for `lo`) or the max
/// (for `hi`): integer min/max over a block vectorise, NaN-aware float ones do not.
trait Key: Voxel {
    type K: Copy + Ord;
    /// Neutral element of `min` (and the key of "no finite value" for `lo`).
    const NONE_LO: Self::K;
    /// Neutral element of `max`.
    const NONE_HI: Self::K;
    fn lo_key(self) -> Self::K;
    fn hi_key(self) -> Self::K;
    /// The value's keys for `lo` and `hi`, or `(none_lo, none_hi)` for a non-finite
    /// value (callers pass [`Key::NONE_LO`] and [`Key::NONE_HI`]).
    fn keys_or(self, none_lo: Self::K, none_hi: Self::K) -> (Self::K, Self::K);
    fn range(lo: Self::K, hi: Self::K) -> Range;
}

macro_rules! int_key {
    ($($t:ty),*) => {$(
        impl Key for $t {
            type K = $t;
            const NONE_LO: $t = <$t>::MAX;
            const NONE_HI: $t = <$t>::MIN;
            #[inline(always)]
            fn lo_key(self) -> $t { self }
            #[inline(always)]
            fn hi_key(self) -> $t { self }
            #[inline(always)]
            fn keys_or(self, _: $t, _: $t) -> ($t, $t) { (self, self) }
            #[inline(always)]
            fn range(lo: $t, hi: $t) -> Range {
                // Only called on non-empty blocks: every integer is a value.
                Range { lo: lo.to_f32(), hi: hi.to_f32() }
            }
        }
    )*};
}
int_key!(u8, i8, u16, i16, u32, i32);

/// The order-preserving integer key of a finite `f32` (negative values have their
/// magnitude bits flipped); the map is its own inverse.
#[inline(always)]
fn f32_key(x: f32) -> i32 {
    let b = x.to_bits() as i32;
    b ^ ((b >> 31) & 0x7fff_ffff)
}

#[inline(always)]
fn f32_from_key(k: i32) -> f32 {
    f32::from_bits((k ^ ((k >> 31) & 0x7fff_ffff)) as u32)
}

macro_rules! float_key {
    ($($t:ty),*) => {$(
        impl Key for $t {
            type K = i32;
            // The keys of NaN bit patterns: no finite value has them.
            const NONE_LO: i32 = i32::MAX;
            const NONE_HI: i32 = i32::MIN;
            #[inline(always)]
            fn lo_key(self) -> i32 {
                let x = self.to_f32();
                if x.is_finite() { f32_key(x) } else { i32::MAX }
            }
            #[inline(always)]
            fn hi_key(self) -> i32 {
                let x = self.to_f32();
                if x.is_finite() { f32_key(x) } else { i32::MIN }
            }
            #[inline(always)]
            fn keys_or(self, none_lo: i32, none_hi: i32) -> (i32, i32) {
                let x = self.to_f32();
                let k = f32_key(x);
                if x.is_finite() { (k, k) } else { (none_lo, none_hi) }
            }
            #[inline(always)]
            fn range(lo: i32, hi: i32) -> Range {
                Range {
                    lo: if lo == i32::MAX { f32::INFINITY } else { f32_from_key(lo) },
                    hi: if hi == i32::MIN { f32::NEG_INFINITY } else { f32_from_key(hi) },
                }
            }
        }
    )*};
}
float_key!(f32, f64);

#[inline(always)]
fn block<T: Key>(block: &[T]) -> Range {
    let (mut lo, mut hi) = (T::NONE_LO, T::NONE_HI);
    for &x in block {
        lo = lo.min(x.lo_key());
        hi = hi.max(x.hi_key());
    }
    T::range(lo, hi)
}

/// The ranges of a row's whole blocks of `M` voxels (a compile-time size, so the
/// loop over a block unrolls and vectorises), then of the partial last block.
#[inline(always)]
fn blocks<T: Key, const M: usize>(row: &[T], out: &mut [Range]) {
    let chunks = row.chunks_exact(M);
    let tail = chunks.remainder();
    let whole = chunks.len();
    for (r, b) in out.iter_mut().zip(chunks) {
        *r = block(b);
    }
    if !tail.is_empty() {
        out[whole] = block(tail);
    }
}

#[cfg(test)]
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

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 96, ..Default::default() })]
        /// The one-pass build gives exactly the per-cell ranges, apron included, for
        /// every type, size and partial last cell.
        #[test]
        fn one_pass_build_matches_the_per_cell_build(
            seed in proptest::prelude::any::<u64>(), dx in 1u32..20, dy in 1u32..20,
            dz in 1u32..20, m in 1u32..18, kind in 0u32..4,
        ) {
            let d = UVec3::new(dx, dy, dz);
            let n = (dx * dy * dz) as usize;
            let mut rng = mdwt_core::Rng::new(seed, 3);
            let data = match kind {
                0 => VoxelData::U8((0..n).map(|_| rng.next_u32() as u8).collect::<Vec<_>>().into()),
                1 => VoxelData::I16((0..n).map(|_| rng.next_u32() as i16).collect::<Vec<_>>().into()),
                2 => VoxelData::F64((0..n).map(|_| rng.next_f32() as f64 * 1e3 - 5e2).collect::<Vec<_>>().into()),
                _ => VoxelData::F32((0..n).map(|_| match rng.next_u32() % 20 {
                    0 => f32::NAN,
                    1 => f32::INFINITY,
                    2 => f32::NEG_INFINITY,
                    _ => rng.next_f32() * 100.0 - 50.0,
                }).collect::<Vec<_>>().into()),
            };
            let ch = Channel::new("r", d, data).unwrap();
            let v = Volume::new(d, Vec3::ONE, vec![Arc::new(ch.clone()), Arc::new(ch)]).unwrap();
            let a = MacrocellGrid::build(&v, m).unwrap();
            let b = MacrocellGrid::build_per_cell(&v, m);
            proptest::prop_assert_eq!(a.cell_dims(), b.cell_dims());
            for c in 0..a.num_cells() {
                for k in 0..2 {
                    let (ra, rb) = (a.range(c, k), b.range(c, k));
                    proptest::prop_assert!(ra == rb || (ra[0] > ra[1] && rb[0] > rb[1]), "cell {} {:?} {:?}", c, ra, rb);
                }
            }
            // Pooling the ranges of cells of `m` voxels gives those of cells of
            // `m·f`, bit for bit, partial cells and empty ranges included.
            let f = 1 + (seed % 5) as u32;
            let pooled = a.pooled(f).unwrap();
            let built = MacrocellGrid::build(&v, m * f).unwrap();
            proptest::prop_assert_eq!(pooled.size(), m * f);
            proptest::prop_assert_eq!(pooled.cell_dims(), built.cell_dims());
            for c in 0..built.num_cells() {
                for k in 0..2 {
                    let (rp, rb) = (pooled.range(c, k), built.range(c, k));
                    proptest::prop_assert!(rp == rb || (rp[0] > rp[1] && rb[0] > rb[1]), "pooled cell {} {:?} {:?}", c, rp, rb);
                }
            }
        }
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
