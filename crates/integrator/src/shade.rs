//! Shading `S(p)` of SPEC section 4: ambient plus, per light, `E_l · V_l(p) · g_l(p)`,
//! with `V_l` estimated by a shadow ray through every medium and `g_l` either 1
//! (shadowed DVR, the paper's model), Blinn–Phong on the normal `−∇α`, or the cosine
//! term of a surface.
//!
//! One lighting loop ([`Shader::illuminate`]) serves volume collisions, surfaces and
//! the ray marchers' peak step; they differ only in the point, the per-light factor
//! `g_l` and how a shadow ray is estimated, which the caller passes in. The shader takes
//! lights as plain data, so it does not care where they come from (command line, glTF,
//! a host program).

use crate::medium::VolumeMedium;
use crate::trackers::Hit;
use crate::world::World;
use glam::Vec3;
use mdwt_accel::bvh::SurfaceHit;
use mdwt_core::light::LightSample;
use mdwt_core::{Light, Ray, Shading};

/// Gradients shorter than this fraction of the channel's largest extinction per voxel
/// are noise, not surfaces: such collisions fall back to `g = 1`.
const FLAT_GRADIENT: f32 = 1e-3;

/// Everything shading needs besides the world.
#[derive(Clone, Debug)]
pub(crate) struct Shader {
    /// The lights; none means `S = 1`.
    pub lights: Vec<Light>,
    /// Ambient term (with lights).
    pub ambient: f32,
    /// Whether shadow rays are traced (otherwise `V_l = 1`).
    pub shadows: bool,
    /// Blinn–Phong instead of `g = 1` at volume collisions.
    pub gradient: bool,
}

impl Shader {
    /// Whether shading is the identity (no lights).
    pub fn is_unlit(&self) -> bool {
        self.lights.is_empty()
    }

    /// `ambient + Σ_l E_l · V_l · g_l` at world point `p`. `g(sample)` is the per-light
    /// factor (lights with `g ≤ 0` trace no shadow ray); `visibility(&shadow)` estimates
    /// `V_l` towards the light sampled at `p`.
    #[inline]
    pub fn illuminate(
        &self,
        p: Vec3,
        mut g: impl FnMut(&LightSample) -> f32,
        mut visibility: impl FnMut(&ShadowRay) -> f32,
    ) -> Vec3 {
        self.illuminate_from(p, p, &mut g, &mut visibility)
    }

    /// [`illuminate`](Self::illuminate) with surface occlusion tested from
    /// `surface_origin` (a point just off the surface being shaded) while the media are
    /// crossed from `p` itself.
    #[inline]
    fn illuminate_from(
        &self,
        p: Vec3,
        surface_origin: Vec3,
        g: &mut impl FnMut(&LightSample) -> f32,
        visibility: &mut impl FnMut(&ShadowRay) -> f32,
    ) -> Vec3 {
        let mut s = Vec3::splat(self.ambient);
        for (index, light) in self.lights.iter().enumerate() {
            let ls = light.sample(p);
            let g = g(&ls);
            if g <= 0.0 {
                continue;
            }
            let v = if self.shadows {
                visibility(&ShadowRay::new(p, surface_origin, &ls, index))
            } else {
                1.0
            };
            s += ls.radiance * (v * g);
        }
        s
    }

    /// `S` at a volume collision `hit` of world ray `ray`.
    pub fn at_collision(
        &self,
        world: &World,
        hit: &Hit,
        ray: &Ray,
        visibility: impl FnMut(&ShadowRay) -> f32,
    ) -> Vec3 {
        if self.is_unlit() {
            return Vec3::ONE;
        }
        let p = ray.at(hit.t);
        let normal = if self.gradient {
            collision_normal(&world.media[hit.instance], hit, p, ray.dir)
        } else {
            None
        };
        let g = |ls: &LightSample| match normal {
            Some((n, m)) => blinn_phong(n, ls.to_light, -ray.dir, &m),
            None => 1.0,
        };
        self.illuminate(p, g, visibility)
    }

    /// `S` at a ray marcher's step of largest weight `p` (`g = 1`).
    pub fn at_point(&self, p: Vec3, visibility: impl FnMut(&ShadowRay) -> f32) -> Vec3 {
        self.illuminate(p, |_| 1.0, visibility)
    }

    /// The colour of a surface hit: `albedo · (ambient + Σ_l E_l · V_l · max(0, n·l))`
    /// with lights, the albedo itself without (SPEC section 4, with `S = 1` unlit as
    /// for volumes), plus the material's emission, which the camera sees but which
    /// lights nothing else. The normal is the mesh's shading normal (interpolated
    /// `NORMAL`, else the triangle's), turned to face the viewer. Shadow rays look for
    /// blocking surfaces from just above the surface, so they do not find their own
    /// triangle, but cross the media from the hit point itself: medium resting on the
    /// surface shadows it in full.
    pub fn at_surface(
        &self,
        world: &World,
        hit: &SurfaceHit,
        ray: &Ray,
        mut visibility: impl FnMut(&ShadowRay) -> f32,
    ) -> Vec3 {
        let mesh = &world.meshes[hit.mesh];
        let albedo = mesh.albedo(hit.triangle, hit.u, hit.v);
        if self.is_unlit() {
            return albedo + mesh.material.emissive;
        }
        let mut n = mesh.shading_normal(hit.triangle, hit.u, hit.v);
        if n.dot(ray.dir) > 0.0 {
            n = -n;
        }
        let p = ray.at(hit.t);
        // Off the surface by a small fraction of the hit distance and of the point's
        // magnitude (the scale of f32 rounding there), for the surface test only.
        let origin = p + n * (1e-4 * (1.0 + hit.t + p.abs().max_element()));
        let mut g = |ls: &LightSample| n.dot(ls.to_light);
        albedo * self.illuminate_from(p, origin, &mut g, &mut visibility) + mesh.material.emissive
    }
}

/// The unit normal `−∇σ` of the collided channel, turned to face the viewer, and the
/// channel's material; `None` where the gradient is too flat to mean a surface.
fn collision_normal(
    medium: &VolumeMedium,
    hit: &Hit,
    p: Vec3,
    dir: Vec3,
) -> Option<(Vec3, Shading)> {
    let grad = medium.sigma_gradient(hit.channel, p);
    let scale =
        medium.transfer_functions()[hit.channel].max_sigma_overall() / medium.min_world_spacing();
    let len = grad.length();
    if len.is_nan() || len <= FLAT_GRADIENT * scale {
        return None;
    }
    let n = -grad.normalize();
    let n = if n.dot(dir) > 0.0 { -n } else { n };
    Some((n, medium.shading(hit.channel)))
}

/// Blinn–Phong: `diffuse·max(0, n·l) + specular·max(0, n·h)^shininess`.
#[inline]
fn blinn_phong(n: Vec3, l: Vec3, v: Vec3, m: &Shading) -> f32 {
    let h = (l + v).normalize_or_zero();
    m.diffuse * n.dot(l).max(0.0) + m.specular * n.dot(h).max(0.0).powf(m.shininess)
}

/// A shadow ray towards one light sample: the media are crossed along `medium` over
/// `[0, medium_t_max)`, surfaces looked for along `surface` over `(0, surface_t_max)`
/// (from a point just off the surface being shaded, or from the same point).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShadowRay {
    /// From the shading point towards the light.
    pub medium: Ray,
    /// Distance to the light along `medium` (∞ for directional lights).
    pub medium_t_max: f32,
    /// From the surface-test origin towards the light.
    pub surface: Ray,
    /// Distance to the light along `surface`.
    pub surface_t_max: f32,
    /// Which of the shader's lights it goes to (a distributed render estimates each
    /// light's transmittance beforehand).
    pub light: usize,
}

impl ShadowRay {
    fn new(p: Vec3, surface_origin: Vec3, ls: &LightSample, light: usize) -> Self {
        let dir = ls.to_light;
        let surface_t_max = if surface_origin == p {
            ls.distance
        } else {
            // The light lies `distance` from p along `dir`; from the offset origin it
            // lies that far less the offset's component along `dir`.
            ls.distance - (surface_origin - p).dot(dir)
        };
        Self {
            medium: Ray::new(p, dir),
            medium_t_max: ls.distance,
            surface: Ray::new(surface_origin, dir),
            surface_t_max,
            light,
        }
    }
}
