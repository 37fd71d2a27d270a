//! The reference solution: fine-step `f64` quadrature of the rendering equation of
//! SPEC section 4 (no surfaces, no lights: `S = 1`, `L_end` = background).
//!
//! Nothing here goes through `mdwt-core`'s sampling or [`mdwt_core::BakedTf`]: the
//! field is trilinear interpolation written out again from SPEC section 1 over
//! [`Channel::voxel`], and transfer functions are read through
//! [`TransferFunction::opacity_at`] / [`color_at`](TransferFunction::color_at), their
//! exact piecewise-linear definitions. Only ray *generation* is shared with the
//! renderer ([`Camera::rays`]), because these tests check the medium, not the camera.
//!
//! # Quadrature
//!
//! The ray's overlap with each instance's box is found in that instance's local space
//! (the world direction mapped by the inverse affine transform, not renormalised, so
//! `t` is world distance everywhere). Transfer functions give extinction per unit of
//! the instance's local frame (SPEC section 2), so along the unit world direction `ω`
//! an instance's `σ` is multiplied by `|A⁻¹ω|`, the length of the local direction. The box entries and exits split the ray into
//! segments on which the set of instances is constant; each segment is cut into
//! `⌈length · steps_per_unit⌉` equal steps, and on each step `σ` and the emission
//! `σ·c` are taken constant at the midpoint and integrated exactly:
//! `L += T·(1 − e^{−σΔ})·(σc/σ)`, `T *= e^{−σΔ}`. This is second order in the step:
//! halving it divides the error by about 4 on smooth media (see
//! `quadrature_is_second_order` below for a measured case). Discontinuities inside a
//! segment (TF steps, non-finite voxels) cost first order locally.

use glam::{DAffine3, DVec3};
use mdwt_core::{Camera, Channel, Ray, Scene, TransferFunction, Volume};

/// How the (instance, channel) terms of SPEC section 4 combine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Blend {
    /// `σ = Σ σ_m`, emission `σ·c = Σ σ_m c_m` (the physical model).
    #[default]
    Density,
    /// `σ = max σ_m`, colour of the arg-max term (the first one on ties).
    Max,
    /// `σ = max σ_m`, emission `σ·c = Σ σ_m c_m`.
    Mix,
}

/// Render settings of the reference, for [`reference_pixel`] and [`reference_image`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceSettings {
    /// Colour behind the media.
    pub background: [f64; 3],
    /// World units per unit of TF opacity (SPEC section 2).
    pub unit_distance: f64,
    /// Which equation to integrate.
    pub blend: Blend,
    /// Quadrature steps per world unit of ray length.
    pub steps_per_unit: f64,
    /// Pixel-area integration: a stratified grid of `jitter_samples²` sub-pixel
    /// positions at cell centres, the deterministic counterpart of SPEC section 5's
    /// uniform jitter; 0 means the pixel centre only (jitter off).
    pub jitter_samples: u32,
}

impl Default for ReferenceSettings {
    /// Black background, unit distance 1, density blend, 64 steps per unit, no jitter.
    fn default() -> Self {
        Self {
            background: [0.0; 3],
            unit_distance: 1.0,
            blend: Blend::Density,
            steps_per_unit: 64.0,
            jitter_samples: 0,
        }
    }
}

impl ReferenceSettings {
    /// [`reference_ray`] with these settings.
    pub fn ray(&self, scene: &Scene, ray: &Ray) -> [f64; 4] {
        reference_ray(
            scene,
            ray,
            self.background,
            self.unit_distance,
            self.blend,
            self.steps_per_unit,
        )
    }
}

/// The field of `channel` of `volume` at local point `p` (SPEC section 1), in `f64`:
/// trilinear interpolation of the voxel values at continuous index `p / spacing − ½`,
/// clamped to the edge. `None` when a voxel of the 8-voxel stencil (after clamping) is
/// not finite: such a point carries no medium of this channel.
pub fn sample_field(volume: &Volume, channel: usize, p: DVec3) -> Option<f64> {
    field(&volume.channels()[channel], p / volume.spacing().as_dvec3())
}

/// The field at `q = p / spacing` (voxel units).
fn field(ch: &Channel, q: DVec3) -> Option<f64> {
    let dims = ch.dims().to_array();
    let q = q.to_array();
    let mut lo = [0u32; 3];
    let mut hi = [0u32; 3];
    let mut w = [0f64; 3];
    for a in 0..3 {
        let last = dims[a] - 1;
        let u = (q[a] - 0.5).clamp(0.0, last as f64);
        lo[a] = (u.floor() as u32).min(last);
        hi[a] = (lo[a] + 1).min(last);
        w[a] = u - lo[a] as f64;
    }
    let mut f = 0.0;
    for corner in 0..8 {
        let pick = |a: usize| corner >> a & 1 == 1;
        let (mut idx, mut weight) = ([0u32; 3], 1.0);
        for a in 0..3 {
            if pick(a) {
                idx[a] = hi[a];
                weight *= w[a];
            } else {
                idx[a] = lo[a];
                weight *= 1.0 - w[a];
            }
        }
        let v = ch.voxel(idx[0], idx[1], idx[2]);
        // A zero weight does not excuse a non-finite voxel: SPEC says the voxel
        // "contributes" wherever it is in the stencil.
        if !v.is_finite() {
            return None;
        }
        f += weight * v;
    }
    Some(f)
}

/// One (instance, channel) term of the sums.
struct Term<'a> {
    channel: &'a Channel,
    tf: &'a TransferFunction,
    d0: f64,
    d1: f64,
    /// `opacity_scale / unit_distance`.
    k: f64,
}

impl Term<'_> {
    /// `σ_m` and, when it is positive, `c_m` at voxel-unit point `q`.
    fn eval(&self, q: DVec3) -> (f64, [f64; 3]) {
        let Some(f) = field(self.channel, q) else {
            return (0.0, [0.0; 3]);
        };
        let x = TransferFunction::normalise(self.d0, self.d1, f);
        let sigma = self.k * self.tf.opacity_at(x);
        if sigma > 0.0 {
            (sigma, self.tf.color_at(x))
        } else {
            (0.0, [0.0; 3])
        }
    }
}

struct Instance<'a> {
    /// World → local.
    to_local: DAffine3,
    inv_spacing: DVec3,
    /// Upper corner of the local box (the lower one is the origin).
    extent: DVec3,
    terms: Vec<Term<'a>>,
}

/// A scene prepared for evaluation under one unit distance and blend.
struct Medium<'a> {
    instances: Vec<Instance<'a>>,
    blend: Blend,
}

/// An instance along one ray: its local ray and parameter interval.
struct Hit {
    instance: usize,
    origin: DVec3,
    dir: DVec3,
    t0: f64,
    t1: f64,
}

impl<'a> Medium<'a> {
    fn new(scene: &'a Scene, unit_distance: f64, blend: Blend) -> Self {
        assert!(
            unit_distance > 0.0 && unit_distance.is_finite(),
            "unit_distance must be positive, got {unit_distance}"
        );
        let instances = scene
            .instances
            .iter()
            .map(|inst| {
                let vol = &inst.volume;
                // The instance's own unit distance, where it sets one, stands in for
                // the caller's (tests set one or the other, as the renderer's
                // settings/scene values override the instances').
                let unit_distance = inst.unit_distance.map_or(unit_distance, f64::from);
                assert_eq!(
                    vol.num_channels(),
                    inst.transfer_functions.len(),
                    "an instance needs one transfer function per channel"
                );
                let terms = vol
                    .channels()
                    .iter()
                    .zip(&inst.transfer_functions)
                    .map(|(channel, tf)| {
                        let (d0, d1) = tf.resolved_domain(channel.range());
                        Term {
                            channel,
                            tf,
                            d0,
                            d1,
                            k: tf.opacity_scale as f64 / unit_distance,
                        }
                    })
                    .collect();
                let m = inst.transform.to_cols_array().map(|v| v as f64);
                Instance {
                    to_local: DAffine3::from_cols_array(&m).inverse(),
                    inv_spacing: vol.spacing().as_dvec3().recip(),
                    extent: vol.bounds().max.as_dvec3(),
                    terms,
                }
            })
            .collect();
        Self { instances, blend }
    }

    /// `(σ, σ·c)` at a point given in the local space of instance `i`, with `σ` per
    /// local unit times `scale` (the local length per world length along the ray).
    fn accumulate(&self, i: usize, local: DVec3, scale: f64, acc: &mut Acc) {
        let inst = &self.instances[i];
        let q = local * inst.inv_spacing;
        for term in &inst.terms {
            let (s, c) = term.eval(q);
            let s = s * scale;
            if s <= 0.0 {
                continue;
            }
            match self.blend {
                Blend::Density => {
                    acc.sigma += s;
                    add_scaled(&mut acc.emission, s, c);
                }
                Blend::Max => {
                    // Strictly greater: on a tie the earlier term keeps its colour.
                    if s > acc.sigma {
                        acc.sigma = s;
                        acc.emission = c.map(|v| v * s);
                    }
                }
                Blend::Mix => {
                    acc.sigma = acc.sigma.max(s);
                    add_scaled(&mut acc.emission, s, c);
                }
            }
        }
    }

    /// The instances `ray` (world, `dir` of any non-zero length) passes through within
    /// `[0, t_max]`, with `t` in world units along the normalised direction.
    fn hits(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Vec<Hit> {
        self.instances
            .iter()
            .enumerate()
            .filter_map(|(instance, inst)| {
                let o = inst.to_local.transform_point3(origin);
                let d = inst.to_local.transform_vector3(dir);
                let (t0, t1) = slab(o, d, inst.extent, t_max)?;
                Some(Hit {
                    instance,
                    origin: o,
                    dir: d,
                    t0,
                    t1,
                })
            })
            .collect()
    }

    /// Integrates along a whole world ray: returns the emitted radiance and the
    /// transmittance `T(0, ∞)`.
    fn integrate(&self, ray: &Ray, steps_per_unit: f64) -> ([f64; 3], f64) {
        assert!(
            steps_per_unit > 0.0 && steps_per_unit.is_finite(),
            "steps_per_unit must be positive, got {steps_per_unit}"
        );
        let origin = ray.origin.as_dvec3();
        let dir = ray.dir.as_dvec3();
        let len = dir.length();
        assert!(
            len > 0.0 && len.is_finite(),
            "ray direction {:?} is degenerate",
            ray.dir
        );
        let hits = self.hits(origin, dir / len, f64::INFINITY);
        let mut breaks: Vec<f64> = hits.iter().flat_map(|h| [h.t0, h.t1]).collect();
        breaks.sort_by(f64::total_cmp);
        breaks.dedup();
        let (mut radiance, mut transmittance) = ([0.0; 3], 1.0f64);
        let mut active = Vec::with_capacity(hits.len());
        'segments: for seg in breaks.windows(2) {
            let (a, b) = (seg[0], seg[1]);
            // Every box boundary is a break, so an instance covers a segment entirely
            // or not at all.
            active.clear();
            active.extend(hits.iter().filter(|h| h.t0 <= a && b <= h.t1));
            if active.is_empty() {
                continue;
            }
            let n = ((b - a) * steps_per_unit).ceil().max(1.0) as u64;
            let dt = (b - a) / n as f64;
            for s in 0..n {
                let t = a + (s as f64 + 0.5) * dt;
                let mut acc = Acc::default();
                for h in &active {
                    let scale = h.dir.length();
                    self.accumulate(h.instance, h.origin + t * h.dir, scale, &mut acc);
                }
                if acc.sigma <= 0.0 {
                    continue;
                }
                let tau = acc.sigma * dt;
                // 1 − e^{−τ} without cancellation for thin steps.
                let w = transmittance * -(-tau).exp_m1() / acc.sigma;
                add_scaled(&mut radiance, w, acc.emission);
                transmittance *= (-tau).exp();
                // Past this the rest of the ray cannot change a digit anyone tests.
                if transmittance < 1e-18 {
                    break 'segments;
                }
            }
        }
        (radiance, transmittance)
    }
}

#[derive(Default)]
struct Acc {
    sigma: f64,
    emission: [f64; 3],
}

fn add_scaled(acc: &mut [f64; 3], s: f64, c: [f64; 3]) {
    for (a, v) in acc.iter_mut().zip(c) {
        *a += s * v;
    }
}

/// The parameter interval of `o + t·d` inside `[0, extent]`, clipped to `[0, t_max]`;
/// `None` when empty or a single point. A zero direction component constrains only
/// through the origin's position in that slab.
fn slab(o: DVec3, d: DVec3, extent: DVec3, t_max: f64) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (0.0f64, t_max);
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < 0.0 || o[a] > extent[a] {
                return None;
            }
            continue;
        }
        let ta = -o[a] / d[a];
        let tb = (extent[a] - o[a]) / d[a];
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    (t0 < t1).then_some((t0, t1))
}

/// The expected value of a camera ray (SPEC section 4, no surfaces, no lights):
/// `L = ∫ T(0,t) σc(t) dt + T(0,∞)·background` as RGBA with `A = 1 − T(0,∞)`,
/// by the quadrature of the module documentation at `steps_per_unit` steps per world
/// unit. `ray.dir` need not be unit length: it is normalised in `f64`, so `t` is
/// world distance.
pub fn reference_ray(
    scene: &Scene,
    ray: &Ray,
    background: [f64; 3],
    unit_distance: f64,
    blend: Blend,
    steps_per_unit: f64,
) -> [f64; 4] {
    let medium = Medium::new(scene, unit_distance, blend);
    trace(&medium, ray, background, steps_per_unit)
}

fn trace(medium: &Medium, ray: &Ray, background: [f64; 3], steps_per_unit: f64) -> [f64; 4] {
    let (l, t) = medium.integrate(ray, steps_per_unit);
    [
        l[0] + t * background[0],
        l[1] + t * background[1],
        l[2] + t * background[2],
        1.0 - t,
    ]
}

/// `σ` and the emission `σ·c` of `blend` at world point `p` (0 outside every box), per
/// unit of each instance's local frame, for tests of bounds such as majorants.
pub fn medium_at(scene: &Scene, p: DVec3, unit_distance: f64, blend: Blend) -> (f64, [f64; 3]) {
    let medium = Medium::new(scene, unit_distance, blend);
    let mut acc = Acc::default();
    for (i, inst) in medium.instances.iter().enumerate() {
        let q = inst.to_local.transform_point3(p);
        if q.cmpge(DVec3::ZERO).all() && q.cmple(inst.extent).all() {
            medium.accumulate(i, q, 1.0, &mut acc);
        }
    }
    (acc.sigma, acc.emission)
}

/// The image positions (pixel units) that [`reference_pixel`] averages for pixel
/// `(px, py)`: cell centres of a `jitter_samples × jitter_samples` grid over the pixel,
/// or the pixel centre when `jitter_samples` is 0.
pub fn pixel_positions(px: u32, py: u32, jitter_samples: u32) -> Vec<(f32, f32)> {
    if jitter_samples == 0 {
        return vec![(px as f32 + 0.5, py as f32 + 0.5)];
    }
    let n = jitter_samples;
    let cell = |i: u32| (i as f64 + 0.5) / n as f64;
    (0..n)
        .flat_map(|b| (0..n).map(move |a| (a, b)))
        .map(|(a, b)| ((px as f64 + cell(a)) as f32, (py as f64 + cell(b)) as f32))
        .collect()
}

/// The expected value of pixel `(px, py)` of a `width × height` image under
/// `settings` (SPEC section 5): the mean of [`reference_ray`] over
/// [`pixel_positions`], rays from [`Camera::rays`].
pub fn reference_pixel(
    scene: &Scene,
    camera: &Camera,
    width: u32,
    height: u32,
    px: u32,
    py: u32,
    settings: &ReferenceSettings,
) -> [f64; 4] {
    let medium = Medium::new(scene, settings.unit_distance, settings.blend);
    pixel(&medium, camera, width, height, px, py, settings)
}

fn pixel(
    medium: &Medium,
    camera: &Camera,
    width: u32,
    height: u32,
    px: u32,
    py: u32,
    settings: &ReferenceSettings,
) -> [f64; 4] {
    let rays = camera.rays(width, height);
    let positions = pixel_positions(px, py, settings.jitter_samples);
    let mut sum = [0.0; 4];
    for &(x, y) in &positions {
        let v = trace(
            medium,
            &rays.ray(x, y),
            settings.background,
            settings.steps_per_unit,
        );
        for (s, v) in sum.iter_mut().zip(v) {
            *s += v;
        }
    }
    sum.map(|s| s / positions.len() as f64)
}

/// [`reference_pixel`] for every pixel, row-major with row 0 at the top. Rows are
/// spread over the machine's threads; the result does not depend on how.
pub fn reference_image(
    scene: &Scene,
    camera: &Camera,
    width: u32,
    height: u32,
    settings: &ReferenceSettings,
) -> Vec<[f64; 4]> {
    use std::sync::atomic::{AtomicU32, Ordering};
    let medium = Medium::new(scene, settings.unit_distance, settings.blend);
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(height as usize)
        .max(1);
    let next_row = AtomicU32::new(0);
    let mut out = vec![[0.0; 4]; width as usize * height as usize];
    let rows: Vec<(u32, Vec<[f64; 4]>)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let y = next_row.fetch_add(1, Ordering::Relaxed);
                        if y >= height {
                            break done;
                        }
                        let row = (0..width)
                            .map(|x| pixel(&medium, camera, width, height, x, y, settings))
                            .collect();
                        done.push((y, row));
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().expect("reference worker panicked"))
            .collect()
    });
    for (y, row) in rows {
        let start = y as usize * width as usize;
        out[start..start + width as usize].copy_from_slice(&row);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{
        constant_tf, homogeneous_volume, instance, linear_tf, random_volume, scene_with,
    };
    use glam::{Affine3A, Quat, UVec3, Vec3};
    use mdwt_core::VoxelData;
    use std::sync::Arc;

    const RED: [f32; 3] = [1.0, 0.0, 0.0];
    const BLUE: [f32; 3] = [0.0, 0.0, 1.0];

    fn assert_close(what: &str, got: [f64; 4], want: [f64; 4], rel: f64) {
        for k in 0..4 {
            let tol = rel * want[k].abs().max(1e-3);
            assert!(
                (got[k] - want[k]).abs() <= tol,
                "{what}: component {k}: got {got:?}, want {want:?} (rel tol {rel:e})"
            );
        }
    }

    /// `c·(1 − e^{−τ}) + e^{−τ}·bg` with alpha `1 − e^{−τ}`.
    fn slab_value(c: [f64; 3], tau: f64, bg: [f64; 3]) -> [f64; 4] {
        let t = (-tau).exp();
        [
            c[0] * (1.0 - t) + t * bg[0],
            c[1] * (1.0 - t) + t * bg[1],
            c[2] * (1.0 - t) + t * bg[2],
            1.0 - t,
        ]
    }

    fn f32c(c: [f32; 3]) -> [f64; 3] {
        c.map(|v| v as f64)
    }

    #[test]
    fn homogeneous_box_matches_beer_lambert() {
        let vol = homogeneous_volume(UVec3::new(8, 6, 5), Vec3::new(1.0, 0.5, 2.0), 0.5);
        let color = [0.9, 0.5, 0.2];
        let tf = constant_tf(color, 0.3).with_opacity_scale(1.5);
        let scene = scene_with(vol, vec![tf], Affine3A::IDENTITY);
        let sigma = 1.5 * 0.3f32 as f64 / 2.0;
        let bg = [0.1, 0.2, 0.3];
        let cases = [
            // Along x through the box: 8 units.
            (Vec3::new(-3.0, 1.3, 4.1), Vec3::X, 8.0),
            // Down through z: 10 units.
            (Vec3::new(2.2, 2.9, 15.0), Vec3::NEG_Z, 10.0),
            // Starting inside: only t ≥ 0 counts.
            (Vec3::new(2.0, 1.0, 1.0), Vec3::X, 6.0),
            // Missing the box.
            (Vec3::new(-3.0, 3.5, 4.1), Vec3::X, 0.0),
        ];
        for (o, d, len) in cases {
            let got = reference_ray(&scene, &Ray::new(o, d), bg, 2.0, Blend::Density, 64.0);
            assert_close(
                "homogeneous",
                got,
                slab_value(f32c(color), sigma * len, bg),
                1e-6,
            );
        }
    }

    fn erf(x: f64) -> f64 {
        // Maclaurin series: plenty for the |x| < 2 used here.
        let (mut term, mut sum, mut n) = (x, x, 0.0);
        while term.abs() > 1e-17 * sum.abs() {
            n += 1.0;
            term *= -x * x / n;
            sum += term / (2.0 * n + 1.0);
        }
        sum * 2.0 / std::f64::consts::PI.sqrt()
    }

    /// A ramp `f = i` along x with opacity and colour ramps: `σ` is linear in `t`,
    /// the colour too, and `L` has a closed form with `erf`. Returns the scene, the
    /// ray, the background and the exact value.
    fn ramp_case() -> (Scene, Ray, [f64; 3], [f64; 4]) {
        const N: u32 = 8;
        let alpha = 0.5f64;
        let values: Vec<f32> = (0..N).map(|i| i as f32).collect();
        let ch = Channel::new("ramp", UVec3::new(N, 1, 1), VoxelData::F32(values.into())).unwrap();
        let vol = Volume::new(UVec3::new(N, 1, 1), Vec3::ONE, vec![Arc::new(ch)]).unwrap();
        // Default domain [0, N − 1]: x = u, colour (u, 1 − u, ½), α = alpha·u.
        let tf = TransferFunction::new(
            vec![[0.0, 0.0, 1.0, 0.5], [1.0, 1.0, 0.0, 0.5]],
            vec![[0.0, 0.0], [1.0, alpha as f32]],
        );
        let scene = scene_with(vol, vec![tf], Affine3A::IDENTITY);
        let ray = Ray::new(Vec3::new(-2.0, 0.5, 0.5), Vec3::X);
        let bg = [0.2, 0.4, 0.6];
        // On [½, N − ½] the field is u·(N − 1) with τ(u) = k u², k = α(N − 1)/2; on
        // [N − ½, N] it is clamped to the last voxel: σ = α, colour (1, 0, ½).
        let k = alpha * (N - 1) as f64 / 2.0;
        let tau = k + alpha / 2.0;
        let sk = k.sqrt();
        let ramp_r = std::f64::consts::PI.sqrt() * erf(sk) / (2.0 * sk) - (-k).exp();
        let r = ramp_r + (-k).exp() * (1.0 - (-alpha / 2.0).exp());
        let w = 1.0 - (-tau).exp();
        let t = (-tau).exp();
        let exact = [r + t * bg[0], w - r + t * bg[1], 0.5 * w + t * bg[2], w];
        (scene, ray, bg, exact)
    }

    #[test]
    fn linear_ramp_matches_its_closed_form() {
        let (scene, ray, bg, exact) = ramp_case();
        let got = reference_ray(&scene, &ray, bg, 1.0, Blend::Density, 256.0);
        assert_close("ramp", got, exact, 1e-6);
    }

    /// Step halving on the closed-form ramp: the error falls by about 4 per halving.
    #[test]
    fn quadrature_is_second_order() {
        let (scene, ray, bg, exact) = ramp_case();
        let err = |spu: f64| {
            let got = reference_ray(&scene, &ray, bg, 1.0, Blend::Density, spu);
            (0..4)
                .map(|k| (got[k] - exact[k]).abs())
                .fold(0.0, f64::max)
        };
        let errors: Vec<f64> = [16.0, 32.0, 64.0, 128.0].map(err).to_vec();
        let shown: Vec<String> = errors.iter().map(|e| format!("{e:.3e}")).collect();
        eprintln!("ramp quadrature max error at 16/32/64/128 steps per unit: {shown:?}");
        for pair in errors.windows(2) {
            let ratio = pair[0] / pair[1];
            assert!(
                (3.5..4.5).contains(&ratio),
                "halving ratio {ratio} in {errors:?}"
            );
        }
        assert!(errors[2] < 1e-5, "{errors:?}");
    }

    /// Self-convergence on a random volume and an oblique ray. The field has kinks at
    /// every voxel-centre plane, where the step that straddles one errs by an amount
    /// that depends on where in the step the kink falls, so single halvings are
    /// erratic (measured ratios 1.8 to 9.6); over six halvings the trend is second
    /// order (the differences fall by about 1600, where first order would give 64).
    #[test]
    fn quadrature_converges_on_random_media() {
        let vol = random_volume(UVec3::new(12, 10, 8), 2, 11);
        let tfs = vec![
            linear_tf([1.0, 0.5, 0.0], 0.6),
            linear_tf([0.0, 0.4, 1.0], 0.9),
        ];
        let scene = scene_with(vol, tfs, Affine3A::IDENTITY);
        let ray = Ray::new(
            Vec3::new(-1.0, -0.5, -2.0),
            Vec3::new(1.0, 0.8, 0.7).normalize(),
        );
        let at = |spu| reference_ray(&scene, &ray, [0.1; 3], 1.0, Blend::Density, spu);
        let halving = |spu: f64| {
            let (a, b) = (at(spu), at(2.0 * spu));
            (0..4).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max)
        };
        let (coarse, mid, fine) = (halving(8.0), halving(64.0), halving(256.0));
        eprintln!(
            "random media step-halving differences 8→16 {coarse:.3e}, 64→128 {mid:.3e}, \
             256→512 {fine:.3e}"
        );
        assert!(at(8.0)[3] > 0.3, "the ray should see real medium");
        assert!(
            mid < 1e-6 && coarse / fine > 300.0,
            "{coarse:e} {mid:e} {fine:e}"
        );
    }

    #[test]
    fn two_density_channels_equal_one_with_summed_sigma() {
        let vol = random_volume(UVec3::new(12, 10, 8), 1, 7);
        let ch = vol.channels()[0].clone();
        let two = Volume::new(vol.dims(), vol.spacing(), vec![ch.clone(), ch]).unwrap();
        let (c1, c2, a1, a2) = ([0.9f32, 0.1, 0.3], [0.2f32, 0.7, 1.0], 0.3f32, 0.5f32);
        let mixed = std::array::from_fn(|k| (a1 * c1[k] + a2 * c2[k]) / (a1 + a2));
        let scene2 = scene_with(
            two,
            vec![linear_tf(c1, a1), linear_tf(c2, a2)],
            Affine3A::IDENTITY,
        );
        let scene1 = scene_with(
            vol.clone(),
            vec![linear_tf(mixed, a1 + a2)],
            Affine3A::IDENTITY,
        );
        // The same pair as two overlapping instances of one channel each.
        let v = Arc::new(vol);
        let overlapping = Scene {
            instances: vec![
                instance(v.clone(), vec![linear_tf(c1, a1)], Affine3A::IDENTITY),
                instance(v, vec![linear_tf(c2, a2)], Affine3A::IDENTITY),
            ],
            ..Default::default()
        };
        let s = ReferenceSettings {
            background: [0.3, 0.2, 0.1],
            steps_per_unit: 16.0,
            ..ReferenceSettings::default()
        };
        for (o, d) in [
            (Vec3::new(-1.0, 5.0, 4.0), Vec3::new(1.0, 0.1, -0.05)),
            (Vec3::new(6.0, -3.0, 12.0), Vec3::new(0.2, 0.5, -1.0)),
            (Vec3::new(13.0, 11.0, 9.0), Vec3::new(-1.0, -0.8, -0.6)),
        ] {
            let ray = Ray::new(o, d.normalize());
            let two = s.ray(&scene2, &ray);
            assert!(two[3] > 0.2, "the ray should see real medium: {two:?}");
            assert_close("summed", two, s.ray(&scene1, &ray), 1e-6);
            assert_close("overlapping", two, s.ray(&overlapping, &ray), 1e-12);
        }
    }

    /// Instance A (red, σ = 0.2) on `[0, 4]`, instance B (blue, σ = 0.5) on `[2, 6]`
    /// along the ray: piecewise constant, so each blend has a short closed form.
    #[test]
    fn max_and_mix_blends_on_overlapping_slabs() {
        let overlap_scene = |sa: f32, sb: f32| {
            let v = Arc::new(homogeneous_volume(UVec3::new(4, 2, 2), Vec3::ONE, 1.0));
            Scene {
                instances: vec![
                    instance(v.clone(), vec![constant_tf(RED, sa)], Affine3A::IDENTITY),
                    instance(
                        v,
                        vec![constant_tf(BLUE, sb)],
                        Affine3A::from_translation(Vec3::new(2.0, 0.0, 0.0)),
                    ),
                ],
                ..Default::default()
            }
        };
        let bg = [0.1, 0.2, 0.3];
        let ray = Ray::new(Vec3::new(-1.0, 1.0, 1.0), Vec3::X);
        let e = |x: f64| (-x).exp();
        let (sa, sb) = (0.2f32 as f64, 0.5f32 as f64);
        let (red, blue) = (f32c(RED), f32c(BLUE));
        // Sums of (colour, weight) pieces, plus the background.
        let compose = |pieces: &[([f64; 3], f64)], t_end: f64| {
            let mut l = [0.0, 0.0, 0.0, 1.0 - t_end];
            for (c, w) in pieces {
                for k in 0..3 {
                    l[k] += c[k] * w;
                }
            }
            for k in 0..3 {
                l[k] += t_end * bg[k];
            }
            l
        };
        let scene = overlap_scene(0.2, 0.5);
        let first = (red, 1.0 - e(2.0 * sa));
        let max = compose(
            &[first, (blue, e(2.0 * sa) * (1.0 - e(4.0 * sb)))],
            e(2.0 * sa + 4.0 * sb),
        );
        let mix_c = [sa / sb, 0.0, 1.0];
        let mix = compose(
            &[
                first,
                (mix_c, e(2.0 * sa) * (1.0 - e(2.0 * sb))),
                (blue, e(2.0 * sa + 2.0 * sb) * (1.0 - e(2.0 * sb))),
            ],
            e(2.0 * sa + 4.0 * sb),
        );
        let dens_c = [sa / (sa + sb), 0.0, sb / (sa + sb)];
        let density = compose(
            &[
                first,
                (dens_c, e(2.0 * sa) * (1.0 - e(2.0 * (sa + sb)))),
                (blue, e(4.0 * sa + 2.0 * sb) * (1.0 - e(2.0 * sb))),
            ],
            e(4.0 * sa + 4.0 * sb),
        );
        for (blend, want) in [
            (Blend::Max, max),
            (Blend::Mix, mix),
            (Blend::Density, density),
        ] {
            let got = reference_ray(&scene, &ray, bg, 1.0, blend, 8.0);
            assert_close(&format!("{blend:?}"), got, want, 1e-9);
        }

        // A tie: the first term's colour wins the max blend, the mix sums both.
        let tie = overlap_scene(0.3, 0.3);
        let s = 0.3f32 as f64;
        let want = compose(
            &[
                (red, 1.0 - e(4.0 * s)),
                (blue, e(4.0 * s) * (1.0 - e(2.0 * s))),
            ],
            e(6.0 * s),
        );
        assert_close(
            "tie",
            reference_ray(&tie, &ray, bg, 1.0, Blend::Max, 8.0),
            want,
            1e-9,
        );
        let want = compose(
            &[
                (red, 1.0 - e(2.0 * s)),
                ([1.0, 0.0, 1.0], e(2.0 * s) * (1.0 - e(2.0 * s))),
                (blue, e(4.0 * s) * (1.0 - e(2.0 * s))),
            ],
            e(6.0 * s),
        );
        assert_close(
            "tie mix",
            reference_ray(&tie, &ray, bg, 1.0, Blend::Mix, 8.0),
            want,
            1e-9,
        );

        // Ties between channels of one instance: channel order decides.
        let v = homogeneous_volume(UVec3::new(4, 2, 2), Vec3::ONE, 1.0);
        let ch = v.channels()[0].clone();
        let two = Volume::new(v.dims(), v.spacing(), vec![ch.clone(), ch]).unwrap();
        let tfs = vec![constant_tf(BLUE, 0.3), constant_tf(RED, 0.3)];
        let scene = scene_with(two, tfs, Affine3A::IDENTITY);
        let want = slab_value(blue, 4.0 * s, bg);
        assert_close(
            "channel tie",
            reference_ray(&scene, &ray, bg, 1.0, Blend::Max, 8.0),
            want,
            1e-9,
        );
    }

    fn transform() -> (Affine3A, f32) {
        let s = 2.5;
        let m = Affine3A::from_scale_rotation_translation(
            Vec3::splat(s),
            Quat::from_axis_angle(Vec3::new(1.0, 2.0, -0.5).normalize(), 0.9),
            Vec3::new(3.0, -7.0, 1.5),
        );
        (m, s)
    }

    #[test]
    fn transformed_instance_matches_the_local_ray_with_extinction_per_local_unit() {
        let vol = random_volume(UVec3::new(10, 8, 6), 2, 3);
        let tfs = vec![
            linear_tf([1.0, 0.5, 0.0], 0.6),
            linear_tf([0.0, 0.4, 1.0], 0.9),
        ];
        let (m, s) = transform();
        let local = scene_with(vol.clone(), tfs.clone(), Affine3A::IDENTITY);
        let world = scene_with(vol, tfs, m);
        let bg = [0.3, 0.3, 0.3];
        for (o, d) in [
            (Vec3::new(-1.0, 4.0, 3.0), Vec3::new(1.0, 0.1, 0.05)),
            (Vec3::new(5.0, -2.0, 8.0), Vec3::new(0.1, 0.4, -0.7)),
        ] {
            let d = d.normalize();
            let ray_l = Ray::new(o, d);
            let ray_w = Ray::new(m.transform_point3(o), m.transform_vector3(d).normalize());
            // The world path is s times longer but extinction is per local unit (SPEC
            // section 2), so the optical depth is the local ray's. Matching step counts
            // keep the quadrature grids identical, so only f32 transform rounding
            // differs.
            let want = reference_ray(&local, &ray_l, bg, 1.0, Blend::Density, 32.0 * s as f64);
            let got = reference_ray(&world, &ray_w, bg, 1.0, Blend::Density, 32.0);
            assert!(want[3] > 0.3, "{want:?}");
            assert_close("transformed", got, want, 1e-5);
        }

        // Homogeneous, with a non-uniform scale: a ray along the image of the local x
        // axis crosses 8 local units (stretched by 2 in the world), so τ = σ · 8.
        let vol = homogeneous_volume(UVec3::new(8, 4, 4), Vec3::ONE, 1.0);
        let m = Affine3A::from_scale_rotation_translation(
            Vec3::new(2.0, 0.5, 3.0),
            Quat::from_rotation_z(0.7) * Quat::from_rotation_x(-0.3),
            Vec3::new(-4.0, 1.0, 2.0),
        );
        let scene = scene_with(vol, vec![constant_tf([0.5, 0.6, 0.7], 0.1)], m);
        let o = m.transform_point3(Vec3::new(-1.0, 2.2, 1.7));
        let d = m.transform_vector3(Vec3::X).normalize();
        let got = reference_ray(&scene, &Ray::new(o, d), bg, 1.0, Blend::Density, 16.0);
        let want = slab_value(
            [0.5f32, 0.6, 0.7].map(|v| v as f64),
            0.1f32 as f64 * 8.0,
            bg,
        );
        assert_close("stretched", got, want, 1e-6);

        // Uniform scale s: τ = σ · L, L = 4 local units, whatever s.
        let (m, s) = transform();
        let vol = homogeneous_volume(UVec3::new(8, 4, 4), Vec3::ONE, 1.0);
        let scene = scene_with(vol, vec![constant_tf([1.0; 3], 0.1)], m);
        let o = m.transform_point3(Vec3::new(2.0, -1.0, 1.5));
        let d = m.transform_vector3(Vec3::Y).normalize();
        let got = reference_ray(&scene, &Ray::new(o, d), [0.0; 3], 1.0, Blend::Density, 16.0);
        assert!((s - 1.0).abs() > 0.1, "the fixture scales");
        let want = slab_value([1.0; 3], 0.1f32 as f64 * 4.0, [0.0; 3]);
        assert_close("scaled", got, want, 1e-6);
    }

    #[test]
    fn non_finite_voxels_remove_their_stencil() {
        // Voxel 2 of 4 is NaN: its stencil covers continuous index u ∈ [1, 3), i.e.
        // x ∈ [1.5, 3.5); medium remains on [0, 1.5) and [3.5, 4].
        let values = vec![0.2f32, 0.4, f32::NAN, 0.8];
        let ch = Channel::new("nan", UVec3::new(4, 1, 1), VoxelData::F32(values.into())).unwrap();
        let vol = Volume::new(UVec3::new(4, 1, 1), Vec3::ONE, vec![Arc::new(ch)]).unwrap();
        let scene = scene_with(
            vol.clone(),
            vec![constant_tf([1.0; 3], 0.5)],
            Affine3A::IDENTITY,
        );
        let ray = Ray::new(Vec3::new(-1.0, 0.5, 0.5), Vec3::X);
        let got = reference_ray(&scene, &ray, [0.0; 3], 1.0, Blend::Density, 64.0);
        assert_close(
            "nan",
            got,
            slab_value([1.0; 3], 0.5f32 as f64 * 2.0, [0.0; 3]),
            1e-9,
        );
        let f = sample_field(&vol, 0, DVec3::new(1.4, 0.5, 0.5)).unwrap();
        assert!(
            (f - (0.1 * 0.2f32 as f64 + 0.9 * 0.4f32 as f64)).abs() < 1e-12,
            "{f}"
        );
        assert_eq!(sample_field(&vol, 0, DVec3::new(1.5, 0.5, 0.5)), None);
        assert!(sample_field(&vol, 0, DVec3::new(3.6, 0.5, 0.5)).is_some());
    }

    /// The two implementations of SPEC section 1 agree (up to `f32` rounding), NaN
    /// stencils included.
    #[test]
    fn sampling_agrees_with_mdwt_core() {
        let mut vol = random_volume(UVec3::new(7, 5, 4), 1, 9);
        let mut values = match vol.channels()[0].data() {
            VoxelData::F32(v) => v.to_vec(),
            _ => unreachable!(),
        };
        values[40] = f32::NAN;
        let ch = Channel::new("x", vol.dims(), VoxelData::F32(values.into())).unwrap();
        vol = Volume::new(vol.dims(), Vec3::new(0.5, 1.0, 2.0), vec![Arc::new(ch)]).unwrap();
        let mut rng = mdwt_core::Rng::new(1, 2);
        let ext = vol.bounds().max;
        for _ in 0..2000 {
            let p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * ext;
            let core = vol.sample(0, p);
            match sample_field(&vol, 0, p.as_dvec3()) {
                Some(f) => assert!((core as f64 - f).abs() < 1e-5, "{p}: {core} vs {f}"),
                None => assert!(!core.is_finite(), "{p}: {core} should be non-finite"),
            }
        }
    }

    #[test]
    fn pixels_and_images_average_the_stratified_rays() {
        let vol = random_volume(UVec3::new(8, 8, 8), 1, 5);
        let scene = scene_with(
            vol,
            vec![linear_tf([0.8, 0.6, 0.2], 0.7)],
            Affine3A::IDENTITY,
        );
        let cam = Camera::frame(&scene.bounds(), 5.0 / 4.0);
        let s = ReferenceSettings {
            background: [0.05, 0.1, 0.2],
            steps_per_unit: 8.0,
            jitter_samples: 2,
            ..ReferenceSettings::default()
        };
        let image = reference_image(&scene, &cam, 5, 4, &s);
        assert_eq!(image.len(), 20);
        for y in 0..4 {
            for x in 0..5 {
                assert_eq!(
                    image[(y * 5 + x) as usize],
                    reference_pixel(&scene, &cam, 5, 4, x, y, &s)
                );
            }
        }
        let rays = cam.rays(5, 4);
        let centre = ReferenceSettings {
            jitter_samples: 0,
            ..s
        };
        let mean: Vec<f64> = (0..4)
            .map(|k| {
                pixel_positions(2, 1, 2)
                    .iter()
                    .map(|&(x, y)| s.ray(&scene, &rays.ray(x, y))[k])
                    .sum::<f64>()
                    / 4.0
            })
            .collect();
        assert_eq!(image[7].to_vec(), mean);
        assert_eq!(
            reference_pixel(&scene, &cam, 5, 4, 2, 1, &centre),
            s.ray(&scene, &rays.ray(2.5, 1.5))
        );
        assert_eq!(
            pixel_positions(3, 4, 2),
            vec![(3.25, 4.25), (3.75, 4.25), (3.25, 4.75), (3.75, 4.75)]
        );
        // A camera looking away sees only the background.
        let away = Camera::look_at(
            Vec3::new(0.0, 0.0, -5.0),
            Vec3::new(0.0, 0.0, -10.0),
            Vec3::Y,
            30.0,
        );
        assert_eq!(
            reference_pixel(&scene, &away, 5, 4, 0, 0, &s),
            [0.05, 0.1, 0.2, 0.0]
        );
    }

    #[test]
    fn point_queries_give_sigma_and_emission() {
        let vol = homogeneous_volume(UVec3::new(4, 4, 4), Vec3::ONE, 1.0);
        let scene = scene_with(
            vol,
            vec![constant_tf([0.5, 0.25, 1.0], 0.4)],
            Affine3A::IDENTITY,
        );
        let s = 0.4f32 as f64;
        let (sigma, e) = medium_at(&scene, DVec3::new(1.0, 1.0, 1.0), 2.0, Blend::Density);
        assert!((sigma - s / 2.0).abs() < 1e-12);
        assert!((e[1] - sigma * 0.25).abs() < 1e-12);
        assert_eq!(
            medium_at(&scene, DVec3::new(5.0, 1.0, 1.0), 1.0, Blend::Density).0,
            0.0
        );
    }
}
