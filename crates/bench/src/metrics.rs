//! Image-comparison metrics for the quality-vs-speed benchmark: [`rmse`],
//! [`mean_abs_error`] and LDR-FLIP ([`flip_error_map`], [`flip_mean`]).
//!
//! # LDR-FLIP
//!
//! This is an independent implementation of the LDR variant of FLIP, written from
//! Andersson, Nilsson, Akenine-Möller, Oskarsson, Åström and Fairchild, "FLIP: A
//! Difference Evaluator for Alternating Images", Proc. ACM Comput. Graph. Interact.
//! Tech. 3(2), 2020 (HPG 2020). Per pixel it yields an error in `[0, 1]`, where 0
//! means the images look the same when flipped between and 1 is the largest
//! perceived difference. Both images run through two pipelines:
//!
//! * **Colour.** sRGB-encoded values are decoded to linear RGB, taken to CIE XYZ
//!   (D65) and on to the linear opponent space YCxCz (achromatic `Y' = 116·Y/Yn − 16`,
//!   red–green `Cx = 500·(X/Xn − Y/Yn)`, blue–yellow `Cz = 200·(Y/Yn − Z/Zn)`).
//!   Each channel is filtered with the paper's contrast-sensitivity filter, a sum of
//!   Gaussians `Σ aₖ·√(π/bₖ)·exp(−π²r²/bₖ)` in visual degrees `r` (achromatic
//!   `a = 1, b = 0.0047`; red–green `a = 1, b = 0.0053`; blue–yellow `a = (34.1, 13.5)`,
//!   `b = (0.04, 0.025)`), sampled at `1/ppd`-degree steps over a square of radius
//!   `⌈3·√(b_max/(2π²))·ppd⌉` pixels and normalised to unit sum. The filtered image is
//!   taken back to linear RGB, clamped to `[0, 1]`, converted to CIELab and Hunt
//!   adjusted (`a*, b*` scaled by `0.01·L*`). The colour difference is the HyAB
//!   distance `|ΔL*| + ‖(Δa*, Δb*)‖`, raised to `qc = 0.7`, and mapped to `[0, 1]` with
//!   `cmax` = the Hunt-adjusted HyAB distance of pure green and pure blue, raised to
//!   `qc`: values below `pc·cmax` (`pc = 0.4`) map linearly onto `[0, pt]`
//!   (`pt = 0.95`), the rest linearly onto `[pt, 1]`.
//! * **Features.** On the achromatic channel normalised to `[0, 1]` (that is
//!   `(Y' + 16)/116 = Y/Yn`, the relative luminance of the *unfiltered* image), edges
//!   and points are detected with the first and second derivatives of a Gaussian of
//!   standard deviation `σ = ½·0.082°·ppd` pixels (radius `⌈3σ⌉`), each kernel scaled
//!   so its positive weights sum to 1 and its negative weights to −1. The feature
//!   difference is `ΔEf = (max(|‖edge_ref‖ − ‖edge_test‖|, |‖point_ref‖ −
//!   ‖point_test‖|) / √2)^qf` with `qf = 0.5`, where `‖·‖` is the magnitude of the
//!   x and y responses.
//!
//! The final error is `ΔE = ΔEc^(1 − ΔEf)`.
//!
//! Every 2D kernel here is separable or a weighted sum of separable Gaussians, so
//! all filtering runs as horizontal and vertical 1D passes (the blue–yellow filter as
//! two such passes, one per Gaussian term, summed with their share of the 2D
//! normalisation). Borders are clamp-to-edge, as in the reference implementation.
//! Arithmetic is `f32`; the mean is accumulated in `f64`.
//!
//! **Inputs.** LDR-FLIP compares *display* images. mdwt writes its PNGs without
//! a gamma step ("TF colours are display colours"), so an [`Image`]'s RGB is
//! already what the display shows: it is taken as sRGB-encoded, clamped to `[0, 1]`
//! (NaN counts as 0, as in [`mdwt_core::image::quantise`]), and alpha is ignored:
//! mdwt's RGB is premultiplied colour, i.e. the image composited over black, which is
//! what a viewer of the RGB PNG sees and so what FLIP should compare.
//!
//! **Viewing conditions.** [`DEFAULT_PPD`] is FLIP's default: a 0.7 m wide monitor
//! of 3840 pixels seen from 0.7 m, `0.7 · 3840/0.7 · π/180 ≈ 67.02` pixels per
//! degree ([`pixels_per_degree`] computes others).
//!
//! # Verification
//!
//! `scripts/check_flip.py` writes five deterministic 96×64 8-bit pairs (a colour
//! gradient against a noisy copy, a checkerboard against a shifted one, a shaded
//! blob against a box-blurred one, the blob against a noisy one, and the gradient
//! against a tinted one) and evaluates them with NVIDIA's `flip-evaluator` 1.7
//! (PyPI; LDR mode, default viewing conditions). The test
//! `matches_flip_evaluator` rebuilds the same pairs bit for bit (checked by a
//! checksum the script also prints) and compares mean FLIP. Measured differences
//! in mean FLIP were at most 8.3e-7 absolute (checker pair) and 2.4e-6 relative
//! (noisy blob); per pixel, error maps differed by at most 1.5e-5 (also on a
//! 512×512 noise pair). That is agreement to `f32` rounding (the reference sums in
//! another order and uses `powf` where this uses `cbrt`); the test allows 0.002
//! absolute or 1 % relative.

use mdwt_core::Image;

/// FLIP's default pixels per degree of visual angle: a 0.7 m wide, 3840 pixel
/// wide monitor viewed from 0.7 m (≈ 67.0206).
pub const DEFAULT_PPD: f32 = (0.7 * (3840.0 / 0.7) * std::f64::consts::PI / 180.0) as f32;

/// Pixels per degree of visual angle for a monitor `monitor_width_m` metres and
/// `resolution_x` pixels wide seen from `distance_m` metres (FLIP's convention:
/// `distance · resolution/width · π/180`).
pub fn pixels_per_degree(distance_m: f32, resolution_x: f32, monitor_width_m: f32) -> f32 {
    distance_m * (resolution_x / monitor_width_m) * (std::f32::consts::PI / 180.0)
}

/// Root-mean-square difference over the R, G and B channels of every pixel,
/// `sqrt(Σ (a − b)² / (3·width·height))`, on the raw float values (no clamping,
/// alpha and layers ignored), accumulated in `f64`. Zero for empty images.
///
/// # Panics
/// If the images differ in size.
pub fn rmse(a: &Image, b: &Image) -> f64 {
    let (sum, n) = channel_sum(a, b, |d| d * d);
    if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
}

/// Mean absolute difference over the R, G and B channels of every pixel, on the
/// raw float values (no clamping, alpha and layers ignored), accumulated in `f64`.
/// Zero for empty images.
///
/// # Panics
/// If the images differ in size.
pub fn mean_abs_error(a: &Image, b: &Image) -> f64 {
    let (sum, n) = channel_sum(a, b, f64::abs);
    if n == 0 { 0.0 } else { sum / n as f64 }
}

fn channel_sum(a: &Image, b: &Image, f: impl Fn(f64) -> f64) -> (f64, usize) {
    assert_same_size(a, b);
    let sum = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .flat_map(|(p, q)| (0..3).map(move |c| f64::from(p[c]) - f64::from(q[c])))
        .map(f)
        .sum();
    (sum, 3 * a.pixels.len())
}

fn assert_same_size(a: &Image, b: &Image) {
    assert!(
        a.width == b.width && a.height == b.height,
        "image sizes differ: {}x{} vs {}x{}",
        a.width,
        a.height,
        b.width,
        b.height
    );
    let n = a.width as usize * a.height as usize;
    assert!(
        a.pixels.len() == n && b.pixels.len() == n,
        "pixel count does not match the image size"
    );
}

/// The LDR-FLIP error of `test` against `reference`, one value in `[0, 1]` per
/// pixel, row-major like [`Image::pixels`], for a viewer seeing
/// `pixels_per_degree` pixels per degree of visual angle ([`DEFAULT_PPD`] for
/// FLIP's default). RGB is taken as sRGB-encoded display values, clamped to
/// `[0, 1]`; alpha is ignored (see the module docs).
///
/// # Panics
/// If the images differ in size, or `pixels_per_degree` is not positive and finite.
pub fn flip_error_map(reference: &Image, test: &Image, pixels_per_degree: f32) -> Vec<f32> {
    assert_same_size(reference, test);
    assert!(
        pixels_per_degree.is_finite() && pixels_per_degree > 0.0,
        "pixels per degree must be positive, got {pixels_per_degree}"
    );
    let (w, h) = (reference.width as usize, reference.height as usize);
    if w == 0 || h == 0 {
        return Vec::new();
    }
    let filters = Filters::new(pixels_per_degree);
    let r = perceive(reference, &filters);
    let t = perceive(test, &filters);

    let cmax = max_colour_distance();
    let pccmax = PC * cmax;
    let inv_sqrt2 = std::f32::consts::FRAC_1_SQRT_2;
    (0..w * h)
        .map(|i| {
            let dc = remap_colour(hyab(r.lab[i], t.lab[i]).powf(QC), cmax, pccmax);
            let edge = (r.edge[i] - t.edge[i]).abs();
            let point = (r.point[i] - t.point[i]).abs();
            let df = (inv_sqrt2 * edge.max(point)).powf(QF);
            dc.powf(1.0 - df)
        })
        .collect()
}

/// Mean LDR-FLIP error of `test` against `reference` under FLIP's default viewing
/// conditions ([`DEFAULT_PPD`]); 0 for empty images. See [`flip_error_map`].
pub fn flip_mean(reference: &Image, test: &Image) -> f32 {
    flip_mean_with_ppd(reference, test, DEFAULT_PPD)
}

/// Mean LDR-FLIP error for a viewer seeing `pixels_per_degree` pixels per degree;
/// 0 for empty images. See [`flip_error_map`].
pub fn flip_mean_with_ppd(reference: &Image, test: &Image, pixels_per_degree: f32) -> f32 {
    let map = flip_error_map(reference, test, pixels_per_degree);
    if map.is_empty() {
        return 0.0;
    }
    (map.iter().map(|&e| f64::from(e)).sum::<f64>() / map.len() as f64) as f32
}

// ---------------------------------------------------------------------------
// Constants of the paper.

/// Exponent of the colour difference.
const QC: f32 = 0.7;
/// Fraction of `cmax` below which colour differences are compressed onto `[0, PT]`.
const PC: f32 = 0.4;
/// The error that `PC · cmax` maps to.
const PT: f32 = 0.95;
/// Exponent of the feature difference.
const QF: f32 = 0.5;
/// Width of the feature detectors in degrees (their σ is half of it).
const FEATURE_WIDTH_DEG: f32 = 0.082;

/// Contrast-sensitivity filters as `(a, b)` terms of `a·√(π/b)·exp(−π²x²/b)`,
/// for the achromatic, red–green and blue–yellow channels.
const CSF_TERMS: [&[(f32, f32)]; 3] = [
    &[(1.0, 0.0047)],
    &[(1.0, 0.0053)],
    &[(34.1, 0.04), (13.5, 0.025)],
];

/// The largest `b` of the paper's filter table (its unused second achromatic and
/// red–green terms have `b = 1e-5`), which sets the filter radius.
const CSF_MAX_B: f32 = 0.04;

/// Linear sRGB to CIE XYZ (D65), IEC 61966-2-1, in exact rational form; its rows
/// sum to the reference white used below, so RGB (1, 1, 1) is the white point.
const RGB_TO_XYZ: [[f32; 3]; 3] = [
    [
        (10_135_552.0 / 24_577_794.0) as f32,
        (8_788_810.0 / 24_577_794.0) as f32,
        (4_435_075.0 / 24_577_794.0) as f32,
    ],
    [
        (2_613_072.0 / 12_288_897.0) as f32,
        (8_788_810.0 / 12_288_897.0) as f32,
        (887_015.0 / 12_288_897.0) as f32,
    ],
    [
        (1_425_312.0 / 73_733_382.0) as f32,
        (8_788_810.0 / 73_733_382.0) as f32,
        (70_074_185.0 / 73_733_382.0) as f32,
    ],
];

// ---------------------------------------------------------------------------
// Colour transforms.

/// The colour space pieces one FLIP evaluation needs.
struct Space {
    xyz_to_rgb: [[f32; 3]; 3],
    white: [f32; 3],
    inv_white: [f32; 3],
}

impl Space {
    fn new() -> Self {
        let rows = RGB_TO_XYZ.map(|r| r.map(f64::from));
        // glam matrices are column-major: build from rows by transposing.
        let m = glam::DMat3::from_cols_array_2d(&rows).transpose();
        let inv = m.inverse().transpose().to_cols_array_2d();
        let white = RGB_TO_XYZ.map(|r| r[0] + r[1] + r[2]);
        Self {
            xyz_to_rgb: inv.map(|r| r.map(|v| v as f32)),
            white,
            inv_white: white.map(|v| 1.0 / v),
        }
    }

    fn rgb_to_xyz(rgb: [f32; 3]) -> [f32; 3] {
        mul(&RGB_TO_XYZ, rgb)
    }

    /// XYZ to `(Y', Cx, Cz)`.
    fn xyz_to_ycxcz(&self, xyz: [f32; 3]) -> [f32; 3] {
        let [x, y, z] = [0, 1, 2].map(|c| xyz[c] * self.inv_white[c]);
        [116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z)]
    }

    fn ycxcz_to_xyz(&self, [yy, cx, cz]: [f32; 3]) -> [f32; 3] {
        let y = (yy + 16.0) / 116.0;
        [
            (y + cx / 500.0) * self.white[0],
            y * self.white[1],
            (y - cz / 200.0) * self.white[2],
        ]
    }

    /// Linear RGB to Hunt-adjusted CIELab (`a*`, `b*` scaled by `L*/100`).
    fn rgb_to_hunt_lab(&self, rgb: [f32; 3]) -> [f32; 3] {
        let xyz = Self::rgb_to_xyz(rgb);
        let [fx, fy, fz] = [0, 1, 2].map(|c| lab_f(xyz[c] * self.inv_white[c]));
        let l = 116.0 * fy - 16.0;
        let a = 500.0 * (fx - fy);
        let b = 200.0 * (fy - fz);
        [l, 0.01 * l * a, 0.01 * l * b]
    }
}

fn mul(m: &[[f32; 3]; 3], v: [f32; 3]) -> [f32; 3] {
    m.map(|r| r[0] * v[0] + r[1] * v[1] + r[2] * v[2])
}

/// The CIELab companding function.
fn lab_f(t: f32) -> f32 {
    const DELTA: f32 = 6.0 / 29.0;
    if t > DELTA * DELTA * DELTA {
        t.cbrt()
    } else {
        t / (3.0 * DELTA * DELTA) + 4.0 / 29.0
    }
}

/// An sRGB-encoded value (already in `[0, 1]`) to linear.
fn srgb_decode(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// Clamp to `[0, 1]`, NaN to 0.
fn unit(v: f32) -> f32 {
    if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) }
}

fn hyab(p: [f32; 3], q: [f32; 3]) -> f32 {
    (p[0] - q[0]).abs() + (p[1] - q[1]).hypot(p[2] - q[2])
}

/// `cmax`: the Hunt-adjusted HyAB distance of pure green and pure blue, to the `QC`.
fn max_colour_distance() -> f32 {
    let space = Space::new();
    let green = space.rgb_to_hunt_lab([0.0, 1.0, 0.0]);
    let blue = space.rgb_to_hunt_lab([0.0, 0.0, 1.0]);
    hyab(green, blue).powf(QC)
}

/// The paper's piecewise-linear remapping of `HyAB^qc` onto `[0, 1]`.
fn remap_colour(d: f32, cmax: f32, pccmax: f32) -> f32 {
    if d < pccmax {
        d * (PT / pccmax)
    } else {
        PT + (d - pccmax) / (cmax - pccmax) * (1.0 - PT)
    }
}

// ---------------------------------------------------------------------------
// Filters.

/// One separable term of a filter: the 2D kernel `weight · k(x) · k(y)`.
struct SeparableTerm {
    weight: f32,
    kernel: Vec<f32>,
}

/// All 1D kernels for one pixels-per-degree value.
struct Filters {
    /// Per YCxCz channel, the CSF as a sum of separable Gaussians whose 2D sum is 1.
    csf: [Vec<SeparableTerm>; 3],
    /// Feature detectors: Gaussian (sum 1), and its first and second derivatives
    /// (positive weights summing to 1, negative to −1).
    gauss: Vec<f32>,
    d1: Vec<f32>,
    d2: Vec<f32>,
}

impl Filters {
    fn new(ppd: f32) -> Self {
        use std::f32::consts::PI;
        let pi2 = PI * PI;

        // Contrast sensitivity: x in degrees, one sample per pixel.
        let radius = (3.0 * (CSF_MAX_B / (2.0 * pi2)).sqrt() * ppd).ceil() as usize;
        let xs: Vec<f32> = (0..=2 * radius)
            .map(|i| (i as f32 - radius as f32) / ppd)
            .collect();
        let csf = CSF_TERMS.map(|terms| {
            // Each term a·√(π/b)·exp(−π²(x²+y²)/b) = w·e(x)·e(y) with e summing to E;
            // as w·E² · n(x)·n(y) with n = e/E, its 2D sum is w·E².
            let mut parts: Vec<SeparableTerm> = terms
                .iter()
                .filter(|&&(a, _)| a != 0.0)
                .map(|&(a, b)| {
                    let e: Vec<f32> = xs.iter().map(|&x| (-pi2 * x * x / b).exp()).collect();
                    let sum: f32 = e.iter().sum();
                    SeparableTerm {
                        weight: a * (PI / b).sqrt() * sum * sum,
                        kernel: e.iter().map(|v| v / sum).collect(),
                    }
                })
                .collect();
            let total: f32 = parts.iter().map(|p| p.weight).sum();
            for p in &mut parts {
                p.weight /= total;
            }
            parts
        });

        // Feature detectors: x in pixels.
        let sigma = 0.5 * FEATURE_WIDTH_DEG * ppd;
        let r = (3.0 * sigma).ceil() as i32;
        let g: Vec<f32> = (-r..=r)
            .map(|x| (-((x * x) as f32) / (2.0 * sigma * sigma)).exp())
            .collect();
        let d1: Vec<f32> = (-r..=r).zip(&g).map(|(x, &g)| -(x as f32) * g).collect();
        let d2: Vec<f32> = (-r..=r)
            .zip(&g)
            .map(|(x, &g)| ((x * x) as f32 / (sigma * sigma) - 1.0) * g)
            .collect();
        let g_sum: f32 = g.iter().sum();
        Self {
            csf,
            gauss: g.iter().map(|v| v / g_sum).collect(),
            d1: balance(d1),
            d2: balance(d2),
        }
    }
}

/// Scale the positive weights to sum to 1 and the negative ones to sum to −1.
///
/// In 2D the detectors are these kernels times a unit-sum Gaussian in the other
/// direction, so the 2D kernels' positive and negative parts sum to ±1 as well.
fn balance(mut k: Vec<f32>) -> Vec<f32> {
    let pos: f32 = k.iter().filter(|&&v| v > 0.0).sum();
    let neg: f32 = -k.iter().filter(|&&v| v < 0.0).sum::<f32>();
    for v in &mut k {
        if *v > 0.0 {
            *v /= pos;
        } else if *v < 0.0 {
            *v /= neg;
        }
    }
    k
}

/// Horizontal pass: `dst[x] = Σₖ kernel[k]·src[clamp(x + k − r)]`, row by row.
fn filter_rows(src: &[f32], width: usize, kernel: &[f32], dst: &mut [f32]) {
    let r = kernel.len() / 2;
    let mut padded = vec![0.0f32; width + 2 * r];
    for (src_row, dst_row) in src.chunks_exact(width).zip(dst.chunks_exact_mut(width)) {
        let (left, rest) = padded.split_at_mut(r);
        let (middle, right) = rest.split_at_mut(width);
        left.fill(src_row[0]);
        middle.copy_from_slice(src_row);
        right.fill(src_row[width - 1]);
        dst_row.fill(0.0);
        for (k, &weight) in kernel.iter().enumerate() {
            for (d, &s) in dst_row.iter_mut().zip(&padded[k..k + width]) {
                *d += weight * s;
            }
        }
    }
}

/// Vertical pass: `dst[y] = Σₖ kernel[k]·src[clamp(y + k − r)]`, a row at a time.
fn filter_cols(src: &[f32], width: usize, kernel: &[f32], dst: &mut [f32]) {
    let height = src.len() / width;
    let r = kernel.len() / 2;
    for (y, dst_row) in dst.chunks_exact_mut(width).enumerate() {
        dst_row.fill(0.0);
        for (k, &weight) in kernel.iter().enumerate() {
            let yy = (y + k).saturating_sub(r).min(height - 1);
            let src_row = &src[yy * width..(yy + 1) * width];
            for (d, &s) in dst_row.iter_mut().zip(src_row) {
                *d += weight * s;
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Per-image work.

/// What FLIP compares of one image.
struct Perceived {
    /// Hunt-adjusted CIELab of the CSF-filtered image.
    lab: Vec<[f32; 3]>,
    /// Edge-detector response magnitude.
    edge: Vec<f32>,
    /// Point-detector response magnitude.
    point: Vec<f32>,
}

fn perceive(image: &Image, filters: &Filters) -> Perceived {
    let space = Space::new();
    let w = image.width as usize;
    let n = image.pixels.len();

    // sRGB → linear → XYZ → YCxCz, plus the [0, 1] luminance for the features.
    let mut planes = [vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n]];
    let mut luminance = vec![0.0f32; n];
    for (i, p) in image.pixels.iter().enumerate() {
        let rgb = [0, 1, 2].map(|c| srgb_decode(unit(p[c])));
        let xyz = Space::rgb_to_xyz(rgb);
        let ycxcz = space.xyz_to_ycxcz(xyz);
        for c in 0..3 {
            planes[c][i] = ycxcz[c];
        }
        // (Y' + 16)/116, written directly.
        luminance[i] = xyz[1] * space.inv_white[1];
    }

    // Contrast-sensitivity filtering, channel by channel.
    let mut tmp = vec![0.0f32; n];
    let mut term = vec![0.0f32; n];
    let filtered = [0, 1, 2].map(|c| {
        let mut out = vec![0.0f32; n];
        for part in &filters.csf[c] {
            filter_rows(&planes[c], w, &part.kernel, &mut tmp);
            filter_cols(&tmp, w, &part.kernel, &mut term);
            for (o, &t) in out.iter_mut().zip(&term) {
                *o += part.weight * t;
            }
        }
        out
    });
    drop(planes);
    let lab = (0..n)
        .map(|i| {
            let ycxcz = [filtered[0][i], filtered[1][i], filtered[2][i]];
            let rgb = mul(&space.xyz_to_rgb, space.ycxcz_to_xyz(ycxcz)).map(unit);
            space.rgb_to_hunt_lab(rgb)
        })
        .collect();
    drop(filtered);

    // Feature detection: d/dx = d1(x)·g(y), d/dy = g(x)·d1(y), likewise d2.
    let mut rows_g = vec![0.0f32; n];
    filter_rows(&luminance, w, &filters.gauss, &mut rows_g);
    let mut x_resp = vec![0.0f32; n];
    let mut y_resp = vec![0.0f32; n];
    let mut magnitude = |along_x: &[f32], across: &[f32], out: &mut Vec<f32>| {
        filter_rows(&luminance, w, along_x, &mut tmp);
        filter_cols(&tmp, w, &filters.gauss, &mut x_resp);
        filter_cols(&rows_g, w, across, &mut y_resp);
        out.extend(x_resp.iter().zip(&y_resp).map(|(x, y)| x.hypot(*y)));
    };
    let mut edge = Vec::with_capacity(n);
    let mut point = Vec::with_capacity(n);
    magnitude(&filters.d1, &filters.d1, &mut edge);
    magnitude(&filters.d2, &filters.d2, &mut point);

    Perceived { lab, edge, point }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image_from_8bit(width: u32, height: u32, rgb: &[[u8; 3]]) -> Image {
        let mut im = Image::new(width, height);
        for (p, c) in im.pixels.iter_mut().zip(rgb) {
            *p = [
                f32::from(c[0]) / 255.0,
                f32::from(c[1]) / 255.0,
                f32::from(c[2]) / 255.0,
                1.0,
            ];
        }
        im
    }

    fn uniform(width: u32, height: u32, rgba: [f32; 4]) -> Image {
        let mut im = Image::new(width, height);
        im.pixels.fill(rgba);
        im
    }

    /// The image pairs of `scripts/check_flip.py`, built with the same integer and
    /// exactly rounded float formulas, so the 8-bit values are identical.
    mod pairs {
        pub const W: usize = 96;
        pub const H: usize = 64;

        pub type Rgb8 = Vec<[u8; 3]>;

        fn hash32(mut x: u32) -> u32 {
            x ^= x >> 16;
            x = x.wrapping_mul(0x7feb_352d);
            x ^= x >> 15;
            x = x.wrapping_mul(0x846c_a68b);
            x ^ (x >> 16)
        }

        fn quant(v: f64) -> u8 {
            (v.clamp(0.0, 1.0) * 255.0 + 0.5).floor() as u8
        }

        fn each(f: impl Fn(f64, f64) -> [f64; 3]) -> Rgb8 {
            (0..H)
                .flat_map(|y| (0..W).map(move |x| (x as f64, y as f64)))
                .map(|(x, y)| f(x, y).map(quant))
                .collect()
        }

        pub fn gradient() -> Rgb8 {
            each(|x, y| {
                let u = x / (W - 1) as f64;
                let v = y / (H - 1) as f64;
                [u, v, 0.5 * (1.0 - u) + 0.25 * v]
            })
        }

        pub fn add_noise(img: &[[u8; 3]], seed: u32, amplitude: i32) -> Rgb8 {
            let offset = seed.wrapping_mul(0x9e37_79b9);
            let span = (2 * amplitude + 1) as u32;
            img.iter()
                .enumerate()
                .map(|(i, p)| {
                    std::array::from_fn(|c| {
                        let h = hash32((3 * i + c) as u32 + offset);
                        let n = (h % span) as i32 - amplitude;
                        (i32::from(p[c]) + n).clamp(0, 255) as u8
                    })
                })
                .collect()
        }

        pub fn checkerboard(dx: usize, dy: usize) -> Rgb8 {
            (0..H)
                .flat_map(|y| (0..W).map(move |x| (x, y)))
                .map(|(x, y)| {
                    if ((x + dx) / 8 + (y + dy) / 8) % 2 == 1 {
                        [230, 200, 60]
                    } else {
                        [30, 60, 160]
                    }
                })
                .collect()
        }

        pub fn blob() -> Rgb8 {
            let (w, h) = (W as f64, H as f64);
            let (cx, cy, r) = (0.55 * w, 0.5 * h, 0.35 * h);
            let (hx, hy) = (cx - 0.3 * r, cy - 0.35 * r);
            each(|x, y| {
                let d2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (r * r);
                let inside = (1.0 - d2).clamp(0.0, 1.0);
                let shade = inside * inside;
                let s2 = ((x - hx) * (x - hx) + (y - hy) * (y - hy)) / (0.3 * r * 0.3 * r);
                let spec = (1.0 - s2).clamp(0.0, 1.0);
                let spec = spec * spec * spec;
                let t = y / (h - 1.0);
                let bg = [0.05 + 0.05 * t, 0.07 + 0.08 * t, 0.15 + 0.2 * t];
                let col = [0.95, 0.55, 0.2];
                std::array::from_fn(|c| bg[c] * (1.0 - inside) + col[c] * shade + spec * 0.6)
            })
        }

        pub fn box_blur(img: &[[u8; 3]], radius: i64) -> Rgb8 {
            let n = (2 * radius + 1) * (2 * radius + 1);
            let at = |x: i64, y: i64, c: usize| {
                let x = x.clamp(0, W as i64 - 1) as usize;
                let y = y.clamp(0, H as i64 - 1) as usize;
                i64::from(img[y * W + x][c])
            };
            (0..H as i64)
                .flat_map(|y| (0..W as i64).map(move |x| (x, y)))
                .map(|(x, y)| {
                    std::array::from_fn(|c| {
                        let mut acc = 0;
                        for oy in -radius..=radius {
                            for ox in -radius..=radius {
                                acc += at(x + ox, y + oy, c);
                            }
                        }
                        ((acc + n / 2) / n) as u8
                    })
                })
                .collect()
        }

        pub fn tint(img: &[[u8; 3]]) -> Rgb8 {
            img.iter()
                .map(|p| {
                    [
                        (i32::from(p[0]) + 12).min(255) as u8,
                        p[1],
                        (i32::from(p[2]) - 12).max(0) as u8,
                    ]
                })
                .collect()
        }

        /// FNV-1a over the RGB bytes, as `check_flip.py` prints it.
        pub fn checksum(img: &[[u8; 3]]) -> u32 {
            img.iter().flatten().fold(0x811c_9dc5, |h, &b| {
                (h ^ u32::from(b)).wrapping_mul(0x0100_0193)
            })
        }

        pub fn all() -> Vec<(&'static str, Rgb8, Rgb8)> {
            let g = gradient();
            let bl = blob();
            vec![
                ("gradient_noise", g.clone(), add_noise(&g, 1, 20)),
                ("checker_shift", checkerboard(0, 0), checkerboard(2, 1)),
                ("blob_blur", bl.clone(), box_blur(&bl, 2)),
                ("blob_noise", bl.clone(), add_noise(&bl, 2, 40)),
                ("gradient_tint", g.clone(), tint(&g)),
            ]
        }
    }

    /// Mean FLIP per pair and the FNV-1a checksums of its reference and test
    /// images, as printed by `python3 scripts/check_flip.py` with flip-evaluator 1.7
    /// (PyPI; LDR, default viewing conditions, PPD 67.0206).
    const PYTHON_FLIP: [(&str, f32, u32, u32); 5] = [
        ("gradient_noise", 0.106_615_19, 0x87de_6024, 0x2615_ab69),
        ("checker_shift", 0.557_823_24, 0x1c05_ddc5, 0x396d_ddc5),
        ("blob_blur", 0.019_203_71, 0x87d1_ce15, 0xc5c3_e3b7),
        ("blob_noise", 0.173_098_67, 0x87d1_ce15, 0x7abb_23fe),
        ("gradient_tint", 0.195_242_9, 0x87de_6024, 0x3568_a83f),
    ];

    #[test]
    fn matches_flip_evaluator() {
        for ((name, reference, test), (py_name, expected, ref_sum, test_sum)) in
            pairs::all().into_iter().zip(PYTHON_FLIP)
        {
            assert_eq!(name, py_name);
            assert_eq!(
                pairs::checksum(&reference),
                ref_sum,
                "{name}: reference differs"
            );
            assert_eq!(pairs::checksum(&test), test_sum, "{name}: test differs");
            let (w, h) = (pairs::W as u32, pairs::H as u32);
            let ours = flip_mean(
                &image_from_8bit(w, h, &reference),
                &image_from_8bit(w, h, &test),
            );
            let diff = (ours - expected).abs();
            eprintln!("{name}: ours {ours:.6}, flip-evaluator {expected:.6}, |diff| {diff:.2e}");
            assert!(
                diff <= 0.002 || diff <= 0.01 * expected,
                "{name}: ours {ours}, flip-evaluator {expected}"
            );
        }
    }

    #[test]
    fn default_ppd_is_flips() {
        assert!((DEFAULT_PPD - 67.020_64).abs() < 1e-4);
        assert!((pixels_per_degree(0.7, 3840.0, 0.7) - DEFAULT_PPD).abs() < 1e-4);
    }

    #[test]
    fn identical_images_have_zero_error() {
        for (_, reference, _) in pairs::all() {
            let im = image_from_8bit(pairs::W as u32, pairs::H as u32, &reference);
            let map = flip_error_map(&im, &im, DEFAULT_PPD);
            assert_eq!(map.len(), pairs::W * pairs::H);
            assert!(map.iter().all(|&e| e == 0.0));
        }
    }

    #[test]
    fn errors_lie_in_unit_interval_and_are_symmetric() {
        let (w, h) = (pairs::W as u32, pairs::H as u32);
        let mut cases: Vec<(Image, Image)> = pairs::all()
            .into_iter()
            .map(|(_, r, t)| (image_from_8bit(w, h, &r), image_from_8bit(w, h, &t)))
            .collect();
        // Extremes: black against white and saturated primaries against each other.
        let checker = pairs::checkerboard(0, 0);
        let bw: Vec<[u8; 3]> = checker
            .iter()
            .map(|p| if p[0] > 100 { [255; 3] } else { [0; 3] })
            .collect();
        let inv: Vec<[u8; 3]> = bw.iter().map(|p| p.map(|v| 255 - v)).collect();
        cases.push((image_from_8bit(w, h, &bw), image_from_8bit(w, h, &inv)));
        let prim = [
            [255, 0, 0],
            [0, 255, 0],
            [0, 0, 255],
            [255, 255, 0],
            [0, 255, 255],
        ];
        let a: Vec<[u8; 3]> = (0..w * h).map(|i| prim[(i % 5) as usize]).collect();
        let b: Vec<[u8; 3]> = (0..w * h)
            .map(|i| prim[((i / 7 + 2) % 5) as usize])
            .collect();
        cases.push((image_from_8bit(w, h, &a), image_from_8bit(w, h, &b)));
        for (r, t) in &cases {
            let rt = flip_error_map(r, t, DEFAULT_PPD);
            let tr = flip_error_map(t, r, DEFAULT_PPD);
            for (&x, &y) in rt.iter().zip(&tr) {
                assert!((0.0..=1.0).contains(&x), "error {x} out of [0, 1]");
                assert!((x - y).abs() < 1e-5, "asymmetric: {x} vs {y}");
            }
        }
    }

    #[test]
    fn green_against_blue_is_the_maximum() {
        let green = uniform(40, 30, [0.0, 1.0, 0.0, 1.0]);
        let blue = uniform(40, 30, [0.0, 0.0, 1.0, 1.0]);
        for e in flip_error_map(&green, &blue, DEFAULT_PPD) {
            assert!((e - 1.0).abs() < 1e-4, "{e}");
        }
    }

    #[test]
    fn more_noise_is_worse_and_lower_ppd_blurs_less() {
        let (w, h) = (pairs::W as u32, pairs::H as u32);
        let bl = pairs::blob();
        let reference = image_from_8bit(w, h, &bl);
        let means: Vec<f32> = [5, 20, 60]
            .iter()
            .map(|&a| {
                flip_mean(
                    &reference,
                    &image_from_8bit(w, h, &pairs::add_noise(&bl, 3, a)),
                )
            })
            .collect();
        assert!(means[0] < means[1] && means[1] < means[2], "{means:?}");
        // Seen from further away (more pixels per degree), fine noise matters less.
        let noisy = image_from_8bit(w, h, &pairs::add_noise(&bl, 3, 20));
        let near = flip_mean_with_ppd(&reference, &noisy, 20.0);
        let far = flip_mean_with_ppd(&reference, &noisy, 150.0);
        assert!(far < near, "near {near}, far {far}");
    }

    #[test]
    fn alpha_is_ignored_and_rgb_clamped() {
        let (w, h) = (pairs::W as u32, pairs::H as u32);
        let (_, r, t) = pairs::all().swap_remove(3);
        let reference = image_from_8bit(w, h, &r);
        let test = image_from_8bit(w, h, &t);
        let base = flip_error_map(&reference, &test, DEFAULT_PPD);
        let mut odd = test.clone();
        for p in &mut odd.pixels {
            p[3] = 0.25;
            for v in &mut p[..3] {
                if *v == 1.0 {
                    *v = 3.0;
                } else if *v == 0.0 {
                    *v = -1.0;
                }
            }
        }
        assert_eq!(flip_error_map(&reference, &odd, DEFAULT_PPD), base);
    }

    #[test]
    fn filters_are_normalised() {
        let f = Filters::new(DEFAULT_PPD);
        for terms in &f.csf {
            let total: f32 = terms.iter().map(|t| t.weight).sum();
            assert!((total - 1.0).abs() < 1e-6);
            for t in terms {
                assert_eq!(t.kernel.len(), 21, "radius 10 at the default PPD");
                assert!((t.kernel.iter().sum::<f32>() - 1.0).abs() < 1e-5);
            }
        }
        assert_eq!(f.gauss.len(), 19, "radius 9 at the default PPD");
        assert!((f.gauss.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        for k in [&f.d1, &f.d2] {
            let pos: f32 = k.iter().filter(|&&v| v > 0.0).sum();
            let neg: f32 = k.iter().filter(|&&v| v < 0.0).sum();
            assert!((pos - 1.0).abs() < 1e-5 && (neg + 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn rmse_and_mean_abs_error() {
        let a = uniform(4, 3, [0.5, 0.5, 0.5, 1.0]);
        let mut b = uniform(4, 3, [0.5, 0.5, 0.5, 0.0]);
        assert_eq!(rmse(&a, &b), 0.0);
        assert_eq!(mean_abs_error(&a, &b), 0.0);
        // One channel of one pixel off by 0.6: 36 channel values in all.
        b.pixels[5][1] = 1.1;
        let d = f64::from(1.1f32) - 0.5;
        assert!((rmse(&a, &b) - (d * d / 36.0).sqrt()).abs() < 1e-12);
        assert!((mean_abs_error(&a, &b) - d / 36.0).abs() < 1e-12);
        assert_eq!(rmse(&Image::new(0, 0), &Image::new(0, 0)), 0.0);
        assert!(flip_error_map(&Image::new(0, 5), &Image::new(0, 5), DEFAULT_PPD).is_empty());
    }

    #[test]
    #[should_panic(expected = "image sizes differ")]
    fn size_mismatch_panics() {
        rmse(&Image::new(2, 2), &Image::new(2, 3));
    }
}
