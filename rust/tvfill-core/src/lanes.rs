//! Four SIMD lanes of 3-vectors, for the kernel that decomposes four matrices at a time.
//! Lanes never interact, so each lane's result is the same whichever lane it is computed in.

use glam::DVec3;
use wide::f64x4;

/// Four lanes of 3-vectors.
#[derive(Clone, Copy)]
pub(crate) struct Lanes3 {
    pub x: f64x4,
    pub y: f64x4,
    pub z: f64x4,
}

impl Lanes3 {
    #[inline]
    pub(crate) fn add(self, o: Lanes3) -> Lanes3 {
        Lanes3 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
    /// `self + o · s`.
    #[inline]
    pub(crate) fn add_scaled(self, o: Lanes3, s: f64x4) -> Lanes3 {
        self.add(o.scale(s))
    }
    #[inline]
    pub(crate) fn splat(v: DVec3) -> Lanes3 {
        Lanes3 { x: f64x4::splat(v.x), y: f64x4::splat(v.y), z: f64x4::splat(v.z) }
    }
    #[inline]
    pub(crate) fn dot(self, o: Lanes3) -> f64x4 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline]
    pub(crate) fn cross(self, o: Lanes3) -> Lanes3 {
        Lanes3 {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }
    #[inline]
    pub(crate) fn scale(self, s: f64x4) -> Lanes3 {
        Lanes3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }
    #[inline]
    pub(crate) fn sub(self, o: Lanes3) -> Lanes3 {
        Lanes3 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
    /// Per lane: `if_true` where `mask` is set, else `self`.
    #[inline]
    pub(crate) fn replace_where(self, mask: f64x4, if_true: Lanes3) -> Lanes3 {
        Lanes3 {
            x: mask.select(if_true.x, self.x),
            y: mask.select(if_true.y, self.y),
            z: mask.select(if_true.z, self.z),
        }
    }
    #[inline]
    pub(crate) fn lane(self, i: usize) -> DVec3 {
        DVec3::new(self.x.to_array()[i], self.y.to_array()[i], self.z.to_array()[i])
    }
}
