//! Per-point hole-boundary criteria (docs/method.md §3, the paper's Eqs. 3–5) on the k nearest
//! neighbours of every point.
//!
//! Every point's neighbours are projected onto its tangent plane, whose normal is the local
//! PCA normal (the least principal direction of the neighbourhood). Measured on a 90° edge,
//! the voted normal `e1` is one of the two face normals: projecting onto that face flattens
//! the other face onto the edge line and leaves an empty half-plane, so edge points look like
//! boundary points. The PCA normal bisects the faces and both project onto a full disc.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use glam::DVec3;

use crate::cloud::Cloud;
use crate::eigen::{any_orthogonal, eigh3_batch, Eigen3};
use crate::order::by_blocks;
use crate::sampling::{nearest_distinct, quantized_sum, spacing_from_sum, Sampling};
use crate::sym3::Sym3;
use crate::{Error, Result};

/// Neighbours nearer to the point in projection than this fraction of the farthest neighbour's
/// distance are dropped: they carry no direction.
const COINCIDENT: f64 = 1e-4;

/// The boundary criteria of every point, in input order.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundaryCriteria {
    /// Maximum-angle criterion `f_θ = (θ_max − 2π/k)/(π − 2π/k)`, clamped to `[0, 1]`.
    pub angle: Vec<f64>,
    /// Half-disc criterion `f_g = 3π‖g − p‖/(4 r̄)` divided by 1.5 (its value on a half disc),
    /// clamped to `[0, 1]`.
    pub half_disc: Vec<f64>,
    /// Shape criterion `f_T = 9(η1 − η2)(η2 − η3)` of the Gaussian-weighted covariance of the
    /// neighbourhood, clamped to `[0, 1]`: 0 inside a surface, about 1 on a straight border.
    pub shape: Vec<f64>,
    /// Mean projected neighbour distance `r̄`.
    pub mean_radius: Vec<f64>,
    /// Unit direction (in the tangent plane) pointing into the middle of the largest empty sector.
    pub gap_direction: Vec<DVec3>,
    /// The PCA normal used for the projection (unoriented).
    pub normal: Vec<DVec3>,
    /// The two neighbours that bound the largest empty sector, `[start, end]` counter-clockwise
    /// about `normal` (input indices).
    pub gap_neighbours: Vec<[u32; 2]>,
    /// Distance of the point from the least-squares plane of its neighbours (their centroid,
    /// `normal`): large for a point off the surface, such as a stray point above a scan.
    pub height: Vec<f64>,
    /// Root-mean-square distance of the neighbours from that plane (`√(η3 / k)`).
    pub roughness: Vec<f64>,
    /// The cloud's spacing `d` (mean nearest-neighbour distance, duplicates aside: see
    /// [`crate::sampling::DUPLICATE_FRACTION`]), computed on the way.
    pub spacing: f64,
    /// The surface area per point and the share of points with a duplicate, as
    /// [`crate::TensorField`] has them (from the same points spread over the cloud).
    pub area_per_point: f64,
    pub duplicate_share: f64,
}

/// The rows of this many points (tree positions) are computed at a time, then put in their
/// columns: no list of every row is held beside the columns (112 bytes a point).
const ROWS_AT_ONCE: usize = 1 << 16;

impl BoundaryCriteria {
    /// `n` points' criteria, all zero, with the cloud's sampling statistics.
    fn zeros(n: usize, sampling: &Sampling) -> Self {
        BoundaryCriteria {
            angle: vec![0.0; n],
            half_disc: vec![0.0; n],
            shape: vec![0.0; n],
            mean_radius: vec![0.0; n],
            gap_direction: vec![DVec3::ZERO; n],
            normal: vec![DVec3::ZERO; n],
            gap_neighbours: vec![[0; 2]; n],
            height: vec![0.0; n],
            roughness: vec![0.0; n],
            spacing: 0.0,
            area_per_point: sampling.area_per_point,
            duplicate_share: sampling.duplicate_share,
        }
    }

    /// Point `i`'s criteria set to `row`.
    fn put(&mut self, i: usize, row: &Row) {
        self.angle[i] = row.angle;
        self.half_disc[i] = row.half_disc;
        self.shape[i] = row.shape;
        self.mean_radius[i] = row.mean_radius;
        self.gap_direction[i] = row.gap_direction;
        self.normal[i] = row.normal;
        self.gap_neighbours[i] = row.gap_neighbours;
        self.height[i] = row.height;
        self.roughness[i] = row.roughness;
    }
}

/// Everything computed for one point (one row of [`BoundaryCriteria`]).
#[derive(Debug, Clone, Copy)]
struct Row {
    angle: f64,
    half_disc: f64,
    shape: f64,
    mean_radius: f64,
    gap_direction: DVec3,
    normal: DVec3,
    gap_neighbours: [u32; 2],
    height: f64,
    roughness: f64,
}

impl Default for Row {
    fn default() -> Row {
        Row {
            angle: 0.0,
            half_disc: 0.0,
            shape: 0.0,
            mean_radius: 0.0,
            gap_direction: DVec3::ZERO,
            normal: DVec3::Z,
            gap_neighbours: [0, 0],
            height: 0.0,
            roughness: 0.0,
        }
    }
}

/// The covariance of `offsets` (relative to the point) about their mean, and their
/// Gaussian-weighted covariance about the weighted centroid (the point itself included, with
/// weight 1; scale = the farthest neighbour): on a jittered grid its shape criterion reads
/// 0.89 on a straight border row and 0.03 inside, where the first-pass tensor reads 0.02 and 0.01.
fn covariances(offsets: &[DVec3], weights: &mut Vec<f64>) -> [Sym3; 2] {
    let mean = offsets.iter().copied().sum::<DVec3>() / offsets.len() as f64;
    let mut covariance = Sym3::ZERO;
    for &r in offsets {
        covariance.add_scaled(&Sym3::outer(r - mean, 1.0), 1.0);
    }
    let scale2 = offsets.iter().map(|r| r.length_squared()).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    weights.clear();
    weights.extend(offsets.iter().map(|r| (-r.length_squared() / scale2).exp()));
    let total: f64 = 1.0 + weights.iter().sum::<f64>();
    let centroid = offsets.iter().zip(weights.iter()).map(|(&r, &w)| r * w).sum::<DVec3>() / total;
    let mut weighted = Sym3::outer(centroid, 1.0); // the point itself, at offset 0
    for (&r, &w) in offsets.iter().zip(weights.iter()) {
        weighted.add_scaled(&Sym3::outer(r - centroid, 1.0), w);
    }
    [covariance, weighted]
}

/// The shape criterion `f_T = 9(η1 − η2)(η2 − η3)` of a weighted covariance's decomposition.
fn shape_criterion(weighted: &Eigen3) -> f64 {
    let values = weighted.values.map(|v| v.max(0.0).sqrt());
    let sum = values[0] + values[1] + values[2];
    if sum > 0.0 {
        let eta = values.map(|v| v / sum);
        (9.0 * (eta[0] - eta[1]) * (eta[1] - eta[2])).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// A neighbour projected onto the point's tangent plane.
#[derive(Debug, Clone, Copy)]
struct Around {
    /// [`pseudo_angle`] of its direction.
    key: f64,
    length: f64,
    index: u32,
    x: f64,
    y: f64,
}

/// A strictly increasing function of `atan2(y, x)`, in `(-2, 2]`, without trigonometry.
#[inline]
fn pseudo_angle(x: f64, y: f64) -> f64 {
    let r = x / (x.abs() + y.abs());
    if y >= 0.0 {
        1.0 - r
    } else {
        r - 1.0
    }
}

/// The criteria of one point from its neighbours (`offsets` relative to it, input `indices`)
/// and the decompositions of their two covariances.
/// `around` is scratch space.
fn criteria(
    offsets: &[DVec3],
    indices: &[u32],
    [covariance, weighted]: [&Eigen3; 2],
    reach: f64,
    around: &mut Vec<Around>,
) -> Row {
    let normal = covariance.vectors[2];
    let shape = shape_criterion(weighted);
    let mean = offsets.iter().copied().sum::<DVec3>() / offsets.len() as f64;
    let height = mean.dot(normal).abs();
    let roughness = (covariance.values[2].max(0.0) / offsets.len() as f64).sqrt();
    let a = any_orthogonal(normal);
    let b = normal.cross(a);
    // Every neighbour that is not on top of the point, projected into the frame (a, b).
    around.clear();
    around.extend(offsets.iter().zip(indices).filter_map(|(&r, &j)| {
        let projected = r - r.dot(normal) * normal;
        let length = projected.length();
        let (x, y) = (projected.dot(a), projected.dot(b));
        (length > 0.0 && length >= COINCIDENT * reach).then(|| Around {
            key: pseudo_angle(x, y),
            length,
            index: j,
            x,
            y,
        })
    }));
    if around.len() < 3 {
        // All neighbours on top of the point: nothing to say about a boundary.
        return Row { normal, shape, height, roughness, ..Row::default() };
    }
    around.sort_by(|p, q| p.key.total_cmp(&q.key).then(p.index.cmp(&q.index)));
    let count = around.len();
    // The gap after neighbour i (counter-clockwise) to the next, the last one wrapping around,
    // compared by a strictly increasing function of its angle: one arctangent per point, not
    // one per neighbour (measured: 13 % of the criteria's time). Opposite directions differ by
    // exactly 2 in pseudo-angle, so the keys tell whether a gap exceeds a half turn, which the
    // sign of a cross product of two nearly parallel directions could not.
    let gap_after = |i: usize| {
        let (p, q) = (&around[i], &around[(i + 1) % count]);
        let turn = if i + 1 < count { q.key - p.key } else { q.key + 4.0 - p.key };
        let (sin, cos) = (p.x * q.y - p.y * q.x, p.x * q.x + p.y * q.y); // times the lengths
        let beyond_half = turn > 2.0;
        let r = cos / (cos.abs() + sin.abs());
        (if beyond_half { 3.0 + r } else { 1.0 - r }, sin, cos, beyond_half)
    };
    let (mut widest, mut widest_key) = (count - 1, gap_after(count - 1).0);
    for i in 0..count - 1 {
        let key = gap_after(i).0;
        if key > widest_key {
            (widest, widest_key) = (i, key);
        }
    }
    let (_, sin, cos, beyond_half) = gap_after(widest);
    let turned = sin.atan2(cos);
    let gap = match (beyond_half, turned < 0.0) {
        (true, true) => turned + TAU,
        (false, true) if turned < -FRAC_PI_2 => turned + TAU, // a half turn, rounded below -π
        (false, true) => 0.0,                                 // no turn, rounded below 0
        _ => turned,
    };
    let uniform = TAU / count as f64;
    let angle = ((gap - uniform) / (PI - uniform)).clamp(0.0, 1.0);
    // The start of the gap turned by half of it.
    let start = &around[widest];
    let (half_sin, half_cos) = (0.5 * gap).sin_cos();
    let (x, y) = ((start.x * half_cos - start.y * half_sin), (start.x * half_sin + start.y * half_cos));
    let gap_direction = (a * x + b * y) / x.hypot(y);

    let mean_radius = around.iter().map(|n| n.length).sum::<f64>() / count as f64;
    let centroid = offsets.iter().map(|&r| r - r.dot(normal) * normal).sum::<DVec3>() / offsets.len() as f64;
    let half_disc = (3.0 * PI * centroid.length() / (4.0 * mean_radius) / 1.5).clamp(0.0, 1.0);
    Row {
        angle,
        half_disc,
        shape,
        mean_radius,
        gap_direction,
        normal,
        gap_neighbours: [around[widest].index, around[(widest + 1) % count].index],
        height,
        roughness,
    }
}

fn check_k(points: usize, k: usize) -> Result<()> {
    if k < 3 {
        return Err(Error::parameter(format!("k must be at least 3, got {k}")));
    }
    if points <= k {
        return Err(Error::too_few(format!(
            "the boundary criteria need more than k={k} points, got {points}"
        )));
    }
    Ok(())
}

/// The boundary criteria of every point of `cloud` over its `k` nearest neighbours (at least 3, and
/// fewer than the points).
///
/// ```
/// use glam::DVec3;
/// use tvfill_core::{boundary_criteria, Cloud};
///
/// // A 20 x 20 grid: a point on its border has a half turn free of neighbours, one inside a
/// // quarter turn at most.
/// let grid: Vec<DVec3> = (0..400).map(|i| DVec3::new((i % 20) as f64, (i / 20) as f64, 0.0)).collect();
/// let criteria = boundary_criteria(&Cloud::new(&grid)?, 16)?;
/// assert_eq!(criteria.angle[10], 1.0);
/// assert!(criteria.angle[210] < 0.2);
/// # Ok::<(), tvfill_core::Error>(())
/// ```
pub fn boundary_criteria(cloud: &Cloud, k: usize) -> Result<BoundaryCriteria> {
    let (tree, points) = (cloud.tree(), cloud.points());
    check_k(points.len(), k)?;
    // First the neighbours and covariances of a block of points, then all their
    // decompositions four at a time, then the angles; the spacing comes from the same search.
    let sampling = cloud.sampling();
    let floor2 = sampling.duplicate_floor2;
    let quantum = sampling.quantum();
    let mut found = BoundaryCriteria::zeros(points.len(), &sampling);
    let mut nearest_sum = 0u128;
    for start in (0..points.len()).step_by(ROWS_AT_ONCE) {
        let count = ROWS_AT_ONCE.min(points.len() - start);
        let rows = by_blocks(count, 1, 64, (0.0, Row::default()), |first, out| {
            let first = start + first;
            let mut best = vec![(0.0f64, 0u32); k];
            let mut offsets = Vec::with_capacity(k * out.len());
            let mut indices = Vec::with_capacity(k * out.len());
            let mut matrices = Vec::with_capacity(2 * out.len());
            let mut weights = Vec::with_capacity(k);
            let mut around = Vec::with_capacity(k);
            for (p, (nearest, _)) in (first..).zip(out.iter_mut()) {
                let centre = tree.points()[p];
                tree.nearest(centre, Some(p), &mut best);
                // The spacing's distance, as `tree_spacing` finds it: to the nearest non-duplicate.
                *nearest = match best.iter().find(|&&(d2, _)| d2 > floor2) {
                    Some(&(d2, _)) => d2.sqrt(),
                    None => nearest_distinct(tree, p, floor2),
                };
                // Offsets relative to the point keep full precision far from the origin.
                offsets.extend(best.iter().map(|&(_, j)| points[j as usize] - centre));
                indices.extend(best.iter().map(|&(_, j)| j));
                matrices.extend(covariances(&offsets[offsets.len() - k..], &mut weights));
            }
            let eigen = eigh3_batch(&matrices);
            for (b, (_, row)) in out.iter_mut().enumerate() {
                let range = b * k..(b + 1) * k;
                let reach = offsets[range.end - 1].length(); // the farthest neighbour
                let decomposed = [&eigen[2 * b], &eigen[2 * b + 1]];
                *row = criteria(&offsets[range.clone()], &indices[range], decomposed, reach, &mut around);
            }
        });
        // Summed as `spacing` sums them, for the same value to the last bit.
        nearest_sum += quantized_sum(rows.iter().map(|row| row.0), quantum);
        for (p, (_, row)) in (start..).zip(&rows) {
            found.put(tree.original()[p] as usize, row);
        }
    }
    found.spacing = spacing_from_sum(nearest_sum, points.len(), quantum);
    cloud.remember_spacing(found.spacing);
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pseudo_angle_increases_with_the_angle_and_gains_2_per_half_turn() {
        let angles: Vec<f64> = (0..200_000).map(|i| -PI + TAU * (i as f64 + 0.5) / 200_000.0).collect();
        let keys: Vec<f64> = angles.iter().map(|t| pseudo_angle(t.cos(), t.sin())).collect();
        assert!(keys.windows(2).all(|w| w[0] < w[1]));
        for (t, key) in angles.iter().zip(&keys).filter(|(t, _)| **t < 0.0) {
            let opposite = pseudo_angle((t + PI).cos(), (t + PI).sin());
            assert!((opposite - key - 2.0).abs() < 1e-12, "{t}");
        }
    }

    /// The direction into the largest gap of neighbours at these angles around a point on the
    /// plane z = 0, and the neighbours bounding it.
    fn widest_gap(angles: &[f64]) -> (DVec3, [u32; 2]) {
        let offsets: Vec<DVec3> = angles.iter().map(|t| DVec3::new(t.cos(), t.sin(), 0.0)).collect();
        let indices: Vec<u32> = (0..offsets.len() as u32).collect();
        let flat = Eigen3 { values: [1.0, 1.0, 0.0], vectors: [DVec3::X, DVec3::Y, DVec3::Z] };
        let row = criteria(&offsets, &indices, [&flat, &flat], 1.0, &mut Vec::new());
        (row.gap_direction, row.gap_neighbours)
    }

    fn at(angle: f64) -> DVec3 {
        DVec3::new(angle.cos(), angle.sin(), 0.0)
    }

    #[test]
    fn the_widest_gap_is_found_beyond_a_half_turn_and_between_parallel_neighbours() {
        // A narrow sector: the gap is 2π − 1, from the neighbour at 1.1 round to the one at 0.1.
        let (direction, ends) = widest_gap(&[0.1, 0.3, 0.5, 0.7, 1.1]);
        assert!((direction - at(1.1 + 0.5 * (TAU - 1.0))).length() < 1e-12 && ends == [4, 0]);
        // Neighbours along the same direction (a cross product of 0 or of rounding noise) are
        // no gap at all.
        let t = 0.2_f64;
        let (direction, ends) = widest_gap(&[t, t + 1e-17, t + 1e-16, 1.0, 2.0, 3.0, 3.8]);
        assert!((direction - at(3.8 + 0.5 * (TAU - 3.8 + t))).length() < 1e-12 && ends == [6, 0]);
        // A half disc: the gap is the half turn from the neighbour at π to the one at 0.
        let (direction, ends) = widest_gap(&[0.0, 0.5, 1.5, 2.5, PI]);
        assert!((direction - at(1.5 * PI)).length() < 1e-12 && ends == [4, 0]);
    }
}
