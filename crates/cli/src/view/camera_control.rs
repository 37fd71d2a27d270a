//! The camera maths of the viewer's mouse controls, free of any window: orbit (a
//! turntable around the camera's up vector), dolly, pan, dragging a light's direction,
//! and the `--camera` line of a view.
//!
//! Every function returns a camera that [`Camera::validate`] accepts whenever its
//! input did, whatever the drag: the orbit stops short of the poles (where the view
//! direction would become parallel to the up vector), the dolly distance and the pan
//! offset are clamped to a range derived from the scene's size, and non-finite deltas
//! change nothing.

use glam::{Quat, Vec3};
use mdwt_core::camera::Projection;
use mdwt_core::{Aabb, Camera};

/// Radians of orbit per pixel of drag: a drag across a 512-pixel window turns the
/// view by about 235°.
pub const ORBIT_PER_PIXEL: f32 = 0.008;
/// Dolly factor per pixel of right-drag: `distance · e^{k·dy}`.
pub const DOLLY_PER_PIXEL: f32 = 0.005;
/// Dolly factor per line of mouse wheel (scrolling up, away from the user, moves in).
pub const DOLLY_PER_LINE: f32 = 0.9;
/// The closest an orbiting eye comes to the up axis, in radians from it.
const POLE_MARGIN: f32 = 0.01;
/// Pans keep the target within this many scene radii of the scene's centre.
const PAN_RADII: f32 = 10.0;

/// How far the camera may move, from the size of the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// The scene's centre.
    pub center: Vec3,
    /// Smallest eye–target distance (and orthographic half height).
    pub min_distance: f32,
    /// Largest eye–target distance (and orthographic half height).
    pub max_distance: f32,
    /// Pans keep the target within this distance of the centre.
    pub max_pan: f32,
}

impl Limits {
    /// Limits for a scene with bounds `bounds` viewed by `camera`: distances up to a
    /// thousand times the scene's radius, pans within ten radii of its centre, and
    /// distances down to a thousandth of the radius, or to where `f32` rounding of
    /// eye and target (anywhere pans can take them) would bend the view direction by
    /// more than about a milliradian, whichever is larger. The camera's own distance
    /// is always within the limits.
    pub fn new(bounds: &Aabb, camera: &Camera) -> Self {
        let finite = bounds.min.is_finite() && bounds.max.is_finite();
        let (center, radius) = if !bounds.is_empty() && finite {
            (bounds.center(), bounds.extent().length() * 0.5)
        } else {
            (camera.target, 0.0)
        };
        let distance = (camera.eye - camera.target).length();
        let radius = if radius.is_finite() && radius > 0.0 {
            radius
        } else {
            distance.max(1e-3)
        };
        let max_pan = PAN_RADII * radius;
        // Coordinates reach |centre| + max_pan; 2e-4 of that is ~1000 ulps.
        let rounding = 2e-4 * (center.abs().max_element() + max_pan);
        let (mut lo, mut hi) = (radius * 1e-3, radius * 1e3);
        lo = lo.max(rounding);
        for d in [distance, half_height(camera).unwrap_or(distance)] {
            if d.is_finite() && d > 0.0 {
                lo = lo.min(d);
                hi = hi.max(d);
            }
        }
        Self {
            center,
            min_distance: lo,
            max_distance: hi,
            max_pan: max_pan.max((camera.target - center).length()),
        }
    }
}

fn half_height(camera: &Camera) -> Option<f32> {
    match camera.projection {
        Projection::Orthographic { half_height } => Some(half_height),
        Projection::Perspective { .. } => None,
    }
}

/// The camera's orthonormal frame: forward (eye to target), right, true up.
pub fn frame(camera: &Camera) -> (Vec3, Vec3, Vec3) {
    let forward = (camera.target - camera.eye).normalize();
    let right = forward.cross(camera.up).normalize();
    (forward, right, right.cross(forward))
}

/// Turns the eye around the target, as a turntable about the camera's up vector:
/// `dx` pixels to the right turn the scene to the right (the eye moves left), `dy`
/// pixels down tilt its top towards the viewer (the eye moves up). The eye–target
/// distance, the target and the up vector stay; the eye stops
/// [`POLE_MARGIN`] short of either pole.
pub fn orbit(camera: &Camera, dx: f32, dy: f32) -> Camera {
    if !(dx.is_finite() && dy.is_finite()) {
        return *camera;
    }
    let axis = camera.up.normalize();
    let offset = camera.eye - camera.target;
    let distance = offset.length();
    let (a, b) = axis.any_orthonormal_pair();
    let polar = (offset.dot(axis) / distance).clamp(-1.0, 1.0).acos();
    let azimuth = offset.dot(b).atan2(offset.dot(a));
    // Reduced modulo a turn, so that endless spinning keeps full precision.
    let azimuth = (azimuth - dx * ORBIT_PER_PIXEL).rem_euclid(std::f32::consts::TAU);
    let polar =
        (polar - dy * ORBIT_PER_PIXEL).clamp(POLE_MARGIN, std::f32::consts::PI - POLE_MARGIN);
    let (sp, cp) = polar.sin_cos();
    let (sa, ca) = azimuth.sin_cos();
    let dir = (a * ca + b * sa) * sp + axis * cp;
    Camera {
        eye: camera.target + dir * distance,
        ..*camera
    }
}

/// Moves the eye towards (`factor < 1`) or away from the target along the view
/// direction, multiplying the distance by `factor` within the limits. An orthographic
/// camera scales its half height instead (moving it would change nothing visible).
pub fn dolly(camera: &Camera, factor: f32, limits: &Limits) -> Camera {
    // 0 (e^{-∞}) and ∞ are as close and as far as the limits allow.
    if factor.is_nan() || factor < 0.0 {
        return *camera;
    }
    let clamp = |d: f32| d.clamp(limits.min_distance, limits.max_distance);
    if let Projection::Orthographic { half_height } = camera.projection {
        return Camera {
            projection: Projection::Orthographic {
                half_height: clamp(half_height * factor),
            },
            ..*camera
        };
    }
    let offset = camera.eye - camera.target;
    let distance = offset.length();
    let dir = offset / distance;
    Camera {
        eye: camera.target + dir * clamp(distance * factor),
        ..*camera
    }
}

/// The dolly factor of a right-drag of `dy` pixels (up moves in).
pub fn drag_dolly_factor(dy: f32) -> f32 {
    (dy * DOLLY_PER_PIXEL).exp()
}

/// The dolly factor of `lines` lines of wheel (positive: scrolled up, moves in).
pub fn wheel_dolly_factor(lines: f32) -> f32 {
    DOLLY_PER_LINE.powf(lines)
}

/// Shifts eye and target together in the image plane so that a point at the
/// target's depth follows a drag of `(dx, dy)` pixels in an image `height` pixels
/// high. The target stays within [`Limits::max_pan`] of the scene's centre.
pub fn pan(camera: &Camera, dx: f32, dy: f32, height: u32, limits: &Limits) -> Camera {
    if !(dx.is_finite() && dy.is_finite()) || height == 0 {
        return *camera;
    }
    let (_, right, up) = frame(camera);
    let distance = (camera.eye - camera.target).length();
    // World units per pixel at the target's depth.
    let half = match camera.projection {
        Projection::Perspective { fovy_degrees } => {
            distance * (fovy_degrees.to_radians() * 0.5).tan()
        }
        Projection::Orthographic { half_height } => half_height,
    };
    let scale = 2.0 * half / height as f32;
    let shift = (right * -dx + up * dy) * scale;
    let target = camera.target + shift;
    let from_center = target - limits.center;
    let target = if from_center.length() > limits.max_pan {
        limits.center + from_center.normalize() * limits.max_pan
    } else {
        target
    };
    let shift = target - camera.target;
    if !shift.is_finite() {
        return *camera;
    }
    Camera {
        eye: camera.eye + shift,
        target,
        ..*camera
    }
}

/// Turns a light's travel direction as if the light were a point on a globe around
/// the scene, dragged by `(dx, dy)` pixels on the globe's near side: right moves a
/// light that shines from the viewer's side to the right, down moves it down (a light
/// behind the scene, on the far side, moves the other way on screen, as a point on
/// the back of a turning globe does). The length of `direction` (and so the light) is
/// kept.
pub fn drag_direction(direction: Vec3, camera: &Camera, dx: f32, dy: f32) -> Vec3 {
    if !(dx.is_finite() && dy.is_finite()) {
        return direction;
    }
    let (_, right, up) = frame(camera);
    // The light sits at −direction. On the near side of the globe (towards the eye,
    // −forward), a positive turn about the up axis moves a point to the right, and a
    // positive turn about the right axis moves it down.
    let q = Quat::from_axis_angle(right, dy * ORBIT_PER_PIXEL)
        * Quat::from_axis_angle(up, dx * ORBIT_PER_PIXEL);
    let turned = q * direction;
    if turned.is_finite() && turned.length_squared() > 0.0 {
        turned
    } else {
        direction
    }
}

/// The `--camera` value of a perspective camera (`EX,EY,EZ,TX,TY,TZ,UX,UY,UZ,FOVY`),
/// each number written so that it parses back to the same `f32`; `None` for an
/// orthographic camera, which `--camera` cannot express.
pub fn camera_value(camera: &Camera) -> Option<String> {
    let fovy = camera.fovy_degrees()?;
    let v = [
        camera.eye.x,
        camera.eye.y,
        camera.eye.z,
        camera.target.x,
        camera.target.y,
        camera.target.z,
        camera.up.x,
        camera.up.y,
        camera.up.z,
        fovy,
    ];
    // `{}` prints the shortest decimal that reads back as the same f32.
    Some(v.map(|x| format!("{x}")).join(","))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera::look_at(
            Vec3::new(1.0, 2.0, 9.0),
            Vec3::new(1.0, 1.5, 0.5),
            Vec3::Y,
            35.0,
        )
    }

    fn limits(c: &Camera) -> Limits {
        Limits::new(&Aabb::new(Vec3::ZERO, Vec3::splat(2.0)), c)
    }

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() <= 1e-4 * b.abs().max(1.0)
    }

    fn dist(c: &Camera) -> f32 {
        (c.eye - c.target).length()
    }

    /// Deterministic drags of every size, sign and axis, extreme ones included.
    fn drags() -> Vec<(f32, f32)> {
        let mut v = vec![
            (0.0, 0.0),
            (1e6, 0.0),
            (0.0, 1e6),
            (0.0, -1e6),
            (-3e7, 4e7),
            (f32::MAX, f32::MAX),
            (0.5, -0.25),
        ];
        let mut s = 0x2545_f491_u32;
        for _ in 0..400 {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            let a = (s % 2001) as f32 - 1000.0;
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            let b = (s % 2001) as f32 - 1000.0;
            v.push((a, b));
        }
        v
    }

    #[test]
    fn orbit_keeps_the_distance_target_and_up() {
        let c0 = cam();
        let mut c = c0;
        for (dx, dy) in drags() {
            c = orbit(&c, dx, dy);
            assert!(close(dist(&c), dist(&c0)), "{dx} {dy}: {}", dist(&c));
            assert_eq!(c.target, c0.target);
            assert_eq!(c.up, c0.up);
            assert_eq!(c.projection, c0.projection);
        }
    }

    #[test]
    fn orbit_turns_the_way_the_drag_goes() {
        let c0 = cam();
        let (_, right, up) = frame(&c0);
        let c = orbit(&c0, 20.0, 0.0);
        assert!(
            (c.eye - c0.eye).dot(right) < 0.0,
            "drag right: eye moves left"
        );
        let c = orbit(&c0, 0.0, 20.0);
        assert!((c.eye - c0.eye).dot(up) > 0.0, "drag down: eye moves up");
        // A full turn of azimuth comes back.
        let turn = std::f32::consts::TAU / ORBIT_PER_PIXEL;
        let c = orbit(&c0, turn, 0.0);
        assert!((c.eye - c0.eye).length() < 1e-3, "{}", c.eye);
    }

    #[test]
    fn orbiting_over_the_pole_stops_short_of_it() {
        let c0 = cam();
        // Far more than half a turn up, then down: the view never becomes parallel
        // to the up vector, and the camera stays usable.
        for dy in [1e4, -1e4, 400.0, -400.0] {
            let mut c = c0;
            for _ in 0..10 {
                c = orbit(&c, 3.0, dy);
                c.validate().unwrap();
                let (f, _, _) = frame(&c);
                assert!(f.cross(c.up.normalize()).length() >= POLE_MARGIN.sin() * 0.99);
            }
        }
        // A camera that starts at the pole is moved off it by the first orbit.
        let top = Camera::look_at(Vec3::new(0.0, 5.0, 1e-3), Vec3::ZERO, Vec3::Y, 30.0);
        top.validate().unwrap();
        orbit(&top, 0.0, 1.0).validate().unwrap();
    }

    #[test]
    fn dolly_keeps_the_direction_and_scales_the_distance() {
        let c0 = cam();
        let l = limits(&c0);
        let dir = (c0.eye - c0.target).normalize();
        let c = dolly(&c0, 0.5, &l);
        assert!(close(dist(&c), dist(&c0) * 0.5));
        assert!(((c.eye - c.target).normalize() - dir).length() < 1e-6);
        assert_eq!(c.target, c0.target);
        // Never through the target, never to infinity.
        for f in [0.0, 1e-30, 1e30, f32::INFINITY] {
            let c = dolly(&c0, f, &l);
            c.validate().unwrap();
            // Within the rounding the limits allow at the closest distance.
            assert!(
                ((c.eye - c.target).normalize() - dir).length() < 1e-3,
                "{f}"
            );
            assert!(dist(&c) >= l.min_distance * 0.999 && dist(&c) <= l.max_distance * 1.001);
        }
        for f in [f32::NAN, -1.0, f32::NEG_INFINITY] {
            assert_eq!(dolly(&c0, f, &l), c0, "{f}");
        }
        // Up on the wheel and up on a right-drag move in.
        assert!(wheel_dolly_factor(1.0) < 1.0 && drag_dolly_factor(-10.0) < 1.0);
        assert!(close(
            wheel_dolly_factor(2.0),
            DOLLY_PER_LINE * DOLLY_PER_LINE
        ));
    }

    #[test]
    fn dolly_of_an_orthographic_camera_scales_its_view() {
        let c0 = Camera::orthographic(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 2.0);
        let l = limits(&c0);
        let c = dolly(&c0, 0.5, &l);
        assert_eq!(c.eye, c0.eye);
        assert_eq!(c.projection, Projection::Orthographic { half_height: 1.0 });
        dolly(&c0, 0.0, &l).validate().unwrap();
        dolly(&c0, f32::INFINITY, &l).validate().unwrap();
    }

    #[test]
    fn pan_moves_eye_and_target_together_with_the_cursor() {
        let c0 = cam();
        let l = limits(&c0);
        let (_, right, up) = frame(&c0);
        let c = pan(&c0, 10.0, -4.0, 512, &l);
        let shift = c.target - c0.target;
        assert!((c.eye - c0.eye - shift).length() < 1e-5, "same shift");
        assert!(shift.dot(right) < 0.0 && shift.dot(up) < 0.0);
        // A point at the target's depth moves by exactly the dragged pixels: the
        // shift is 10 pixels' worth of the view's height at that depth.
        let half = dist(&c0) * (17.5f32).to_radians().tan();
        let want = (10.0f32.hypot(4.0)) * 2.0 * half / 512.0;
        assert!(close(shift.length(), want), "{} {want}", shift.length());
        // The view direction does not change.
        assert!((frame(&c).0 - frame(&c0).0).length() < 1e-6);
        // Endless pans stay near the scene.
        let mut c = c0;
        for (dx, dy) in drags() {
            c = pan(&c, dx, dy, 512, &l);
            c.validate().unwrap();
            assert!((c.target - l.center).length() <= l.max_pan * 1.001);
            assert!(close(dist(&c), dist(&c0)));
        }
    }

    #[test]
    fn no_drag_makes_a_degenerate_camera() {
        let cams = [
            cam(),
            Camera::look_at(Vec3::new(0.0, 0.0, 1e-3), Vec3::ZERO, Vec3::Y, 1.0),
            Camera::look_at(
                Vec3::new(1e4, -3e3, 2e4),
                Vec3::ZERO,
                Vec3::new(0.0, 0.0, 1.0),
                170.0,
            ),
            Camera::orthographic(Vec3::new(0.0, 3.0, 0.1), Vec3::ZERO, Vec3::Z, 0.5),
        ];
        for c0 in cams {
            c0.validate().unwrap();
            let l = limits(&c0);
            let mut c = c0;
            for (i, (dx, dy)) in drags().into_iter().enumerate() {
                c = match i % 4 {
                    0 => orbit(&c, dx, dy),
                    1 => dolly(&c, drag_dolly_factor(dy), &l),
                    2 => pan(&c, dx, dy, 300, &l),
                    _ => dolly(&c, wheel_dolly_factor(dx / 100.0), &l),
                };
                c.validate()
                    .unwrap_or_else(|e| panic!("drag {i} ({dx}, {dy}) of {c0:?}: {e}: {c:?}"));
            }
        }
    }

    #[test]
    fn a_dragged_light_keeps_its_strength_and_follows_the_cursor() {
        let c = cam();
        let (forward, right, up) = frame(&c);
        // Lights shining from the viewer's side: along the view, and from up left.
        for d0 in [forward * 2.0, forward + up * 0.5 - right * 0.3] {
            let d = drag_direction(d0, &c, 15.0, 0.0);
            assert!(close(d.length(), d0.length()));
            // The light sits at −d.
            assert!(
                (-d + d0).dot(right) > 0.0,
                "drag right: the light moves right"
            );
            let d = drag_direction(d0, &c, 0.0, 15.0);
            assert!((-d + d0).dot(up) < 0.0, "drag down: the light moves down");
        }
        let d0 = Vec3::new(0.3, -2.0, 0.1);
        for (dx, dy) in drags() {
            let d = drag_direction(d0, &c, dx, dy);
            assert!(d.is_finite() && close(d.length(), d0.length()), "{dx} {dy}");
        }
    }

    #[test]
    fn the_camera_line_parses_back_to_the_same_camera() {
        let mut c = cam();
        let l = limits(&c);
        for (i, (dx, dy)) in drags().into_iter().take(60).enumerate() {
            c = if i % 2 == 0 {
                orbit(&c, dx, dy)
            } else {
                pan(&c, dx / 10.0, dy / 10.0, 512, &l)
            };
            let value = camera_value(&c).unwrap();
            let cli = crate::args::parse(["mdwt", "render", "--camera", &value]).unwrap();
            let crate::args::Command::Render(r) = cli.command else {
                panic!("not render")
            };
            let v = r.view.camera.unwrap();
            let back = Camera::look_at(
                Vec3::new(v[0], v[1], v[2]),
                Vec3::new(v[3], v[4], v[5]),
                Vec3::new(v[6], v[7], v[8]),
                v[9],
            );
            assert_eq!(back, c, "{value}");
        }
        let ortho = Camera::orthographic(Vec3::Z, Vec3::ZERO, Vec3::Y, 1.0);
        assert_eq!(camera_value(&ortho), None);
    }
}
