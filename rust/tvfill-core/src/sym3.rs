//! Symmetric 3x3 tensors and their eigen-decomposition.
//!
//! [`eigh3`] starts from a closed-form basis and finishes with cyclic Jacobi. The closed form
//! alone is fast but loses accuracy for repeated and nearly repeated eigenvalues, which tensor
//! voting produces all the time (a ball token has three equal eigenvalues, an edge point two
//! nearly equal ones); Jacobi alone is accurate but needs several sweeps of rotations.

use glam::DVec3;
use rayon::prelude::*;

use crate::{Error, Result};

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
/// Returns `(t, s, tau)`: tangent and sine of the angle and `s / (1 + c)`.
#[inline]
fn jacobi_rotation(app: f64, aqq: f64, apq: f64) -> (f64, f64, f64) {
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
    (t, s, s / (1.0 + c))
}

/// Off-diagonal entries at most this (relative to the largest entry of the matrix) count as
/// zero: dropping them changes `V Λ Vᵀ` by less than 1e-15 relative.
const NEGLIGIBLE: f64 = 4.0 * f64::EPSILON;

/// Cyclic Jacobi on `a` (scaled so that its largest entry is about 1), accumulating the
/// rotations into the columns of `v`. Stops when every off-diagonal entry is negligible.
fn jacobi_polish(a: &mut [[f64; 3]; 3], v: &mut [[f64; 3]; 3]) {
    const PAIRS: [(usize, usize, usize); 3] = [(0, 1, 2), (0, 2, 1), (1, 2, 0)];
    for _sweep in 0..50 {
        let mut rotated = false;
        for &(p, q, r) in &PAIRS {
            let apq = a[p][q];
            if apq.abs() <= NEGLIGIBLE {
                continue;
            }
            rotated = true;
            let (t, sn, tau) = jacobi_rotation(a[p][p], a[q][q], apq);
            a[p][p] -= t * apq;
            a[q][q] += t * apq;
            a[p][q] = 0.0;
            a[q][p] = 0.0;
            let (arp, arq) = (a[r][p], a[r][q]);
            a[r][p] = arp - sn * (arq + tau * arp);
            a[p][r] = a[r][p];
            a[r][q] = arq + sn * (arp - tau * arq);
            a[q][r] = a[r][q];
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = vp - sn * (vq + tau * vp);
                row[q] = vq + sn * (vp - tau * vq);
            }
        }
        if !rotated {
            break;
        }
    }
}

/// The eigenvalue of a symmetric matrix that lies farthest from the other two (the largest
/// or the smallest), to full precision, without trigonometry.
///
/// With `m = tr(A)/3`, `K = A − mI`, `p = tr(K²)/6` and `x = det(K) / (2 p^{3/2}) ∈ [−1, 1]`,
/// the eigenvalues are `m + 2√p c` for the three roots `c` of `4c³ − 3c = x` (Smith 1961).
/// The root of largest magnitude has the sign of `x` and is the isolated one; for `|x|` it
/// lies in `[√3/2, 1]`, where the cubic's slope is at least 6, so Newton's method from the
/// chord between the end points converges fast and safely.
fn isolated_eigenvalue(a: &[[f64; 3]; 3]) -> f64 {
    let m = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    let (k00, k11, k22) = (a[0][0] - m, a[1][1] - m, a[2][2] - m);
    let (k01, k02, k12) = (a[0][1], a[0][2], a[1][2]);
    let p = (k00 * k00 + k11 * k11 + k22 * k22 + 2.0 * (k01 * k01 + k02 * k02 + k12 * k12)) / 6.0;
    if p <= 0.0 {
        return m;
    }
    let det = k00 * (k11 * k22 - k12 * k12) - k01 * (k01 * k22 - k12 * k02) + k02 * (k01 * k12 - k11 * k02);
    let sp = p.sqrt();
    let x = (0.5 * det / (p * sp)).clamp(-1.0, 1.0);
    let target = x.abs();
    const HALF_SQRT3: f64 = 0.866_025_403_784_438_6;
    let mut c = HALF_SQRT3 + (1.0 - HALF_SQRT3) * target;
    for _ in 0..4 {
        c -= (4.0 * c * c * c - 3.0 * c - target) / (12.0 * c * c - 3.0);
    }
    m + 2.0 * sp * c.copysign(x)
}

/// A unit vector orthogonal to the unit vector `u`.
fn any_orthogonal(u: DVec3) -> DVec3 {
    let helper = if u.x.abs() < 0.6 { DVec3::X } else { DVec3::Y };
    (helper - u * u.dot(helper)).normalize()
}

/// The eigenvector of the best separated eigenvalue (its null space is well conditioned),
/// as the largest cross product of two rows of `a − λI`, completed to an orthonormal basis.
fn starting_basis(a: &[[f64; 3]; 3]) -> [DVec3; 3] {
    let lambda = isolated_eigenvalue(a);
    let r0 = DVec3::new(a[0][0] - lambda, a[0][1], a[0][2]);
    let r1 = DVec3::new(a[0][1], a[1][1] - lambda, a[1][2]);
    let r2 = DVec3::new(a[0][2], a[1][2], a[2][2] - lambda);
    let (direction, len2) = [r0.cross(r1), r0.cross(r2), r1.cross(r2)]
        .into_iter()
        .map(|c| (c, c.length_squared()))
        .fold((DVec3::ZERO, 0.0), |best, c| if c.1 > best.1 { c } else { best });
    // len2 = 0 only for a multiple of the identity, where any basis is an eigenbasis.
    let first = if len2 > 1e-200 { direction / len2.sqrt() } else { DVec3::X };
    let second = any_orthogonal(first);
    [first, second, first.cross(second)]
}

/// Eigen-decomposition of one symmetric 3x3 matrix.
///
/// A closed-form starting basis `V0` (the eigenvector of the isolated eigenvalue from a cross
/// product, completed to an orthonormal basis) makes `V0ᵀ A V0` block diagonal to
/// rounding error for most matrices, so cyclic Jacobi usually needs one rotation (the 2x2
/// block) and a check; for nearly repeated eigenvalues, where the closed form alone would lose
/// half the digits, Jacobi simply rotates more. The result is as
/// accurate as pure Jacobi (reconstruction to ~1e-15 relative, orthonormal to rounding) at a
/// fraction of its cost.
///
/// Eigenvalues come sorted in descending order; each eigenvector's sign is fixed so that its
/// largest-magnitude component is positive, which makes the output a deterministic function
/// of the input. Non-finite input gives NaN output (callers validate first).
pub fn eigh3(tensor: &Sym3) -> Eigen3 {
    // Scaling by the largest entry keeps every intermediate within range.
    let scale = tensor.max_abs();
    if scale == 0.0 || !scale.is_finite() {
        let v = if scale == 0.0 { 0.0 } else { f64::NAN };
        return Eigen3 { values: [v; 3], vectors: [DVec3::X, DVec3::Y, DVec3::Z] };
    }
    let s = tensor.scale(1.0 / scale);
    let basis = starting_basis(&[[s.xx, s.xy, s.xz], [s.xy, s.yy, s.yz], [s.xz, s.yz, s.zz]]);
    let image = basis.map(|b| s.mul_vec(b));
    let mut a = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in i..3 {
            a[i][j] = basis[i].dot(image[j]);
            a[j][i] = a[i][j];
        }
    }
    let mut v = [
        [basis[0].x, basis[1].x, basis[2].x],
        [basis[0].y, basis[1].y, basis[2].y],
        [basis[0].z, basis[1].z, basis[2].z],
    ];
    jacobi_polish(&mut a, &mut v);
    let mut order = [0usize, 1, 2];
    let mut swap_if_smaller = |x: usize, y: usize| {
        if a[order[x]][order[x]] < a[order[y]][order[y]] {
            order.swap(x, y);
        }
    };
    swap_if_smaller(0, 1);
    swap_if_smaller(1, 2);
    swap_if_smaller(0, 1);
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

/// [`eigh3`] over row-major `(n, 3, 3)` data (`tensors.len() == 9n`, upper triangles read),
/// writing `(n, 3)` eigenvalues and `(n, 3, 3)` eigenvectors (column `i` of each matrix
/// belongs to eigenvalue `i`), in parallel.
pub fn eigh3_rows(tensors: &[f64], values: &mut [f64], vectors: &mut [f64]) -> Result<()> {
    let n = tensors.len() / 9;
    if tensors.len() != 9 * n || values.len() != 3 * n || vectors.len() != 9 * n {
        return Err(Error::invalid(format!(
            "eigh3: {} tensor values, {} eigenvalue and {} eigenvector slots do not describe (n, 3, 3) \
             tensors",
            tensors.len(),
            values.len(),
            vectors.len()
        )));
    }
    if let Some(row) = tensors.par_chunks_exact(9).position_first(|m| !m.iter().all(|v| v.is_finite())) {
        return Err(Error::invalid(format!("tensors contain NaN or infinite values (first at row {row})")));
    }
    tensors
        .par_chunks_exact(9)
        .zip(values.par_chunks_exact_mut(3))
        .zip(vectors.par_chunks_exact_mut(9))
        .with_min_len(1024)
        .for_each(|((m, value), vector)| {
            let eigen = eigh3(&Sym3::from_rows(m.try_into().expect("chunks of 9")));
            value.copy_from_slice(&eigen.values);
            vector.copy_from_slice(&eigen.vectors_as_columns());
        });
    Ok(())
}

/// [`eigh3`] over many tensors, in parallel, results in input order.
pub fn eigh3_batch(tensors: &[Sym3]) -> Vec<Eigen3> {
    tensors.par_iter().with_min_len(1024).map(eigh3).collect()
}
