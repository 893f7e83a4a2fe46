//! The cubic polyharmonic spline in 3D, `f(x) = Σ wᵢ ‖x − cᵢ‖³ + a₀ + a · x + b ‖x‖²`: over a
//! given base `b ‖x‖²` (with its affine part: an algebraic sphere), the smoothest correction
//! (least triharmonic energy) through values at scattered centres, solved for a whole hole at
//! once. The Python layer (`tvfill_rs.implicit`) chooses the centres (the points round a
//! hole's rim, and offsets of them along their normals) and grows the fill on the zero set.
//!
//! Both the solve and the evaluation give the same bits on any number of threads: elimination
//! rows and evaluated points are each computed by one thread, in a fixed order (a BLAS solve's
//! blocking depends on its thread count).

use glam::DVec3;
use rayon::prelude::*;

use crate::checks::check_points;
use crate::{Error, Result};

/// A fitted spline: the kernel weights of its centres, its affine part `(a₀, a)` and the
/// coefficient `b` of `‖x‖²`.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline {
    pub centres: Vec<DVec3>,
    pub weights: Vec<f64>,
    pub affine: [f64; 4],
    pub quadratic: f64,
}

/// Pivots smaller than this times the largest entry of the system make it singular.
const SINGULAR: f64 = 1e-14;

impl CubicSpline {
    /// The spline through `values` at `centres` over the algebraic sphere `base`
    /// (`u₀ + u · x + u₄ ‖x‖²`, coefficients `[u₀, u₁, u₂, u₃, u₄]`; zero for none), the
    /// kernel's diagonal raised by `regularisation` (a smoothing spline: it follows the values
    /// less closely, and the system stays well posed where two centres nearly coincide).
    pub fn fit(
        centres: &[DVec3],
        values: &[f64],
        regularisation: f64,
        base: [f64; 5],
    ) -> Result<CubicSpline> {
        check_points(centres, "centres")?;
        if values.len() != centres.len() {
            return Err(Error::mismatch(format!(
                "{} centres with {} values: the counts must match",
                centres.len(),
                values.len()
            )));
        }
        if !values.iter().all(|v| v.is_finite()) {
            return Err(Error::value("values contain NaN or infinite values"));
        }
        if !base.iter().all(|u| u.is_finite()) {
            return Err(Error::parameter("the base sphere's coefficients must be finite"));
        }
        if !(regularisation.is_finite() && regularisation >= 0.0) {
            return Err(Error::parameter(format!(
                "regularisation must be a non-negative finite number, got {regularisation}"
            )));
        }
        if centres.len() < 4 {
            return Err(Error::too_few(format!("a spline needs at least 4 centres, got {}", centres.len())));
        }
        let n = centres.len();
        let size = n + 4;
        let mut system = vec![0.0; size * size];
        system.par_chunks_exact_mut(size).enumerate().for_each(|(row, entries)| {
            if row < n {
                let c = centres[row];
                for (column, other) in centres.iter().enumerate() {
                    entries[column] = c.distance(*other).powi(3);
                }
                entries[row] += regularisation;
                entries[n..].copy_from_slice(&[1.0, c.x, c.y, c.z]);
            } else {
                for (column, other) in centres.iter().enumerate() {
                    entries[column] = [1.0, other.x, other.y, other.z][row - n];
                }
            }
        });
        let sphere =
            |c: DVec3| base[0] + base[1] * c.x + base[2] * c.y + base[3] * c.z + base[4] * c.length_squared();
        let mut rhs: Vec<f64> =
            values.iter().zip(centres).map(|(v, &c)| v - sphere(c)).chain([0.0; 4]).collect();
        solve_dense(&mut system, &mut rhs)?;
        let affine = [rhs[n] + base[0], rhs[n + 1] + base[1], rhs[n + 2] + base[2], rhs[n + 3] + base[3]];
        rhs.truncate(n);
        Ok(CubicSpline { centres: centres.to_vec(), weights: rhs, affine, quadratic: base[4] })
    }

    /// The spline's value and gradient at `x`.
    pub fn value_and_gradient(&self, x: DVec3) -> (f64, DVec3) {
        let mut value = self.affine[0]
            + self.affine[1] * x.x
            + self.affine[2] * x.y
            + self.affine[3] * x.z
            + self.quadratic * x.length_squared();
        let mut gradient =
            DVec3::new(self.affine[1], self.affine[2], self.affine[3]) + x * (2.0 * self.quadratic);
        for (c, w) in self.centres.iter().zip(&self.weights) {
            let offset = x - *c;
            let r = offset.length();
            value += w * r * r * r;
            gradient += offset * (3.0 * w * r); // ∇‖x‖³ = 3 ‖x‖ x
        }
        (value, gradient)
    }

    /// `points` moved onto the zero set along the gradient, `iterations` Newton steps each (a
    /// point where the gradient vanishes stays where it is).
    pub fn project(&self, points: &[DVec3], iterations: usize) -> Result<Vec<DVec3>> {
        check_points(points, "points")?;
        Ok(points
            .par_iter()
            .with_min_len(16)
            .map(|&start| {
                let mut x = start;
                for _ in 0..iterations {
                    let (value, gradient) = self.value_and_gradient(x);
                    let length2 = gradient.length_squared();
                    if !(length2 > 0.0 && length2.is_finite()) {
                        break;
                    }
                    x -= gradient * (value / length2);
                }
                x
            })
            .collect())
    }
}

/// Solves the square system `matrix · x = rhs` (row-major) in place by Gaussian elimination
/// with partial pivoting; `rhs` holds `x` after. The same bits on any number of threads.
pub fn solve_dense(matrix: &mut [f64], rhs: &mut [f64]) -> Result<()> {
    let n = rhs.len();
    if matrix.len() != n * n {
        return Err(Error::mismatch(format!(
            "a system of {n} unknowns needs {} matrix entries, got {}",
            n * n,
            matrix.len()
        )));
    }
    if !matrix.iter().chain(rhs.iter()).all(|v| v.is_finite()) {
        return Err(Error::value("the system contains NaN or infinite values"));
    }
    let largest = matrix.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for k in 0..n {
        let pivot =
            (k..n).max_by(|&a, &b| matrix[a * n + k].abs().total_cmp(&matrix[b * n + k].abs())).unwrap_or(k);
        let size = matrix[pivot * n + k].abs();
        if size.is_nan() || size <= SINGULAR * largest {
            return Err(Error::value("the system is singular (a spline's centres on a line or in a plane)"));
        }
        if pivot != k {
            for column in 0..n {
                matrix.swap(k * n + column, pivot * n + column);
            }
            rhs.swap(k, pivot);
        }
        let (done, below) = matrix.split_at_mut((k + 1) * n);
        let pivot_row = &done[k * n..];
        let (rhs_done, rhs_below) = rhs.split_at_mut(k + 1);
        let pivot_rhs = rhs_done[k];
        below.par_chunks_exact_mut(n).zip(rhs_below.par_iter_mut()).with_min_len(32).for_each(|(row, b)| {
            let factor = row[k] / pivot_row[k];
            if factor != 0.0 {
                for column in k..n {
                    row[column] -= factor * pivot_row[column];
                }
                *b -= factor * pivot_rhs;
            }
        });
    }
    for k in (0..n).rev() {
        let mut sum = rhs[k];
        for column in k + 1..n {
            sum -= matrix[k * n + column] * rhs[column];
        }
        rhs[k] = sum / matrix[k * n + k];
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere_points(radius: f64, count: usize) -> Vec<DVec3> {
        // A Fibonacci sphere: evenly spread, deterministic.
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        (0..count)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / count as f64;
                let r = (1.0 - z * z).sqrt();
                let t = golden * i as f64;
                DVec3::new(r * t.cos(), r * t.sin(), z) * radius
            })
            .collect()
    }

    #[test]
    fn interpolates_its_values_and_reproduces_affine_functions() {
        let centres = sphere_points(1.0, 60);
        let affine = |x: DVec3| 0.5 + 2.0 * x.x - x.y + 0.25 * x.z;
        let values: Vec<f64> = centres.iter().map(|&c| affine(c)).collect();
        let spline = CubicSpline::fit(&centres, &values, 0.0, [0.0; 5]).unwrap();
        for x in [DVec3::ZERO, DVec3::new(0.3, -0.2, 0.9), DVec3::new(2.0, 1.0, -1.0)] {
            assert!((spline.value_and_gradient(x).0 - affine(x)).abs() < 1e-9);
        }
        assert!(spline.weights.iter().all(|w| w.abs() < 1e-9));
    }

    #[test]
    fn projects_onto_a_sphere_it_was_fitted_to() {
        // Zero on a sphere of radius 1, ±0.1 on spheres 0.1 outside and inside.
        let on = sphere_points(1.0, 200);
        let centres: Vec<DVec3> = on.iter().flat_map(|&p| [p, p * 1.1, p * 0.9]).collect();
        let values: Vec<f64> = on.iter().flat_map(|_| [0.0, 0.1, -0.1]).collect();
        let spline = CubicSpline::fit(&centres, &values, 1e-9, [0.0; 5]).unwrap();
        let starts = [DVec3::new(0.7, 0.2, 0.5), DVec3::new(-0.1, 1.2, 0.3), DVec3::new(0.0, 0.0, -0.8)];
        for p in spline.project(&starts, 6).unwrap() {
            assert!((p.length() - 1.0).abs() < 2e-3, "{p} is {} from the centre", p.length());
        }
    }

    #[test]
    fn over_a_base_sphere_that_fits_its_values_the_weights_vanish() {
        // (‖x‖² − 1) / 2: zero on the unit sphere, about the distance to it nearby.
        let base = [-0.5, 0.0, 0.0, 0.0, 0.5];
        let on = sphere_points(1.0, 80);
        let centres: Vec<DVec3> = on.iter().flat_map(|&p| [p, p * 1.2]).collect();
        let values: Vec<f64> = centres.iter().map(|c| 0.5 * (c.length_squared() - 1.0)).collect();
        let spline = CubicSpline::fit(&centres, &values, 1e-3, base).unwrap();
        assert!(spline.weights.iter().all(|w| w.abs() < 1e-12));
        for p in spline.project(&[DVec3::new(0.1, 0.2, 0.3), DVec3::new(2.0, -1.0, 0.5)], 8).unwrap() {
            assert!((p.length() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn the_same_bits_on_one_thread_and_two() {
        let on = sphere_points(1.0, 150);
        let centres: Vec<DVec3> = on.iter().flat_map(|&p| [p, p * 1.05]).collect();
        let values: Vec<f64> = on.iter().flat_map(|_| [0.0, 0.05]).collect();
        let fit = |threads| {
            crate::with_threads(Some(threads), || {
                let spline = CubicSpline::fit(&centres, &values, 1e-9, [0.0; 5]).unwrap();
                let moved = spline.project(&on, 4).unwrap();
                (spline, moved)
            })
            .unwrap()
        };
        assert_eq!(fit(1), fit(2));
    }

    #[test]
    fn bad_input_is_an_error() {
        let on = sphere_points(1.0, 10);
        assert!(CubicSpline::fit(&on, &[0.0; 9], 0.0, [0.0; 5]).is_err());
        assert!(CubicSpline::fit(&on[..3], &[0.0; 3], 0.0, [0.0; 5]).is_err());
        let mut values = vec![0.0; 10];
        values[2] = f64::NAN;
        assert!(CubicSpline::fit(&on, &values, 0.0, [0.0; 5]).is_err());
        // Every centre on one line: no affine part to solve for.
        let line: Vec<DVec3> = (0..10).map(|i| DVec3::new(i as f64, 0.0, 0.0)).collect();
        assert!(CubicSpline::fit(&line, &[0.0; 10], 0.0, [0.0; 5]).is_err());
    }
}
