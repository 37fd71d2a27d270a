//! Punctual lights (SPEC sections 3 and 4) as `KHR_lights_punctual` defines them, and
//! the exposure that scales them.
//!
//! Intensities are in the extension's units (directional: lux, point and spot:
//! candela), as exporters write them: a Blender scene's sun of 2049 lux next to
//! volumes whose emission is of order 1 would be blown out, so renders scale every
//! light by `2^EV` ([`Exposure`]), and [`auto_exposure`] picks the `EV` that brings the
//! brightest light's irradiance at the centre of the scene to 1.

use crate::math::Aabb;
use glam::Vec3;

/// A light. `E_l` of SPEC section 4 is its colour times intensity, divided by the
/// squared distance for point and spot lights, times the spot cone and range windows
/// where they apply ([`Light::sample`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// Parallel light travelling along `direction` (need not be unit length).
    Directional {
        /// Direction the light travels (from the light into the scene).
        direction: Vec3,
        /// Irradiance colour × intensity.
        irradiance: Vec3,
    },
    /// A point light with inverse-square falloff.
    Point {
        /// Position in world space.
        position: Vec3,
        /// Intensity colour × intensity.
        intensity: Vec3,
        /// Distance beyond which the light has no effect, with the extension's
        /// smooth window ([`range_window`]); `None`: unlimited.
        range: Option<f32>,
    },
    /// A spot light: a point light restricted to a cone, with the smooth falloff
    /// between the inner and the outer cone angle that `KHR_lights_punctual` defines
    /// ([`spot_window`]).
    Spot {
        /// Position in world space.
        position: Vec3,
        /// Direction the cone's axis points (from the light into the scene; need not
        /// be unit length).
        direction: Vec3,
        /// Intensity colour × intensity on the axis.
        intensity: Vec3,
        /// Angle from the axis, in radians, inside which the light is at full
        /// intensity: `0 ≤ inner < outer`.
        inner_cone_angle: f32,
        /// Angle from the axis, in radians, outside which there is no light:
        /// `inner < outer ≤ π/2`.
        outer_cone_angle: f32,
        /// As for point lights.
        range: Option<f32>,
    },
}

/// Why a light cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LightError {
    /// A zero or non-finite direction.
    #[error("light direction must be finite and non-zero")]
    BadDirection,
    /// A negative or non-finite colour.
    #[error("light colour and intensity must be finite and non-negative")]
    BadColor,
    /// A non-finite position.
    #[error("light position must be finite")]
    BadPosition,
    /// A range that is not positive and finite.
    #[error("light range must be positive and finite, got {0}")]
    BadRange(f32),
    /// Cone angles outside `0 ≤ inner < outer ≤ π/2`.
    #[error(
        "spot cone angles must satisfy 0 ≤ inner < outer ≤ π/2 radians, got inner {inner} \
         and outer {outer}"
    )]
    BadCone {
        /// The inner cone angle.
        inner: f32,
        /// The outer cone angle.
        outer: f32,
    },
}

/// What a shading point sees of one light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSample {
    /// Unit direction from the point towards the light.
    pub to_light: Vec3,
    /// Distance to the light (∞ for directional lights).
    pub distance: f32,
    /// `E_l` at the point, before visibility.
    pub radiance: Vec3,
}

/// The range window `KHR_lights_punctual` recommends, by which the inverse-square
/// falloff is multiplied: `clamp(1 − (d / range)⁴, 0, 1)`; 1 without a range. It
/// reaches 0 exactly at `d = range` and stays 0 beyond.
#[inline]
pub fn range_window(distance: f32, range: Option<f32>) -> f32 {
    match range {
        None => 1.0,
        Some(r) => {
            let x = distance / r;
            let x2 = x * x;
            (1.0 - x2 * x2).clamp(0.0, 1.0)
        }
    }
}

/// The spot cone falloff of `KHR_lights_punctual`: with `cd` the cosine of the angle
/// between the spot axis and the direction from the light to the point,
/// `t = clamp((cd − cos outer) / max(0.001, cos inner − cos outer), 0, 1)` and the
/// window is `t²`: 1 inside the inner cone, 0 outside the outer cone, smooth between.
#[inline]
pub fn spot_window(cos_angle: f32, inner_cone_angle: f32, outer_cone_angle: f32) -> f32 {
    let (cos_inner, cos_outer) = (inner_cone_angle.cos(), outer_cone_angle.cos());
    let scale = 1.0 / (cos_inner - cos_outer).max(0.001);
    let t = ((cos_angle - cos_outer) * scale).clamp(0.0, 1.0);
    t * t
}

impl Light {
    /// A directional light travelling along `direction` with irradiance `e`.
    pub fn directional(direction: Vec3, e: Vec3) -> Self {
        Light::Directional {
            direction,
            irradiance: e,
        }
    }

    /// A point light at `position` with intensity `i` and no range.
    pub fn point(position: Vec3, i: Vec3) -> Self {
        Light::Point {
            position,
            intensity: i,
            range: None,
        }
    }

    /// A spot light at `position` pointing along `direction`, with intensity `i` on
    /// its axis, cone angles in radians and no range.
    pub fn spot(
        position: Vec3,
        direction: Vec3,
        i: Vec3,
        inner_cone_angle: f32,
        outer_cone_angle: f32,
    ) -> Self {
        Light::Spot {
            position,
            direction,
            intensity: i,
            inner_cone_angle,
            outer_cone_angle,
            range: None,
        }
    }

    /// The same light with a range (point and spot lights; directional lights have
    /// none and are returned unchanged).
    pub fn with_range(self, range: Option<f32>) -> Self {
        match self {
            Light::Directional { .. } => self,
            Light::Point {
                position,
                intensity,
                ..
            } => Light::Point {
                position,
                intensity,
                range,
            },
            Light::Spot {
                position,
                direction,
                intensity,
                inner_cone_angle,
                outer_cone_angle,
                ..
            } => Light::Spot {
                position,
                direction,
                intensity,
                inner_cone_angle,
                outer_cone_angle,
                range,
            },
        }
    }

    /// Colour × intensity: irradiance for directional lights, intensity otherwise.
    pub fn power(&self) -> Vec3 {
        match *self {
            Light::Directional { irradiance, .. } => irradiance,
            Light::Point { intensity, .. } | Light::Spot { intensity, .. } => intensity,
        }
    }

    /// The same light with its colour × intensity multiplied by `k` (exposure).
    pub fn scaled(self, k: f32) -> Self {
        match self {
            Light::Directional {
                direction,
                irradiance,
            } => Light::Directional {
                direction,
                irradiance: irradiance * k,
            },
            Light::Point {
                position,
                intensity,
                range,
            } => Light::Point {
                position,
                intensity: intensity * k,
                range,
            },
            Light::Spot {
                position,
                direction,
                intensity,
                inner_cone_angle,
                outer_cone_angle,
                range,
            } => Light::Spot {
                position,
                direction,
                intensity: intensity * k,
                inner_cone_angle,
                outer_cone_angle,
                range,
            },
        }
    }

    /// Checks directions, positions, colours, ranges and cones.
    pub fn validate(&self) -> Result<(), LightError> {
        let position = |p: Vec3| {
            if p.is_finite() {
                Ok(())
            } else {
                Err(LightError::BadPosition)
            }
        };
        // Shading normalises the direction: it must survive that (a huge vector's
        // squared length overflows, a tiny one's underflows, both to a zero direction).
        let direction = |d: Vec3| {
            if d.is_finite() && d.normalize_or_zero() != Vec3::ZERO {
                Ok(())
            } else {
                Err(LightError::BadDirection)
            }
        };
        let range = |r: Option<f32>| match r {
            Some(r) if !(r.is_finite() && r > 0.0) => Err(LightError::BadRange(r)),
            _ => Ok(()),
        };
        match *self {
            Light::Directional { direction: d, .. } => direction(d)?,
            Light::Point {
                position: p,
                range: r,
                ..
            } => {
                position(p)?;
                range(r)?;
            }
            Light::Spot {
                position: p,
                direction: d,
                inner_cone_angle: inner,
                outer_cone_angle: outer,
                range: r,
                ..
            } => {
                position(p)?;
                direction(d)?;
                range(r)?;
                // Written so that NaN fails.
                if !(inner >= 0.0 && inner < outer && outer <= std::f32::consts::FRAC_PI_2) {
                    return Err(LightError::BadCone { inner, outer });
                }
            }
        }
        let color = self.power();
        if !color.is_finite() || color.min_element() < 0.0 {
            return Err(LightError::BadColor);
        }
        Ok(())
    }

    /// Direction, distance and incident `E_l` at world point `p`.
    #[inline]
    pub fn sample(&self, p: Vec3) -> LightSample {
        match *self {
            Light::Directional {
                direction,
                irradiance,
            } => LightSample {
                to_light: -direction.normalize(),
                distance: f32::INFINITY,
                radiance: irradiance,
            },
            Light::Point {
                position,
                intensity,
                range,
            } => {
                let d = position - p;
                let d2 = d.length_squared().max(1e-12);
                let dist = d2.sqrt();
                let radiance = match range {
                    None => intensity / d2,
                    Some(_) => intensity * (range_window(dist, range) / d2),
                };
                LightSample {
                    to_light: d / dist,
                    distance: dist,
                    radiance,
                }
            }
            Light::Spot {
                position,
                direction,
                intensity,
                inner_cone_angle,
                outer_cone_angle,
                range,
            } => {
                let d = position - p;
                let d2 = d.length_squared().max(1e-12);
                let dist = d2.sqrt();
                let to_light = d / dist;
                let cos_angle = direction.normalize().dot(-to_light);
                let w = spot_window(cos_angle, inner_cone_angle, outer_cone_angle)
                    * range_window(dist, range);
                LightSample {
                    to_light,
                    distance: dist,
                    radiance: intensity * (w / d2),
                }
            }
        }
    }
}

/// The exposure of a render (SPEC section 3): every light's `E_l` is multiplied by
/// `2^EV` (not the ambient term, not the background, not volume emission).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Exposure {
    /// A fixed `EV` (0: lights as given).
    Ev(f32),
    /// The `EV` of [`auto_exposure`] for the scene's lights and bounds.
    Auto,
}

/// Why an exposure cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExposureError {
    /// Neither `auto` nor a number.
    #[error("exposure must be `auto` or a number of stops (EV), not `{0}`")]
    Syntax(String),
    /// A non-finite or absurd EV.
    #[error("exposure {0} EV must be finite and within ±{max} stops", max = Exposure::MAX_EV)]
    OutOfRange(f32),
}

impl Exposure {
    /// The largest `|EV|` accepted: `2^64` covers any physical light level.
    pub const MAX_EV: f32 = 64.0;

    /// Parses `auto` or a number of stops.
    pub fn parse(s: &str) -> Result<Self, ExposureError> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Exposure::Auto);
        }
        let ev: f32 = s
            .parse()
            .map_err(|_| ExposureError::Syntax(s.to_string()))?;
        let e = Exposure::Ev(ev);
        e.validate()?;
        Ok(e)
    }

    /// Checks that a fixed EV is finite and within [`Exposure::MAX_EV`].
    pub fn validate(&self) -> Result<(), ExposureError> {
        match *self {
            Exposure::Ev(ev) if !(ev.is_finite() && ev.abs() <= Self::MAX_EV) => {
                Err(ExposureError::OutOfRange(ev))
            }
            _ => Ok(()),
        }
    }

    /// The EV for `lights` in a scene with `bounds`.
    pub fn ev(&self, lights: &[Light], bounds: &Aabb) -> f32 {
        match *self {
            Exposure::Ev(ev) => ev,
            Exposure::Auto => auto_exposure(lights, bounds),
        }
    }

    /// The factor `2^EV` that multiplies every light.
    pub fn gain(&self, lights: &[Light], bounds: &Aabb) -> f32 {
        self.ev(lights, bounds).exp2()
    }
}

impl std::str::FromStr for Exposure {
    type Err = ExposureError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Exposure::parse(s)
    }
}

/// The `EV` of `--exposure auto` (SPEC section 3): the one that makes the brightest
/// light's irradiance at the centre `c` of `bounds` equal to 1, `EV = −log2 max_l E_l(c)`.
///
/// `E_l(c)` is the largest RGB component of colour × intensity for a directional
/// light, and of colour × intensity / d² for point and spot lights at distance `d`
/// from `c`, as if the light faced `c`: the spot cone and the range window are left
/// out, because they say where a light reaches, not how bright it is, and a spot aimed
/// at an object beside the centre would otherwise count as dark. `d` is at least 1% of
/// the bounds' half diagonal, so that a light at the very centre does not set an
/// absurd EV. Without lights, or with only black ones, EV is 0. Empty bounds count as
/// the unit box at the origin, as the renderer frames them.
pub fn auto_exposure(lights: &[Light], bounds: &Aabb) -> f32 {
    let bounds = if bounds.is_empty() {
        Aabb::new(Vec3::ZERO, Vec3::ONE)
    } else {
        *bounds
    };
    let centre = bounds.center();
    let min_d = (0.01 * 0.5 * bounds.extent().length()).max(1e-6);
    let brightest = lights
        .iter()
        .map(|l| {
            let e = match *l {
                Light::Directional { irradiance, .. } => irradiance,
                Light::Point {
                    position,
                    intensity,
                    ..
                }
                | Light::Spot {
                    position,
                    intensity,
                    ..
                } => {
                    let d = (position - centre).length().max(min_d);
                    intensity / (d * d)
                }
            };
            e.max_element()
        })
        .filter(|e| e.is_finite())
        .fold(0.0f32, f32::max);
    if brightest > 0.0 {
        -brightest.log2()
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4};

    #[test]
    fn point_lights_fall_off_with_squared_distance() {
        let l = Light::point(Vec3::new(0.0, 0.0, 2.0), Vec3::splat(8.0));
        let s = l.sample(Vec3::ZERO);
        assert_eq!(s.to_light, Vec3::Z);
        assert_eq!(s.distance, 2.0);
        assert_eq!(s.radiance, Vec3::splat(2.0));
        let d = Light::directional(Vec3::new(0.0, -3.0, 0.0), Vec3::ONE).sample(Vec3::ZERO);
        assert_eq!(d.to_light, Vec3::Y);
        assert!(
            Light::directional(Vec3::ZERO, Vec3::ONE)
                .validate()
                .is_err()
        );
        assert!(
            Light::point(Vec3::ZERO, Vec3::splat(-1.0))
                .validate()
                .is_err()
        );
    }

    /// The window the extension recommends, written out independently.
    fn khr_range(d: f32, r: f32) -> f32 {
        (1.0 - (d / r).powi(4)).clamp(0.0, 1.0)
    }

    #[test]
    fn range_cuts_off_smoothly_at_the_range() {
        let l = Light::point(Vec3::ZERO, Vec3::splat(4.0)).with_range(Some(2.0));
        l.validate().unwrap();
        for d in [0.1f32, 0.5, 1.0, 1.5, 1.9, 1.999, 2.0, 2.5, 100.0] {
            let s = l.sample(Vec3::new(d, 0.0, 0.0));
            let want = 4.0 / (d * d) * khr_range(d, 2.0);
            assert!(
                (s.radiance.x - want).abs() <= 1e-5 * want.max(1e-6),
                "{d}: {} vs {want}",
                s.radiance.x
            );
        }
        // Exactly zero at and beyond the range; half-way, 1 − 1/16.
        assert_eq!(range_window(2.0, Some(2.0)), 0.0);
        assert_eq!(range_window(3.0, Some(2.0)), 0.0);
        assert_eq!(range_window(1.0, Some(2.0)), 15.0 / 16.0);
        assert_eq!(range_window(1e9, None), 1.0);
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let l = Light::point(Vec3::ZERO, Vec3::ONE).with_range(Some(bad));
            assert!(
                matches!(l.validate(), Err(LightError::BadRange(_))),
                "{bad}"
            );
        }
    }

    #[test]
    fn spot_cones_as_the_extension_defines_them() {
        // A spot at the origin pointing down −Y, full inside 20°, nothing beyond 40°.
        let (inner, outer) = (20f32.to_radians(), 40f32.to_radians());
        let l = Light::spot(
            Vec3::ZERO,
            Vec3::NEG_Y * 3.0,
            Vec3::splat(9.0),
            inner,
            outer,
        );
        l.validate().unwrap();
        let at = |deg: f32| {
            // A point at distance 3 from the light, `deg` off the axis.
            let a = deg.to_radians();
            l.sample(Vec3::new(3.0 * a.sin(), -3.0 * a.cos(), 0.0))
                .radiance
                .x
        };
        // Independent form of the extension's glsl: scale, offset, clamp, square.
        let khr = |deg: f32| {
            let scale = 1.0 / (inner.cos() - outer.cos()).max(0.001);
            let offset = -outer.cos() * scale;
            let t = (deg.to_radians().cos() * scale + offset).clamp(0.0, 1.0);
            t * t
        };
        assert!((at(0.0) - 1.0).abs() < 1e-5);
        assert!((at(19.9) - 1.0).abs() < 1e-5);
        assert_eq!(at(40.1), 0.0);
        assert_eq!(at(90.0), 0.0);
        assert_eq!(at(170.0), 0.0);
        for deg in [21.0f32, 25.0, 30.0, 35.0, 39.0] {
            let want = khr(deg);
            assert!(want > 0.0 && want < 1.0, "{deg}");
            assert!(
                (at(deg) - want).abs() < 1e-5,
                "{deg}: {} vs {want}",
                at(deg)
            );
        }
        // Monotone between the cones.
        assert!(at(25.0) > at(30.0) && at(30.0) > at(35.0));
        // Range applies on top of the cone.
        let ranged = l.with_range(Some(4.0)).sample(Vec3::new(0.0, -3.0, 0.0));
        assert!((ranged.radiance.x - khr_range(3.0, 4.0)).abs() < 1e-5);
        // Cones outside 0 ≤ inner < outer ≤ π/2 are rejected.
        for (i, o) in [
            (0.5, 0.5),
            (0.6, 0.5),
            (-0.1, 0.5),
            (0.0, FRAC_PI_2 + 0.01),
            (f32::NAN, 0.5),
        ] {
            let l = Light::spot(Vec3::ZERO, Vec3::Y, Vec3::ONE, i, o);
            assert!(
                matches!(l.validate(), Err(LightError::BadCone { .. })),
                "{i} {o}"
            );
        }
        Light::spot(Vec3::ZERO, Vec3::Y, Vec3::ONE, 0.0, FRAC_PI_4)
            .validate()
            .unwrap();
        // A zero-width cone does not divide by zero (the extension's 0.001 floor).
        let w = spot_window(1.0, 0.3, 0.3);
        assert!(w.is_finite());
    }

    #[test]
    fn auto_exposure_makes_the_brightest_light_one_at_the_centre() {
        let b = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        // A Blender-like sun of 2049 lux and a 10870 cd point light 5 units away.
        let sun = Light::directional(Vec3::NEG_Y, Vec3::new(2049.0, 2000.0, 1900.0));
        let bulb = Light::point(Vec3::new(0.0, 5.0, 0.0), Vec3::splat(10870.0));
        let ev = auto_exposure(&[sun, bulb], &b);
        assert!((ev + 2049f32.log2()).abs() < 1e-5, "{ev}");
        assert!((Exposure::Auto.gain(&[sun, bulb], &b) * 2049.0 - 1.0).abs() < 1e-5);
        // The point light alone: 10870 / 25 at the centre.
        let ev = auto_exposure(&[bulb], &b);
        assert!(((10870.0f32 / 25.0) * ev.exp2() - 1.0).abs() < 1e-5);
        // A spot counts as if it faced the centre, whatever its cone, and ranges are
        // left out.
        let spot = Light::spot(
            Vec3::new(0.0, 5.0, 0.0),
            Vec3::Y,
            Vec3::splat(10870.0),
            0.1,
            0.2,
        )
        .with_range(Some(1.0));
        assert_eq!(auto_exposure(&[spot], &b), auto_exposure(&[bulb], &b));
        // Nothing to expose for: 0.
        assert_eq!(auto_exposure(&[], &b), 0.0);
        assert_eq!(
            auto_exposure(&[Light::directional(Vec3::Y, Vec3::ZERO)], &b),
            0.0
        );
        // A light at the very centre gives a finite EV.
        assert!(auto_exposure(&[Light::point(Vec3::ZERO, Vec3::ONE)], &b).is_finite());
        assert!(auto_exposure(&[bulb], &Aabb::EMPTY).is_finite());
        // Fixed EVs.
        assert_eq!(Exposure::Ev(-1.0).gain(&[sun], &b), 0.5);
        assert_eq!(Exposure::Ev(0.0).gain(&[sun], &b), 1.0);
    }

    #[test]
    fn exposure_parses_auto_and_stops() {
        assert_eq!(Exposure::parse("auto"), Ok(Exposure::Auto));
        assert_eq!(Exposure::parse(" AUTO "), Ok(Exposure::Auto));
        assert_eq!("-2.5".parse::<Exposure>(), Ok(Exposure::Ev(-2.5)));
        assert!(matches!(
            Exposure::parse("bright"),
            Err(ExposureError::Syntax(_))
        ));
        for bad in ["nan", "inf", "65", "-1e9"] {
            assert!(
                matches!(Exposure::parse(bad), Err(ExposureError::OutOfRange(_))),
                "{bad}"
            );
        }
    }

    #[test]
    fn scaling_multiplies_colour_only() {
        let l = Light::spot(Vec3::ONE, Vec3::Y, Vec3::splat(2.0), 0.1, 0.2).with_range(Some(3.0));
        let s = l.scaled(0.25);
        assert_eq!(s.power(), Vec3::splat(0.5));
        assert_eq!(s.with_range(Some(3.0)), s);
        assert_eq!(
            Light::point(Vec3::ZERO, Vec3::ONE).scaled(4.0),
            Light::point(Vec3::ZERO, Vec3::splat(4.0))
        );
    }
}
