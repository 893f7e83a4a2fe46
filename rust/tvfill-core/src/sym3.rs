//! Symmetric 3x3 tensors and their eigen-decomposition.
//!
//! The solver is cyclic Jacobi (Rutishauser's rotation formulas): each rotation zeroes one
//! off-diagonal entry, and a few sweeps converge quadratically to full double precision.
//! Jacobi is slower per matrix than closed-form (trigonometric) solutions but stays accurate
//! for repeated and nearly repeated eigenvalues, which tensor voting produces all the time
//! (a ball token has three equal eigenvalues, an edge point two nearly equal ones).

use glam::DVec3;
use rayon::prelude::*;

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

    fn max_abs(&self) -> f64 {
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

/// Eigenvalues in descending order and the matching orthonormal eigenvectors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eigen3 {
    pub values: [f64; 3],
    pub vectors: [DVec3; 3],
}

impl Eigen3 {
    /// The eigenvectors as a row-major 3x3 array whose column `i` belongs to `values[i]`.
    pub fn vectors_as_columns(&self) -> [f64; 9] {
        let [a, b, c] = self.vectors;
        [a.x, b.x, c.x, a.y, b.y, c.y, a.z, b.z, c.z]
    }
}

/// Rotation that zeroes `a[p][q]` (Rutishauser's stable form, as in Numerical Recipes §11.1).
/// Returns `(t, c, s, tau)`: tangent, cosine, sine of the angle and `s / (1 + c)`.
#[inline]
fn jacobi_rotation(app: f64, aqq: f64, apq: f64) -> (f64, f64, f64, f64) {
    let h = aqq - app;
    let t = if apq.abs() * 1e30 < h.abs() {
        apq / h // theta so large that theta² would overflow: t ≈ 1/(2 theta)
    } else {
        let theta = 0.5 * h / apq;
        let t = 1.0 / (theta.abs() + (1.0 + theta * theta).sqrt());
        if theta < 0.0 {
            -t
        } else {
            t
        }
    };
    let c = 1.0 / (1.0 + t * t).sqrt();
    let s = t * c;
    (t, c, s, s / (1.0 + c))
}

/// Eigen-decomposition of one symmetric 3x3 matrix.
///
/// Eigenvalues come sorted in descending order; each eigenvector's sign is fixed so that its
/// largest-magnitude component is positive, which makes the output a deterministic function
/// of the input. Non-finite input gives non-finite output (callers validate first).
pub fn eigh3(tensor: &Sym3) -> Eigen3 {
    // Scaling by the largest entry keeps every intermediate within range.
    let scale = tensor.max_abs();
    if scale == 0.0 || !scale.is_finite() {
        let v = if scale == 0.0 { 0.0 } else { f64::NAN };
        return Eigen3 { values: [v; 3], vectors: [DVec3::X, DVec3::Y, DVec3::Z] };
    }
    let s = tensor.scale(1.0 / scale);
    let mut a = [[s.xx, s.xy, s.xz], [s.xy, s.yy, s.yz], [s.xz, s.yz, s.zz]];
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    const PAIRS: [(usize, usize, usize); 3] = [(0, 1, 2), (0, 2, 1), (1, 2, 0)];
    for sweep in 0..60 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off == 0.0 {
            break;
        }
        for &(p, q, r) in &PAIRS {
            let apq = a[p][q];
            let (app, aqq) = (a[p][p], a[q][q]);
            // Past the first sweeps an entry too small to change either diagonal entry is
            // set to zero outright: the rotation would be the identity in floating point.
            if sweep > 3
                && (app.abs() + 1e2 * apq.abs() == app.abs())
                && (aqq.abs() + 1e2 * apq.abs() == aqq.abs())
            {
                a[p][q] = 0.0;
                a[q][p] = 0.0;
                continue;
            }
            if apq == 0.0 {
                continue;
            }
            let (t, _c, sn, tau) = jacobi_rotation(app, aqq, apq);
            a[p][p] = app - t * apq;
            a[q][q] = aqq + t * apq;
            a[p][q] = 0.0;
            a[q][p] = 0.0;
            let (arp, arq) = (a[r][p], a[r][q]);
            a[r][p] = arp - sn * (arq + tau * arp);
            a[p][r] = a[r][p];
            a[r][q] = arq + sn * (arp - tau * arq);
            a[q][r] = a[r][q];
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = vp - sn * (vq + tau * vp);
                row[q] = vq + sn * (vp - tau * vq);
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| a[j][j].total_cmp(&a[i][i]));
    let values = order.map(|i| a[i][i] * scale);
    let vectors = order.map(|i| canonical_sign(DVec3::new(v[0][i], v[1][i], v[2][i])));
    Eigen3 { values, vectors }
}

/// Flips `v` so that its largest-magnitude component (the first of equals) is positive.
#[inline]
fn canonical_sign(v: DVec3) -> DVec3 {
    let a = v.abs();
    let dominant = if a.x >= a.y && a.x >= a.z {
        v.x
    } else if a.y >= a.z {
        v.y
    } else {
        v.z
    };
    if dominant < 0.0 {
        -v
    } else {
        v
    }
}

/// [`eigh3`] over many tensors, in parallel, results in input order.
pub fn eigh3_batch(tensors: &[Sym3]) -> Vec<Eigen3> {
    tensors.par_iter().with_min_len(1024).map(eigh3).collect()
}
