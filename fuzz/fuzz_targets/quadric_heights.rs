//! The quadric surface projection against a direct reference: for fuzzed voters, strengths,
//! guesses, directions and scale, `quadric_heights` equals the same weighted least-squares
//! fit computed independently (brute-force neighbours, another in-plane frame, nalgebra's LU,
//! the condition number from nalgebra's eigenvalues), wherever the inputs are not on a knife
//! edge (a tie at the k-th neighbour, a condition number near the limit).
#![no_main]

use glam::DVec3;
use libfuzzer_sys::fuzz_target;
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use tvfill_core::surface::QUADRIC_NEIGHBOURS;
use tvfill_core::{quadric_heights, Cloud};

mod common;

const MAX_CONDITION: f64 = 1e8;

fuzz_target!(|data: &[u8]| {
    let Some((&head, rest)) = data.split_first() else { return };
    let (guess_bytes, rest) = rest.split_at(rest.len().min(12));
    if guess_bytes.len() < 12 {
        return;
    }
    let voters = common::cloud(rest, 1.0);
    if voters.len() < 7 || !voters.iter().all(|p| p.is_finite()) {
        return;
    }
    let guess = DVec3::new(
        (guess_bytes[0] as f64 - 128.0) / 16.0,
        (guess_bytes[1] as f64 - 128.0) / 16.0,
        (guess_bytes[2] as f64 - 128.0) / 16.0,
    );
    let direction = DVec3::new(
        guess_bytes[3] as f64 - 128.0,
        guess_bytes[4] as f64 - 128.0,
        guess_bytes[5] as f64 - 128.0,
    );
    if direction.length() < 1.0 {
        return;
    }
    let w = direction.normalize();
    let scale = 0.25 + f64::from(head % 32) / 8.0;
    let strength: Vec<f64> =
        (0..voters.len()).map(|i| 0.1 + f64::from(rest[i % rest.len()] % 10) / 10.0).collect();
    let cloud = Cloud::new(&voters).expect("finite voters");
    let heights =
        quadric_heights(&cloud, &strength, &[guess], &[direction], scale, None).expect("valid input");
    let Some(expected) = reference(&voters, &strength, guess, w, scale) else { return };
    let tolerance = 1e-6 * scale * (1.0 + expected.abs() / scale);
    assert!((heights[0] - expected).abs() <= tolerance, "{} against {expected}", heights[0]);
});

/// The height by the definition, or None on a knife edge.
fn reference(voters: &[DVec3], strength: &[f64], guess: DVec3, w: DVec3, scale: f64) -> Option<f64> {
    let k = QUADRIC_NEIGHBOURS.min(voters.len());
    let mut order: Vec<(f64, usize)> =
        voters.iter().enumerate().map(|(i, p)| ((*p - guess).length_squared(), i)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    if k < order.len() && order[k].0 - order[k - 1].0 <= 1e-9 * (1.0 + order[k].0) {
        return None; // a tie at the k-th neighbour: either may be chosen
    }
    // Another frame in the plane than the code's: the fit does not depend on it.
    let helper = if w.z.abs() < 0.6 { DVec3::Z } else { DVec3::X };
    let u = (helper - w * w.dot(helper)).normalize();
    let v = w.cross(u);
    let (mut design, mut heights, mut weights) = (Vec::new(), Vec::new(), Vec::new());
    for &(d2, j) in &order[..k] {
        let o = (voters[j] - guess) / scale;
        let (a, b) = (o.dot(u), o.dot(v));
        design.extend_from_slice(&[1.0, a, b, a * a, a * b, b * b]);
        heights.push(o.dot(w));
        weights.push((-d2 / (9.0 * scale * scale)).exp() * strength[j]);
    }
    // The fit does not change with a common factor of the weights: scaled to a largest of 1.
    let largest = weights.iter().fold(0.0f64, |m, w| m.max(*w));
    if !(largest > 1e-250) {
        return None; // every weight underflows
    }
    let mut ranked = weights.clone();
    ranked.sort_by(|a, b| b.total_cmp(a));
    if ranked.len() < 6 || ranked[5] < 1e-8 * largest {
        return None; // fewer than six voters count: the fit is ill posed either way
    }
    let rows = DMatrix::from_row_slice(k, 6, &design);
    let root = DVector::from_iterator(k, weights.iter().map(|w| (w / largest).sqrt()));
    let scaled = DMatrix::from_fn(k, 6, |r, c| rows[(r, c)] * root[r]);
    let target = DVector::from_iterator(k, heights.iter().zip(root.iter()).map(|(h, r)| h * r));
    let normal = scaled.transpose() * &scaled;
    let values = SymmetricEigen::new(normal).eigenvalues;
    if !values.iter().all(|v| v.is_finite()) {
        return None; // nalgebra's eigensolver gives NaN on weights spanning 1e-160: no reference
    }
    let (low, high) = (values.min(), values.max());
    let condition = if low > 0.0 { high / low } else { f64::INFINITY };
    if (MAX_CONDITION / 20.0..MAX_CONDITION * 20.0).contains(&condition) {
        return None; // near the limit, either fit may be chosen
    }
    let columns = if condition < MAX_CONDITION { 6 } else { 3 };
    let used = scaled.columns(0, columns).into_owned();
    // The plane of the code has a ridge of 1e-12 (of its equations' scale) on its normal
    // equations: planes whose condition number reaches 1e4 differ with it by more than 1e-8.
    let plane_normal = used.transpose() * &used;
    let plane_values = SymmetricEigen::new(plane_normal).eigenvalues;
    let plane_solid = plane_values.iter().all(|v| v.is_finite())
        && plane_values.min() >= 1e-4 * plane_values.max().max(1e-300);
    if columns == 3 && !plane_solid {
        return None;
    }
    // The normal equations by LU with full pivoting (nalgebra's SVD solve disagrees with
    // numpy's lstsq by 7e-4 on a well-conditioned 7 x 6 fit that this agrees with).
    let solution = (used.transpose() * &used).full_piv_lu().solve(&(used.transpose() * &target))?;
    Some(solution[0] * scale)
}
