//! SIMD lanes of 3-vectors (four for the vote kernel, eight for the eigensolver). Lanes never
//! interact, so each lane's result is the same whichever lane it is computed in.

use glam::DVec3;
use wide::{f64x4, f64x8};

/// Lanes of 3-vectors, one SIMD vector per coordinate.
#[derive(Clone, Copy)]
pub(crate) struct Lanes3<F = f64x4> {
    pub x: F,
    pub y: F,
    pub z: F,
}

macro_rules! lanes3_methods {
    ($f:ty) => {
        impl Lanes3<$f> {
            #[inline]
            pub(crate) fn add(self, o: Self) -> Self {
                Lanes3 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
            }
            /// `self + o · s`.
            #[inline]
            pub(crate) fn add_scaled(self, o: Self, s: $f) -> Self {
                self.add(o.scale(s))
            }
            #[inline]
            pub(crate) fn splat(v: DVec3) -> Self {
                Lanes3 { x: <$f>::splat(v.x), y: <$f>::splat(v.y), z: <$f>::splat(v.z) }
            }
            #[inline]
            pub(crate) fn dot(self, o: Self) -> $f {
                self.x * o.x + self.y * o.y + self.z * o.z
            }
            #[inline]
            #[allow(dead_code)] // not every width uses every method
            pub(crate) fn cross(self, o: Self) -> Self {
                Lanes3 {
                    x: self.y * o.z - o.y * self.z,
                    y: self.z * o.x - o.z * self.x,
                    z: self.x * o.y - o.x * self.y,
                }
            }
            #[inline]
            pub(crate) fn scale(self, s: $f) -> Self {
                Lanes3 { x: self.x * s, y: self.y * s, z: self.z * s }
            }
            #[inline]
            pub(crate) fn sub(self, o: Self) -> Self {
                Lanes3 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
            }
            /// Per lane: `if_true` where `mask` is set, else `self`.
            #[inline]
            pub(crate) fn replace_where(self, mask: $f, if_true: Self) -> Self {
                Lanes3 {
                    x: mask.select(if_true.x, self.x),
                    y: mask.select(if_true.y, self.y),
                    z: mask.select(if_true.z, self.z),
                }
            }
            #[inline]
            #[allow(dead_code)]
            pub(crate) fn lane(self, i: usize) -> DVec3 {
                DVec3::new(self.x.to_array()[i], self.y.to_array()[i], self.z.to_array()[i])
            }
        }
    };
}

lanes3_methods!(f64x4);
lanes3_methods!(f64x8);
