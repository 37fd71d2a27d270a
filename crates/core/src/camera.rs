//! The camera of SPEC sections 3 and 5: a pinhole (perspective) or orthographic view,
//! and the rule that sizes an image from the camera's aspect ratio.

use crate::math::{Aabb, Ray};
use glam::Vec3;

/// Image width when neither `--width` nor `--height` is given (SPEC section 3).
pub const DEFAULT_IMAGE_WIDTH: u32 = 512;

/// The image size SPEC section 3 asks for, given the camera's preferred aspect ratio
/// (width / height; `None`, zero or non-finite: no preference, square) and the sizes
/// the user gave:
///
/// - neither: width [`DEFAULT_IMAGE_WIDTH`], height = width / aspect, rounded;
/// - one of them: the other follows the aspect, rounded;
/// - both: exactly those (the camera's horizontal field then follows the image).
///
/// Every side is at least 1 pixel; a side too large for `u32` saturates (the renderer's
/// settings reject images that large).
pub fn image_size(aspect: Option<f32>, width: Option<u32>, height: Option<u32>) -> (u32, u32) {
    let aspect = aspect
        .filter(|a| a.is_finite() && *a > 0.0)
        .map_or(1.0, f64::from);
    // f64, so that 16384 / aspect rounds the same on every platform; `as` saturates.
    let side = |x: f64| (x.round() as u32).max(1);
    match (width, height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, side(f64::from(w) / aspect)),
        (None, Some(h)) => (side(f64::from(h) * aspect), h),
        (None, None) => (
            DEFAULT_IMAGE_WIDTH,
            side(f64::from(DEFAULT_IMAGE_WIDTH) / aspect),
        ),
    }
}

/// How the camera maps the image to rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// A pinhole at the eye: rays fan out over the vertical field of view.
    Perspective {
        /// Vertical field of view in degrees.
        fovy_degrees: f32,
    },
    /// Parallel rays along the view direction, from the plane through the eye
    /// (glTF's orthographic camera): the image spans `2·half_height` world units
    /// vertically and `2·half_height·W/H` horizontally.
    Orthographic {
        /// Half the height of the view in world units (glTF's `ymag`).
        half_height: f32,
    },
}

/// A camera: eye, look-at target, up vector and projection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position in world space.
    pub eye: Vec3,
    /// Point the camera looks at.
    pub target: Vec3,
    /// Approximate up direction (made orthogonal to the view direction).
    pub up: Vec3,
    /// Perspective or orthographic.
    pub projection: Projection,
    /// The image aspect ratio (width / height) the camera was made for, as glTF's
    /// `aspectRatio` (orthographic: `xmag / ymag`); `None` when it has no preference.
    /// It sizes the image when the user does not ([`image_size`]); an image of
    /// another shape keeps the vertical field and widens or narrows the horizontal.
    pub aspect_ratio: Option<f32>,
}

/// Why a camera cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// Eye and target coincide, or a component is not finite.
    #[error("camera eye and target must be distinct finite points")]
    Degenerate,
    /// The up vector is zero or parallel to the view direction.
    #[error("camera up vector must not be zero or parallel to the view direction")]
    BadUp,
    /// The field of view is outside (0, 180) degrees.
    #[error("camera field of view must lie strictly between 0 and 180 degrees, got {0}")]
    BadFov(f32),
    /// An orthographic half height that is not positive and finite.
    #[error("orthographic camera height must be positive and finite, got {0}")]
    BadHeight(f32),
    /// An aspect ratio that is not positive and finite.
    #[error("camera aspect ratio must be positive and finite, got {0}")]
    BadAspect(f32),
}

impl Camera {
    /// A perspective camera at `eye` looking at `target`.
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3, fovy_degrees: f32) -> Self {
        Self {
            eye,
            target,
            up,
            projection: Projection::Perspective { fovy_degrees },
            aspect_ratio: None,
        }
    }

    /// An orthographic camera at `eye` looking at `target`, its view `2·half_height`
    /// world units high.
    pub fn orthographic(eye: Vec3, target: Vec3, up: Vec3, half_height: f32) -> Self {
        Self {
            projection: Projection::Orthographic { half_height },
            ..Self::look_at(eye, target, up, 0.0)
        }
    }

    /// The same camera with a preferred image aspect ratio.
    pub fn with_aspect_ratio(self, aspect_ratio: Option<f32>) -> Self {
        Self {
            aspect_ratio,
            ..self
        }
    }

    /// The vertical field of view in degrees of a perspective camera.
    pub fn fovy_degrees(&self) -> Option<f32> {
        match self.projection {
            Projection::Perspective { fovy_degrees } => Some(fovy_degrees),
            Projection::Orthographic { .. } => None,
        }
    }

    /// The image size for this camera and the sizes the user gave ([`image_size`]).
    pub fn image_size(&self, width: Option<u32>, height: Option<u32>) -> (u32, u32) {
        image_size(self.aspect_ratio, width, height)
    }

    /// The default view of a box, as ParaView's "reset camera": looking down −Z from
    /// the +Z side, +Y up, 30° vertical field of view, far enough back that the box's
    /// bounding sphere fits in the narrower of the two fields of view of an image with
    /// the given aspect ratio (width / height).
    pub fn frame(bounds: &Aabb, aspect: f32) -> Self {
        Self::frame_from(bounds, aspect, Vec3::Z, Vec3::Y, 30.0)
    }

    /// Frames `bounds` from direction `from` (pointing from the target to the eye).
    pub fn frame_from(bounds: &Aabb, aspect: f32, from: Vec3, up: Vec3, fovy_degrees: f32) -> Self {
        let center = bounds.center();
        let radius = (bounds.extent().length() * 0.5).max(1e-6);
        let half_v = (fovy_degrees.to_radians() * 0.5).tan();
        let half_narrow = half_v * aspect.min(1.0);
        // Distance at which a sphere of `radius` touches the narrower view cone.
        let dist = radius * (1.0 + half_narrow * half_narrow).sqrt() / half_narrow;
        Self::look_at(center + from.normalize() * dist, center, up, fovy_degrees)
    }

    /// Checks that the camera defines a proper view.
    pub fn validate(&self) -> Result<(), CameraError> {
        // Ray generation normalises the view direction and the up vector and their
        // cross product: each must survive that (squared lengths of huge vectors
        // overflow, of tiny ones underflow, both to a zero or NaN direction).
        let d = self.target - self.eye;
        let forward = d.normalize_or_zero();
        if !(self.eye.is_finite() && self.target.is_finite() && d.is_finite())
            || forward == Vec3::ZERO
        {
            return Err(CameraError::Degenerate);
        }
        let up = self.up.normalize_or_zero();
        let right = forward.cross(self.up).normalize_or_zero();
        if !self.up.is_finite()
            || up == Vec3::ZERO
            || right == Vec3::ZERO
            || forward.cross(up).length_squared() < 1e-12
        {
            return Err(CameraError::BadUp);
        }
        match self.projection {
            Projection::Perspective { fovy_degrees } => {
                if !(fovy_degrees > 0.0 && fovy_degrees < 180.0) {
                    return Err(CameraError::BadFov(fovy_degrees));
                }
            }
            Projection::Orthographic { half_height } => {
                if !(half_height.is_finite() && half_height > 0.0) {
                    return Err(CameraError::BadHeight(half_height));
                }
            }
        }
        if let Some(a) = self.aspect_ratio.filter(|a| !(a.is_finite() && *a > 0.0)) {
            return Err(CameraError::BadAspect(a));
        }
        Ok(())
    }

    /// Precomputes the per-pixel ray generator for a `width × height` image.
    pub fn rays(&self, width: u32, height: u32) -> CameraRays {
        let forward = (self.target - self.eye).normalize();
        let right = forward.cross(self.up).normalize();
        let up = right.cross(forward);
        // Perspective: half the image plane at distance 1; orthographic: half the
        // view in world units.
        let (half, parallel) = match self.projection {
            Projection::Perspective { fovy_degrees } => {
                ((fovy_degrees.to_radians() * 0.5).tan(), false)
            }
            Projection::Orthographic { half_height } => (half_height, true),
        };
        let aspect = width as f32 / height as f32;
        CameraRays {
            eye: self.eye,
            right: right * half * aspect,
            up: up * half,
            forward,
            inv_w: 1.0 / width as f32,
            inv_h: 1.0 / height as f32,
            parallel,
        }
    }
}

/// Generates camera rays for one image size (SPEC section 5).
#[derive(Clone, Copy, Debug)]
pub struct CameraRays {
    eye: Vec3,
    right: Vec3,
    up: Vec3,
    forward: Vec3,
    inv_w: f32,
    inv_h: f32,
    /// Orthographic: rays leave the image plane through the eye along `forward`.
    parallel: bool,
}

impl CameraRays {
    /// The ray through image position `(x, y)` in pixel units, `y = 0` at the top
    /// edge: pixel `(px, py)` sampled at `(px + ξx, py + ξy)`.
    #[inline]
    pub fn ray(&self, x: f32, y: f32) -> Ray {
        let sx = 2.0 * x * self.inv_w - 1.0;
        let sy = 1.0 - 2.0 * y * self.inv_h;
        if self.parallel {
            return Ray::new(self.eye + self.right * sx + self.up * sy, self.forward);
        }
        let dir = (self.right * sx + self.up * sy + self.forward).normalize();
        Ray::new(self.eye, dir)
    }

    /// Where world point `p` lies in the image, in the pixel units of
    /// [`ray`](Self::ray) (the inverse of it: the ray through the point returned passes
    /// through `p`, up to rounding); `None` when `p` is not strictly in front of the
    /// eye (perspective; orthographic views project every point).
    ///
    /// A perspective projection maps segments in front of the eye to segments, so the
    /// image of a box with every corner in front lies in the convex hull of its
    /// corners' images: what the renderer uses to skip pixels whose rays cannot reach
    /// a volume.
    pub fn image_point(&self, p: Vec3) -> Option<glam::Vec2> {
        let d = p - self.eye;
        let (rx, uy) = (d.dot(self.right), d.dot(self.up));
        let (r2, u2) = (self.right.length_squared(), self.up.length_squared());
        let (sx, sy) = if self.parallel {
            (rx / r2, uy / u2)
        } else {
            // The depth along the (unit) view direction; the corners of a box the eye
            // is inside or beside have some at or behind the eye plane.
            let z = d.dot(self.forward);
            // Written so that NaN is refused too.
            if z.partial_cmp(&(1e-6 * d.length())) != Some(std::cmp::Ordering::Greater) {
                return None;
            }
            (rx / (r2 * z), uy / (u2 * z))
        };
        let x = (sx + 1.0) / (2.0 * self.inv_w);
        let y = (1.0 - sy) / (2.0 * self.inv_h);
        (x.is_finite() && y.is_finite()).then_some(glam::Vec2::new(x, y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_at_target_and_top_row_is_up() {
        let cam = Camera::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 60.0);
        let rays = cam.rays(100, 50);
        let c = rays.ray(50.0, 25.0);
        assert!((c.dir - Vec3::NEG_Z).length() < 1e-6);
        let top = rays.ray(50.0, 0.0);
        let expect = Vec3::new(0.0, (30f32).to_radians().tan(), -1.0).normalize();
        assert!((top.dir - expect).length() < 1e-6);
        let right = rays.ray(100.0, 25.0);
        let expect = Vec3::new((30f32).to_radians().tan() * 2.0, 0.0, -1.0).normalize();
        assert!((right.dir - expect).length() < 1e-6);
    }

    /// `image_point` inverts `ray`: the ray through a point's image passes through
    /// the point, for both projections; points behind the eye have no image.
    #[test]
    fn image_point_inverts_ray() {
        for cam in [
            Camera::look_at(Vec3::new(1.0, 2.0, 5.0), Vec3::ZERO, Vec3::Y, 50.0),
            Camera::orthographic(Vec3::new(1.0, 2.0, 5.0), Vec3::ZERO, Vec3::Y, 1.5),
        ] {
            let rays = cam.rays(64, 48);
            for p in [
                Vec3::ZERO,
                Vec3::new(0.3, -0.2, 0.7),
                Vec3::new(-1.0, 0.5, -2.0),
            ] {
                let q = rays.image_point(p).unwrap();
                let r = rays.ray(q.x, q.y);
                let t = (p - r.origin).dot(r.dir);
                assert!(t > 0.0);
                assert!((r.at(t) - p).length() < 1e-4, "{p} {q}");
            }
        }
        let rays =
            Camera::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 50.0).rays(64, 48);
        assert_eq!(rays.image_point(Vec3::new(0.0, 0.0, 6.0)), None);
        assert_eq!(rays.image_point(Vec3::new(0.0, 0.0, 5.0)), None);
    }

    #[test]
    fn framing_keeps_the_box_in_view() {
        let b = Aabb::new(Vec3::ZERO, Vec3::new(4.0, 2.0, 1.0));
        let cam = Camera::frame(&b, 0.5);
        cam.validate().unwrap();
        let rays = cam.rays(50, 100);
        // Every corner projects inside the image.
        let fwd = (cam.target - cam.eye).normalize();
        for i in 0..8 {
            let p = Vec3::new(
                if i & 1 == 0 { b.min.x } else { b.max.x },
                if i & 2 == 0 { b.min.y } else { b.max.y },
                if i & 4 == 0 { b.min.z } else { b.max.z },
            );
            let d = p - cam.eye;
            let z = d.dot(fwd);
            assert!(z > 0.0);
            let half = (15f32).to_radians().tan();
            assert!(d.y.abs() / z <= half + 1e-4 && d.x.abs() / z <= half * 0.5 + 1e-4);
        }
        let _ = rays;
    }

    #[test]
    fn degenerate_cameras_are_rejected() {
        assert!(
            Camera::look_at(Vec3::ONE, Vec3::ONE, Vec3::Y, 30.0)
                .validate()
                .is_err()
        );
        assert!(
            Camera::look_at(Vec3::Z, Vec3::ZERO, Vec3::Z, 30.0)
                .validate()
                .is_err()
        );
        assert!(
            Camera::look_at(Vec3::Z, Vec3::ZERO, Vec3::Y, 180.0)
                .validate()
                .is_err()
        );
        for h in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let c = Camera::orthographic(Vec3::Z, Vec3::ZERO, Vec3::Y, h);
            assert!(
                matches!(c.validate(), Err(CameraError::BadHeight(_))),
                "{h}"
            );
        }
        let c = Camera::look_at(Vec3::Z, Vec3::ZERO, Vec3::Y, 30.0).with_aspect_ratio(Some(0.0));
        assert_eq!(c.validate(), Err(CameraError::BadAspect(0.0)));
    }

    #[test]
    fn orthographic_rays_are_parallel_and_span_the_view() {
        let cam = Camera::orthographic(
            Vec3::new(1.0, 2.0, 5.0),
            Vec3::new(1.0, 2.0, 0.0),
            Vec3::Y,
            3.0,
        );
        cam.validate().unwrap();
        // A 2:1 image: 6 units high, 12 wide.
        let rays = cam.rays(200, 100);
        for (x, y, want) in [
            (100.0, 50.0, Vec3::new(1.0, 2.0, 5.0)),
            (0.0, 0.0, Vec3::new(-5.0, 5.0, 5.0)),
            (200.0, 100.0, Vec3::new(7.0, -1.0, 5.0)),
            (150.0, 25.0, Vec3::new(4.0, 3.5, 5.0)),
        ] {
            let r = rays.ray(x, y);
            assert_eq!(r.dir, Vec3::NEG_Z);
            assert!((r.origin - want).length() < 1e-5, "{x} {y}: {}", r.origin);
        }
        assert_eq!(cam.fovy_degrees(), None);
    }

    #[test]
    fn image_size_follows_the_aspect() {
        assert_eq!(image_size(None, None, None), (512, 512));
        assert_eq!(image_size(Some(1.6), None, None), (512, 320));
        assert_eq!(image_size(Some(1.6), Some(640), None), (640, 400));
        assert_eq!(image_size(Some(1.6), None, Some(400)), (640, 400));
        assert_eq!(image_size(Some(1.6), Some(100), Some(100)), (100, 100));
        // Rounded to the nearest pixel, at least one.
        assert_eq!(image_size(Some(4.0 / 3.0), Some(100), None), (100, 75));
        assert_eq!(image_size(Some(3.0), Some(100), None), (100, 33));
        assert_eq!(image_size(Some(1e6), None, None), (512, 1));
        assert_eq!(image_size(Some(1e-6), Some(2), None), (2, 2_000_000));
        assert_eq!(image_size(Some(1e-30), None, None), (512, u32::MAX));
        // No usable aspect: square.
        for bad in [
            Some(0.0),
            Some(-1.0),
            Some(f32::NAN),
            Some(f32::INFINITY),
            None,
        ] {
            assert_eq!(image_size(bad, None, Some(96)), (96, 96));
        }
        let cam = Camera::look_at(Vec3::Z, Vec3::ZERO, Vec3::Y, 30.0).with_aspect_ratio(Some(2.0));
        assert_eq!(cam.image_size(None, None), (512, 256));
    }
}
