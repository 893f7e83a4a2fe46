//! A kd-tree for exact k-nearest-neighbour and fixed-radius queries in 3-D.
//!
//! The tree splits at the median of the widest axis, so it is a complete binary tree of a
//! known height: internal nodes are stored in pre-order in one array (a subtree of height
//! `h` occupies `2^h - 1` consecutive slots), and every node's range of points follows from
//! halving counts. That makes the build recursive over disjoint slices and so parallel
//! without locks. Points are stored in tree order, which keeps each leaf contiguous and puts
//! nearby points next to each other in memory, like a space-filling curve.
//!
//! The tree is a function of the point *set*: ties at a split are broken by the full
//! coordinates and each leaf is sorted lexicographically, so permuting the input gives the
//! same tree, the same traversal order and therefore bit-identical sums downstream.
//! Queries use the incremental cell distance of Arya and Mount (as in nanoflann) to prune.

use std::cmp::Ordering;
use std::ops::Range;

use glam::DVec3;
use rayon::prelude::*;

use crate::{Error, Result};

/// Most points in a leaf.
const LEAF_SIZE: usize = 12;
/// Below this many points a subtree is built on the current thread.
const PARALLEL_BUILD_MIN: usize = 1 << 14;
/// Below this many points a subtree's leaves are processed on the current thread.
const PARALLEL_LEAVES_MIN: usize = 256;

#[derive(Debug, Clone, Copy, Default)]
struct Split {
    dim: usize,
    value: f64,
}

/// An internal node's two children, as seen from a query point.
struct Children {
    /// The split axis.
    dim: usize,
    /// How far the query lies beyond the split plane (negative: on the left side).
    diff: f64,
    /// The first tree position of the right child.
    mid: usize,
    left: usize,
    right: usize,
}

/// A static kd-tree over a set of points.
#[derive(Debug, Clone)]
pub struct KdTree {
    points: Vec<DVec3>,
    original: Vec<u32>,
    splits: Vec<Split>,
    height: u32,
}

#[inline]
fn lexicographic(a: DVec3, b: DVec3) -> Ordering {
    a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)).then(a.z.total_cmp(&b.z))
}

/// Checks that `points` can be indexed: not too many and all finite.
pub(crate) fn check_points(points: &[DVec3], name: &str) -> Result<()> {
    if points.len() >= u32::MAX as usize {
        return Err(Error::invalid(format!("{name}: at most {} points are supported", u32::MAX - 1)));
    }
    if let Some(row) = points.iter().position(|p| !p.is_finite()) {
        return Err(Error::invalid(format!(
            "{name} contain NaN or infinite coordinates (first at row {row})"
        )));
    }
    Ok(())
}

/// A point and its input index, moved together while building (no indirection, so the
/// partitioning streams through memory).
type Entry = (DVec3, u32);

fn entry_order(a: &Entry, b: &Entry) -> Ordering {
    lexicographic(a.0, b.0).then(a.1.cmp(&b.1))
}

fn build_node(entries: &mut [Entry], splits: &mut [Split], height: u32) {
    if height == 0 {
        entries.sort_unstable_by(entry_order);
        return;
    }
    let (lo, hi) =
        entries.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), e| (lo.min(e.0), hi.max(e.0)));
    let extent = hi - lo;
    let dim = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let mid = entries.len() / 2;
    entries.select_nth_unstable_by(mid, |a, b| a.0[dim].total_cmp(&b.0[dim]).then_with(|| entry_order(a, b)));
    splits[0] = Split { dim, value: entries[mid].0[dim] };
    let parallel = entries.len() >= PARALLEL_BUILD_MIN;
    let (left, right) = entries.split_at_mut(mid);
    let (left_splits, right_splits) = splits[1..].split_at_mut((1 << (height - 1)) - 1);
    if parallel {
        rayon::join(
            || build_node(left, left_splits, height - 1),
            || build_node(right, right_splits, height - 1),
        );
    } else {
        build_node(left, left_splits, height - 1);
        build_node(right, right_splits, height - 1);
    }
}

/// The best candidates seen so far, sorted by (squared distance, input index).
struct KBest<'a> {
    slots: &'a mut [(f64, u32)],
    len: usize,
    /// The squared distance a candidate must not exceed to enter (infinite until full).
    worst: f64,
    /// The squared distance a candidate must exceed to enter (-1: none).
    floor: f64,
}

impl KBest<'_> {
    #[inline]
    fn new(slots: &mut [(f64, u32)], floor: f64) -> KBest<'_> {
        KBest { slots, len: 0, worst: f64::INFINITY, floor }
    }

    /// Inserts a candidate with `d2 <= self.worst`.
    #[inline]
    fn push(&mut self, d2: f64, index: u32) {
        let k = self.slots.len();
        let before = |slot: &(f64, u32)| d2 < slot.0 || (d2 == slot.0 && index < slot.1);
        if self.len == k && !before(&self.slots[k - 1]) {
            return; // a tie with the worst, and not a smaller index
        }
        let mut at = self.len.min(k - 1);
        while at > 0 && before(&self.slots[at - 1]) {
            self.slots[at] = self.slots[at - 1];
            at -= 1;
        }
        self.slots[at] = (d2, index);
        self.len = (self.len + 1).min(k);
        if self.len == k {
            self.worst = self.slots[k - 1].0;
        }
    }
}

impl KdTree {
    /// Builds the tree (in parallel on the current rayon pool).
    pub fn new(points: &[DVec3]) -> Result<KdTree> {
        check_points(points, "points")?;
        let n = points.len();
        let mut height = 0u32;
        while n.div_ceil(1 << height) > LEAF_SIZE {
            height += 1;
        }
        let mut entries: Vec<Entry> = points.par_iter().enumerate().map(|(i, &p)| (p, i as u32)).collect();
        let mut splits = vec![Split::default(); (1usize << height) - 1];
        build_node(&mut entries, &mut splits, height);
        let (tree_points, original) = entries.into_par_iter().unzip();
        Ok(KdTree { points: tree_points, original, splits, height })
    }

    /// What points spread over the tree tell of its sampling ([`Sampled`]).
    pub fn sampled(&self) -> Sampled {
        sampled(self)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The points in tree order.
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    /// For each tree position, the index of that point in the input.
    pub fn original(&self) -> &[u32] {
        &self.original
    }

    /// The `k = best.len()` nearest points to `query` as (squared distance, *input* index),
    /// nearest first, ties broken by the smaller input index, so the answer does not depend on
    /// the tree's shape. `exclude` (a tree position) is skipped. Writes `min(k, available)`
    /// results and returns that count.
    pub fn nearest(&self, query: DVec3, exclude: Option<usize>, best: &mut [(f64, u32)]) -> usize {
        self.nearest_beyond(query, exclude, -1.0, best)
    }

    /// [`KdTree::nearest`] among the points farther than `sqrt(floor2)` from `query`.
    pub fn nearest_beyond(
        &self,
        query: DVec3,
        exclude: Option<usize>,
        floor2: f64,
        best: &mut [(f64, u32)],
    ) -> usize {
        if best.is_empty() || self.points.is_empty() {
            return 0;
        }
        let mut best = KBest::new(best, floor2);
        let exclude = exclude.map_or(u32::MAX, |e| e as u32);
        let mut offsets = [0.0f64; 3];
        self.nearest_in(query, exclude, 0, self.height, 0, self.points.len(), 0.0, &mut offsets, &mut best);
        best.len
    }

    #[allow(clippy::too_many_arguments)]
    fn nearest_in(
        &self,
        query: DVec3,
        exclude: u32,
        node: usize,
        height: u32,
        lo: usize,
        hi: usize,
        cell_d2: f64,
        offsets: &mut [f64; 3],
        best: &mut KBest,
    ) {
        if height == 0 {
            for j in lo..hi {
                if j as u32 == exclude {
                    continue;
                }
                let d2 = (self.points[j] - query).length_squared();
                if d2 <= best.worst && d2 > best.floor {
                    best.push(d2, self.original[j]);
                }
            }
            return;
        }
        let Children { dim, diff, mid, left, right } = self.children(node, height, lo, hi, query);
        let (near, near_lo, near_hi, far, far_lo, far_hi) =
            if diff < 0.0 { (left, lo, mid, right, mid, hi) } else { (right, mid, hi, left, lo, mid) };
        self.nearest_in(query, exclude, near, height - 1, near_lo, near_hi, cell_d2, offsets, best);
        let old = offsets[dim];
        let far_d2 = cell_d2 - old * old + diff * diff;
        if far_d2 <= best.worst {
            offsets[dim] = diff;
            self.nearest_in(query, exclude, far, height - 1, far_lo, far_hi, far_d2, offsets, best);
            offsets[dim] = old;
        }
    }

    /// The children of internal `node` (of `height`, spanning tree positions `lo..hi`).
    #[inline]
    fn children(&self, node: usize, height: u32, lo: usize, hi: usize, query: DVec3) -> Children {
        let Split { dim, value } = self.splits[node];
        Children {
            dim,
            diff: query[dim] - value,
            mid: lo + (hi - lo) / 2,
            left: node + 1,
            right: node + (1 << (height - 1)),
        }
    }

    /// Calls `work(range, out)` for every leaf, in parallel: `range` is the leaf's span of tree
    /// positions and `out` the matching part of `outputs` (one entry per point, tree order).
    pub fn for_each_leaf<T: Send>(&self, outputs: &mut [T], work: &(impl Fn(Range<usize>, &mut [T]) + Sync)) {
        if outputs.len() != self.points.len() {
            return;
        }
        self.leaves_in(self.height, 0, outputs, work);
    }

    fn leaves_in<T: Send>(
        &self,
        height: u32,
        lo: usize,
        outputs: &mut [T],
        work: &(impl Fn(Range<usize>, &mut [T]) + Sync),
    ) {
        let hi = lo + outputs.len();
        if height == 0 {
            work(lo..hi, outputs);
            return;
        }
        let half = outputs.len() / 2;
        let (left, right) = outputs.split_at_mut(half);
        if half >= PARALLEL_LEAVES_MIN {
            rayon::join(
                || self.leaves_in(height - 1, lo, left, work),
                || self.leaves_in(height - 1, lo + half, right, work),
            );
        } else {
            self.leaves_in(height - 1, lo, left, work);
            self.leaves_in(height - 1, lo + half, right, work);
        }
    }

    /// Calls `visit(tree position, squared distance)` for every point within `radius` of `query`
    /// (boundary included), in increasing tree position: an order that depends only on the
    /// point set, so sums over the visits are reproducible.
    #[inline]
    pub fn for_each_within(&self, query: DVec3, radius: f64, mut visit: impl FnMut(usize, f64)) {
        if self.points.is_empty() {
            return;
        }
        let r2 = radius * radius;
        let mut offsets = [0.0f64; 3];
        self.within_in(query, r2, 0, self.height, 0, self.points.len(), 0.0, &mut offsets, &mut visit);
    }

    #[allow(clippy::too_many_arguments)]
    fn within_in(
        &self,
        query: DVec3,
        r2: f64,
        node: usize,
        height: u32,
        lo: usize,
        hi: usize,
        cell_d2: f64,
        offsets: &mut [f64; 3],
        visit: &mut impl FnMut(usize, f64),
    ) {
        if height == 0 {
            for j in lo..hi {
                let d2 = (self.points[j] - query).length_squared();
                if d2 <= r2 {
                    visit(j, d2);
                }
            }
            return;
        }
        let Children { dim, diff, mid, left, right } = self.children(node, height, lo, hi, query);
        // Children are always visited left then right, so the order of visits is fixed.
        let old = offsets[dim];
        let far_d2 = cell_d2 - old * old + diff * diff;
        let (left_d2, right_d2) = if diff < 0.0 { (cell_d2, far_d2) } else { (far_d2, cell_d2) };
        if left_d2 <= r2 {
            if diff >= 0.0 {
                offsets[dim] = diff;
            }
            self.within_in(query, r2, left, height - 1, lo, mid, left_d2, offsets, visit);
            offsets[dim] = old;
        }
        if right_d2 <= r2 {
            if diff < 0.0 {
                offsets[dim] = diff;
            }
            self.within_in(query, r2, right, height - 1, mid, hi, right_d2, offsets, visit);
            offsets[dim] = old;
        }
    }
}

/// Spreads the low 21 bits of `v` to every third bit (for Morton codes).
#[inline]
fn spread_bits(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | x << 32) & 0x001f_0000_0000_ffff;
    x = (x | x << 16) & 0x001f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

/// Input indices of `points` sorted along a Morton (Z-order) curve over their bounding box.
/// Queries handled in this order touch the tree's memory coherently; the same kernel runs
/// several times faster than in a random order. Ties are broken by coordinates and index, so
/// the order is a function of the input alone.
pub fn spatial_order(points: &[DVec3]) -> Vec<u32> {
    let (lo, hi) =
        points.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    let cells = ((1u64 << 21) - 1) as f64;
    let extent = (hi - lo).max_element();
    let scale = if extent > 0.0 { cells / extent } else { 0.0 };
    let mut keyed: Vec<(u64, u32)> = points
        .par_iter()
        .enumerate()
        .map(|(i, &p)| {
            let c = ((p - lo) * scale).clamp(DVec3::ZERO, DVec3::splat(cells));
            let code = spread_bits(c.x as u64) | spread_bits(c.y as u64) << 1 | spread_bits(c.z as u64) << 2;
            (code, i as u32)
        })
        .collect();
    keyed.par_sort_unstable_by(|a, b| {
        a.0.cmp(&b.0)
            .then_with(|| lexicographic(points[a.1 as usize], points[b.1 as usize]))
            .then(a.1.cmp(&b.1))
    });
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// Evaluates `compute(first, out)` over blocks of `block` consecutive positions in parallel:
/// `out` holds `width` outputs per position of the block, starting at position `first`.
/// Every output is computed by exactly one task in a fixed way, so the result does not depend
/// on the number of threads.
pub(crate) fn by_blocks<T: Copy + Send + Sync>(
    positions: usize,
    width: usize,
    block: usize,
    fill: T,
    compute: impl Fn(usize, &mut [T]) + Sync,
) -> Vec<T> {
    let mut by_position = vec![fill; positions * width];
    if width > 0 {
        by_position.par_chunks_mut(width * block).enumerate().for_each(|(b, out)| compute(b * block, out));
    }
    by_position
}

/// The inverse of the permutation `order`: the position of every input index.
pub(crate) fn positions_of(order: &[u32]) -> Vec<u32> {
    let mut position_of = vec![0u32; order.len()];
    for (p, &i) in order.iter().enumerate() {
        position_of[i as usize] = p as u32;
    }
    position_of
}

/// Rearranges `by_position` (`width` values per position of `order`) so that the values of
/// position `p` land at input index `order[p]`.
pub(crate) fn to_input_order<T: Copy + Send + Sync>(
    order: &[u32],
    width: usize,
    by_position: &[T],
) -> Vec<T> {
    let position_of = positions_of(order);
    if width == 1 {
        // Written once, in parallel (a copy first, then overwritten, touched every value twice).
        return position_of.par_iter().with_min_len(256).map(|&p| by_position[p as usize]).collect();
    }
    let mut by_input = by_position.to_vec();
    by_input.par_chunks_mut(width.max(1)).with_min_len(256).enumerate().for_each(|(i, out)| {
        let p = position_of[i] as usize;
        out.copy_from_slice(&by_position[p * width..(p + 1) * width]);
    });
    by_input
}

/// [`by_blocks`] over the positions of `order`, returned in input order.
pub(crate) fn compute_in_order<T: Copy + Send + Sync>(
    order: &[u32],
    width: usize,
    block: usize,
    fill: T,
    compute: impl Fn(usize, &mut [T]) + Sync,
) -> Vec<T> {
    to_input_order(order, width, &by_blocks(order.len(), width, block, fill, compute))
}

/// Neighbours found by [`knn`]: row-major `(m, k)` arrays of input indices and distances.
#[derive(Debug, Clone, PartialEq)]
pub struct Neighbours {
    pub indices: Vec<u32>,
    pub distances: Vec<f64>,
    pub k: usize,
}

/// The `k` nearest neighbours among `points` of every query point, nearest first, ties broken
/// by the smaller index. With `queries = None` the queries are the points themselves and each
/// point's neighbours exclude itself (a duplicate of it is still a neighbour, at distance 0).
pub fn knn(points: &[DVec3], k: usize, queries: Option<&[DVec3]>) -> Result<Neighbours> {
    if points.is_empty() {
        return Err(Error::invalid("points is empty"));
    }
    knn_in(&KdTree::new(points)?, k, queries)
}

/// [`knn`] among the points of a tree built already.
pub fn knn_in(tree: &KdTree, k: usize, queries: Option<&[DVec3]>) -> Result<Neighbours> {
    if tree.is_empty() {
        return Err(Error::invalid("points is empty"));
    }
    if k == 0 {
        return Err(Error::invalid("k must be at least 1"));
    }
    let n = tree.len();
    match queries {
        None if k >= n => {
            return Err(Error::invalid(format!(
                "k={k} neighbours requested but the cloud has {n} points; each point's neighbours \
                 exclude itself, so k must be at most {}",
                n - 1
            )))
        }
        Some(_) if k > n => {
            return Err(Error::invalid(format!(
                "k={k} neighbours requested but the cloud has only {n} points"
            )))
        }
        _ => {}
    }
    if let Some(q) = queries {
        check_points(q, "queries")?;
    }
    let order = match queries {
        None => tree.original().to_vec(),
        Some(q) => spatial_order(q),
    };
    let by_position = by_blocks(order.len(), k, 64, (0.0f64, 0u32), |first, out| {
        for (p, row) in (first..).zip(out.chunks_exact_mut(k)) {
            let (query, exclude) = match queries {
                None => (tree.points()[p], Some(p)),
                Some(q) => (q[order[p] as usize], None),
            };
            // The checks above guarantee k candidates, so every slot is filled.
            tree.nearest(query, exclude, row);
        }
    });
    // Straight into the two output arrays, in input order.
    let position_of = positions_of(&order);
    let (mut indices, mut distances) = (vec![0u32; by_position.len()], vec![0.0f64; by_position.len()]);
    indices.par_chunks_mut(k).zip(distances.par_chunks_mut(k)).enumerate().with_min_len(256).for_each(
        |(i, (index_row, distance_row))| {
            let p = position_of[i] as usize;
            for ((&(d2, j), index), distance) in
                by_position[p * k..(p + 1) * k].iter().zip(index_row).zip(distance_row)
            {
                *index = j;
                *distance = d2.sqrt();
            }
        },
    );
    Ok(Neighbours { indices, distances, k })
}

/// Neighbours nearer than this fraction of the cloud's typical distance to its 8th nearest
/// neighbour count as the same sample, not as a spacing: merged scans hold duplicates, exact
/// or nearly so, and with every point of a holed plane given twice the mean nearest-neighbour
/// distance was 0 (no scale could be chosen), with half of them twice 0.33 of the true
/// spacing (and no hole was found). No point of the test shapes, Fandisk's vertices or a
/// 20k sample of it has a neighbour that near; 1.8 % of uniformly random points do.
pub const DUPLICATE_FRACTION: f64 = 0.05;

/// Points up to 1024 spread over the tree: enough for a typical neighbour distance.
const SPACING_SAMPLES: usize = 1024;

/// The squared distance within which two points count as duplicates: [`DUPLICATE_FRACTION`]
/// of the median distance to the 8th nearest neighbour over points spread over the tree.
pub(crate) fn duplicate_floor2(tree: &KdTree) -> f64 {
    sampled(tree).duplicate_floor2
}

/// What points spread over a tree tell of its sampling.
#[derive(Debug, Clone, Copy)]
pub struct Sampled {
    /// See [`duplicate_floor2`] (-1 with no neighbours).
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

/// [`Sampled`] from the 8 nearest neighbours (fewer in a smaller tree) of up to
/// [`SPACING_SAMPLES`] points spread over the tree.
pub(crate) fn sampled(tree: &KdTree) -> Sampled {
    let n = tree.len();
    let k = 8.min(n.saturating_sub(1));
    if k == 0 {
        return Sampled {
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
    Sampled {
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

/// The cloud's spacing `d`: the mean distance from each point to its nearest other point,
/// duplicates aside (points nearer each other than [`DUPLICATE_FRACTION`] of the typical
/// distance to the 8th nearest neighbour count as one).
pub fn spacing(points: &[DVec3]) -> Result<f64> {
    if points.len() < 2 {
        return Err(Error::invalid(format!("the spacing needs at least 2 points, got {}", points.len())));
    }
    let tree = KdTree::new(points)?;
    Ok(tree_spacing(&tree, duplicate_floor2(&tree)))
}

/// Greedy thinning in input order: the indices of the points kept when a point is kept unless
/// a kept point lies nearer than `distance` (strictly). Sequential by nature; each kept point
/// strikes out its neighbourhood once, so the cost is one radius search per kept point.
pub fn spaced_subset(points: &[DVec3], distance: f64) -> Result<Vec<u32>> {
    if !(distance.is_finite() && distance >= 0.0) {
        return Err(Error::invalid(format!("distance must be a finite number >= 0, got {distance}")));
    }
    if points.is_empty() {
        return Ok(Vec::new());
    }
    let tree = KdTree::new(points)?;
    let limit = distance * distance;
    let mut struck = vec![false; points.len()];
    let mut kept = Vec::new();
    for (i, &p) in points.iter().enumerate() {
        if struck[i] {
            continue;
        }
        kept.push(i as u32);
        tree.for_each_within(p, distance, |position, d2| {
            if d2 < limit {
                struck[tree.original()[position] as usize] = true;
            }
        });
    }
    Ok(kept)
}
