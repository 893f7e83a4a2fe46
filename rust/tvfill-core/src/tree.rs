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

use crate::checks::check_points;
use crate::Result;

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
pub(crate) fn lexicographic(a: DVec3, b: DVec3) -> Ordering {
    a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)).then(a.z.total_cmp(&b.z))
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
