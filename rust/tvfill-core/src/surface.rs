//! Where a new point meets the surface: the height, along a search direction, of the quadric
//! height field fitted by weighted least squares to the known points near it (the per-point
//! work of filling; the Python layer chooses the guesses and directions).
//!
//! For each guess `g` with unit direction `w` and in-plane axes `u, v`: its `k` nearest
//! voters give coordinates `(a, b, h)` of `x − g` in units of the scale `s`, weights
//! `exp(−(‖x − g‖ / 3s)²)` times the voter's strength, and the fit
//! `h ≈ c0 + c1 a + c2 b + c3 a² + c4 ab + c5 b²`; the height is `c0 · s`. The fit is invariant
//! to the choice of `u, v` in the plane. Ill-posed normal equations (condition number ≥ 1e8)
//! fall back to the plane `c0 + c1 a + c2 b`; with a selection threshold, the plane is also kept
//! wherever the three curvature terms do not explain significantly more (F statistic below it,
//! its degrees of freedom from the effective number of weighted neighbours).

use glam::DVec3;
use rayon::prelude::*;

use crate::checks::check_points;
use crate::cloud::Cloud;
use crate::eigen::any_orthogonal;
use crate::{Error, Result};

/// Neighbours of each fit.
pub const QUADRIC_NEIGHBOURS: usize = 64;
/// Normal equations at least this ill-conditioned fall back to the plane.
const MAX_CONDITION: f64 = 1e8;

/// The height (model units, along each direction) of the fitted surface at each guess, fitted
/// to the points of `voters` with their `strength`.
pub fn quadric_heights(
    voters: &Cloud,
    strength: &[f64],
    guesses: &[DVec3],
    directions: &[DVec3],
    scale: f64,
    select: Option<f64>,
) -> Result<Vec<f64>> {
    let (tree, voters) = (voters.tree(), voters.points());
    check_points(guesses, "guesses")?;
    check_points(directions, "directions")?;
    if strength.len() != voters.len() || directions.len() != guesses.len() {
        return Err(Error::mismatch(format!(
            "{} voters with {} strengths, {} guesses with {} directions: the counts must match",
            voters.len(),
            strength.len(),
            guesses.len(),
            directions.len()
        )));
    }
    if !strength.iter().all(|s| s.is_finite()) {
        return Err(Error::value("strength contains NaN or infinite values"));
    }
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::parameter(format!("scale must be a positive finite number, got {scale}")));
    }
    let k = QUADRIC_NEIGHBOURS.min(voters.len());
    Ok(guesses
        .par_iter()
        .zip(directions)
        .with_min_len(64)
        .map_init(
            || vec![(0.0f64, 0u32); k],
            |best, (&guess, &direction)| {
                tree.nearest(guess, None, best);
                height(voters, strength, best, guess, direction.normalize(), scale, select)
            },
        )
        .collect())
}

/// One fit (see the module docs); `best` holds the (squared distance, index) of the neighbours.
fn height(
    voters: &[DVec3],
    strength: &[f64],
    best: &[(f64, u32)],
    guess: DVec3,
    w: DVec3,
    scale: f64,
    select: Option<f64>,
) -> f64 {
    let u = any_orthogonal(w);
    let v = w.cross(u);
    let mut normal = [[0.0f64; 6]; 6];
    let mut right = [0.0f64; 6];
    let mut samples = Vec::with_capacity(best.len());
    for &(d2, j) in best {
        let o = (voters[j as usize] - guess) / scale;
        let (a, b, h) = (o.dot(u), o.dot(v), o.dot(w));
        let weight = (-d2 / (9.0 * scale * scale)).exp() * strength[j as usize];
        let basis = [1.0, a, b, a * a, a * b, b * b];
        for r in 0..6 {
            right[r] += weight * basis[r] * h;
            for c in r..6 {
                normal[r][c] += weight * basis[r] * basis[c];
            }
        }
        samples.push((basis, h, weight));
    }
    for r in 0..6 {
        for c in 0..r {
            normal[r][c] = normal[c][r];
        }
    }
    // Scaled by a power of two (exactly) to a largest diagonal entry in [1, 2): weights can be
    // as small as 1e-168 (voters far from the guess), whose squares in the eigenvalue sweeps
    // underflow to 0 and would let a singular system pass for well conditioned.
    let largest = (0..6).map(|r| normal[r][r]).fold(0.0f64, f64::max);
    if largest > 0.0 && largest.is_finite() {
        let factor = 2f64.powi(-(largest.log2().floor() as i32));
        for r in 0..6 {
            right[r] *= factor;
            for c in 0..6 {
                normal[r][c] *= factor;
            }
        }
    }
    // A ridge relative to the equations' own scale keeps a degenerate plane solvable without
    // outweighing equations of tiny weights (which would pull the height towards 0).
    let ridge = 1e-12 * (normal[0][0] + normal[1][1] + normal[2][2]) / 3.0;
    let mut plane3 = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            plane3[r][c] = normal[r][c] + if r == c { ridge } else { 0.0 };
        }
    }
    let plane = solve::<3>(plane3, [right[0], right[1], right[2]]).map(|p| [p[0], p[1], p[2], 0.0, 0.0, 0.0]);
    let quadric = if well_conditioned(&normal) { solve::<6>(normal, right) } else { None };
    let chosen = match (quadric, plane, select) {
        (Some(q), Some(p), Some(threshold)) => {
            let residual = |c: &[f64; 6]| -> f64 {
                samples
                    .iter()
                    .map(|(basis, h, weight)| {
                        let fit: f64 = basis.iter().zip(c).map(|(x, y)| x * y).sum();
                        weight * (h - fit) * (h - fit)
                    })
                    .sum()
            };
            let (rp, rq) = (residual(&p), residual(&q));
            // Degrees of freedom from Kish's effective sample size, not the neighbour count:
            // read across a hole the Gaussian weights leave a few near voters that count, and
            // with 58 an F test called noise of 0.006 d significant curvature, which bent a
            // straight edge 8 d into a hole by 0.12 d (0.04 d with the effective count).
            let (sum_w, sum_w2) = samples.iter().fold((0.0, 0.0), |(a, b), s| (a + s.2, b + s.2 * s.2));
            let effective = sum_w * sum_w / sum_w2;
            let f = ((rp - rq) / 3.0) / (rq / (effective - 6.0).max(1.0));
            // On exact data both residuals are rounding (the ratio of two roundings decides
            // nothing, and would differ for the same data moved): curvature that explains less
            // than 1e-10 of the scale, rms, is none.
            let explained = rp - rq > 1e-20 * sum_w;
            if explained && f > threshold {
                Some(q) // NaN (both exact) keeps the plane
            } else {
                Some(p)
            }
        }
        (Some(q), _, None) => Some(q),
        (_, p, _) => p,
    };
    chosen.map_or(0.0, |c| c[0] * scale)
}

/// Whether `condition(a) < MAX_CONDITION`, mostly without the Jacobi sweeps: for a positive
/// definite `a`, `tr(a) tr(a⁻¹)` lies between the condition number and 36 times it (six
/// eigenvalues), and the Cholesky factor `L` gives `tr(a⁻¹) = ‖L⁻¹‖²_F`. Only a matrix
/// whose bounds straddle the limit (or that is not numerically positive definite) is
/// decomposed: a third less time than decomposing every matrix, the same heights to the last
/// bit.
fn well_conditioned(a: &[[f64; 6]; 6]) -> bool {
    // A factor 2 of margin each side, far beyond the rounding of either computation.
    match trace_bound(a) {
        Some(upper) if upper < 0.5 * MAX_CONDITION => true,
        Some(upper) if upper > 2.0 * 36.0 * MAX_CONDITION => false,
        _ => condition(*a) < MAX_CONDITION,
    }
}

/// `tr(a) tr(a⁻¹)` of a symmetric positive definite matrix (from its Cholesky factor); None
/// when the factorisation fails.
fn trace_bound(a: &[[f64; 6]; 6]) -> Option<f64> {
    let mut l = [[0.0f64; 6]; 6];
    for r in 0..6 {
        for c in 0..=r {
            let dot: f64 = (0..c).map(|k| l[r][k] * l[c][k]).sum();
            if r == c {
                let pivot = a[r][r] - dot;
                if !(pivot > 0.0 && pivot.is_finite()) {
                    return None;
                }
                l[r][r] = pivot.sqrt();
            } else {
                l[r][c] = (a[r][c] - dot) / l[c][c];
            }
        }
    }
    // Column c of L⁻¹ by forward substitution; tr(a⁻¹) = sum of the squares of L⁻¹.
    let mut inverse_trace = 0.0;
    for c in 0..6 {
        let mut x = [0.0f64; 6];
        for r in c..6 {
            let dot: f64 = (c..r).map(|k| l[r][k] * x[k]).sum();
            x[r] = (if r == c { 1.0 } else { 0.0 } - dot) / l[r][r];
            inverse_trace += x[r] * x[r];
        }
    }
    let trace: f64 = (0..6).map(|r| a[r][r]).sum();
    let bound = trace * inverse_trace;
    bound.is_finite().then_some(bound)
}

/// The 2-norm condition number of a symmetric positive semi-definite matrix: the ratio of its
/// extreme eigenvalues (cyclic Jacobi); infinite when singular.
fn condition(mut a: [[f64; 6]; 6]) -> f64 {
    for _ in 0..30 {
        let off: f64 = (0..6)
            .flat_map(|r| (0..6).filter(move |&c| c != r).map(move |c| (r, c)))
            .map(|(r, c)| a[r][c] * a[r][c])
            .sum();
        let diagonal: f64 = (0..6).map(|r| a[r][r] * a[r][r]).sum();
        if off <= 1e-30 * diagonal {
            break;
        }
        for p in 0..6 {
            for q in p + 1..6 {
                if a[p][q] == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for r in 0..6 {
                    let (x, y) = (a[r][p], a[r][q]);
                    a[r][p] = c * x - s * y;
                    a[r][q] = s * x + c * y;
                }
                for r in 0..6 {
                    let (x, y) = (a[p][r], a[q][r]);
                    a[p][r] = c * x - s * y;
                    a[q][r] = s * x + c * y;
                }
            }
        }
    }
    let values: Vec<f64> = (0..6).map(|r| a[r][r].abs()).collect();
    let (lo, hi) = values.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if lo > 0.0 {
        hi / lo
    } else {
        f64::INFINITY
    }
}

/// `A x = b` by Gaussian elimination with partial pivoting; `None` when singular.
fn solve<const N: usize>(mut a: [[f64; N]; N], mut b: [f64; N]) -> Option<[f64; N]> {
    for col in 0..N {
        let pivot = (col..N).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col] == 0.0 || !a[pivot][col].is_finite() {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..N {
            let factor = a[row][col] / a[col][col];
            for c in col..N {
                a[row][c] -= factor * a[col][c];
            }
            b[row] -= factor * b[col];
        }
    }
    let mut x = [0.0; N];
    for row in (0..N).rev() {
        let tail: f64 = (row + 1..N).map(|c| a[row][c] * x[c]).sum();
        x[row] = (b[row] - tail) / a[row][row];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `MᵀM` of a random 6x6 `M` whose columns are scaled by up to 10^-`spread`: condition
    /// numbers from 1 to far beyond the limit, and exactly singular ones with a zero column.
    fn random_normal_matrix(state: &mut u64, spread: f64) -> [[f64; 6]; 6] {
        let mut uniform = || {
            *state ^= *state << 13;
            *state ^= *state >> 7;
            *state ^= *state << 17;
            (*state >> 11) as f64 / (1u64 << 53) as f64
        };
        let scales: Vec<f64> = (0..6).map(|_| 10f64.powf(-spread * uniform())).collect();
        let zero_column = if uniform() < 0.05 { Some((uniform() * 6.0) as usize) } else { None };
        let m: Vec<[f64; 6]> = (0..6)
            .map(|_| {
                let mut row = [0.0; 6];
                for (c, value) in row.iter_mut().enumerate() {
                    *value = if Some(c) == zero_column { 0.0 } else { (2.0 * uniform() - 1.0) * scales[c] };
                }
                row
            })
            .collect();
        let mut a = [[0.0; 6]; 6];
        for r in 0..6 {
            for c in 0..6 {
                a[r][c] = (0..6).map(|k| m[k][r] * m[k][c]).sum();
            }
        }
        a
    }

    #[test]
    fn the_trace_bounds_decide_as_the_condition_number_does() {
        let mut state = 0x9e3779b97f4a7c15u64;
        let (mut decided, mut well, mut ill) = (0, 0, 0);
        for i in 0..20_000 {
            let a = random_normal_matrix(&mut state, (i % 9) as f64);
            let exact = condition(a) < MAX_CONDITION;
            assert_eq!(well_conditioned(&a), exact, "matrix {i}: {a:?}");
            if let Some(upper) = trace_bound(&a) {
                decided += usize::from(!(0.5 * MAX_CONDITION..=72.0 * MAX_CONDITION).contains(&upper));
            }
            if exact {
                well += 1;
            } else {
                ill += 1;
            }
        }
        // Both answers occur, and the bounds alone decide most matrices.
        assert!(well > 5_000 && ill > 5_000, "well {well}, ill {ill}");
        assert!(decided > 15_000, "decided by the bounds: {decided}");
    }

    /// Voters so far from the guess that their weights are 1e-168, three of them (four, one
    /// doubled) outweighing the rest by 1e16: the plane through those three, not the
    /// numerically singular quadric (an input the differential fuzzer found).
    #[test]
    fn voters_of_tiny_weight_give_the_plane_they_define() {
        let heavy = [[1.75, -7.375, 1.75], [-7.375, 1.75, 1.75], [1.75, 1.75, -7.375], [1.75, -7.375, 1.75]];
        let light =
            [[-8.0, -8.0, -8.0], [-6.5625, -5.25, -5.3125], [-4.6875, -4.875, -5.0], [5.4375, -7.375, -8.0]];
        let voters: Vec<DVec3> = heavy.iter().chain(&light).map(|&p| DVec3::from_array(p)).collect();
        let cloud = Cloud::new(&voters).unwrap();
        let guess = DVec3::splat(6.0);
        let heights = quadric_heights(&cloud, &[0.1; 8], &[guess], &[DVec3::ONE], 0.25, None).unwrap();
        // The plane x + y + z = -3.875 lies (6 · 3 + 3.875) / √3 below the guess along (1, 1, 1).
        let expected = -(18.0 + 3.875) / 3f64.sqrt();
        assert!((heights[0] - expected).abs() < 1e-6, "{} against {expected}", heights[0]);
    }

    /// Seven voters, six unknowns, weights over six orders of magnitude (a fuzzer's case):
    /// the height numpy's `lstsq` gives, 4.330455611149715.
    #[test]
    fn a_seven_point_fit_matches_least_squares() {
        let voters = [
            [-5.5, 4.0625, -5.0625],
            [-3.8125, -5.5, 5.5],
            [-4.125, -4.125, 4.4375],
            [-5.375, 4.0625, 5.375],
            [-2.0, 5.375, -8.0],
            [-7.8125, -8.0, -2.875],
            [-8.0, -8.0, -8.0],
        ]
        .map(DVec3::from_array);
        let strength = [0.1, 0.4, 0.8, 0.8, 0.1, 0.7, 0.3];
        let cloud = Cloud::new(&voters).unwrap();
        let guess = DVec3::splat(-5.5);
        let heights =
            quadric_heights(&cloud, &strength, &[guess], &[DVec3::splat(-88.0)], 1.25, None).unwrap();
        assert!((heights[0] - 4.330455611149715).abs() < 1e-9, "{}", heights[0]);
    }

    /// Voters far from the guess (weights about 1e-9): the plane through them is found exactly,
    /// the ridge not outweighing their equations (an input the differential fuzzer found).
    #[test]
    fn a_plane_of_far_voters_keeps_its_height() {
        let voters: Vec<DVec3> = (0..8)
            .map(|i| {
                let angle = f64::from(i) * std::f64::consts::TAU / 8.0;
                DVec3::new(13.0 * angle.cos(), 13.0 * angle.sin(), 0.5 + 0.01 * angle.cos())
            })
            .collect();
        let cloud = Cloud::new(&voters).unwrap();
        let heights = quadric_heights(&cloud, &[1.0; 8], &[DVec3::ZERO], &[DVec3::Z], 1.0, None).unwrap();
        assert!((heights[0] - 0.5).abs() < 1e-9, "{}", heights[0]);
    }
}
