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
        let n = if alpha { 4 } else { 3 };
        let mut out = Vec::with_capacity(self.pixels.len() * n);
        for p in &self.pixels {
            out.extend(p[..n].iter().map(|&v| quantise(v)));
        }
        out
    }
}

/// `[0, 1]` float to an 8-bit value, NaN to 0.
pub fn quantise(v: f32) -> u8 {
    if v.is_nan() {
        0
    } else {
        (v.clamp(0.0, 1.0) * 255.0).round() as u8
    }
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
}
