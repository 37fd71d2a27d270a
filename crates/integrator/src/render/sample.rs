//! One camera sample: a pure function of the scene, the settings, the seed and
//! `(pixel, sample index)`.

use super::{Renderer, SampleResult};
use crate::march::{march, march_transmittance};
use crate::settings::Technique;
use crate::shade::ShadowRay;
use crate::trackers::{Hit, Tracker};
use crate::tracking::Counters;
use mdwt_core::{Ray, Rng};

/// RGBA, the first real collision (trackers), the depth of the sample.
type Traced = ([f32; 4], Option<Hit>, Option<f32>);

impl Renderer {
    /// Traces sample `s` of pixel `(px, py)`, adding its work to `counters`.
    #[inline]
    pub(super) fn sample(&self, px: u32, py: u32, s: u32, counters: &mut Counters) -> SampleResult {
        let before = counters.density_samples;
        let pixel = py as u64 * self.settings.width as u64 + px as u64;
        let mut rng = Rng::for_sample(self.settings.seed, pixel, s as u64);
        let (jx, jy) = if self.settings.jitter {
            (rng.next_f32(), rng.next_f32())
        } else {
            (0.5, 0.5)
        };
        let ray = self.rays.ray(px as f32 + jx, py as f32 + jy);
        let (rgba, hit, depth) = match self.settings.method.technique() {
            Technique::Track(tracker) => self.tracked(tracker, &ray, &mut rng, counters),
            Technique::March => self.marched(&ray, &mut rng, counters),
        };
        SampleResult {
            rgba,
            hit,
            depth,
            density_samples: counters.density_samples - before,
        }
    }

    /// Transmittance along a shadow ray by the configured estimator through every
    /// medium, 0 when a surface blocks it.
    #[inline]
    fn tracked_visibility(
        &self,
        shadow: &ShadowRay,
        rng: &mut Rng,
        counters: &mut Counters,
    ) -> f32 {
        if self
            .world
            .surface_blocks(&shadow.surface, shadow.surface_t_max)
        {
            return 0.0;
        }
        self.world.medium_transmittance(
            self.settings.method.blend(),
            self.settings.shadow_estimator,
            &shadow.medium,
            shadow.medium_t_max,
            rng,
            counters,
        )
    }

    /// A Woodcock sample: the colour `c_m · S` of the first real collision before the
    /// nearest surface; else the shaded surface; else the background.
    fn tracked(
        &self,
        tracker: Tracker,
        ray: &Ray,
        rng: &mut Rng,
        counters: &mut Counters,
    ) -> Traced {
        let surface = self.world.nearest_surface(ray, f32::INFINITY);
        let t_s = surface.map_or(f32::INFINITY, |s| s.t);
        let hit = self.world.first_collision(tracker, ray, t_s, rng, counters);
        let visibility = |shadow: &ShadowRay| self.tracked_visibility(shadow, rng, counters);
        match (hit, surface) {
            (Some(h), _) => {
                let c = h.color * self.shader.at_collision(&self.world, &h, ray, visibility);
                ([c.x, c.y, c.z, 1.0], hit, Some(h.t))
            }
            (None, Some(s)) => {
                let c = self.shader.at_surface(&self.world, &s, ray, visibility);
                ([c.x, c.y, c.z, 1.0], None, Some(s.t))
            }
            (None, None) => (
                [self.background.x, self.background.y, self.background.z, 0.0],
                None,
                None,
            ),
        }
    }

    /// Transmittance by a marched shadow ray, 0 when a surface blocks it.
    fn marched_visibility(&self, shadow: &ShadowRay, jitter: f32, counters: &mut Counters) -> f32 {
        if self
            .world
            .surface_blocks(&shadow.surface, shadow.surface_t_max)
        {
            return 0.0;
        }
        march_transmittance(
            &self.world.media,
            &shadow.medium,
            shadow.medium_t_max,
            &self.march,
            jitter,
            counters,
        )
    }

    /// A marched sample up to the nearest surface, composited over that surface (or
    /// the background). With lights, one marched shadow ray per light from the step of
    /// largest weight shades the whole ray (SPEC section 4).
    fn marched(&self, ray: &Ray, rng: &mut Rng, counters: &mut Counters) -> Traced {
        let surface = self.world.nearest_surface(ray, f32::INFINITY);
        let t_s = surface.map_or(f32::INFINITY, |s| s.t);
        let m = march(&self.world.media, ray, t_s, &self.march, rng, counters);
        let jitter = rng.next_f32();
        let peak = m.t_peak.is_finite().then_some(m.t_peak);
        let mut color = m.color;
        if let (false, Some(t)) = (self.shader.is_unlit(), peak) {
            color *= self.shader.at_point(ray.at(t), |shadow| {
                self.marched_visibility(shadow, jitter, counters)
            });
        }
        let (behind, alpha) = match surface {
            Some(sh) => {
                let c = self.shader.at_surface(&self.world, &sh, ray, |shadow| {
                    self.marched_visibility(shadow, jitter, counters)
                });
                (c, 1.0)
            }
            None => (self.background, m.alpha),
        };
        let c = color + (1.0 - m.alpha) * behind;
        let depth = peak.or(surface.map(|s| s.t));
        ([c.x, c.y, c.z, alpha], None, depth)
    }
}
