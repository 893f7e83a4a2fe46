//! Orders of work: queries along a space-filling curve, results back in input order.
//!
//! Each output is computed by exactly one task in a fixed way, so results do not depend on the
//! number of threads.

use glam::DVec3;
use rayon::prelude::*;

use crate::tree::lexicographic;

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
