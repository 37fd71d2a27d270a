//! Image files chosen by extension (SPEC section 6).

use crate::error::{IoError, Result};
use crate::{exr_file, png_file};
use mdwt_core::Image;
use std::path::Path;

/// Writes `image` as PNG or EXR by the extension of `path` (case-insensitive).
/// `alpha` only matters for PNG (RGBA or RGB); EXR always holds RGBA and every layer.
pub fn write_image(path: &Path, image: &Image, alpha: bool) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("png") => png_file::write_png(path, image, alpha),
        Some("exr") => exr_file::write_exr(path, image),
        _ => Err(IoError::ImageFormat {
            path: path.to_path_buf(),
        }),
    }
}

/// Refuses images the encoders cannot write: no pixels, or a pixel buffer that does
/// not match the size (an encoder would panic or write garbage).
pub(crate) fn check_pixels(path: &Path, image: &Image) -> Result<()> {
    let problem = |problem: String| IoError::ImageLayout {
        path: path.to_path_buf(),
        problem,
    };
    if image.width == 0 || image.height == 0 {
        return Err(problem(format!(
            "cannot write an empty {}x{} image",
            image.width, image.height
        )));
    }
    let n = image.width as usize * image.height as usize;
    if image.pixels.len() != n {
        return Err(problem(format!(
            "image has {} pixels but {}x{} needs {n}",
            image.pixels.len(),
            image.width,
            image.height
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extension_picks_the_format() {
        let dir = tempfile::TempDir::new().unwrap();
        let mut im = Image::new(2, 1);
        im.pixels[1] = [1.0, 0.5, 0.25, 1.0];
        for name in ["a.png", "b.PNG", "c.exr", "d.Exr"] {
            let p = dir.path().join(name);
            write_image(&p, &im, true).unwrap();
            assert!(p.is_file(), "{name}");
        }
        assert!(png_file::read_png(&dir.path().join("b.PNG")).is_ok());
        assert!(exr_file::read_exr_rgba(&dir.path().join("d.Exr")).is_ok());
        for name in ["e.jpg", "f", "g.png.txt"] {
            let p = dir.path().join(name);
            let e = write_image(&p, &im, true).unwrap_err();
            let msg = e.to_string();
            assert!(msg.contains(name) && msg.contains(".png and .exr"), "{msg}");
            assert!(!p.exists());
        }
    }

    #[test]
    fn malformed_images_are_errors() {
        let dir = tempfile::TempDir::new().unwrap();
        let mut im = Image::new(2, 2);
        im.pixels.pop();
        for name in ["a.png", "a.exr"] {
            let e = write_image(&dir.path().join(name), &im, true).unwrap_err();
            assert!(
                e.to_string().contains("image has 3 pixels but 2x2 needs 4"),
                "{e}"
            );
            let e = write_image(&dir.path().join(name), &Image::new(0, 3), true).unwrap_err();
            assert!(matches!(e, IoError::ImageLayout { .. }), "{e}");
        }
        let e = write_image(&dir.path().join("no/such/dir.png"), &Image::new(1, 1), true);
        assert!(matches!(e, Err(IoError::File { .. })));
        let e = write_image(&dir.path().join("no/such/dir.exr"), &Image::new(1, 1), true);
        assert!(e.is_err());
    }
}
