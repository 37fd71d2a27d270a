//! Extinction majorants per macrocell: per channel, summed, and max over channels.

use crate::macrocell::MacrocellGrid;
use glam::UVec3;
use mdwt_core::BakedTf;
use mdwt_core::memory::{self, OutOfMemory};
use rayon::prelude::*;

/// Majorants of one volume under one set of transfer functions. For each macrocell it
/// holds `N` per-channel majorants (N-DDA and 1-DDA read these), their sum (the
/// cumulative method #3 and shadow rays through the density blend) and their max (the
/// max and mix blends, whose extinction is `max_m σ_m`).
#[derive(Clone, Debug)]
pub struct MajorantGrid {
    channels: usize,
    per_channel: Vec<f32>,
    sum: Vec<f32>,
    max: Vec<f32>,
    /// Inclusive cell-index box of the cells with a non-zero majorant, `None` when
    /// every cell is empty.
    occupied: Option<[UVec3; 2]>,
}

impl MajorantGrid {
    /// Computes majorants from the cached ranges: for channel `n` of a cell,
    /// [`BakedTf::max_sigma`] over the cell's range, which bounds `σ_n` at every point
    /// of the cell. No voxel is read. `tfs` holds one TF per channel of `cells` (extra
    /// ones are ignored, missing ones bound to 0: the caller checks the count); fails
    /// before allocating when the machine cannot hold the grid.
    pub fn build(cells: &MacrocellGrid, tfs: &[BakedTf]) -> Result<Self, OutOfMemory> {
        let n = cells.num_channels();
        let count = cells.num_cells() as u64;
        memory::check(
            || format!("majorants of {count} macrocells x {n} channels"),
            memory::bytes_of(count, 4 * (n as u64 + 2)),
        )?;
        let mut per_channel = memory::vec(String::new, count * n as u64, 0.0f32)?;
        // Blocks of cells per task: one task per cell costs more than its majorants.
        const BLOCK: usize = 4096;
        per_channel
            .par_chunks_mut(n * BLOCK)
            .enumerate()
            .for_each(|(b, block)| {
                let mut memo = SigmaMemo::new(n);
                for (i, out) in block.chunks_mut(n).enumerate() {
                    memo.cell_majorants(cells, b * BLOCK + i, tfs, out);
                }
            });
        let sum: Vec<f32> = per_channel.chunks(n).map(summed).collect();
        let max = per_channel
            .chunks(n)
            .map(|m| m.iter().fold(0.0f32, |a, &b| a.max(b)))
            .collect();
        let occupied = occupied_box(&sum, cells.cell_dims());
        Ok(Self {
            channels: n,
            per_channel,
            sum,
            max,
            occupied,
        })
    }

    /// The inclusive cell-index box of every cell whose summed majorant is non-zero
    /// (`None` when no cell holds medium). Every majorant, per channel, summed or
    /// maxed, is zero outside it, so rays need not be tracked there.
    pub fn occupied_cells(&self) -> Option<[UVec3; 2]> {
        self.occupied
    }

    /// Number of channels.
    pub fn num_channels(&self) -> usize {
        self.channels
    }

    /// Number of macrocells.
    pub fn num_cells(&self) -> usize {
        self.sum.len()
    }

    /// The `N` per-channel majorants of `cell`.
    #[inline(always)]
    pub fn channels(&self, cell: u32) -> &[f32] {
        let i = cell as usize * self.channels;
        &self.per_channel[i..i + self.channels]
    }

    /// A grid of `channels` per-channel majorants per cell, cell by cell (sums, maxima
    /// and the occupied box left empty), for the traversal's tests.
    #[cfg(test)]
    pub(crate) fn from_per_channel(channels: usize, per_channel: Vec<f32>) -> Self {
        Self {
            channels,
            per_channel,
            sum: Vec::new(),
            max: Vec::new(),
            occupied: None,
        }
    }

    /// Every cell's `N` per-channel majorants, cell by cell.
    pub fn per_channel(&self) -> &[f32] {
        &self.per_channel
    }

    /// Every cell's summed majorant, cell by cell.
    pub(crate) fn sums(&self) -> &[f32] {
        &self.sum
    }

    /// Majorant of channel `n` in `cell`.
    #[inline(always)]
    pub fn channel(&self, cell: u32, n: usize) -> f32 {
        self.per_channel[cell as usize * self.channels + n]
    }

    /// Bound of `Σ_n σ_n` in `cell`.
    #[inline(always)]
    pub fn sum(&self, cell: u32) -> f32 {
        self.sum[cell as usize]
    }

    /// Bound of `max_n σ_n` in `cell`.
    #[inline(always)]
    pub fn max(&self, cell: u32) -> f32 {
        self.max[cell as usize]
    }

    /// Bytes of the per-channel majorants (the paper's "majorants" column for
    /// methods #1 and #2).
    pub fn per_channel_bytes(&self) -> usize {
        self.per_channel.len() * 4
    }

    /// Bytes of one single-majorant grid (summed or max), the cumulative method's
    /// "majorants" column.
    pub fn single_bytes(&self) -> usize {
        self.sum.len() * 4
    }

    /// Bytes of all majorant storage held.
    pub fn bytes(&self) -> usize {
        (self.per_channel.len() + self.sum.len() + self.max.len()) * 4
    }
}

/// [`BakedTf::max_sigma`] over the ranges of cells in turn, per channel, reusing the
/// previous cell's result when its range repeats: neighbouring cells often share a
/// range (empty space, a uint8 volume's plateaus), and the lookup is most of a
/// majorant's cost.
struct SigmaMemo {
    last: Vec<Option<([u32; 2], f32)>>,
}

impl SigmaMemo {
    /// A memo for `channels` channels, empty.
    fn new(channels: usize) -> Self {
        Self {
            last: vec![None; channels],
        }
    }

    /// The per-channel majorants of cell `cell` of `cells` under `tfs` into `out`
    /// (one per channel; channels without a TF bound to 0).
    #[inline]
    fn cell_majorants(
        &mut self,
        cells: &MacrocellGrid,
        cell: usize,
        tfs: &[BakedTf],
        out: &mut [f32],
    ) {
        out.fill(0.0);
        for (k, (tf, o)) in tfs.iter().zip(out.iter_mut()).enumerate() {
            *o = self.max_sigma(k, tf, cells.range(cell, k));
        }
    }

    /// `tf.max_sigma` over `range` for channel `k`.
    #[inline]
    fn max_sigma(&mut self, k: usize, tf: &BakedTf, range: [f32; 2]) -> f32 {
        let bits = range.map(f32::to_bits);
        match self.last.get_mut(k) {
            Some(Some((seen, m))) if *seen == bits => *m,
            Some(memo) => {
                let m = tf.max_sigma(range[0], range[1]);
                *memo = Some((bits, m));
                m
            }
            None => tf.max_sigma(range[0], range[1]),
        }
    }
}

/// The summed majorant of one cell's per-channel majorants `m`. Summing in f32 can
/// round below the exact sum; one ulp of headroom per term keeps it a true bound of
/// `Σ σ_n`.
#[inline]
pub(crate) fn summed(m: &[f32]) -> f32 {
    m.iter().sum::<f32>() * (1.0 + m.len() as f32 * f32::EPSILON)
}

/// The smallest cell box holding every cell of `sum` above zero, scanned row by row.
fn occupied_box(sum: &[f32], d: UVec3) -> Option<[UVec3; 2]> {
    let mut lo = UVec3::MAX;
    let mut hi = UVec3::ZERO;
    for (r, row) in sum.chunks(d.x.max(1) as usize).enumerate() {
        let first = row.iter().position(|&m| m > 0.0);
        let Some(first) = first else { continue };
        // `first` exists, so `rposition` does too.
        let last = row.iter().rposition(|&m| m > 0.0).unwrap_or(first);
        let (y, z) = (r as u32 % d.y, r as u32 / d.y);
        lo = lo.min(UVec3::new(first as u32, y, z));
        hi = hi.max(UVec3::new(last as u32, y, z));
    }
    (lo.x <= hi.x).then_some([lo, hi])
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{UVec3, Vec3};
    use mdwt_core::{Channel, Rng, TransferFunction, Volume, VoxelData};
    use proptest::prelude::*;
    use std::sync::Arc;

    /// A TF with random sorted control points, some of them steps.
    fn random_tf(rng: &mut Rng) -> TransferFunction {
        let k = 1 + (rng.next_u32() % 6) as usize;
        let mut xs: Vec<f32> = (0..k).map(|_| rng.next_f32()).collect();
        xs.sort_by(f32::total_cmp);
        if k > 2 && rng.next_f32() < 0.5 {
            xs[1] = xs[2]; // a step
        }
        let opacity = xs.iter().map(|&x| [x, rng.next_f32()]).collect();
        let color = vec![[0.0, rng.next_f32(), rng.next_f32(), rng.next_f32()]];
        let mut tf = TransferFunction::new(color, opacity).with_opacity_scale(4.0 * rng.next_f32());
        if rng.next_f32() < 0.5 {
            let a = rng.next_f32() as f64 * 100.0;
            tf = tf.with_domain(a, a + 1.0 + rng.next_f32() as f64 * 200.0);
        }
        tf
    }

    fn random_channel(dims: UVec3, rng: &mut Rng, kind: u32) -> Channel {
        let n = (dims.x * dims.y * dims.z) as usize;
        let data = match kind % 3 {
            0 => VoxelData::U8(
                (0..n)
                    .map(|_| (rng.next_u32() % 256) as u8)
                    .collect::<Vec<_>>()
                    .into(),
            ),
            1 => VoxelData::I16(
                (0..n)
                    .map(|_| (rng.next_u32() % 600) as i16 - 300)
                    .collect::<Vec<_>>()
                    .into(),
            ),
            _ => VoxelData::F32(
                (0..n)
                    .map(|_| {
                        if rng.next_f32() < 0.02 {
                            f32::NAN
                        } else {
                            rng.next_f32() * 300.0 - 20.0
                        }
                    })
                    .collect::<Vec<_>>()
                    .into(),
            ),
        };
        Channel::new("r", dims, data).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        #[test]
        fn majorants_bound_the_density_everywhere(
            seed in any::<u64>(), dx in 1u32..12, dy in 1u32..12, dz in 1u32..12,
            m in 1u32..6, channels in 1usize..4, unit in 0.25f32..4.0,
        ) {
            let mut rng = Rng::new(seed, 1);
            let dims = UVec3::new(dx, dy, dz);
            let chans: Vec<_> = (0..channels).map(|c| Arc::new(random_channel(dims, &mut rng, c as u32 + seed as u32))).collect();
            let volume = Volume::new(dims, Vec3::ONE, chans).unwrap();
            let tfs: Vec<BakedTf> = volume
                .channels()
                .iter()
                .map(|c| BakedTf::new(&random_tf(&mut rng), c.range(), unit))
                .collect();
            let cells = MacrocellGrid::build(&volume, m).unwrap();
            let maj = MajorantGrid::build(&cells, &tfs).unwrap();
            let cd = cells.cell_dims();
            for cz in 0..cd.z { for cy in 0..cd.y { for cx in 0..cd.x {
                let c = UVec3::new(cx, cy, cz);
                let lo = (c * m).as_vec3();
                let hi = ((c + 1) * m).min(dims).as_vec3();
                let cell = cells.linear(c);
                for s in 0..48 {
                    // Interior points, then points on and within an ulp of the faces.
                    let mut q = lo + (hi - lo) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                    if s % 2 == 1 {
                        let axis = (rng.next_u32() % 3) as usize;
                        q[axis] = if rng.next_f32() < 0.5 { lo[axis] } else { hi[axis] };
                        if s % 4 == 3 { q[axis] = f32::from_bits(q[axis].to_bits().saturating_sub(1)).max(lo[axis]); }
                    }
                    let mut total = 0.0;
                    let mut largest = 0.0f32;
                    for (n, tf) in tfs.iter().enumerate() {
                        let sigma = tf.sigma(volume.channels()[n].sample(q));
                        prop_assert!(sigma <= maj.channel(cell, n), "cell {c} ch {n} at {q}: {sigma} > {}", maj.channel(cell, n));
                        total += sigma;
                        largest = largest.max(sigma);
                    }
                    prop_assert!(total <= maj.sum(cell));
                    prop_assert!(largest <= maj.max(cell));
                }
            }}}
        }

        /// The occupied box holds every cell with a majorant and is the smallest such box.
        #[test]
        fn occupied_cells_are_the_tight_box_of_non_zero_majorants(
            seed in any::<u64>(), dx in 1u32..12, dy in 1u32..12, dz in 1u32..12,
            m in 1u32..4, blobs in 0usize..3,
        ) {
            let mut rng = Rng::new(seed, 2);
            let dims = UVec3::new(dx, dy, dz);
            // Zero everywhere but a few random voxels, under a TF that is zero at 0.
            let n = (dx * dy * dz) as usize;
            let mut v = vec![0u8; n];
            for _ in 0..blobs {
                v[rng.next_u32() as usize % n] = 255;
            }
            let ch = Channel::new("r", dims, VoxelData::U8(v.into())).unwrap();
            let volume = Volume::new(dims, Vec3::ONE, vec![Arc::new(ch)]).unwrap();
            let tf = TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0]], vec![[0.0, 0.0], [1.0, 1.0]])
                .with_domain(0.0, 255.0);
            let tfs = [BakedTf::new(&tf, volume.channels()[0].range(), 1.0)];
            let cells = MacrocellGrid::build(&volume, m).unwrap();
            let maj = MajorantGrid::build(&cells, &tfs).unwrap();
            let cd = cells.cell_dims();
            let mut lo = UVec3::MAX;
            let mut hi = UVec3::ZERO;
            for cz in 0..cd.z { for cy in 0..cd.y { for cx in 0..cd.x {
                let c = UVec3::new(cx, cy, cz);
                if maj.sum(cells.linear(c)) > 0.0 {
                    lo = lo.min(c);
                    hi = hi.max(c);
                }
            }}}
            let expected = (lo.x <= hi.x).then_some([lo, hi]);
            prop_assert_eq!(maj.occupied_cells(), expected);
            prop_assert_eq!(expected.is_none(), blobs == 0);
        }
    }

    #[test]
    fn changing_a_tf_recomputes_from_ranges() {
        let dims = UVec3::new(4, 4, 4);
        let ch = Channel::new(
            "x",
            dims,
            VoxelData::U8((0..64).map(|i| i as u8).collect::<Vec<_>>().into()),
        )
        .unwrap();
        let volume = Volume::new(dims, Vec3::ONE, vec![Arc::new(ch)]).unwrap();
        let cells = MacrocellGrid::build(&volume, 2).unwrap();
        let opaque = TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0]], vec![[0.0, 1.0]]);
        let clear = TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0]], vec![[0.0, 0.0]]);
        let a = MajorantGrid::build(
            &cells,
            &[BakedTf::new(&opaque, volume.channels()[0].range(), 1.0)],
        )
        .unwrap();
        let b = MajorantGrid::build(
            &cells,
            &[BakedTf::new(&clear, volume.channels()[0].range(), 1.0)],
        )
        .unwrap();
        assert!((0..8).all(|c| a.channel(c, 0) == 1.0 && b.channel(c, 0) == 0.0));
    }
}
