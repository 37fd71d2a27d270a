//! PNG output (SPEC section 6): 8-bit RGBA or RGB, clamped and rounded, no gamma.

use crate::error::{IoError, Result};
use crate::image_file::check_pixels;
use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder, ImageFormat};
use mdwt_core::Image;
use std::path::Path;

/// Writes `image` as an 8-bit PNG: RGBA, or RGB when `alpha` is false. Layers are
/// not written (PNG has no place for them).
pub fn write_png(path: &Path, image: &Image, alpha: bool) -> Result<()> {
    check_pixels(path, image)?;
    let color = if alpha {
        ExtendedColorType::Rgba8
    } else {
        ExtendedColorType::Rgb8
    };
    // Encoding to memory first: a `BufWriter` handed to the encoder would report a
    // failed final flush nowhere.
    let mut bytes = Vec::new();
    PngEncoder::new(&mut bytes)
        .write_image(&image.to_8bit(alpha), image.width, image.height, color)
        .map_err(|source| IoError::Png {
            path: path.to_path_buf(),
            source,
        })?;
    std::fs::write(path, bytes).map_err(|e| IoError::file(path, e))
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
        assert_eq!(back.pixels[1], [0.0, 1.0, 0.0, q(64)]);
        assert_eq!(back.pixels[3], [0.0, 1.0, q(1), q(2)]);
        assert_eq!(back.to_8bit(true), im.to_8bit(true));

        let rgb = dir.path().join("rgb.png");
        write_png(&rgb, &im, false).unwrap();
        let back = read_png(&rgb).unwrap();
        assert_eq!(back.to_8bit(false), im.to_8bit(false));
        assert!(back.pixels.iter().all(|p| p[3] == 1.0));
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
