//! Per-pixel sums as something several processes combine: which samples a renderer
//! takes ([`SampleSet`]), the sums as flat arrays a transport reduces element-wise
//! ([`PixelSums::parts`], [`PixelSums::parts_mut`]), and how two sets of sums merge
//! ([`SumsMerge`]).
//!
//! This is the whole interface a distributed render needs from the accumulation (SPEC
//! section 9). In `samples` mode each process renders a [`SampleSet::strided`] share
//! of every pixel's samples, with the same per-(pixel, sample) random streams as one
//! process would, and the sums add up ([`SumsMerge::Samples`]: counts add too). In
//! `bricks` mode every process takes part in every sample and holds a *share* of it
//! (the colour where its brick won, nothing elsewhere), so the sums add up and the
//! counts stay ([`SumsMerge::Shares`]). Either way the merged sums are the ones a
//! single process would hold, up to the order of the additions.

use super::{BAND_ROWS, PixelAccum, PixelSums};
use crate::render::SampleResult;
use crate::settings::Aovs;
use mdwt_core::Image;
use mdwt_core::memory::OutOfMemory;
use rayon::prelude::*;
use std::ops::Range;

/// Which sample indices of every pixel a renderer takes: `first, first + stride,
/// first + 2·stride, …` ([`SampleSet::ALL`]: every one, in order). The `k`-th sample a
/// renderer accumulates is sample [`index(k)`](Self::index), traced with the random
/// stream of that index, so the samples a set of renderers take are exactly the ones
/// one renderer would take.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SampleSet {
    first: u32,
    stride: u32,
}

impl SampleSet {
    /// Every sample, in order: what a single process renders.
    pub const ALL: SampleSet = SampleSet {
        first: 0,
        stride: 1,
    };

    /// Samples `first + k·stride`: share `first` of `stride` (process `rank` of `P`
    /// takes `strided(rank, P)`). `None` unless `first < stride`.
    pub fn strided(first: u32, stride: u32) -> Option<Self> {
        (first < stride).then_some(Self { first, stride })
    }

    /// The first sample index.
    pub fn first(&self) -> u32 {
        self.first
    }

    /// The step between indices.
    pub fn stride(&self) -> u32 {
        self.stride
    }

    /// The sample index of the `k`-th sample of the set (saturating at `u32::MAX`).
    #[inline]
    pub fn index(&self, k: u32) -> u32 {
        let s = self.first as u64 + k as u64 * self.stride as u64;
        s.min(u32::MAX as u64) as u32
    }

    /// How many samples of the set lie below `spp`: the share of a render of `spp`
    /// samples per pixel.
    pub fn count_below(&self, spp: u32) -> u32 {
        if spp <= self.first {
            0
        } else {
            (spp - self.first).div_ceil(self.stride)
        }
    }
}

/// How [`PixelSums::merge`] combines two sets of sums of the same image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SumsMerge {
    /// Disjoint sets of samples (`samples` mode): sums and sample counts add.
    Samples,
    /// Shares of the same samples (`bricks` mode): sums add, sample counts must agree.
    Shares,
}

/// Why two sets of sums cannot be merged or installed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SumsError {
    /// Different image sizes, layers or channel slots.
    #[error("the sums are of a different image ({0})")]
    Shape(String),
    /// [`SumsMerge::Shares`] of sums holding different sample counts.
    #[error("shares of one set of samples hold different sample counts")]
    Counts,
}

/// One flat array of a [`PixelSums`], for a transport to reduce element-wise by sum.
#[derive(Debug)]
pub enum SumsPart<'a> {
    /// `f64` sums (RGBA and squares; depth sums and counts).
    F64(&'a [f64]),
    /// `u32` counts (channel hits).
    U32(&'a [u32]),
    /// `u64` counts (density evaluations).
    U64(&'a [u64]),
}

/// [`SumsPart`], writable.
#[derive(Debug)]
pub enum SumsPartMut<'a> {
    /// `f64` sums.
    F64(&'a mut [f64]),
    /// `u32` counts.
    U32(&'a mut [u32]),
    /// `u64` counts.
    U64(&'a mut [u64]),
}

impl PixelSums {
    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.rgba.len().checked_div(self.width).unwrap_or(0)
    }

    /// The extra layers accumulated.
    pub fn aovs(&self) -> Aovs {
        self.aovs
    }

    /// Sums of the same shape with no sample: a buffer to receive merged sums in.
    pub fn zeroed_like(&self) -> Result<Self, OutOfMemory> {
        Self::new(self.width, self.height(), self.aovs, self.slots)
    }

    /// Samples per pixel held, per band of rows (the pixels of a band hold the same
    /// count; a cancelled pass leaves some bands one sample ahead).
    pub fn sample_counts(&self) -> &[u32] {
        &self.done
    }

    /// [`sample_counts`](Self::sample_counts), writable (for a transport that reduces
    /// them).
    pub fn sample_counts_mut(&mut self) -> &mut [u32] {
        &mut self.done
    }

    /// The sums as flat arrays, always in the same order for sums of one shape: a
    /// transport reduces each element-wise by sum (and the sample counts apart, see
    /// [`SumsMerge`]). A pixel whose band holds no sample may hold stale values (a
    /// band's first sample overwrites them); they count for nothing.
    pub fn parts(&self) -> Vec<SumsPart<'_>> {
        vec![
            SumsPart::F64(self.rgba.as_flattened()),
            SumsPart::F64(self.depth.as_flattened()),
            SumsPart::U32(&self.channel),
            SumsPart::U64(&self.samples),
        ]
    }

    /// [`parts`](Self::parts), writable, in the same order.
    pub fn parts_mut(&mut self) -> Vec<SumsPartMut<'_>> {
        vec![
            SumsPartMut::F64(self.rgba.as_flattened_mut()),
            SumsPartMut::F64(self.depth.as_flattened_mut()),
            SumsPartMut::U32(&mut self.channel),
            SumsPartMut::U64(&mut self.samples),
        ]
    }

    /// Zeroes the sums of bands that hold no sample, whose values are stale: before a
    /// transport adds them to other processes' sums.
    pub fn clear_untraced(&mut self) {
        let band = self.width * BAND_ROWS;
        for (b, &n) in self.done.iter().enumerate() {
            if n > 0 {
                continue;
            }
            let pixels = b * band..((b + 1) * band).min(self.rgba.len());
            self.rgba[pixels.clone()].fill([0.0; 8]);
            if !self.depth.is_empty() {
                self.depth[pixels.clone()].fill([0.0; 2]);
            }
            if !self.channel.is_empty() {
                self.channel[pixels.start * self.slots..pixels.end * self.slots].fill(0);
            }
            if !self.samples.is_empty() {
                self.samples[pixels].fill(0);
            }
        }
    }

    fn check_shape(&self, other: &PixelSums) -> Result<(), SumsError> {
        let shape = |s: &PixelSums| (s.width, s.height(), s.aovs, s.slots);
        if shape(self) == shape(other) {
            Ok(())
        } else {
            Err(SumsError::Shape(format!(
                "{}x{} with layers {:?} and {} channel slots, not {}x{} with {:?} and {}",
                other.width,
                other.height(),
                other.aovs,
                other.slots,
                self.width,
                self.height(),
                self.aovs,
                self.slots
            )))
        }
    }

    /// Adds `other`'s sums to these (of the same image), as `how` says. Sums of bands
    /// without samples count as zero on either side.
    pub fn merge(&mut self, other: &PixelSums, how: SumsMerge) -> Result<(), SumsError> {
        self.check_shape(other)?;
        if how == SumsMerge::Shares && self.done != other.done {
            return Err(SumsError::Counts);
        }
        let mut other = other.clone();
        other.clear_untraced();
        self.clear_untraced();
        for (a, b) in self.parts_mut().into_iter().zip(other.parts()) {
            match (a, b) {
                (SumsPartMut::F64(a), SumsPart::F64(b)) => add(a, b),
                (SumsPartMut::U32(a), SumsPart::U32(b)) => add(a, b),
                (SumsPartMut::U64(a), SumsPart::U64(b)) => add(a, b),
                _ => unreachable!("parts of one shape come in one order"),
            }
        }
        if how == SumsMerge::Samples {
            add(&mut self.done, &other.done);
        }
        Ok(())
    }

    /// Whether `other` has this shape (so it can replace these sums).
    pub(crate) fn same_shape(&self, other: &PixelSums) -> Result<(), SumsError> {
        self.check_shape(other)
    }

    /// The image of the means (see [`Renderer::image`](crate::Renderer::image)).
    pub fn to_image(&self) -> Image {
        self.image(self.width as u32, self.height() as u32)
    }

    /// Rows per band: the granularity of sample counts.
    pub(crate) fn band_rows(&self) -> usize {
        BAND_ROWS
    }

    /// Bands (of the accumulation's rows) covering rows `rows`, rounded out to whole
    /// bands: the granularity [`add_round`](Self::add_round) works in.
    pub(crate) fn bands_of_rows(&self, rows: Range<usize>) -> Range<usize> {
        rows.start / BAND_ROWS..rows.end.div_ceil(BAND_ROWS).min(self.done.len())
    }

    /// The pixels of bands `bands`.
    pub(crate) fn pixels_of_bands(&self, bands: &Range<usize>) -> Range<usize> {
        let band = self.width * BAND_ROWS;
        (bands.start * band).min(self.rgba.len())..(bands.end * band).min(self.rgba.len())
    }

    /// Adds the `k`-th sample to every pixel of bands `bands`, each band holding `k`
    /// samples so far, from `result(pixel)` (in parallel on the current pool).
    pub(crate) fn add_round(
        &mut self,
        bands: Range<usize>,
        k: u32,
        result: impl Fn(usize) -> SampleResult + Sync,
    ) {
        let width = self.width;
        let band = width * BAND_ROWS;
        let slots = self.slots;
        let first_pixel = bands.start * band;
        let pixels = self.pixels_of_bands(&bands);
        let rgba = &mut self.rgba[pixels];
        let done = &mut self.done[bands.clone()];
        let depth = optional_range(&mut self.depth, first_pixel, rgba.len());
        let channel = optional_range(&mut self.channel, first_pixel * slots, rgba.len() * slots);
        let samples = optional_range(&mut self.samples, first_pixel, rgba.len());
        let n = done.len();
        done.par_iter_mut()
            .zip(rgba.par_chunks_mut(band))
            .zip(super::par_optional(depth, band, n))
            .zip(
                super::par_optional(channel, band * slots, n)
                    .zip(super::par_optional(samples, band, n)),
            )
            .enumerate()
            .for_each(
                |(b, (((done, rgba), mut depth), (mut channel, mut dsamples)))| {
                    if *done != k {
                        return;
                    }
                    for (i, rgba) in rgba.iter_mut().enumerate() {
                        let pixel = first_pixel + b * band + i;
                        PixelAccum::in_band(
                            rgba,
                            depth.as_deref_mut(),
                            channel.as_deref_mut(),
                            dsamples.as_deref_mut(),
                            i,
                            slots,
                        )
                        .add(&result(pixel), k == 0);
                    }
                    *done = k + 1;
                },
            );
    }
}

/// `v[start..start + len]`, or an empty slice for a layer that is off.
fn optional_range<T>(v: &mut [T], start: usize, len: usize) -> &mut [T] {
    if v.is_empty() {
        v
    } else {
        &mut v[start..start + len]
    }
}

fn add<T: Copy + std::ops::AddAssign>(a: &mut [T], b: &[T]) {
    for (a, &b) in a.iter_mut().zip(b) {
        *a += b;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strided_sets_partition_the_samples() {
        for p in 1..6u32 {
            let mut seen = vec![0u32; 23];
            let mut total = 0;
            for r in 0..p {
                let set = SampleSet::strided(r, p).unwrap();
                let n = set.count_below(23);
                total += n;
                for k in 0..n {
                    seen[set.index(k) as usize] += 1;
                }
                assert!(set.index(n) >= 23);
            }
            assert_eq!(total, 23);
            assert!(seen.iter().all(|&c| c == 1), "{p}: {seen:?}");
        }
        assert_eq!(SampleSet::strided(3, 3), None);
        assert_eq!(SampleSet::ALL.count_below(7), 7);
        assert_eq!(SampleSet::strided(5, 8).unwrap().count_below(5), 0);
        assert_eq!(SampleSet::strided(1, u32::MAX).unwrap().index(9), u32::MAX);
    }

    fn result(v: f32) -> SampleResult {
        SampleResult {
            rgba: [v, v, v, 1.0],
            hit: None,
            depth: Some(v),
            density_samples: 2,
        }
    }

    #[test]
    fn merging_shares_and_samples() {
        let aovs = Aovs {
            depth: true,
            samples: true,
            ..Aovs::default()
        };
        let mut a = PixelSums::new(3, 5, aovs, 1).unwrap();
        let mut b = a.zeroed_like().unwrap();
        let bands = a.bands_of_rows(0..5);
        a.add_round(bands.clone(), 0, |p| result(p as f32));
        b.add_round(bands.clone(), 0, |_| result(1.0));
        let mut shares = a.clone();
        shares.merge(&b, SumsMerge::Shares).unwrap();
        assert_eq!(shares.spp(), 1);
        assert_eq!(shares.rgba[4][0], 5.0);
        assert_eq!(shares.depth[4], [5.0, 2.0]);
        let mut samples = a.clone();
        samples.merge(&b, SumsMerge::Samples).unwrap();
        assert_eq!(samples.spp(), 2);
        assert_eq!(samples.to_image().pixels[4][0], 2.5);
        b.add_round(bands, 1, |_| result(1.0));
        assert_eq!(
            a.clone().merge(&b, SumsMerge::Shares),
            Err(SumsError::Counts)
        );
        let other = PixelSums::new(4, 5, aovs, 1).unwrap();
        assert!(matches!(
            a.merge(&other, SumsMerge::Samples),
            Err(SumsError::Shape(_))
        ));
        // Stale sums of untraced bands count for nothing.
        let mut c = a.clone();
        c.restart();
        let mut d = a.zeroed_like().unwrap();
        d.merge(&c, SumsMerge::Samples).unwrap();
        assert!(d.rgba.iter().all(|p| p[0] == 0.0));
    }
}
