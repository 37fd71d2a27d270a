//! Rays and axis-aligned boxes.

use glam::{Affine3A, Vec3};

/// A ray `r(t) = origin + t·dir`. The direction need not be unit length: instances
/// are traced in their own grid space with the world direction mapped but not
/// renormalised, so that `t` means the same distance everywhere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin.
    pub origin: Vec3,
    /// Direction (unit length in world space).
    pub dir: Vec3,
}

impl Ray {
    /// A ray from `origin` along `dir`.
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Self { origin, dir }
    }

    /// The point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}

/// An axis-aligned box `[min, max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: Vec3,
    /// Upper corner.
    pub max: Vec3,
}

impl Aabb {
    /// The box spanned by two corners.
    pub fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }

    /// The empty box (union identity).
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    /// Whether the box contains no point.
    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }

    /// The smallest box holding both.
    pub fn union(&self, other: &Aabb) -> Aabb {
        Aabb::new(self.min.min(other.min), self.max.max(other.max))
    }

    /// The smallest box holding this one and `p`.
    pub fn grow(&self, p: Vec3) -> Aabb {
        Aabb::new(self.min.min(p), self.max.max(p))
    }

    /// The box's eight corners.
    pub fn corners(&self) -> [Vec3; 8] {
        std::array::from_fn(|i| {
            Vec3::new(
                if i & 1 == 0 { self.min.x } else { self.max.x },
                if i & 2 == 0 { self.min.y } else { self.max.y },
                if i & 4 == 0 { self.min.z } else { self.max.z },
            )
        })
    }

    /// The bounds of this box after an affine transform (of its eight corners).
    pub fn transformed(&self, m: &Affine3A) -> Aabb {
        self.corners()
            .iter()
            .fold(Aabb::EMPTY, |b, &c| b.grow(m.transform_point3(c)))
    }

    /// Centre point.
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Edge lengths.
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }

    /// The parameter interval `[t0, t1] ∩ [tmin, tmax]` over which `ray` is inside the
    /// box (slab test), or `None` when they do not overlap. Works for unnormalised
    /// directions and for direction components that are exactly zero.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        let inv = ray.dir.recip();
        let ta = (self.min - ray.origin) * inv;
        let tb = (self.max - ray.origin) * inv;
        // A zero direction component gives ±inf (or NaN when the origin lies on the
        // slab plane); `min`/`max` of glam ignore NaN the way we need: a ray inside a
        // slab is unconstrained by it.
        let lo = ta.min(tb);
        let hi = ta.max(tb);
        let t0 = lo.max_element().max(tmin);
        let t1 = hi.min_element().min(tmax);
        (t0 <= t1).then_some((t0, t1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slab_test_hits_and_misses() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let r = Ray::new(Vec3::new(-1.0, 0.5, 0.5), Vec3::X);
        assert_eq!(b.intersect(&r, 0.0, f32::INFINITY), Some((1.0, 2.0)));
        let miss = Ray::new(Vec3::new(-1.0, 1.5, 0.5), Vec3::X);
        assert_eq!(b.intersect(&miss, 0.0, f32::INFINITY), None);
        let inside = Ray::new(Vec3::splat(0.5), Vec3::new(0.0, 0.0, -2.0));
        assert_eq!(b.intersect(&inside, 0.0, f32::INFINITY), Some((0.0, 0.25)));
    }
}
