//! Transfer functions (SPEC section 2): control points as users write them, and the
//! baked lookup tables the trackers evaluate.

use crate::volume::ValueRange;
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// A transfer function as written by a user: piecewise-linear colour and opacity over
/// the normalised coordinate `x ∈ [0, 1]` of a data-unit domain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransferFunction {
    /// Optional label (ignored by rendering).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Data-unit domain `[d0, d1]`; `None` means the channel's finite min and max.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub domain: Option<[f64; 2]>,
    /// Multiplies the opacity (≥ 0).
    #[serde(default = "one")]
    pub opacity_scale: f32,
    /// Colour control points `[x, r, g, b]`, sorted by `x`.
    pub color: Vec<[f32; 4]>,
    /// Opacity control points `[x, a]`, sorted by `x`.
    pub opacity: Vec<[f32; 2]>,
    /// Blinn–Phong parameters for gradient shading; `None` uses [`Shading::default`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shading: Option<Shading>,
}

fn one() -> f32 {
    1.0
}

/// Per-channel Blinn–Phong material for gradient shading (`--gradient-shading`):
/// `g = diffuse·max(0, n·l) + specular·max(0, n·h)^shininess` on the normal `−∇α`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shading {
    /// Diffuse weight.
    #[serde(default = "default_diffuse")]
    pub diffuse: f32,
    /// Specular weight.
    #[serde(default = "default_specular")]
    pub specular: f32,
    /// Specular exponent.
    #[serde(default = "default_shininess")]
    pub shininess: f32,
}

fn default_diffuse() -> f32 {
    0.8
}
fn default_specular() -> f32 {
    0.2
}
fn default_shininess() -> f32 {
    20.0
}

impl Default for Shading {
    /// Mostly diffuse with a soft highlight, as OSPRay's default volume material.
    fn default() -> Self {
        Self {
            diffuse: default_diffuse(),
            specular: default_specular(),
            shininess: default_shininess(),
        }
    }
}

/// What is wrong with a transfer function.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfError {
    /// A control-point list is empty.
    #[error("the {0} list has no control points")]
    Empty(&'static str),
    /// A number is NaN or infinite.
    #[error("{0} must be finite")]
    NotFinite(&'static str),
    /// A value lies outside `[0, 1]`.
    #[error("{what} {value} of control point {index} is outside [0, 1]")]
    OutOfUnit {
        /// Which list and field.
        what: &'static str,
        /// The index of the control point.
        index: usize,
        /// The offending value.
        value: f32,
    },
    /// Control points are not sorted by `x`.
    #[error("{0} control points are not sorted by x (point {1} comes before a smaller x)")]
    Unsorted(&'static str, usize),
    /// `d0 ≥ d1`.
    #[error("domain [{0}, {1}] must have d0 < d1")]
    BadDomain(f64, f64),
    /// Negative shading parameters.
    #[error("shading diffuse, specular and shininess must be ≥ 0")]
    BadShading,
    /// Negative opacity scale.
    #[error("opacity_scale {0} must be ≥ 0")]
    BadScale(f32),
}

impl TransferFunction {
    /// A TF with the given colour and opacity points, no domain and scale 1.
    pub fn new(color: Vec<[f32; 4]>, opacity: Vec<[f32; 2]>) -> Self {
        Self {
            name: None,
            domain: None,
            opacity_scale: 1.0,
            color,
            opacity,
            shading: None,
        }
    }

    /// Sets the domain (builder style).
    pub fn with_domain(mut self, d0: f64, d1: f64) -> Self {
        self.domain = Some([d0, d1]);
        self
    }

    /// Sets the opacity scale (builder style).
    pub fn with_opacity_scale(mut self, s: f32) -> Self {
        self.opacity_scale = s;
        self
    }

    /// Checks every rule of SPEC section 2.
    pub fn validate(&self) -> Result<(), TfError> {
        if let Some([d0, d1]) = self.domain {
            if !d0.is_finite() || !d1.is_finite() {
                return Err(TfError::NotFinite("domain"));
            }
            if d0 >= d1 {
                return Err(TfError::BadDomain(d0, d1));
            }
        }
        if !self.opacity_scale.is_finite() {
            return Err(TfError::NotFinite("opacity_scale"));
        }
        if self.opacity_scale < 0.0 {
            return Err(TfError::BadScale(self.opacity_scale));
        }
        if let Some(s) = &self.shading {
            let v = [s.diffuse, s.specular, s.shininess];
            if v.iter().any(|x| !x.is_finite()) {
                return Err(TfError::NotFinite("shading"));
            }
            if v.iter().any(|&x| x < 0.0) {
                return Err(TfError::BadShading);
            }
        }
        check_points("color", self.color.iter().map(|p| p.as_slice()))?;
        check_points("opacity", self.opacity.iter().map(|p| p.as_slice()))?;
        Ok(())
    }

    /// The domain actually used for a channel with the given finite value range.
    /// Returns `(d0, d1)`; `d0 == d1` for a constant channel without an explicit domain.
    pub fn resolved_domain(&self, range: Option<ValueRange>) -> (f64, f64) {
        match (self.domain, range) {
            (Some([d0, d1]), _) => (d0, d1),
            (None, Some(r)) => (r.min, r.max),
            (None, None) => (0.0, 1.0),
        }
    }

    /// Colour at normalised `x` (exact piecewise-linear evaluation).
    pub fn color_at(&self, x: f64) -> [f64; 3] {
        let c = eval_points(&self.color, x, |p| [p[1] as f64, p[2] as f64, p[3] as f64]);
        [c[0], c[1], c[2]]
    }

    /// Opacity `α` at normalised `x` (exact, before `opacity_scale`).
    pub fn opacity_at(&self, x: f64) -> f64 {
        eval_points(&self.opacity, x, |p| [p[1] as f64, 0.0, 0.0])[0]
    }

    /// `(f − d0) / (d1 − d0)` clamped to `[0, 1]`, with a constant channel's default
    /// domain mapping `f ≤ d0` to 0 and anything above to 1.
    pub fn normalise(d0: f64, d1: f64, f: f64) -> f64 {
        if d1 > d0 {
            ((f - d0) / (d1 - d0)).clamp(0.0, 1.0)
        } else if f > d0 {
            1.0
        } else {
            0.0
        }
    }
}

fn check_points<'a>(
    what: &'static str,
    points: impl Iterator<Item = &'a [f32]>,
) -> Result<(), TfError> {
    let mut prev = f32::NEG_INFINITY;
    let mut count = 0;
    for (index, p) in points.enumerate() {
        count += 1;
        for (k, &v) in p.iter().enumerate() {
            if !v.is_finite() {
                return Err(TfError::NotFinite(what));
            }
            if !(0.0..=1.0).contains(&v) {
                let field = match (what, k) {
                    (_, 0) => "x",
                    ("color", _) => "colour component",
                    _ => "opacity",
                };
                return Err(TfError::OutOfUnit {
                    what: field,
                    index,
                    value: v,
                });
            }
        }
        if p[0] < prev {
            return Err(TfError::Unsorted(what, index - 1));
        }
        prev = p[0];
    }
    if count == 0 {
        return Err(TfError::Empty(what));
    }
    Ok(())
}

/// Piecewise-linear, right-continuous evaluation of sorted control points, extended
/// constantly past both ends.
fn eval_points<const N: usize, P: AsRef<[f32]>>(
    points: &[P],
    x: f64,
    value: impl Fn(&[f32]) -> [f64; N],
) -> [f64; N] {
    // The last point with p.x ≤ x: with two equal x the later wins (right-continuous).
    let i = points.partition_point(|p| p.as_ref()[0] as f64 <= x);
    if i == 0 {
        return value(points[0].as_ref());
    }
    let a = points[i - 1].as_ref();
    if i == points.len() {
        return value(a);
    }
    let b = points[i].as_ref();
    let (xa, xb) = (a[0] as f64, b[0] as f64);
    let w = (x - xa) / (xb - xa);
    let (va, vb) = (value(a), value(b));
    std::array::from_fn(|k| va[k] + w * (vb[k] - va[k]))
}

/// Intervals of the baked tables: control points at multiples of `1/1024` are
/// reproduced exactly, everything else to within one table step.
pub const TABLE_INTERVALS: usize = 1024;
const TABLE_LEN: usize = TABLE_INTERVALS + 1;

/// A transfer function baked for one channel: extinction `σ` (per world unit, with
/// `opacity_scale` and `unit_distance` applied) and colour in tables of
/// [`TABLE_INTERVALS`]` + 1` entries, linearly interpolated. This is the TF "as
/// evaluated" (SPEC section 4): majorants are bounds of these tables.
#[derive(Clone, Debug)]
pub struct BakedTf {
    d0: f32,
    scale: f32,
    sigma: Box<[f32; TABLE_LEN]>,
    color: Box<[[f32; 3]; TABLE_LEN]>,
    /// `sigma_max[k][i]` = max of `sigma[i .. i + 2^k]` (a sparse table), so that
    /// [`max_sigma`](Self::max_sigma) over any index range is two lookups, whatever
    /// the width of a cell's value range.
    sigma_max: Box<[[f32; TABLE_LEN]; MAX_LEVELS]>,
}

/// Levels of the sparse table: `2^(MAX_LEVELS − 1) ≥ TABLE_LEN`.
const MAX_LEVELS: usize = 12;

impl BakedTf {
    /// Bakes `tf` for a channel whose finite values span `range` (used for the default
    /// domain), with extinction per `unit_distance` world units.
    pub fn new(tf: &TransferFunction, range: Option<ValueRange>, unit_distance: f32) -> Self {
        let (d0, d1) = tf.resolved_domain(range);
        // A constant channel's default domain: a huge finite scale sends f = d0 to 0 and
        // anything above it to 1 after clamping, without a branch in the lookup.
        let scale = if d1 > d0 {
            (1.0 / (d1 - d0)) as f32
        } else {
            f32::MAX
        };
        let scale = if scale.is_finite() { scale } else { f32::MAX };
        let k = (tf.opacity_scale / unit_distance) as f64;
        let mut sigma = Box::new([0.0f32; TABLE_LEN]);
        let mut color = Box::new([[0.0f32; 3]; TABLE_LEN]);
        for i in 0..TABLE_LEN {
            let x = i as f64 / TABLE_INTERVALS as f64;
            sigma[i] = (tf.opacity_at(x) * k) as f32;
            let c = tf.color_at(x);
            color[i] = [c[0] as f32, c[1] as f32, c[2] as f32];
        }
        let mut sigma_max = Box::new([[0.0f32; TABLE_LEN]; MAX_LEVELS]);
        sigma_max[0] = *sigma;
        for k in 1..MAX_LEVELS {
            let half = 1 << (k - 1);
            for i in 0..TABLE_LEN {
                let (a, b) = (
                    sigma_max[k - 1][i],
                    sigma_max[k - 1][(i + half).min(TABLE_LEN - 1)],
                );
                sigma_max[k][i] = a.max(b);
            }
        }
        Self {
            d0: d0 as f32,
            scale,
            sigma,
            color,
            sigma_max,
        }
    }

    /// Table coordinate `u ∈ [0, TABLE_INTERVALS]` of a finite data value.
    #[inline(always)]
    fn table_coord(&self, f: f32) -> f32 {
        ((f - self.d0) * self.scale).clamp(0.0, 1.0) * TABLE_INTERVALS as f32
    }

    #[inline(always)]
    fn lerp_index(&self, f: f32) -> (usize, f32) {
        let u = self.table_coord(f);
        let i = (u as usize).min(TABLE_INTERVALS - 1);
        (i, u - i as f32)
    }

    /// Extinction at data value `f`; 0 for a non-finite value (SPEC section 1).
    #[inline(always)]
    pub fn sigma(&self, f: f32) -> f32 {
        if !f.is_finite() {
            return 0.0;
        }
        let (i, w) = self.lerp_index(f);
        let (a, b) = (self.sigma[i], self.sigma[i + 1]);
        a + w * (b - a)
    }

    /// Colour at data value `f` (black for a non-finite value, which has no medium).
    #[inline(always)]
    pub fn color(&self, f: f32) -> Vec3 {
        if !f.is_finite() {
            return Vec3::ZERO;
        }
        let (i, w) = self.lerp_index(f);
        let a = Vec3::from_array(self.color[i]);
        let b = Vec3::from_array(self.color[i + 1]);
        a + w * (b - a)
    }

    /// An upper bound of [`sigma`](Self::sigma) over every value that trilinear
    /// interpolation of voxel values within `[lo, hi]` can produce, rounding included.
    /// An empty range (`lo > hi`, a cell with no finite voxel) bounds to 0.
    pub fn max_sigma(&self, lo: f32, hi: f32) -> f32 {
        if lo > hi || lo.is_nan() || hi.is_nan() {
            return 0.0;
        }
        // Seven nested lerps can overshoot the stencil's range by a few ulps.
        let pad = 16.0 * f32::EPSILON * lo.abs().max(hi.abs());
        // Floor and ceiling by truncation (no libm call on targets without SSE4.1): the
        // cast saturates negative values and NaN to 0, as `floor() as usize` does.
        let u0 = self.table_coord(lo - pad) as usize;
        let c1 = self.table_coord(hi + pad);
        let t1 = (c1 as usize).min(TABLE_INTERVALS);
        let u1 = (t1 + ((t1 as f32) < c1) as usize).min(TABLE_INTERVALS);
        if u1 < u0 {
            return 0.0;
        }
        // Two overlapping power-of-two windows cover [u0, u1].
        let k = (usize::BITS - 1 - (u1 - u0 + 1).leading_zeros()) as usize;
        let t = &self.sigma_max[k];
        t[u0].max(t[u1 + 1 - (1 << k)]).max(0.0)
    }

    /// The largest extinction anywhere in the table.
    pub fn max_sigma_overall(&self) -> f32 {
        self.sigma.iter().fold(0.0f32, |m, &s| m.max(s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tf() -> TransferFunction {
        TransferFunction::new(
            vec![[0.0, 0.0, 0.0, 1.0], [1.0, 1.0, 0.0, 0.0]],
            vec![[0.0, 0.0], [0.5, 0.0], [0.5, 0.5], [1.0, 1.0]],
        )
    }

    #[test]
    fn steps_are_right_continuous() {
        let t = tf();
        assert_eq!(t.opacity_at(0.25), 0.0);
        assert_eq!(t.opacity_at(0.5), 0.5);
        assert!((t.opacity_at(0.75) - 0.75).abs() < 1e-12);
        assert_eq!(t.opacity_at(-1.0), 0.0);
        assert_eq!(t.opacity_at(2.0), 1.0);
    }

    #[test]
    fn validation_catches_each_rule() {
        let mut t = tf();
        assert!(t.validate().is_ok());
        t.opacity.clear();
        assert_eq!(t.validate(), Err(TfError::Empty("opacity")));
        let mut t = tf();
        t.color[1][2] = 1.5;
        assert!(matches!(t.validate(), Err(TfError::OutOfUnit { .. })));
        let mut t = tf();
        t.opacity.swap(0, 3);
        assert!(matches!(t.validate(), Err(TfError::Unsorted(..))));
        assert!(tf().with_domain(1.0, 1.0).validate().is_err());
        assert!(tf().with_opacity_scale(-1.0).validate().is_err());
    }

    #[test]
    fn baked_table_matches_exact_at_control_points_and_bounds_ranges() {
        let t = tf().with_domain(10.0, 20.0).with_opacity_scale(2.0);
        let b = BakedTf::new(&t, None, 0.5);
        assert!((b.sigma(17.5) - 4.0 * 0.75).abs() < 1e-5);
        assert_eq!(b.sigma(f32::NAN), 0.0);
        assert_eq!(b.sigma(f32::INFINITY), 0.0);
        assert_eq!(b.max_sigma(0.0, 14.0), 0.0);
        assert!(b.max_sigma(14.0, 16.0) >= 4.0 * 0.6);
        assert_eq!(b.max_sigma(3.0, 2.0), 0.0);
        assert!((b.color(20.0) - Vec3::X).length() < 1e-6);
    }

    #[test]
    fn max_sigma_is_the_table_maximum_over_the_range() {
        let t = TransferFunction::new(
            vec![[0.0, 1.0, 1.0, 1.0]],
            vec![
                [0.0, 0.3],
                [0.2, 0.9],
                [0.21, 0.0],
                [0.6, 0.0],
                [0.8, 0.5],
                [1.0, 0.1],
            ],
        );
        let b = BakedTf::new(&t, None, 1.0);
        let mut rng = crate::Rng::new(5, 1);
        for _ in 0..2000 {
            let (x, y) = (rng.next_f32() * 1.2 - 0.1, rng.next_f32() * 1.2 - 0.1);
            let (lo, hi) = (x.min(y), x.max(y));
            let pad = 16.0 * f32::EPSILON * lo.abs().max(hi.abs());
            let u0 = b.table_coord(lo - pad).floor() as usize;
            let u1 = (b.table_coord(hi + pad).ceil() as usize).min(TABLE_INTERVALS);
            let brute = b.sigma[u0..=u1].iter().fold(0.0f32, |m, &s| m.max(s));
            assert_eq!(b.max_sigma(lo, hi), brute, "[{lo}, {hi}]");
        }
    }

    #[test]
    fn constant_channel_default_domain_is_a_step() {
        let t = TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0]], vec![[0.0, 0.1], [1.0, 0.9]]);
        let r = Some(ValueRange { min: 5.0, max: 5.0 });
        let b = BakedTf::new(&t, r, 1.0);
        assert!((b.sigma(5.0) - 0.1).abs() < 1e-6);
        assert!((b.sigma(6.0) - 0.9).abs() < 1e-6);
        assert!((b.sigma(4.0) - 0.1).abs() < 1e-6);
    }
}
