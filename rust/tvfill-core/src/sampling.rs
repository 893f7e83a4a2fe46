//! What a cloud's sampling is like: its spacing `d`, the area per point, duplicates.
//!
//! Everything here can be computed from a stream of the points as well as from their tree (a
//! cloud too large for memory, read tile by tile): the sample points are chosen by a hash of
//! their coordinates, their neighbours' distances are all that is kept of them
//! ([`Sampling::of_neighbours`]), and the spacing is a sum of integers ([`quantized_sum`]),
//! the same in any order.

use glam::DVec3;
use rayon::prelude::*;

use crate::order::positions_of;
use crate::tree::KdTree;

/// Neighbours nearer than this fraction of the cloud's typical distance to its 8th nearest
/// neighbour count as the same sample, not as a spacing: merged scans hold duplicates, exact
/// or nearly so, and with every point of a holed plane given twice the mean nearest-neighbour
/// distance would be 0 (no scale could be chosen). No point of the test shapes, Fandisk's vertices or a
/// 20k sample of it has a neighbour that near; 1.8 % of uniformly random points do.
pub const DUPLICATE_FRACTION: f64 = 0.05;

/// Up to this many sample points: enough for a typical neighbour distance.
pub const SAMPLE_POINTS: usize = 1024;

/// The distances to this many nearest neighbours are kept per sample point.
pub const SAMPLE_NEIGHBOURS: usize = 16;

/// What the sample points tell of a cloud's sampling.
#[derive(Debug, Clone, Copy)]
pub struct Sampling {
    /// The squared distance within which two points count as duplicates: the square of
    /// [`DUPLICATE_FRACTION`] of the median distance to the 8th nearest neighbour (-1 with no
    /// neighbours).
    pub duplicate_floor2: f64,
    /// The surface area per point: the area of the disc reaching the 8th nearest neighbour,
    /// divided by 8 (median). On a surface sampled at random it is the true area per point
    /// (4 % under); on an even sampling about 0.8 of it.
    pub area_per_point: f64,
    /// The share of the points with a duplicate (a neighbour within the floor).
    pub duplicate_share: f64,
    /// The mean distance from these points to their nearest non-duplicate: the spacing `d`
    /// estimated from them (on uniformly random points the mean of 1024 is within 2 % of the
    /// whole cloud's, one standard deviation).
    pub spacing_estimate: f64,
    /// The coefficient of variation of their distances to their nearest neighbours: low on a
    /// regular sampling however anisotropic (a scan's rows), about 0.5 on a random one.
    pub nearest_variation: f64,
}

impl Sampling {
    /// The statistics of sample points from their distances to their nearest other points:
    /// `rows` of `width` ascending distances each, one row per sample point.
    pub fn of_neighbours(rows: &[f64], width: usize) -> Sampling {
        let samples = rows.len().checked_div(width).unwrap_or(0);
        if samples == 0 {
            return Sampling {
                duplicate_floor2: -1.0,
                area_per_point: 0.0,
                duplicate_share: 0.0,
                spacing_estimate: 0.0,
                nearest_variation: 0.0,
            };
        }
        let k = 8.min(width);
        let rows: Vec<&[f64]> = rows.chunks_exact(width).collect();
        let mut reach: Vec<f64> = rows.iter().map(|row| row[k - 1]).collect();
        reach.sort_by(f64::total_cmp);
        let median = reach[samples / 2];
        let floor = DUPLICATE_FRACTION * median;
        let duplicated = rows.iter().filter(|row| row[0] <= floor).count();
        // The nearest non-duplicate among the row (a point with more duplicates than the row
        // holds tells nothing of the spacing and is left out).
        let distinct: Vec<f64> =
            rows.iter().filter_map(|row| row.iter().copied().find(|&r| r > floor)).collect();
        let nearest: Vec<f64> = rows.iter().map(|row| row[0]).collect();
        let mean = nearest.iter().sum::<f64>() / samples as f64;
        let variance = nearest.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / samples as f64;
        Sampling {
            duplicate_floor2: floor * floor,
            area_per_point: std::f64::consts::PI * median * median / k as f64,
            duplicate_share: duplicated as f64 / samples as f64,
            spacing_estimate: if distinct.is_empty() {
                0.0
            } else {
                distinct.iter().sum::<f64>() / distinct.len() as f64
            },
            nearest_variation: if mean > 0.0 { variance.sqrt() / mean } else { 0.0 },
        }
    }

    /// The unit the spacing's distances are counted in ([`spacing_quantum`]).
    pub fn quantum(&self) -> f64 {
        spacing_quantum(self.area_per_point)
    }
}

/// The unit the spacing's distances are counted in ([`quantized_sum`]): the power of two
/// 2^-60 of the typical neighbour distance (the root of `area_per_point`), so that the sum is
/// exact to about 1e-18 of `d`.
pub fn spacing_quantum(area_per_point: f64) -> f64 {
    let typical = area_per_point.sqrt();
    if !typical.is_normal() {
        return f64::MIN_POSITIVE;
    }
    let exponent = ((typical.to_bits() >> 52) & 0x7ff) as i32 - 1023;
    2f64.powi((exponent - 60).max(-1022))
}

/// A hash of a point's coordinates (their bits, mixed): it picks the sample points, the same
/// ones for any order of the points.
pub fn coordinate_hash(point: DVec3) -> u64 {
    let mix = |v: u64| {
        let mut z = v.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    mix(point.z.to_bits() ^ mix(point.y.to_bits() ^ mix(point.x.to_bits())))
}

/// The input indices of the sample points: the [`SAMPLE_POINTS`] points of smallest
/// (coordinate hash, index), in that order.
pub fn sample_indices(points: &[DVec3]) -> Vec<u32> {
    let smallest = |mut keys: Vec<(u64, u32)>| {
        if keys.len() > SAMPLE_POINTS {
            keys.select_nth_unstable(SAMPLE_POINTS);
            keys.truncate(SAMPLE_POINTS);
        }
        keys
    };
    let candidates: Vec<(u64, u32)> = points
        .par_chunks(1 << 16)
        .enumerate()
        .flat_map_iter(|(c, chunk)| {
            let first = c << 16;
            smallest(
                chunk.iter().enumerate().map(|(i, &p)| (coordinate_hash(p), (first + i) as u32)).collect(),
            )
        })
        .collect();
    let mut keys = smallest(candidates);
    keys.sort_unstable();
    keys.into_iter().map(|(_, i)| i).collect()
}

/// [`Sampling`] of a cloud from its sample points' nearest neighbours in its tree.
pub(crate) fn sampled(points: &[DVec3], tree: &KdTree) -> Sampling {
    let width = SAMPLE_NEIGHBOURS.min(tree.len().saturating_sub(1));
    let position_of = positions_of(tree.original());
    let mut rows = Vec::new();
    let mut best = vec![(0.0f64, 0u32); width];
    for i in sample_indices(points) {
        let p = position_of[i as usize] as usize;
        tree.nearest(tree.points()[p], Some(p), &mut best);
        rows.extend(best.iter().map(|&(d2, _)| d2.sqrt()));
    }
    Sampling::of_neighbours(&rows, width)
}

/// The distance from the tree's point at `position` to its nearest point beyond `floor2`
/// (0 if there is none).
pub(crate) fn nearest_distinct(tree: &KdTree, position: usize, floor2: f64) -> f64 {
    let mut best = [(0.0f64, 0u32)];
    let found = tree.nearest_beyond(tree.points()[position], Some(position), floor2, &mut best);
    if found == 1 {
        best[0].0.sqrt()
    } else {
        0.0
    }
}

/// A sum of distances as whole multiples of `quantum` (each rounded down; capped at 2^80 of
/// them): exact, so the same in any order and for any split of the points into parts.
pub fn quantized_sum(distances: impl Iterator<Item = f64>, quantum: f64) -> u128 {
    const CAP: f64 = (1u128 << 80) as f64;
    distances.map(|r| (r / quantum).floor().min(CAP) as u128).sum()
}

/// The spacing from a [`quantized_sum`] over `count` points.
pub fn spacing_from_sum(sum: u128, count: usize, quantum: f64) -> f64 {
    sum as f64 * quantum / count as f64
}

/// The cloud's spacing: the mean distance from each point to its nearest point that is not
/// a duplicate of it (nearer than `sqrt(floor2)`: see [`Sampling::duplicate_floor2`]).
pub(crate) fn tree_spacing(tree: &KdTree, sampling: &Sampling) -> f64 {
    let nearest: Vec<f64> = (0..tree.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|p| nearest_distinct(tree, p, sampling.duplicate_floor2))
        .collect();
    let quantum = sampling.quantum();
    spacing_from_sum(quantized_sum(nearest.into_iter(), quantum), tree.len(), quantum)
}
