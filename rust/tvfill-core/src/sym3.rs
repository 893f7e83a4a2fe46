//! Symmetric 3x3 tensors.

use glam::DVec3;

/// A symmetric 3x3 matrix, stored as its upper triangle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sym3 {
    pub xx: f64,
    pub xy: f64,
    pub xz: f64,
    pub yy: f64,
    pub yz: f64,
    pub zz: f64,
}

impl Sym3 {
    pub const ZERO: Sym3 = Sym3 { xx: 0.0, xy: 0.0, xz: 0.0, yy: 0.0, yz: 0.0, zz: 0.0 };
    pub const IDENTITY: Sym3 = Sym3 { xx: 1.0, xy: 0.0, xz: 0.0, yy: 1.0, yz: 0.0, zz: 1.0 };

    /// `w · a aᵀ`.
    #[inline]
    pub fn outer(a: DVec3, w: f64) -> Sym3 {
        let (x, y, z) = (w * a.x, w * a.y, w * a.z);
        Sym3 { xx: x * a.x, xy: x * a.y, xz: x * a.z, yy: y * a.y, yz: y * a.z, zz: z * a.z }
    }

    /// `w · (a bᵀ + b aᵀ)`.
    #[inline]
    pub fn sym_outer(a: DVec3, b: DVec3, w: f64) -> Sym3 {
        Sym3 {
            xx: 2.0 * w * a.x * b.x,
            xy: w * (a.x * b.y + a.y * b.x),
            xz: w * (a.x * b.z + a.z * b.x),
            yy: 2.0 * w * a.y * b.y,
            yz: w * (a.y * b.z + a.z * b.y),
            zz: 2.0 * w * a.z * b.z,
        }
    }

    /// From a row-major 3x3 array; the lower triangle is taken as the mirror of the upper one.
    #[inline]
    pub fn from_rows(m: &[f64; 9]) -> Sym3 {
        Sym3 { xx: m[0], xy: m[1], xz: m[2], yy: m[4], yz: m[5], zz: m[8] }
    }

    /// As a row-major 3x3 array.
    #[inline]
    pub fn to_rows(&self) -> [f64; 9] {
        [self.xx, self.xy, self.xz, self.xy, self.yy, self.yz, self.xz, self.yz, self.zz]
    }

    #[inline]
    pub fn mul_vec(&self, v: DVec3) -> DVec3 {
        DVec3::new(
            self.xx * v.x + self.xy * v.y + self.xz * v.z,
            self.xy * v.x + self.yy * v.y + self.yz * v.z,
            self.xz * v.x + self.yz * v.y + self.zz * v.z,
        )
    }

    #[inline]
    pub fn trace(&self) -> f64 {
        self.xx + self.yy + self.zz
    }

    #[inline]
    pub fn scale(&self, w: f64) -> Sym3 {
        Sym3 {
            xx: w * self.xx,
            xy: w * self.xy,
            xz: w * self.xz,
            yy: w * self.yy,
            yz: w * self.yz,
            zz: w * self.zz,
        }
    }

    /// `self += w · other`.
    #[inline]
    pub fn add_scaled(&mut self, other: &Sym3, w: f64) {
        self.xx += w * other.xx;
        self.xy += w * other.xy;
        self.xz += w * other.xz;
        self.yy += w * other.yy;
        self.yz += w * other.yz;
        self.zz += w * other.zz;
    }

    pub(crate) fn max_abs(&self) -> f64 {
        [self.xx, self.xy, self.xz, self.yy, self.yz, self.zz].iter().fold(0.0f64, |m, v| m.max(v.abs()))
    }
}

impl std::ops::Add for Sym3 {
    type Output = Sym3;
    #[inline]
    fn add(mut self, other: Sym3) -> Sym3 {
        self.add_scaled(&other, 1.0);
        self
    }
}

impl std::ops::AddAssign for Sym3 {
    #[inline]
    fn add_assign(&mut self, other: Sym3) {
        self.add_scaled(&other, 1.0);
    }
}
