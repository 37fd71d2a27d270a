//! PNG output (SPEC section 6): 8-bit RGBA with straight alpha, or RGB, clamped and
//! rounded, no gamma.
//!
//! mdwt's images hold the estimate `L` over the background and the alpha `a`; over
//! black that is colour premultiplied by coverage, as EXR stores it. PNG defines
//! straight (unassociated) alpha, so RGBA files store `L / a` (0 where `a = 0`) and `a`:
//! a viewer compositing `rgb·a + (1 − a)·B` over any background `B` then shows
//! `L + (1 − a)·B`, the right picture. Over a background that is not black, `L` already
//! holds it and the file is RGB (the caller passes `alpha = false`).

use crate::error::{IoError, Result};
use crate::image_file::check_pixels;
use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder, ImageFormat};
use mdwt_core::Image;
use mdwt_core::image::quantise;
use std::path::Path;

/// Writes `image` (the estimate over a black background, and alpha) as an 8-bit PNG:
/// RGBA with straight alpha, or, when `alpha` is false, RGB as it is (the estimate over
/// the image's background) with no alpha. Layers are not written (PNG has no place for
/// them).
pub fn write_png(path: &Path, image: &Image, alpha: bool) -> Result<()> {
    check_pixels(path, image)?;
    let (color, samples) = if alpha {
        (ExtendedColorType::Rgba8, straight_alpha_8bit(image))
    } else {
        (ExtendedColorType::Rgb8, image.to_8bit(false))
    };
    // Encoding to memory first: a `BufWriter` handed to the encoder would report a
    // failed final flush nowhere.
    let mut bytes = Vec::new();
    PngEncoder::new(&mut bytes)
        .write_image(&samples, image.width, image.height, color)
        .map_err(|source| IoError::Png {
            path: path.to_path_buf(),
            source,
        })?;
    std::fs::write(path, bytes).map_err(|e| IoError::file(path, e))
}

/// 8-bit straight-alpha RGBA of a premultiplied image: `L / a` (0 where `a` is 0 or
/// not a number) and `a`, each clamped and rounded.
pub fn straight_alpha_8bit(image: &Image) -> Vec<u8> {
    let mut out = vec![0u8; image.pixels.len() * 4];
    for (o, p) in out.chunks_exact_mut(4).zip(&image.pixels) {
        let a = p[3];
        let inv = if a > 0.0 { 1.0 / a } else { 0.0 };
        for c in 0..3 {
            o[c] = quantise(p[c] * inv);
        }
        o[3] = quantise(a);
    }
    out
}

/// Reads a PNG as floats `v / 255` (`v / 65535` for 16-bit files); alpha is 1 where
/// the file has none.
pub fn read_png(path: &Path) -> Result<Image> {
    let file = std::fs::File::open(path).map_err(|e| IoError::file(path, e))?;
    let decoded = image::ImageReader::with_format(std::io::BufReader::new(file), ImageFormat::Png)
        .decode()
        .map_err(|source| IoError::Png {
            path: path.to_path_buf(),
            source,
        })?
        .into_rgba32f();
    let mut image = Image::new(decoded.width(), decoded.height());
    for (out, p) in image.pixels.iter_mut().zip(decoded.pixels()) {
        *out = p.0;
    }
    Ok(image)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_image() -> Image {
        let mut im = Image::new(3, 2);
        im.pixels = vec![
            [0.0, 1.0, 0.5, 1.0],
            [-1.0, 2.0, f32::NAN, 0.25],
            [0.2, 0.4, 0.6, 0.8],
            [0.001, 0.999, 0.5 / 255.0, 1.5 / 255.0],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.5],
        ];
        im
    }

    #[test]
    fn png_round_trip_clamps_and_rounds() {
        let dir = tempfile::TempDir::new().unwrap();
        let im = test_image();
        let path = dir.path().join("t.png");
        write_png(&path, &im, true).unwrap();
        let back = read_png(&path).unwrap();
        assert_eq!((back.width, back.height), (3, 2));
        let q = |v: u8| v as f32 / 255.0;
        // Straight alpha: colour divided by alpha, then clamped; NaN is 0.
        assert_eq!(back.pixels[0], [0.0, 1.0, q(128), 1.0]);
        assert_eq!(back.pixels[1], [0.0, 1.0, 0.0, q(64)]);
        assert_eq!(back.pixels[2], [q(64), q(128), q(191), q(204)]);
        // Transparent pixels store black, whatever their colour.
        assert_eq!(back.pixels[4], [0.0, 0.0, 0.0, 0.0]);
        assert_eq!(back.pixels[5], [0.0, 0.0, 1.0, q(128)]);

        let rgb = dir.path().join("rgb.png");
        write_png(&rgb, &im, false).unwrap();
        let back = read_png(&rgb).unwrap();
        assert_eq!(back.to_8bit(false), im.to_8bit(false));
        assert!(back.pixels.iter().all(|p| p[3] == 1.0));
    }

    #[test]
    fn a_viewer_compositing_the_png_over_white_sees_the_estimate_over_white() {
        // A half-transparent pixel: estimate L over black, alpha a. Over white the
        // renderer's estimate is L + (1 − a)·1.
        let (l, a) = ([0.3f32, 0.2, 0.1], 0.5f32);
        let mut im = Image::new(1, 1);
        im.pixels[0] = [l[0], l[1], l[2], a];
        let dir = tempfile::TempDir::new().unwrap();
        let path = dir.path().join("half.png");
        write_png(&path, &im, true).unwrap();
        let p = read_png(&path).unwrap().pixels[0];
        for c in 0..3 {
            // The straight-alpha "over" rule any viewer applies.
            let shown = p[c] * p[3] + (1.0 - p[3]) * 1.0;
            let want = l[c] + (1.0 - a) * 1.0;
            assert!(
                (shown - want).abs() <= 1.0 / 255.0,
                "channel {c}: {shown} vs {want}"
            );
        }
        // Premultiplied storage (the old behaviour) would show L·a + (1 − a): too dark.
        assert!((l[0] * a + (1.0 - a) - (l[0] + 1.0 - a)).abs() > 0.1);
    }

    #[test]
    fn unreadable_pngs_are_errors() {
        let dir = tempfile::TempDir::new().unwrap();
        let path = dir.path().join("junk.png");
        assert!(matches!(read_png(&path), Err(IoError::File { .. })));
        std::fs::write(&path, b"not a png").unwrap();
        let e = read_png(&path).unwrap_err();
        assert!(matches!(e, IoError::Png { .. }), "{e}");
        assert!(e.to_string().contains("junk.png"), "{e}");
    }
}
