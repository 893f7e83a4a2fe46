//! What a cloud's sampling is like: its spacing `d`, the area per point, duplicates.

use rayon::prelude::*;

use crate::tree::KdTree;

/// Neighbours nearer than this fraction of the cloud's typical distance to its 8th nearest
/// neighbour count as the same sample, not as a spacing: merged scans hold duplicates, exact
/// or nearly so, and with every point of a holed plane given twice the mean nearest-neighbour
/// distance would be 0 (no scale could be chosen). No point of the test shapes, Fandisk's vertices or a
/// 20k sample of it has a neighbour that near; 1.8 % of uniformly random points do.
pub const DUPLICATE_FRACTION: f64 = 0.05;

/// Points up to 1024 spread over the tree: enough for a typical neighbour distance.
const SPACING_SAMPLES: usize = 1024;

/// What points spread over a tree tell of its sampling.
#[derive(Debug, Clone, Copy)]
pub struct Sampling {
    /// The squared distance within which two points count as duplicates: [`DUPLICATE_FRACTION`]²
    /// of the median squared distance to the 8th nearest neighbour (-1 with no neighbours).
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
}

/// [`Sampling`] from the 8 nearest neighbours (fewer in a smaller tree) of up to
/// [`SPACING_SAMPLES`] points spread over the tree.
pub(crate) fn sampled(tree: &KdTree) -> Sampling {
    let n = tree.len();
    let k = 8.min(n.saturating_sub(1));
    if k == 0 {
        return Sampling {
            duplicate_floor2: -1.0,
            area_per_point: 0.0,
            duplicate_share: 0.0,
            spacing_estimate: 0.0,
        };
    }
    let samples = n.min(SPACING_SAMPLES);
    let reach: Vec<(f64, f64)> = (0..samples)
        .map(|s| {
            let p = s * n / samples;
            let mut best = [(0.0f64, 0u32); 8];
            tree.nearest(tree.points()[p], Some(p), &mut best[..k]);
            (best[0].0, best[k - 1].0)
        })
        .collect();
    let mut reach2: Vec<f64> = reach.iter().map(|&(_, far)| far).collect();
    reach2.sort_by(f64::total_cmp);
    let median = reach2[samples / 2];
    let duplicate_floor2 = DUPLICATE_FRACTION * DUPLICATE_FRACTION * median;
    let duplicated = reach.iter().filter(|&&(near, _)| near <= duplicate_floor2).count();
    Sampling {
        duplicate_floor2,
        area_per_point: std::f64::consts::PI * median / k as f64,
        duplicate_share: duplicated as f64 / samples as f64,
        spacing_estimate: spacing_estimate(tree, samples, duplicate_floor2),
    }
}

/// The mean distance from `samples` of the tree's points to their nearest points beyond
/// `floor2` ([`tree_spacing`] from a sample). The points are taken at scattered tree positions:
/// taken every `n / samples` positions, as [`sampled`] takes them, they sit where the tree's
/// cells begin, and on 200,000 uniformly random points their mean came out 10 % over.
fn spacing_estimate(tree: &KdTree, samples: usize, floor2: f64) -> f64 {
    let n = tree.len();
    if samples == n {
        return tree_spacing(tree, floor2);
    }
    // A multiplicative hash of the sample's number: spread over the positions, fixed.
    let positions = (0..samples as u64).map(|s| (s.wrapping_mul(0x9E37_79B9_7F4A_7C15) % n as u64) as usize);
    positions.map(|p| nearest_distinct(tree, p, floor2)).sum::<f64>() / samples as f64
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

/// The cloud's spacing: the mean distance from each point to its nearest point that is not
/// a duplicate of it (nearer than `sqrt(floor2)`: see [`duplicate_floor2`]), summed in a fixed
/// order.
pub(crate) fn tree_spacing(tree: &KdTree, floor2: f64) -> f64 {
    let nearest: Vec<f64> = (0..tree.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|p| nearest_distinct(tree, p, floor2))
        .collect();
    nearest.iter().sum::<f64>() / tree.len() as f64
}
