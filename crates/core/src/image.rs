//! Float RGBA images and named extra layers (AOVs).

/// A `width × height` image of linear RGBA floats, row 0 at the top (SPEC section 5).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major pixels.
    pub pixels: Vec<[f32; 4]>,
    /// Extra single-float layers written beside RGBA in EXR files.
    pub layers: Vec<Layer>,
}

/// One extra image layer: a float per pixel (depth, channel id, sample count, …).
#[derive(Clone, Debug, PartialEq)]
pub struct Layer {
    /// Layer name as written into EXR files.
    pub name: String,
    /// Row-major values.
    pub values: Vec<f32>,
}

impl Image {
    /// A black, transparent image.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            pixels: vec![[0.0; 4]; width as usize * height as usize],
            layers: Vec::new(),
        }
    }

    /// The pixel at `(x, y)`.
    pub fn pixel(&self, x: u32, y: u32) -> [f32; 4] {
        self.pixels[(y * self.width + x) as usize]
    }

    /// 8-bit samples as SPEC section 6 writes them: each value clamped to `[0, 1]`,
    /// scaled by 255 and rounded; RGBA, or RGB when `alpha` is false.
    pub fn to_8bit(&self, alpha: bool) -> Vec<u8> {
        fn each<const N: usize>(pixels: &[[f32; 4]]) -> Vec<u8> {
            // Filled in place, a known number of values per pixel: the loop vectorises.
            let mut out = vec![0u8; pixels.len() * N];
            for (o, p) in out.chunks_exact_mut(N).zip(pixels) {
                for c in 0..N {
                    o[c] = quantise(p[c]);
                }
            }
            out
        }
        if alpha {
            each::<4>(&self.pixels)
        } else {
            each::<3>(&self.pixels)
        }
    }
}

/// `[0, 1]` float to an 8-bit value, NaN to 0: `clamp(v, 0, 1) · 255` rounded half
/// away from zero.
#[inline]
#[allow(clippy::manual_clamp)] // `clamp` keeps NaN; max/min send it to 0.
pub fn quantise(v: f32) -> u8 {
    // `max` and `min` return the number when the other operand is NaN, so NaN goes
    // to 0 with no branch.
    let x = v.max(0.0).min(1.0) * 255.0;
    // `f32::round` is a libm call on the baseline x86-64 (no SSE4.1), and this runs
    // per component of every displayed pixel. For 0 ≤ x ≤ 255 the truncation is
    // exact and so is `x − t`: the result equals `x.round()` for every input.
    let t = x as i32;
    (t + (x - t as f32 >= 0.5) as i32) as u8
}

/// The smallest and largest finite values (0, 0 when there is none).
pub fn finite_range(values: &[f32]) -> (f32, f32) {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if lo <= hi { (lo, hi) } else { (0.0, 0.0) }
}

/// A scalar layer as a false-colour image: viridis over its finite range, black where
/// a value is not finite (e.g. depth where nothing was hit).
pub fn heatmap(values: &[f32], width: u32, height: u32) -> Image {
    let (lo, hi) = finite_range(values);
    let scale = if hi > lo { 1.0 / (hi - lo) } else { 0.0 };
    let tf = crate::colormap::transfer_function("viridis").expect("built-in map");
    let mut im = Image::new(width, height);
    for (p, &v) in im.pixels.iter_mut().zip(values) {
        *p = if v.is_finite() {
            let c = tf.color_at(((v - lo) * scale) as f64);
            [c[0] as f32, c[1] as f32, c[2] as f32, 1.0]
        } else {
            [0.0, 0.0, 0.0, 1.0]
        };
    }
    im
}

/// A layer of small non-negative integers (channel ids) in distinct colours, black for
/// negative values (no collision).
pub fn categorical(values: &[f32], width: u32, height: u32) -> Image {
    const PALETTE: [[f32; 3]; 8] = [
        [0.90, 0.30, 0.10],
        [0.20, 0.50, 0.95],
        [0.25, 0.80, 0.30],
        [0.95, 0.80, 0.15],
        [0.70, 0.35, 0.85],
        [0.15, 0.80, 0.80],
        [0.95, 0.50, 0.70],
        [0.60, 0.60, 0.60],
    ];
    let mut im = Image::new(width, height);
    for (p, &v) in im.pixels.iter_mut().zip(values) {
        *p = if v >= 0.0 {
            let c = PALETTE[v as usize % PALETTE.len()];
            [c[0], c[1], c[2], 1.0]
        } else {
            [0.0, 0.0, 0.0, 1.0]
        };
    }
    im
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantisation_clamps_and_rounds() {
        let mut im = Image::new(1, 1);
        im.pixels[0] = [-0.5, 0.5, 2.0, f32::NAN];
        assert_eq!(im.to_8bit(true), vec![0, 128, 255, 0]);
        assert_eq!(im.to_8bit(false), vec![0, 128, 255]);
    }

    /// The libm-free rounding is `(clamp(v, 0, 1) · 255).round()` exactly: at every
    /// half-way point and its neighbouring floats, and on a stride through every bit
    /// pattern (negative, NaN and infinite ones included).
    #[test]
    fn quantise_is_clamp_scale_and_round() {
        let reference = |v: f32| {
            if v.is_nan() {
                0
            } else {
                (v.clamp(0.0, 1.0) * 255.0).round() as u8
            }
        };
        let mut values = Vec::new();
        for k in 0..=256u32 {
            let half = (k as f32 - 0.5) / 255.0;
            let mut v = half;
            for _ in 0..8 {
                v = v.next_down();
            }
            for _ in 0..17 {
                values.push(v);
                v = v.next_up();
            }
        }
        values.extend((0..u32::MAX / 4093).map(|i| f32::from_bits(i * 4093)));
        values.extend([
            0.0,
            -0.0,
            1.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MIN_POSITIVE,
        ]);
        for v in values {
            assert_eq!(quantise(v), reference(v), "{v:e} ({:#x})", v.to_bits());
        }
    }
}
