//! A coarse preview of the current view for interactive hosts: one sample per block
//! of pixels, shown over the whole block, at a fraction of a pass's cost. A host
//! shows it right after the view changes, while the first full pass is still to come.

use super::Renderer;
use crate::error::RenderError;
use crate::tracking::Counters;
use rayon::prelude::*;

impl Renderer {
    /// Writes a coarse picture of the current view into `out` as `0x00RRGGBB` words
    /// (the layout of [`display_into`](Self::display_into)), one per pixel, row 0 at
    /// the top: the image is cut into `block × block` squares and each square shows
    /// sample 0 of its centre pixel. It costs about `1/block²` of a one-sample pass
    /// and leaves the accumulation, the statistics and any abort untouched; with
    /// `block` 1 it is exactly the picture after one sample per pixel. Nothing is
    /// allocated.
    pub fn preview_into(&self, block: u32, out: &mut [u32]) -> Result<(), RenderError> {
        let (width, height) = (self.settings.width as usize, self.settings.height as usize);
        let expected = width * height;
        if out.len() != expected {
            return Err(RenderError::BufferSize {
                expected,
                got: out.len(),
            });
        }
        let block = (block.max(1) as usize).min(width.max(height));
        let q = |v: f32| mdwt_core::image::quantise(v) as u32;
        self.pool.install(|| {
            out.par_chunks_mut(width * block)
                .enumerate()
                .for_each(|(by, rows)| {
                    let mut counters = Counters::default();
                    let y0 = by * block;
                    let py = (y0 + block / 2).min(height - 1) as u32;
                    let (first, rest) = rows.split_at_mut(width);
                    for (bx, span) in first.chunks_mut(block).enumerate() {
                        let px = (bx * block + block / 2).min(width - 1) as u32;
                        let p = self.sample(px, py, 0, &mut counters).rgba;
                        span.fill((q(p[0]) << 16) | (q(p[1]) << 8) | q(p[2]));
                    }
                    for row in rest.chunks_exact_mut(width) {
                        row.copy_from_slice(first);
                    }
                });
        });
        Ok(())
    }
}
