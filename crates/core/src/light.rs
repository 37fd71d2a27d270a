//! Punctual lights (SPEC sections 3 and 4).

use glam::Vec3;

/// A light. `E_l` of SPEC section 4 is its colour times intensity, divided by the
/// squared distance for point lights.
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

impl Light {
    /// A directional light travelling along `direction` with irradiance `e`.
    pub fn directional(direction: Vec3, e: Vec3) -> Self {
        Light::Directional {
            direction,
            irradiance: e,
        }
    }

    /// A point light at `position` with intensity `i`.
    pub fn point(position: Vec3, i: Vec3) -> Self {
        Light::Point {
            position,
            intensity: i,
        }
    }

    /// Checks directions, positions and colours.
    pub fn validate(&self) -> Result<(), LightError> {
        let color = match *self {
            Light::Directional {
                direction,
                irradiance,
            } => {
                if !direction.is_finite() || direction.length_squared() == 0.0 {
                    return Err(LightError::BadDirection);
                }
                irradiance
            }
            Light::Point {
                position,
                intensity,
            } => {
                if !position.is_finite() {
                    return Err(LightError::BadPosition);
                }
                intensity
            }
        };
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
            } => {
                let d = position - p;
                let d2 = d.length_squared().max(1e-12);
                let dist = d2.sqrt();
                LightSample {
                    to_light: d / dist,
                    distance: dist,
                    radiance: intensity / d2,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
