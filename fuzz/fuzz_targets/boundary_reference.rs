//! The boundary criteria against a direct reference: for every point of a fuzzed cloud, the
//! angle and half-disc criteria equal their definitions computed independently (brute-force
//! neighbours, the normal from nalgebra's eigenvectors, angles by `atan2` in another frame),
//! wherever the inputs are not on a knife edge (a tie at the k-th neighbour, a normal that is
//! not well defined, a neighbour at the coincidence threshold).
#![no_main]

use std::f64::consts::{PI, TAU};

use glam::DVec3;
use libfuzzer_sys::fuzz_target;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use tvfill_core::{boundary_criteria, Cloud};

mod common;

/// As the code's: neighbours nearer in projection than this share of the farthest are dropped.
const COINCIDENT: f64 = 1e-4;

fuzz_target!(|data: &[u8]| {
    let Some((&k, rest)) = data.split_first() else { return };
    let k = 3 + k as usize % 14;
    let points = common::cloud(rest, 1.0);
    if points.len() <= k || !points.iter().all(|p| p.is_finite()) {
        return;
    }
    let criteria = boundary_criteria(&Cloud::new(&points).expect("finite"), k).expect("valid input");
    for (i, &p) in points.iter().enumerate() {
        let Some((angle, half_disc)) = reference(&points, i, k) else { continue };
        assert!(
            (criteria.angle[i] - angle).abs() < 1e-7,
            "point {i}: angle {} against {angle}",
            criteria.angle[i]
        );
        assert!(
            (criteria.half_disc[i] - half_disc).abs() < 1e-7,
            "point {i} at {p}: half disc {} against {half_disc}",
            criteria.half_disc[i]
        );
    }
});

fn reference(points: &[DVec3], i: usize, k: usize) -> Option<(f64, f64)> {
    let centre = points[i];
    let mut order: Vec<(f64, usize)> = points
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != i)
        .map(|(j, q)| ((*q - centre).length_squared(), j))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    if k < order.len() && order[k].0 - order[k - 1].0 <= 1e-9 * (1.0 + order[k].0) {
        return None; // a tie at the k-th neighbour
    }
    let offsets: Vec<DVec3> = order[..k].iter().map(|&(_, j)| points[j] - centre).collect();
    let mean = offsets.iter().copied().sum::<DVec3>() / k as f64;
    let mut covariance = Matrix3::zeros();
    for r in &offsets {
        let d = Vector3::new(r.x - mean.x, r.y - mean.y, r.z - mean.z);
        covariance += d * d.transpose();
    }
    let eigen = SymmetricEigen::new(covariance);
    let mut values: Vec<(f64, usize)> = eigen.eigenvalues.iter().copied().zip(0..3).collect();
    values.sort_by(|a, b| a.0.total_cmp(&b.0));
    if values[1].0 - values[0].0 <= 1e-6 * values[2].0.max(1e-300) {
        return None; // the normal is not well defined
    }
    let column = eigen.eigenvectors.column(values[0].1);
    let normal = DVec3::new(column[0], column[1], column[2]).normalize();
    let reach = offsets[k - 1].length();
    let helper = if normal.z.abs() < 0.6 { DVec3::Z } else { DVec3::X };
    let a = (helper - normal * normal.dot(helper)).normalize();
    let b = normal.cross(a);
    let mut angles = Vec::new();
    let mut lengths = Vec::new();
    for r in &offsets {
        let projected = *r - r.dot(normal) * normal;
        let length = projected.length();
        let threshold = COINCIDENT * reach;
        if (length - threshold).abs() <= 1e-6 * threshold.max(1e-300) {
            return None; // at the coincidence threshold
        }
        if length > 0.0 && length >= threshold {
            angles.push(projected.dot(b).atan2(projected.dot(a)));
            lengths.push(length);
        }
    }
    if angles.len() < 3 {
        return Some((0.0, 0.0));
    }
    angles.sort_by(f64::total_cmp);
    let count = angles.len();
    let gap = (0..count)
        .map(|j| if j + 1 < count { angles[j + 1] - angles[j] } else { angles[0] + TAU - angles[j] })
        .fold(0.0f64, f64::max);
    let uniform = TAU / count as f64;
    let angle = ((gap - uniform) / (PI - uniform)).clamp(0.0, 1.0);
    let mean_radius = lengths.iter().sum::<f64>() / count as f64;
    let centroid = offsets.iter().map(|&r| r - r.dot(normal) * normal).sum::<DVec3>() / k as f64;
    let half_disc = (3.0 * PI * centroid.length() / (4.0 * mean_radius) / 1.5).clamp(0.0, 1.0);
    Some((angle, half_disc))
}
