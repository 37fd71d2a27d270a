//! The pinhole camera of SPEC section 5.

use crate::math::{Aabb, Ray};
use glam::Vec3;

/// A pinhole camera: eye, look-at target, up vector and vertical field of view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position in world space.
    pub eye: Vec3,
    /// Point the camera looks at.
    pub target: Vec3,
    /// Approximate up direction (made orthogonal to the view direction).
    pub up: Vec3,
    /// Vertical field of view in degrees.
    pub fovy_degrees: f32,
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
}

impl Camera {
    /// A camera at `eye` looking at `target`.
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3, fovy_degrees: f32) -> Self {
        Self {
            eye,
            target,
            up,
            fovy_degrees,
        }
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
        let d = self.target - self.eye;
        if !d.is_finite() || d.length_squared() == 0.0 {
            return Err(CameraError::Degenerate);
        }
        if !self.up.is_finite() || d.normalize().cross(self.up).length_squared() < 1e-12 {
            return Err(CameraError::BadUp);
        }
        if !(self.fovy_degrees > 0.0 && self.fovy_degrees < 180.0) {
            return Err(CameraError::BadFov(self.fovy_degrees));
        }
        Ok(())
    }

    /// Precomputes the per-pixel ray generator for a `width × height` image.
    pub fn rays(&self, width: u32, height: u32) -> CameraRays {
        let forward = (self.target - self.eye).normalize();
        let right = forward.cross(self.up).normalize();
        let up = right.cross(forward);
        let tan_half = (self.fovy_degrees.to_radians() * 0.5).tan();
        let aspect = width as f32 / height as f32;
        CameraRays {
            eye: self.eye,
            right: right * tan_half * aspect,
            up: up * tan_half,
            forward,
            inv_w: 1.0 / width as f32,
            inv_h: 1.0 / height as f32,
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
}

impl CameraRays {
    /// The ray through image position `(x, y)` in pixel units, `y = 0` at the top
    /// edge: pixel `(px, py)` sampled at `(px + ξx, py + ξy)`.
    #[inline]
    pub fn ray(&self, x: f32, y: f32) -> Ray {
        let sx = 2.0 * x * self.inv_w - 1.0;
        let sy = 1.0 - 2.0 * y * self.inv_h;
        let dir = (self.right * sx + self.up * sy + self.forward).normalize();
        Ray::new(self.eye, dir)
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
    }
}
