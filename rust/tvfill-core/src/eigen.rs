//! Eigen-decomposition of symmetric 3x3 matrices, eight at a time.
//!
//! Every matrix gets a closed-form starting basis: the eigenvector of its best separated
//! eigenvalue (from Smith's trigonometric formula, evaluated by Newton's method, and a cross
//! product), completed to an orthonormal basis. In that basis the matrix is block diagonal to
//! rounding error, and one Jacobi rotation finishes the 2x2 block. Eight matrices go through
//! these steps together in SIMD lanes ([`eigh3_lanes`]), branch-free: eight rather than four
//! give the processor independent chains to overlap (SSE2 computes two at a time, AVX2 four,
//! [`crate::simd::fastest`]), a fifth less time on one thread. A matrix whose result
//! is not diagonal to 4ε afterwards (nearly repeated eigenvalues, where the closed form loses
//! half its digits) is redone by cyclic Jacobi from the same start until it is.
//!
//! The closed form alone would be fast but inaccurate for the repeated and nearly repeated
//! eigenvalues that tensor voting produces all the time (a ball token has three equal
//! eigenvalues, an edge point two nearly equal ones); Jacobi alone is accurate but needs
//! several sweeps of rotations. Together: reconstruction to ~1e-15 relative, orthonormal to
//! rounding, at the cost of about one rotation.

use glam::DVec3;
use rayon::prelude::*;

use crate::simd::{fastest, Lanes3, Simd, Simd4, Simd8, Work};

/// Matrices decomposed at once, one per SIMD lane (see the module docs).
pub const LANES: usize = 8;

use crate::sym3::Sym3;
use crate::{Error, Result};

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
pub(crate) fn any_orthogonal(u: DVec3) -> DVec3 {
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

/// Eigen-decomposition of one symmetric 3x3 matrix, one matrix at a time: the fallback of
/// [`eigh3_lanes`] for the matrices its single rotation cannot finish.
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
fn eigh3_scalar(tensor: &Sym3) -> Eigen3 {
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

/// `(A v)` for the lanes' symmetric matrices given by their upper triangles.
#[inline(always)]
fn mul_lanes<W: Simd>(a: &[W; 6], v: Lanes3<W>) -> Lanes3<W> {
    let [xx, xy, xz, yy, yz, zz] = *a;
    Lanes3 {
        x: xx * v.x + xy * v.y + xz * v.z,
        y: xy * v.x + yy * v.y + yz * v.z,
        z: xz * v.x + yz * v.y + zz * v.z,
    }
}

/// The lanes' x, y and z coordinates.
#[inline(always)]
fn coordinates<W: Simd8>(v: Lanes3<W>) -> [[f64; LANES]; 3] {
    [v.x.to_array(), v.y.to_array(), v.z.to_array()]
}

/// Eigen-decomposition of `LANES` symmetric 3x3 matrices at once (see the module docs).
///
/// Eigenvalues come sorted in descending order; each eigenvector's sign is fixed so that its
/// largest-magnitude component is positive. Each lane's result depends only on its own matrix,
/// so a matrix gets the same answer wherever it stands in a batch. Non-finite input gives NaN.
pub fn eigh3_lanes(tensors: &[Sym3; LANES]) -> [Eigen3; LANES] {
    fastest(Decompose(tensors))
}

/// [`eigh3_lanes`] as a [`Work`].
struct Decompose<'a>(&'a [Sym3; LANES]);

impl Work for Decompose<'_> {
    type Output = [Eigen3; LANES];
    #[inline(always)]
    fn run<F: Simd4>(self) -> [Eigen3; LANES] {
        decompose::<F::Pair>(self.0)
    }
}

/// [`eigh3_lanes`] with the lanes `W`.
#[inline(always)]
fn decompose<W: Simd8>(tensors: &[Sym3; LANES]) -> [Eigen3; LANES] {
    let raw = [
        W::from_array(tensors.map(|t| t.xx)),
        W::from_array(tensors.map(|t| t.xy)),
        W::from_array(tensors.map(|t| t.xz)),
        W::from_array(tensors.map(|t| t.yy)),
        W::from_array(tensors.map(|t| t.yz)),
        W::from_array(tensors.map(|t| t.zz)),
    ];
    // Scaling by the largest entry keeps every intermediate within range.
    // Loops and arrays written out, not closures: a closure is compiled without AVX2, and
    // the AVX2 instructions in it would become calls.
    let mut scale = W::splat(0.0);
    for v in raw {
        scale = scale.max(v.abs());
    }
    let inv = W::splat(1.0) / scale;
    let a = [raw[0] * inv, raw[1] * inv, raw[2] * inv, raw[3] * inv, raw[4] * inv, raw[5] * inv];
    let [xx, xy, xz, yy, yz, zz] = a;

    // The isolated eigenvalue, as in `isolated_eigenvalue`.
    let m = (xx + yy + zz) / W::splat(3.0);
    let (k00, k11, k22) = (xx - m, yy - m, zz - m);
    let p =
        (k00 * k00 + k11 * k11 + k22 * k22 + W::splat(2.0) * (xy * xy + xz * xz + yz * yz)) / W::splat(6.0);
    let det = k00 * (k11 * k22 - yz * yz) - xy * (xy * k22 - yz * xz) + xz * (xy * yz - k11 * xz);
    let sp = p.sqrt();
    let x = (W::splat(0.5) * det / (p * sp)).max(W::splat(-1.0)).min(W::splat(1.0));
    let target = x.abs();
    const HALF_SQRT3: f64 = 0.866_025_403_784_438_6;
    let mut c = W::splat(HALF_SQRT3) + W::splat(1.0 - HALF_SQRT3) * target;
    for _ in 0..4 {
        c -= (W::splat(4.0) * c * c * c - W::splat(3.0) * c - target)
            / (W::splat(12.0) * c * c - W::splat(3.0));
    }
    let signed = W::select(x.simd_lt(W::splat(0.0)), -c, c);
    let lambda = m + W::splat(2.0) * sp * signed;

    // Its eigenvector: the largest cross product of two rows of A − λI.
    let r0 = Lanes3::<W> { x: xx - lambda, y: xy, z: xz };
    let r1 = Lanes3::<W> { x: xy, y: yy - lambda, z: yz };
    let r2 = Lanes3::<W> { x: xz, y: yz, z: zz - lambda };
    let (c01, c02, c12) = (r0.cross(r1), r0.cross(r2), r1.cross(r2));
    let (n01, n02, n12) = (c01.dot(c01), c02.dot(c02), c12.dot(c12));
    let take02 = n02.simd_gt(n01);
    let (mut direction, mut len2) = (c01.replace_where(take02, c02), W::select(take02, n02, n01));
    let take12 = n12.simd_gt(len2);
    direction = direction.replace_where(take12, c12);
    len2 = W::select(take12, n12, len2);
    let first = direction.scale(W::splat(1.0) / len2.sqrt());
    let use_x = first.x.abs().simd_lt(W::splat(0.6));
    let helper = Lanes3::<W>::splat(DVec3::Y).replace_where(use_x, Lanes3::<W>::splat(DVec3::X));
    let second = helper.sub(first.scale(first.dot(helper)));
    let mut second = second.scale(W::splat(1.0) / second.dot(second).sqrt());
    let mut third = first.cross(second);

    // The matrix in that basis, and the rotation that zeroes its (1, 2) entry.
    let (af, as_, at) = (mul_lanes(&a, first), mul_lanes(&a, second), mul_lanes(&a, third));
    let (b00, mut b01, mut b02) = (first.dot(af), first.dot(as_), first.dot(at));
    let (mut b11, b12, mut b22) = (second.dot(as_), second.dot(at), third.dot(at));
    let theta = W::splat(0.5) * (b22 - b11) / b12;
    let t = W::splat(1.0) / (theta.abs() + (W::splat(1.0) + theta * theta).sqrt());
    let t = W::select(theta.simd_lt(W::splat(0.0)), -t, t);
    let t = W::select(b12.abs().simd_le(W::splat(NEGLIGIBLE)), W::splat(0.0), t);
    let cos = W::splat(1.0) / (W::splat(1.0) + t * t).sqrt();
    let sin = t * cos;
    let tau = sin / (W::splat(1.0) + cos);
    b11 -= t * b12;
    b22 += t * b12;
    let (o1, o2) = (b01, b02);
    b01 = o1 - sin * (o2 + tau * o1);
    b02 = o2 + sin * (o1 - tau * o2);
    let (s0, t0) = (second, third);
    second = s0.sub(t0.add_scaled(s0, tau).scale(sin));
    third = t0.add(s0.sub(t0.scale(tau)).scale(sin));

    // Lanes not diagonal to NEGLIGIBLE, or with degenerate intermediates, start over alone.
    let finished = b01.abs().simd_le(W::splat(NEGLIGIBLE))
        & b02.abs().simd_le(W::splat(NEGLIGIBLE))
        & len2.simd_gt(W::splat(1e-200))
        & p.simd_gt(W::splat(0.0))
        & (b00 + b11 + b22).is_finite();
    let finished = W::to_bitmask(finished);
    let values = [(b00 * scale).to_array(), (b11 * scale).to_array(), (b22 * scale).to_array()];
    let vectors = [coordinates(first), coordinates(second), coordinates(third)];
    std::array::from_fn(|lane| {
        if finished & (1 << lane) == 0 {
            return eigh3_scalar(&tensors[lane]);
        }
        let mut order = [0usize, 1, 2];
        let value = |k: usize| values[k][lane];
        let mut swap_if_smaller = |x: usize, y: usize| {
            if value(order[x]) < value(order[y]) {
                order.swap(x, y);
            }
        };
        swap_if_smaller(0, 1);
        swap_if_smaller(1, 2);
        swap_if_smaller(0, 1);
        Eigen3 {
            values: order.map(value),
            vectors: order.map(|k| canonical_sign(DVec3::from_array(vectors[k].map(|c| c[lane])))),
        }
    })
}

/// Eigen-decomposition of one symmetric 3x3 matrix (see the module docs): eigenvalues in
/// descending order, orthonormal eigenvectors, each with its largest-magnitude component
/// positive. The same function of the matrix as every batch entry point here.
pub fn eigh3(tensor: &Sym3) -> Eigen3 {
    eigh3_lanes(&[*tensor; LANES])[0]
}

/// [`eigh3`] over row-major `(n, 3, 3)` data (`tensors.len() == 9n`, upper triangles read),
/// writing `(n, 3)` eigenvalues and `(n, 3, 3)` eigenvectors (column `i` of each matrix
/// belongs to eigenvalue `i`), in parallel.
pub fn eigh3_rows(tensors: &[f64], values: &mut [f64], vectors: &mut [f64]) -> Result<()> {
    let n = tensors.len() / 9;
    if tensors.len() != 9 * n || values.len() != 3 * n || vectors.len() != 9 * n {
        return Err(Error::mismatch(format!(
            "eigh3: {} tensor values, {} eigenvalue and {} eigenvector slots do not describe (n, 3, 3) \
             tensors",
            tensors.len(),
            values.len(),
            vectors.len()
        )));
    }
    // One pass: each chunk is checked, then decomposed while it is in cache.
    let first_bad = tensors
        .par_chunks(9 * CHUNK)
        .zip(values.par_chunks_mut(3 * CHUNK))
        .zip(vectors.par_chunks_mut(9 * CHUNK))
        .enumerate()
        .filter_map(|(c, ((rows, value), vector))| {
            // Checked without a branch per value (one costs a tenth of the time), then
            // searched only when something is wrong.
            if !rows.iter().fold(true, |finite, v| finite & v.is_finite()) {
                let row = rows.chunks_exact(9).position(|m| !m.iter().all(|v| v.is_finite()));
                return Some(c * CHUNK + row.expect("a non-finite value"));
            }
            // Read straight from the rows, a lane group at a time (a list of them per chunk
            // would cost about a fifth of the single-thread time).
            let groups = rows.chunks(9 * LANES).map(|group| {
                let used = group.len() / 9;
                let tensor = |i: usize| {
                    Sym3::from_rows(group[9 * i.min(used - 1)..][..9].try_into().expect("9 values"))
                };
                (std::array::from_fn(tensor), used)
            });
            decompose_into(groups, value, vector);
            None
        })
        .min();
    match first_bad {
        Some(row) => Err(Error::NonFinite { name: "tensors".to_string(), row, what: "values" }),
        None => Ok(()),
    }
}

/// Tensors per parallel task of the batch entry points.
const CHUNK: usize = 256;

/// Writes the decompositions of groups of `LANES` tensors (the first `used` of each count) as rows
/// of `values` (3 each) and `vectors` (9 each, column `i` belonging to eigenvalue `i`).
fn decompose_into(
    groups: impl Iterator<Item = ([Sym3; LANES], usize)>,
    values: &mut [f64],
    vectors: &mut [f64],
) {
    let (mut value, mut vector) = (values.chunks_exact_mut(3), vectors.chunks_exact_mut(9));
    for (tensors, used) in groups {
        for eigen in &eigh3_lanes(&tensors)[..used] {
            value.next().expect("3 per tensor").copy_from_slice(&eigen.values);
            vector.next().expect("9 per tensor").copy_from_slice(&eigen.vectors_as_columns());
        }
    }
}

/// `tensors` in groups of `LANES`, the last one padded by repetition, with the count used.
fn lane_groups(tensors: &[Sym3]) -> impl Iterator<Item = ([Sym3; LANES], usize)> + '_ {
    tensors.chunks(LANES).map(|chunk| (std::array::from_fn(|i| chunk[i.min(chunk.len() - 1)]), chunk.len()))
}

/// [`eigh3`] over many tensors, in parallel, written as in [`eigh3_rows`]: `(n, 3)` values and
/// `(n, 3, 3)` vectors.
pub fn eigh3_columns(tensors: &[Sym3], values: &mut [f64], vectors: &mut [f64]) -> Result<()> {
    if values.len() != 3 * tensors.len() || vectors.len() != 9 * tensors.len() {
        return Err(Error::mismatch(format!(
            "eigh3: {} eigenvalue and {} eigenvector slots do not fit {} tensors",
            values.len(),
            vectors.len(),
            tensors.len()
        )));
    }
    tensors
        .par_chunks(CHUNK)
        .zip(values.par_chunks_mut(3 * CHUNK))
        .zip(vectors.par_chunks_mut(9 * CHUNK))
        .for_each(|((chunk, value), vector)| decompose_into(lane_groups(chunk), value, vector));
    Ok(())
}

/// [`eigh3`] over many tensors, in parallel, results in input order.
pub fn eigh3_batch(tensors: &[Sym3]) -> Vec<Eigen3> {
    let blank = Eigen3 { values: [0.0; 3], vectors: [DVec3::ZERO; 3] };
    let mut out = vec![blank; tensors.len()];
    out.par_chunks_mut(1024).zip(tensors.par_chunks(1024)).for_each(|(out, chunk)| {
        let mut slots = out.iter_mut();
        for (tensors, used) in lane_groups(chunk) {
            for eigen in &eigh3_lanes(&tensors)[..used] {
                *slots.next().expect("one per tensor") = *eigen;
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn avx2_lanes_decompose_as_the_baseline_does() {
        let rows = |m: [f64; 6]| Sym3 { xx: m[0], xy: m[1], xz: m[2], yy: m[3], yz: m[4], zz: m[5] };
        let awkward = [
            [1.0, 0.0, 0.0, 1.0, 0.0, 1.0],             // identity: three equal eigenvalues
            [0.0; 6],                                   // zero
            [1.0, 1.0, 1.0, 1.0, 1.0, 1.0],             // rank 1
            [2.0, 0.0, 0.0, 1.0, 0.0, 1.0 + 1e-13],     // a nearly repeated pair
            [1e-300, 3e-301, 0.0, 2e-300, 0.0, 5e-301], // tiny
            [1e300, -2e299, 1e299, 3e300, 0.0, 1e300],  // huge
            [0.3, -1.7, 2.2, 0.9, 0.4, -1.1],           // generic
            [f64::NAN, 0.0, 0.0, 1.0, 0.0, 1.0],        // invalid: NaN out
        ]
        .map(rows);
        let mut rotated = awkward;
        rotated.rotate_left(3);
        for tensors in [awkward, rotated, [awkward[6]; LANES]] {
            let bits = |e: [Eigen3; LANES]| -> Vec<u64> {
                e.iter()
                    .flat_map(|e| e.values.into_iter().chain(e.vectors.iter().flat_map(|v| v.to_array())))
                    .map(f64::to_bits)
                    .collect()
            };
            let fast = bits(fastest(Decompose(&tensors)));
            assert_eq!(fast, bits(crate::simd::baseline(Decompose(&tensors))));
        }
    }
}
