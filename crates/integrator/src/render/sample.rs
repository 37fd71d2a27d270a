//! One camera sample: a pure function of the scene, the settings, the seed and
//! `(pixel, sample index)`.

use super::{Renderer, SampleResult};
use crate::march::{march, march_transmittance};
use crate::settings::Technique;
use crate::shade::ShadowRay;
use crate::trackers::{Hit, Tracker, one_dda_packet};
use crate::tracking::Counters;
use glam::Vec3;
use mdwt_accel::SurfaceHit;
use mdwt_accel::dda::packet::LANES;
use mdwt_core::{Ray, Rng};

/// RGBA, the first real collision (trackers), the depth of the sample.
type Traced = ([f32; 4], Option<Hit>, Option<f32>);

impl Renderer {
    /// Traces sample `s` of pixel `(px, py)`, adding its work to `counters`.
    #[inline]
    pub(super) fn sample(&self, px: u32, py: u32, s: u32, counters: &mut Counters) -> SampleResult {
        let before = counters.density_samples;
        let (mut rng, ray) = self.camera_sample(px, py, s);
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

    /// The random numbers of sample `s` of pixel `(px, py)`, the jitter drawn, and its
    /// camera ray: where every sample starts.
    #[inline(always)]
    fn camera_sample(&self, px: u32, py: u32, s: u32) -> (Rng, Ray) {
        let pixel = py as u64 * self.settings.width as u64 + px as u64;
        let mut rng = Rng::for_sample(self.settings.seed, pixel, s as u64);
        let (jx, jy) = if self.settings.jitter {
            (rng.next_f32(), rng.next_f32())
        } else {
            (0.5, 0.5)
        };
        let ray = self.rays.ray(px as f32 + jx, py as f32 + jy);
        (rng, ray)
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
        self.shade_tracked(hit, surface, ray, rng, counters)
    }

    /// Whether [`sample_packet`](Self::sample_packet) can trace this renderer's
    /// samples: method #2 (`1dda`) of one instance of at most 4 channels, no surfaces.
    pub(super) fn packets_apply(&self) -> bool {
        matches!(
            self.settings.method.technique(),
            Technique::Track(Tracker::OneDda)
        ) && self.world.meshes.is_empty()
            && matches!(self.world.media.as_slice(), [m] if (1..=4).contains(&m.num_channels()))
    }

    /// Sample `s` of pixel `(px, py)` for each lane `[px, py, s]` of `lanes` (a
    /// pixel's samples, or those of neighbouring pixels) into `out`, each exactly what
    /// [`sample`](Self::sample) returns for it (`density_samples` aside: 0, the
    /// counters take them), their camera rays tracked together (see
    /// [`one_dda_packet`]). Only where [`packets_apply`](Self::packets_apply).
    pub(super) fn sample_packet(
        &self,
        lanes: &[[u32; 3]; LANES],
        out: &mut [SampleResult; LANES],
        counters: &mut Counters,
    ) {
        match self.world.media[0].num_channels() {
            1 => self.packet_n::<1>(lanes, out, counters),
            2 => self.packet_n::<2>(lanes, out, counters),
            3 => self.packet_n::<3>(lanes, out, counters),
            _ => self.packet_n::<4>(lanes, out, counters),
        }
    }

    fn packet_n<const N: usize>(
        &self,
        lanes: &[[u32; 3]; LANES],
        out: &mut [SampleResult; LANES],
        counters: &mut Counters,
    ) {
        let mut rays = [Ray::new(Vec3::ZERO, Vec3::X); LANES];
        let [px0, py0, _] = lanes[0];
        // A packet of one pixel's samples (the usual case from 8 samples per pixel on)
        // starts its rays from one pixel: with the pixel a constant, the compiler
        // shares its part of the seeding and jitter across the lanes (that loop took
        // 60 % longer with each lane's pixel read from `lanes`).
        let mut rngs: [Rng; LANES] = if lanes.iter().all(|&[px, py, _]| (px, py) == (px0, py0)) {
            std::array::from_fn(|l| {
                let (rng, ray) = self.camera_sample(px0, py0, lanes[l][2]);
                rays[l] = ray;
                rng
            })
        } else {
            std::array::from_fn(|l| {
                let [px, py, s] = lanes[l];
                let (rng, ray) = self.camera_sample(px, py, s);
                rays[l] = ray;
                rng
            })
        };
        // As `World::first_collision` of one instance and no surface.
        let medium = &self.world.media[0];
        let mut walks = [None; LANES];
        for (walk, ray) in walks.iter_mut().zip(&rays) {
            *walk = medium.ray(ray, 0.0, f32::INFINITY);
        }
        let hits = one_dda_packet::<N>(&walks, &mut rngs, counters);
        for l in 0..LANES {
            let (rgba, hit, depth) =
                self.shade_tracked(hits[l], None, &rays[l], &mut rngs[l], counters);
            out[l] = SampleResult {
                rgba,
                hit,
                depth,
                density_samples: 0,
            };
        }
    }

    /// A Woodcock sample's colour from its first real collision `hit` (before the
    /// nearest surface `surface`): `c_m · S` at the collision; else the shaded surface;
    /// else the background.
    #[inline(always)]
    fn shade_tracked(
        &self,
        hit: Option<Hit>,
        surface: Option<SurfaceHit>,
        ray: &Ray,
        rng: &mut Rng,
        counters: &mut Counters,
    ) -> Traced {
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
