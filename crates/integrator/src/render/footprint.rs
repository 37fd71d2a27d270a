//! The pixels whose camera rays can reach a volume: per image row, the span of pixels
//! inside the image of the volumes' occupied boxes. A camera sample outside it is the
//! background without a ray being traced (most of the samples of a small volume in a
//! wide view), and exactly what tracing it would give: its ray misses every box of
//! occupied macrocells, so the trackers see no segment, draw no random number after
//! the jitter and count nothing.
//!
//! The image of a box (all of its corners in front of a perspective eye, or any box
//! under an orthographic view) lies in the convex hull of its corners' images; each
//! row's span is that hull's extent over the row's strip of image plane, widened by a
//! margin far above the rounding of ray generation and box intersection. Where that
//! argument does not hold (a corner at or behind the eye plane, surfaces in the
//! scene, image coordinates too large for the margin) there is no footprint and every
//! sample is traced.

use crate::world::World;
use glam::Vec2;
use mdwt_core::camera::CameraRays;

/// Instances beyond which the footprint is not worth its per-row cost.
const MAX_BOXES: usize = 16;

/// Image coordinates (pixels) beyond which the margin is not trusted.
const MAX_COORDINATE: f32 = 1e6;

/// Per row, the pixels `[lo, hi)` whose camera rays may reach a volume.
#[derive(Clone, Debug, Default)]
pub(super) struct Footprint {
    rows: Vec<(u32, u32)>,
}

impl Footprint {
    /// The footprint of `world`'s volumes in a `width × height` image through `rays`,
    /// or `None` when it cannot be bounded (see the module documentation).
    pub fn new(world: &World, rays: &CameraRays, width: u32, height: u32) -> Option<Self> {
        if !world.meshes.is_empty() || world.media.len() > MAX_BOXES {
            return None;
        }
        let mut boxes: Vec<[Vec2; 8]> = Vec::with_capacity(world.media.len());
        let mut reach = 0.0f32;
        for medium in &world.media {
            let Some(corners) = medium.occupied_world_corners() else {
                continue;
            };
            let mut image = [Vec2::ZERO; 8];
            for (q, &p) in image.iter_mut().zip(&corners) {
                *q = rays.image_point(p)?;
                reach = reach.max(q.abs().max_element());
            }
            boxes.push(image);
        }
        if reach > MAX_COORDINATE {
            return None;
        }
        // Pixel (px, py) samples [px, px + 1) × [py, py + 1): one pixel of margin
        // around that, plus a relative one for rounding at the largest coordinates.
        let margin = 1.0 + 1e-4 * reach;
        let rows = (0..height)
            .map(|py| {
                let (y0, y1) = (py as f32 - margin, py as f32 + 1.0 + margin);
                let (mut x0, mut x1) = (f32::INFINITY, f32::NEG_INFINITY);
                for b in &boxes {
                    if let Some((a, z)) = hull_extent(b, y0, y1) {
                        x0 = x0.min(a);
                        x1 = x1.max(z);
                    }
                }
                if x0 > x1 {
                    return (0, 0);
                }
                // px + 1 > x0 - margin and px < x1 + margin.
                let lo = (x0 - margin - 1.0).floor().clamp(0.0, width as f32) as u32;
                let hi = ((x1 + margin).floor() + 1.0).clamp(0.0, width as f32) as u32;
                (lo, hi.max(lo))
            })
            .collect();
        Some(Self { rows })
    }

    /// Whether a camera ray of pixel `(px, py)` may reach a volume.
    #[inline(always)]
    pub fn covers(&self, px: u32, py: u32) -> bool {
        let (lo, hi) = self.rows[py as usize];
        px >= lo && px < hi
    }

    /// The pixels covered, for tests.
    #[cfg(test)]
    fn count(&self) -> u64 {
        self.rows.iter().map(|&(lo, hi)| (hi - lo) as u64).sum()
    }
}

/// The x extent of the convex hull of `points` within the strip `y0 ≤ y ≤ y1`, or
/// `None` when they do not meet. The hull's part in the strip is a convex polygon
/// whose vertices are hull vertices inside the strip and crossings of hull edges with
/// its two lines; every pair of points is tried (the hull's edges are among them, the
/// other pairs' crossings lie inside it).
fn hull_extent(points: &[Vec2; 8], y0: f32, y1: f32) -> Option<(f32, f32)> {
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    let mut take = |x: f32| {
        lo = lo.min(x);
        hi = hi.max(x);
    };
    for (i, a) in points.iter().enumerate() {
        if a.y >= y0 && a.y <= y1 {
            take(a.x);
        }
        for b in &points[i + 1..] {
            for y in [y0, y1] {
                // Strictly on both sides: the segment crosses the line at one point.
                if (a.y < y && b.y > y) || (a.y > y && b.y < y) {
                    let s = (y - a.y) / (b.y - a.y);
                    take(a.x + s * (b.x - a.x));
                }
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::Renderer;
    use crate::settings::{Method, RenderSettings};
    use glam::{Affine3A, UVec3, Vec3};
    use mdwt_core::{Camera, Scene};
    use mdwt_test_support::fixtures::{ramp_tf, random_volume, scene_with};

    fn scene(camera: Camera, transform: Affine3A) -> Scene {
        let vol = random_volume(UVec3::new(10, 9, 8), 2, 5);
        let tfs = vec![
            ramp_tf([0.9, 0.2, 0.1], [1.0, 0.9, 0.3], 0.5),
            ramp_tf([0.1, 0.8, 0.3], [0.2, 0.3, 1.0], 0.4),
        ];
        let mut s = scene_with(vol, tfs, transform);
        s.camera = Some(camera);
        s
    }

    /// Every pixel outside the footprint traces to exactly the background sample, for
    /// perspective and orthographic views of a rotated, scaled instance; the footprint
    /// leaves out a good part of the image; a view from inside the box has none.
    #[test]
    fn pixels_outside_the_footprint_trace_to_the_background() {
        let transform = Affine3A::from_rotation_y(0.7) * Affine3A::from_scale(Vec3::splat(0.8));
        let target = Vec3::new(4.0, 3.5, 3.0);
        let cameras = [
            Camera::look_at(Vec3::new(20.0, 14.0, 24.0), target, Vec3::Y, 30.0),
            Camera::orthographic(Vec3::new(20.0, 14.0, 24.0), target, Vec3::Y, 12.0),
        ];
        for camera in cameras {
            let settings = RenderSettings {
                width: 40,
                height: 30,
                spp: 1,
                method: Method::OneDda,
                macrocell_size: Some(4),
                background: Some(Vec3::new(0.1, 0.2, 0.3)),
                threads: Some(1),
                jitter: true,
                ..RenderSettings::default()
            };
            let r = Renderer::new(&scene(camera, transform), settings).unwrap();
            let f = Footprint::new(&r.world, &r.rays, 40, 30).expect("a footprint");
            assert!(f.count() < 40 * 30 * 3 / 4, "{} of 1200 covered", f.count());
            assert!(f.count() > 40, "{} covered", f.count());
            let miss = r.background_sample();
            let mut traced_hits = 0;
            for py in 0..30 {
                for px in 0..40 {
                    for s in 0..8 {
                        let t = r.trace_sample(px, py, s);
                        if !f.covers(px, py) {
                            assert_eq!(t, miss, "pixel ({px}, {py}) sample {s}");
                        } else if t.hit.is_some() {
                            traced_hits += 1;
                        }
                    }
                }
            }
            assert!(traced_hits > 0);
        }
        let inside = Camera::look_at(
            Vec3::new(4.0, 3.0, 3.0),
            Vec3::new(9.0, 3.5, 3.0),
            Vec3::Y,
            30.0,
        );
        let r = Renderer::new(
            &scene(inside, Affine3A::IDENTITY),
            RenderSettings {
                width: 8,
                height: 6,
                threads: Some(1),
                ..RenderSettings::default()
            },
        )
        .unwrap();
        assert!(Footprint::new(&r.world, &r.rays, 8, 6).is_none());
    }

    #[test]
    fn hull_extent_of_a_square() {
        let mut p = [Vec2::ZERO; 8];
        for (i, q) in p.iter_mut().enumerate() {
            *q = Vec2::new((i & 1) as f32 * 4.0, ((i >> 1) & 1) as f32 * 2.0);
        }
        assert_eq!(hull_extent(&p, 0.5, 1.0), Some((0.0, 4.0)));
        assert_eq!(hull_extent(&p, -3.0, -1.0), None);
        // A diamond: the extent narrows away from its middle.
        let d = [
            Vec2::new(0.0, 2.0),
            Vec2::new(2.0, 0.0),
            Vec2::new(4.0, 2.0),
            Vec2::new(2.0, 4.0),
            Vec2::new(2.0, 4.0),
            Vec2::new(2.0, 4.0),
            Vec2::new(2.0, 4.0),
            Vec2::new(2.0, 4.0),
        ];
        assert_eq!(hull_extent(&d, 0.5, 1.0), Some((1.0, 3.0)));
    }
}
