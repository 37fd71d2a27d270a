//! Contact sheets: many renders of one scene side by side in one picture.

use mdwt_core::Image;

/// Tiles equally sized images into a grid of `columns`, each reduced by `shrink`
/// (box filter), with a one-pixel grey gutter.
pub fn contact_sheet(images: &[&Image], columns: usize, shrink: u32) -> Image {
    let Some(first) = images.first() else {
        return Image::new(1, 1);
    };
    let k = shrink.max(1);
    let (w, h) = (first.width / k, first.height / k);
    let cols = columns.max(1).min(images.len());
    let rows = images.len().div_ceil(cols);
    let (sw, sh) = (cols as u32 * (w + 1) + 1, rows as u32 * (h + 1) + 1);
    let mut sheet = Image::new(sw, sh);
    sheet
        .pixels
        .iter_mut()
        .for_each(|p| *p = [0.5, 0.5, 0.5, 1.0]);
    for (n, im) in images.iter().enumerate() {
        let (ox, oy) = (
            (n % cols) as u32 * (w + 1) + 1,
            (n / cols) as u32 * (h + 1) + 1,
        );
        for y in 0..h {
            for x in 0..w {
                let mut acc = [0.0f32; 4];
                for dy in 0..k {
                    for dx in 0..k {
                        let p = im.pixel(
                            (x * k + dx).min(im.width - 1),
                            (y * k + dy).min(im.height - 1),
                        );
                        acc.iter_mut().zip(p).for_each(|(a, v)| *a += v);
                    }
                }
                let inv = 1.0 / (k * k) as f32;
                sheet.pixels[((oy + y) * sw + ox + x) as usize] = acc.map(|a| a * inv);
            }
        }
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sheet_tiles_shrunk_images_between_grey_gutters() {
        let mut a = Image::new(4, 2);
        a.pixels.fill([1.0, 0.0, 0.0, 1.0]);
        let mut b = Image::new(4, 2);
        b.pixels.fill([0.0, 0.0, 1.0, 1.0]);
        b.pixels[0] = [0.0, 0.0, 0.0, 1.0];
        let sheet = contact_sheet(&[&a, &b, &a], 2, 2);
        // Two columns of 2x1 tiles, two rows, one-pixel gutters all round.
        assert_eq!((sheet.width, sheet.height), (2 * 3 + 1, 2 * 2 + 1));
        let grey = [0.5, 0.5, 0.5, 1.0];
        assert_eq!(sheet.pixel(0, 0), grey);
        assert_eq!(sheet.pixel(3, 1), grey);
        assert_eq!(sheet.pixel(1, 1), [1.0, 0.0, 0.0, 1.0]);
        // The first 2x2 block of `b` averages one black pixel with three blue ones.
        assert_eq!(sheet.pixel(4, 1), [0.0, 0.0, 0.75, 1.0]);
        assert_eq!(sheet.pixel(5, 1), [0.0, 0.0, 1.0, 1.0]);
        assert_eq!(sheet.pixel(1, 3), [1.0, 0.0, 0.0, 1.0]);
        // The empty slot of the last row stays grey.
        assert_eq!(sheet.pixel(4, 3), grey);
    }
}
