//! A point cloud prepared once for every stage: its points, their kd-tree and what its sampling
//! is like (spacing, area per point, duplicates), each computed at most once.
//!
//! The stages take a `&Cloud`, each in its own module: [`crate::boundary_criteria`],
//! [`crate::tensor_field`], [`crate::stick_field_near`], [`crate::vote_at`] and
//! [`crate::quadric_heights`]; its own queries ([`Cloud::knn`], [`Cloud::spacing`],
//! [`Cloud::sampling`]) are methods.

use std::sync::OnceLock;

use glam::DVec3;
use rayon::prelude::*;

use crate::checks::{check_distance, check_points};
use crate::order::{by_blocks, positions_of, spatial_order};
use crate::sampling::{nearest_distinct, sampled, tree_spacing, Sampling};
use crate::tree::KdTree;
use crate::{Error, Result};

/// Points with their kd-tree; the sampling statistics and the spacing are computed when first
/// asked for and kept.
#[derive(Debug)]
pub struct Cloud {
    points: Vec<DVec3>,
    tree: KdTree,
    sampling: OnceLock<Sampling>,
    spacing: OnceLock<f64>,
}

/// Neighbours found by [`Cloud::knn`]: row-major `(m, k)` arrays of input indices and distances.
#[derive(Debug, Clone, PartialEq)]
pub struct Neighbours {
    pub indices: Vec<u32>,
    pub distances: Vec<f64>,
    pub k: usize,
}

impl Cloud {
    /// The cloud of `points` (at least one, all finite), its tree built in parallel on the
    /// current rayon pool.
    ///
    /// ```
    /// use glam::DVec3;
    /// use tvfill_core::Cloud;
    ///
    /// let grid: Vec<DVec3> = (0..100).map(|i| DVec3::new((i % 10) as f64, (i / 10) as f64, 0.0)).collect();
    /// let cloud = Cloud::new(&grid)?;
    /// assert_eq!(cloud.len(), 100);
    /// assert_eq!(cloud.spacing()?, 1.0);
    /// # Ok::<(), tvfill_core::Error>(())
    /// ```
    pub fn new(points: &[DVec3]) -> Result<Cloud> {
        if points.is_empty() {
            return Err(Error::empty("points"));
        }
        let tree = KdTree::new(points)?;
        Ok(Cloud { points: points.to_vec(), tree, sampling: OnceLock::new(), spacing: OnceLock::new() })
    }

    /// The cloud of `points` with a given spacing and sampling: a tile of a larger cloud,
    /// searched with that cloud's statistics, not its own.
    pub fn with_statistics(points: &[DVec3], spacing: f64, sampling: Sampling) -> Result<Cloud> {
        let part = Cloud::new(points)?;
        let _ = part.sampling.set(sampling);
        let _ = part.spacing.set(spacing);
        Ok(part)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: a cloud holds at least one point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The points, in input order.
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }

    /// The kd-tree of the points.
    pub fn tree(&self) -> &KdTree {
        &self.tree
    }

    /// What up to 1024 sample points of the cloud tell of its sampling ([`Sampling`]).
    pub fn sampling(&self) -> Sampling {
        *self.sampling.get_or_init(|| sampled(&self.points, &self.tree))
    }

    /// The cloud's spacing `d`: the mean distance from each point to its nearest other point,
    /// duplicates aside (points nearer each other than [`crate::sampling::DUPLICATE_FRACTION`]
    /// of the typical distance to the 8th nearest neighbour count as one).
    pub fn spacing(&self) -> Result<f64> {
        if self.len() < 2 {
            return Err(Error::too_few(format!("the spacing needs at least 2 points, got {}", self.len())));
        }
        Ok(*self.spacing.get_or_init(|| tree_spacing(&self.tree, &self.sampling())))
    }

    /// For every point (in input order), its distance to its nearest point that is not a
    /// duplicate of it: what [`Cloud::spacing`] averages (for a tile's own points, their
    /// part of the whole cloud's spacing).
    pub fn distinct_distances(&self) -> Vec<f64> {
        let (tree, floor2) = (&self.tree, self.sampling().duplicate_floor2);
        let by_position: Vec<f64> = (0..tree.len())
            .into_par_iter()
            .with_min_len(256)
            .map(|p| nearest_distinct(tree, p, floor2))
            .collect();
        let mut distances = vec![0.0; tree.len()];
        for (&i, &r) in tree.original().iter().zip(&by_position) {
            distances[i as usize] = r;
        }
        distances
    }

    /// For every point (in input order), the smallest index of a point equal to it: its own
    /// where no earlier point repeats it exactly. One search of radius 0 per point, in the
    /// tree's spatial order.
    ///
    /// ```
    /// use glam::DVec3;
    /// use tvfill_core::Cloud;
    ///
    /// let points = [DVec3::X, DVec3::Y, DVec3::X, DVec3::Y, DVec3::Z];
    /// assert_eq!(Cloud::new(&points)?.first_equal(), vec![0, 1, 0, 1, 4]);
    /// # Ok::<(), tvfill_core::Error>(())
    /// ```
    pub fn first_equal(&self) -> Vec<u32> {
        let tree = &self.tree;
        let original = tree.original();
        let by_position: Vec<u32> = (0..tree.len())
            .into_par_iter()
            .with_min_len(1024)
            .map(|p| {
                let mut first = original[p];
                tree.for_each_within(tree.points()[p], 0.0, |j, _| first = first.min(original[j]));
                first
            })
            .collect();
        let mut first = vec![0u32; tree.len()];
        for (p, &f) in by_position.iter().enumerate() {
            first[original[p] as usize] = f;
        }
        first
    }

    /// Keeps `spacing` as the cloud's spacing where a stage computed it in its own search
    /// (the same sum as [`Cloud::spacing`]).
    pub(crate) fn remember_spacing(&self, spacing: f64) {
        let _ = self.spacing.set(spacing);
    }

    /// The input indices, increasing, of the points within `radius` of `query` (its boundary
    /// included): a ball search of the tree, where a scan of every point would cost one pass
    /// over the cloud per query.
    ///
    /// ```
    /// use glam::DVec3;
    /// use tvfill_core::Cloud;
    ///
    /// let line: Vec<DVec3> = (0..5).map(|i| DVec3::new(i as f64, 0.0, 0.0)).collect();
    /// assert_eq!(Cloud::new(&line)?.within(DVec3::new(3.2, 0.0, 0.0), 1.2)?, vec![3, 4]);
    /// # Ok::<(), tvfill_core::Error>(())
    /// ```
    pub fn within(&self, query: DVec3, radius: f64) -> Result<Vec<u32>> {
        check_points(&[query], "queries")?;
        check_distance(radius, "radius")?;
        let original = self.tree.original();
        let mut found = Vec::new();
        self.tree.for_each_within(query, radius, |position, _| found.push(original[position]));
        found.sort_unstable();
        Ok(found)
    }

    /// The `k` nearest of the cloud's points to every query, nearest first, ties broken by the
    /// smaller index. With `queries = None` the queries are the points themselves and each
    /// point's neighbours exclude itself (a duplicate of it is still a neighbour, at distance 0).
    ///
    /// ```
    /// use glam::DVec3;
    /// use tvfill_core::Cloud;
    ///
    /// let line: Vec<DVec3> = (0..5).map(|i| DVec3::new(i as f64, 0.0, 0.0)).collect();
    /// let found = Cloud::new(&line)?.knn(2, Some(&[DVec3::new(3.2, 0.0, 0.0)]))?;
    /// assert_eq!(found.indices, vec![3, 4]);
    /// # Ok::<(), tvfill_core::Error>(())
    /// ```
    pub fn knn(&self, k: usize, queries: Option<&[DVec3]>) -> Result<Neighbours> {
        if k == 0 {
            return Err(Error::parameter("k must be at least 1"));
        }
        let (tree, n) = (&self.tree, self.len());
        match queries {
            None if k >= n => {
                return Err(Error::too_few(format!(
                    "k={k} neighbours requested but the cloud has {n} points; each point's neighbours \
                     exclude itself, so k must be at most {}",
                    n - 1
                )))
            }
            Some(_) if k > n => {
                return Err(Error::too_few(format!(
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
}

/// Greedy thinning in input order: the indices of the points kept when a point is kept unless
/// a kept point lies nearer than `distance` (strictly). Sequential by nature; each kept point
/// strikes out its neighbourhood once, so the cost is one radius search per kept point.
///
/// ```
/// use glam::DVec3;
/// use tvfill_core::spaced_subset;
///
/// let line: Vec<DVec3> = (0..5).map(|i| DVec3::new(i as f64, 0.0, 0.0)).collect();
/// assert_eq!(spaced_subset(&line, 1.5)?, vec![0, 2, 4]);
/// # Ok::<(), tvfill_core::Error>(())
/// ```
pub fn spaced_subset(points: &[DVec3], distance: f64) -> Result<Vec<u32>> {
    check_distance(distance, "distance")?;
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
