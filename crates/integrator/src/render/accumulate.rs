//! Progressive accumulation: per-pixel sums of the samples (in `f64`) and of the extra
//! layers, filled in parallel bands of rows, and the image built from them.
//!
//! Each band counts the samples per pixel it holds. A pass brings every band up to a
//! target count, a few rounds (one sample per pixel each) at a time, taking a pixel's
//! samples of those rounds one after the other, and checking between visits whether
//! it was asked to stop; so a cancelled pass leaves every band with whole samples
//! (some bands a few rounds ahead of others), each pixel still the mean of its
//! samples `0..n`, and the next pass completes the bands that are behind first. Sample
//! `s` of a pixel always uses the same random numbers and is added in order, so the
//! image never depends on how the samples were split into passes or threads.
//!
//! Restarting (after a camera or TF change) only zeroes the counts: a band's first
//! sample overwrites the sums instead of adding to them, so a reset costs nothing per
//! pixel.

mod sums;

use super::SampleResult;
use crate::settings::Aovs;
use crate::tracking::Counters;
use mdwt_accel::dda::packet::LANES;
use mdwt_core::Image;
use mdwt_core::image::Layer;
use mdwt_core::memory::{self, OutOfMemory};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Rows of pixels one parallel task renders: small enough to balance two cores on a
/// small image, large enough that task overhead vanishes.
const BAND_ROWS: usize = 4;

/// Rounds of samples a band takes pixel by pixel before it looks at the abort flag
/// again: a pixel's consecutive samples walk the same macrocells and voxels, still in
/// cache from the one before (the Mitsuba workload, one thread: 3 % less time than
/// round by round, BENCHMARKS.md). Small enough that an abort still lands within a
/// few milliseconds of a band's work.
const ROUNDS_PER_VISIT: u32 = 16;

pub use sums::{SampleSet, SumsError, SumsMerge, SumsPart, SumsPartMut};

/// Traces [`LANES`] samples at once, sample `s` of pixel `(px, py)` for each lane
/// `[px, py, s]`, into the lane's slot of the results, each what the one-sample
/// closure of [`PixelSums::add_samples`] returns for it (only the RGBA is used). The
/// results are written in place: returned by value, the eight of them were copied
/// once more on the way out of every packet.
pub(crate) type PacketFn<'a> =
    dyn Fn(&[[u32; 3]; LANES], &mut [SampleResult; LANES], &mut Counters) + Sync + 'a;

/// Rounds `rounds` of every pixel of row `y` (its RGBA sums `row`), [`LANES`] samples
/// at a time by `packet`: a pixel's samples in order, then the next pixel's, so that a
/// packet holds one pixel's samples or those of neighbours (at 4 samples per pixel,
/// two pixels; at 1, eight). The few left at the row's end go one by one through
/// `sample`. Each sample's result is what `sample` gives it, and each pixel adds its
/// samples in their order, so the sums are those of tracing them one by one.
fn add_row_in_packets(
    row: &mut [[f64; 8]],
    y: u32,
    rounds: &std::ops::Range<u32>,
    set: SampleSet,
    packet: &PacketFn<'_>,
    sample: &impl Fn(u32, u32, u32, &mut Counters) -> SampleResult,
    counters: &mut Counters,
) {
    // Each lane: pixel x, round j, and the sample it traces.
    let mut queue = [(0u32, 0u32); LANES];
    let mut lanes = [[0u32, y, 0]; LANES];
    let mut results = [SampleResult::default(); LANES];
    let mut queued = 0;
    for x in 0..row.len() as u32 {
        for j in rounds.clone() {
            queue[queued] = (x, j);
            lanes[queued] = [x, y, set.index(j)];
            queued += 1;
            if queued == LANES {
                packet(&lanes, &mut results, counters);
                for (&(x, j), r) in queue.iter().zip(&results) {
                    add_rgba(&mut row[x as usize], &r.rgba, j == 0);
                }
                queued = 0;
            }
        }
    }
    for &(x, j) in &queue[..queued] {
        let r = sample(x, y, set.index(j), counters);
        add_rgba(&mut row[x as usize], &r.rgba, j == 0);
    }
}

/// The accumulation under the name the renderer has always used for it.
pub(super) type Accum = PixelSums;

/// Per-pixel sums behind the image and its extra layers: what a [`Renderer`]
/// accumulates, and what processes that render parts of one image combine (see
/// [`PixelSums::merge`] and the `sums` module).
///
/// [`Renderer`]: super::Renderer
#[derive(Clone, Debug, Default)]
pub struct PixelSums {
    /// Image width in pixels.
    width: usize,
    /// Samples per pixel done in each band of [`BAND_ROWS`] rows.
    done: Vec<u32>,
    /// Sums of RGBA and of RGBA², in f64 so thousands of samples lose nothing.
    rgba: Vec<[f64; 8]>,
    /// Sum of depths and count of samples with a depth (when the depth layer is on);
    /// the count in `f64` (exact to 2^53) so that both reduce as one flat array.
    depth: Vec<[f64; 2]>,
    /// Per pixel, how many samples hit each channel (when the channel layer is on).
    channel: Vec<u32>,
    /// Channel slots per pixel in `channel` (the most channels of any instance).
    slots: usize,
    /// Density evaluations per pixel (when the samples layer is on).
    samples: Vec<u64>,
    /// The layers accumulated.
    aovs: Aovs,
}

/// One pixel's slice of [`Accum`], for the parallel bands.
struct PixelAccum<'a> {
    rgba: &'a mut [f64; 8],
    depth: Option<&'a mut [f64; 2]>,
    channel: Option<&'a mut [u32]>,
    samples: Option<&'a mut u64>,
}

impl<'a> PixelAccum<'a> {
    /// Pixel `i` of a band: its RGBA sums and its slots in the band's extra layers
    /// (`slots` channel counters per pixel), where those layers are kept.
    #[inline]
    fn in_band(
        rgba: &'a mut [f64; 8],
        depth: Option<&'a mut [[f64; 2]]>,
        channel: Option<&'a mut [u32]>,
        samples: Option<&'a mut [u64]>,
        i: usize,
        slots: usize,
    ) -> Self {
        PixelAccum {
            rgba,
            depth: depth.map(|d| &mut d[i]),
            channel: channel.map(|c| &mut c[i * slots..(i + 1) * slots]),
            samples: samples.map(|s| &mut s[i]),
        }
    }

    /// Adds one sample's outcome; `first` replaces whatever the sums held.
    #[inline]
    fn add(&mut self, r: &SampleResult, first: bool) {
        add_rgba(self.rgba, &r.rgba, first);
        if first {
            if let Some(d) = self.depth.as_deref_mut() {
                *d = [0.0; 2];
            }
            if let Some(c) = self.channel.as_deref_mut() {
                c.fill(0);
            }
            if let Some(n) = self.samples.as_deref_mut() {
                *n = 0;
            }
        }
        if let (Some(d), Some(t)) = (self.depth.as_deref_mut(), r.depth) {
            d[0] += t as f64;
            d[1] += 1.0;
        }
        if let (Some(c), Some(h)) = (self.channel.as_deref_mut(), r.hit) {
            c[h.channel] += 1;
        }
        if let Some(n) = self.samples.as_deref_mut() {
            *n += r.density_samples;
        }
    }
}

/// Adds one sample's RGBA to a pixel's sums of RGBA and RGBA²; `first` replaces them.
#[inline(always)]
fn add_rgba(sums: &mut [f64; 8], rgba: &[f32; 4], first: bool) {
    if first {
        *sums = [0.0; 8];
    }
    for c in 0..4 {
        let v = rgba[c] as f64;
        sums[c] += v;
        sums[4 + c] += v * v;
    }
}

impl Accum {
    /// Sums for a `width × height` image and the layers `aovs` asks for, with `slots`
    /// channel counters per pixel, no sample taken yet; an error, before anything is
    /// allocated, when they do not fit in memory.
    pub(crate) fn new(
        width: usize,
        height: usize,
        aovs: Aovs,
        slots: usize,
    ) -> Result<Self, OutOfMemory> {
        let pixels = (width as u64) * (height as u64);
        let layer = |on: bool, len: u64| if on { len } else { 0 };
        let (depth, channel, samples) = (
            layer(aovs.depth, pixels),
            layer(aovs.channel, pixels * slots as u64),
            layer(aovs.samples, pixels),
        );
        let bytes = [
            memory::bytes_of(pixels, 64),
            memory::bytes_of(depth, 16),
            memory::bytes_of(channel, 4),
            memory::bytes_of(samples, 8),
        ]
        .iter()
        .fold(0u64, |a, &b| a.saturating_add(b));
        let what =
            || format!("the accumulation buffers of a {width}x{height} image with its layers");
        memory::check(what, bytes)?;
        Ok(Self {
            width,
            done: memory::vec(what, height.div_ceil(BAND_ROWS) as u64, 0)?,
            // Zeroed pages from the allocator: their first touch, by the bands of the
            // first pass, is spread over the render threads (a 512² image's sums are
            // 16 MiB, 4096 page faults: 9 ms when written here on one thread).
            rgba: memory::zeroed(what, pixels)?,
            depth: memory::zeroed(what, depth)?,
            channel: memory::zeroed(what, channel)?,
            slots,
            samples: memory::zeroed(what, samples)?,
            aovs,
        })
    }

    /// Forgets every sample (the sums are overwritten by each band's next sample).
    pub(crate) fn restart(&mut self) {
        self.done.fill(0);
    }

    /// Samples per pixel every band has: the image's sample count.
    pub fn spp(&self) -> u32 {
        self.done.iter().copied().min().unwrap_or(0)
    }

    /// Brings every band to `target` samples per pixel, traced by
    /// `sample(px, py, s, counters)`, in parallel on the current rayon pool, each band
    /// up to [`ROUNDS_PER_VISIT`] rounds at a time, pixel by pixel (a pixel's samples
    /// in order; [`LANES`] at a time by `packet`, when given, for bands without extra
    /// layers: a pixel's own, or those of the next pixels of its row, see
    /// [`add_row_in_packets`]); stops at the next such visit once `abort` is set. The
    /// `k`-th sample a band takes is sample `s = set.index(k)` of its pixels (every
    /// sample in order for [`SampleSet::ALL`]). Returns the summed work counters.
    pub(crate) fn add_samples(
        &mut self,
        target: u32,
        set: SampleSet,
        abort: &AtomicBool,
        sample: impl Fn(u32, u32, u32, &mut Counters) -> SampleResult + Sync,
        packet: Option<&PacketFn<'_>>,
    ) -> Counters {
        let width = self.width;
        let band = width * BAND_ROWS;
        let slots = self.slots;
        let (density, nulls) = (AtomicU64::new(0), AtomicU64::new(0));
        let n = self.done.len();
        let bands = self
            .done
            .par_iter_mut()
            .zip(self.rgba.par_chunks_mut(band))
            .zip(par_optional(&mut self.depth, band, n))
            .zip(
                par_optional(&mut self.channel, band * slots, n).zip(par_optional(
                    &mut self.samples,
                    band,
                    n,
                )),
            );
        bands.enumerate().for_each(
            |(b, (((done, rgba), mut depth), (mut channel, mut dsamples)))| {
                let mut counters = Counters::default();
                // Without extra layers a sample only adds to the RGBA sums.
                let plain = depth.is_none() && channel.is_none() && dsamples.is_none();
                let row0 = (b * BAND_ROWS) as u32;
                while *done < target && !abort.load(Ordering::Relaxed) {
                    let k = *done;
                    let rounds = k..k + (target - k).min(ROUNDS_PER_VISIT);
                    if plain {
                        for (y, row) in (row0..).zip(rgba.chunks_mut(width)) {
                            match packet {
                                Some(packet) => add_row_in_packets(
                                    row,
                                    y,
                                    &rounds,
                                    set,
                                    packet,
                                    &sample,
                                    &mut counters,
                                ),
                                None => {
                                    for (x, sums) in (0..).zip(row) {
                                        for j in rounds.clone() {
                                            let r = sample(x, y, set.index(j), &mut counters);
                                            add_rgba(sums, &r.rgba, j == 0);
                                        }
                                    }
                                }
                            }
                        }
                    } else {
                        for (i, rgba) in rgba.iter_mut().enumerate() {
                            let pixel = b * band + i;
                            let (px, py) = ((pixel % width) as u32, (pixel / width) as u32);
                            let mut acc = PixelAccum::in_band(
                                rgba,
                                depth.as_deref_mut(),
                                channel.as_deref_mut(),
                                dsamples.as_deref_mut(),
                                i,
                                slots,
                            );
                            for j in rounds.clone() {
                                acc.add(&sample(px, py, set.index(j), &mut counters), j == 0);
                            }
                        }
                    }
                    *done = rounds.end;
                }
                density.fetch_add(counters.density_samples, Ordering::Relaxed);
                nulls.fetch_add(counters.null_collisions, Ordering::Relaxed);
            },
        );
        Counters {
            density_samples: density.into_inner(),
            null_collisions: nulls.into_inner(),
        }
    }

    /// The samples of pixel `pixel` (0 where nothing was traced yet).
    #[inline]
    fn count(&self, pixel: usize) -> u32 {
        self.done[pixel / (self.width * BAND_ROWS)]
    }

    /// Writes each pixel's mean RGBA into `out` (`4 × pixels` floats, row 0 first);
    /// pixels without a sample are transparent black.
    ///
    /// In parallel over the bands (a host that shows every pass calls this per pass,
    /// and a large image's sums are tens of megabytes), on the calling thread's pool.
    pub(crate) fn means_into(&self, out: &mut [f32]) {
        let band = (self.width * BAND_ROWS).max(1);
        out.par_chunks_mut(4 * band)
            .zip(self.rgba.par_chunks(band))
            .zip(self.done.par_iter())
            .for_each(|((out, sums), &n)| {
                if n == 0 {
                    out.fill(0.0);
                    return;
                }
                let n = n as f64;
                for (o, a) in out.chunks_exact_mut(4).zip(sums) {
                    for c in 0..4 {
                        o[c] = (a[c] / n) as f32;
                    }
                }
            });
    }

    /// The `width × height` image of the per-pixel means, with the layers accumulated
    /// (SPEC section 6): `depth` the mean distance to the first collision over the
    /// samples that had one (∞ where none did), `channel` the channel most samples
    /// collided with (−1 where none did), `samples` density evaluations per sample.
    pub(crate) fn image(&self, width: u32, height: u32) -> Image {
        let mut im = Image::new(width, height);
        self.means_into(im.pixels.as_flattened_mut());
        let traced = |pixel: usize| self.count(pixel) > 0;
        if self.aovs.depth {
            let values = self.depth.iter().enumerate().map(|(p, &[s, k])| {
                if traced(p) && k > 0.0 {
                    (s / k) as f32
                } else {
                    f32::INFINITY
                }
            });
            im.layers.push(Layer {
                name: "depth".into(),
                values: values.collect(),
            });
        }
        if self.aovs.channel {
            let values = self
                .channel
                .chunks(self.slots.max(1))
                .enumerate()
                .map(|(p, counts)| {
                    let (best, &k) = counts
                        .iter()
                        .enumerate()
                        .max_by_key(|&(i, &k)| (k, std::cmp::Reverse(i)))
                        .unwrap_or((0, &0));
                    if traced(p) && k > 0 {
                        best as f32
                    } else {
                        -1.0
                    }
                });
            let mut values: Vec<f32> = values.collect();
            values.resize(im.pixels.len(), -1.0);
            im.layers.push(Layer {
                name: "channel".into(),
                values,
            });
        }
        if self.aovs.samples {
            let values = self.samples.iter().enumerate().map(|(p, &k)| {
                let n = self.count(p);
                if n > 0 {
                    (k as f64 / n as f64) as f32
                } else {
                    0.0
                }
            });
            im.layers.push(Layer {
                name: "samples".into(),
                values: values.collect(),
            });
        }
        im
    }

    /// Per-pixel mean and standard error of the mean of each RGBA component.
    pub fn pixel_statistics(&self, pixel: usize) -> ([f64; 4], [f64; 4]) {
        let n = self.count(pixel);
        if n == 0 {
            return ([0.0; 4], [0.0; 4]);
        }
        let a = &self.rgba[pixel];
        let n = n as f64;
        let mean: [f64; 4] = std::array::from_fn(|c| a[c] / n);
        let se = std::array::from_fn(|c| {
            let var = (a[4 + c] / n - mean[c] * mean[c]).max(0.0) * n / (n - 1.0).max(1.0);
            (var / n).sqrt()
        });
        (mean, se)
    }
}

/// `chunks_mut` of an optional layer: its `bands` chunks when allocated, as many
/// `None`s otherwise, so that bands zip every layer uniformly.
fn par_optional<T: Send>(
    v: &mut [T],
    size: usize,
    bands: usize,
) -> impl IndexedParallelIterator<Item = Option<&mut [T]>> {
    if v.is_empty() {
        rayon::iter::Either::Right((0..bands).into_par_iter().map(|_| None))
    } else {
        rayon::iter::Either::Left(v.par_chunks_mut(size).map(Some))
    }
}
