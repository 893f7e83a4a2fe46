//! Closed-form tensor votes and the voting passes (docs/method.md §2).
//!
//! A voter at `x_j` casts a vote at a receiver `x` through `v = x − x_j`, `l = ‖v‖`,
//! `r = v / l`, the decay `c = exp(−l²/σ²)` and the reflection `R = I − 2 r rᵀ` (the
//! osculating-circle transport of a normal from voter to receiver):
//!
//! ```text
//! stick (normal n):   S = c (1 − (n·r)²) (R n)(R n)ᵀ
//! plate (tangent t):  P = c R [(1 − ‖p‖²/4) P_t − ½ p pᵀ] R,   P_t = I − t tᵀ,  p = P_t r
//! ball:               B = (4/5) c (I − ½ r rᵀ)
//! ```
//!
//! The plate and ball votes are the exact integrals of the stick vote over the token's normal
//! circle and normal sphere (normalised so that a unit plate or ball is the uniform superposition
//! of unit sticks), so a general token `(λ1−λ2) e1e1ᵀ + (λ2−λ3)(e1e1ᵀ + e2e2ᵀ) + λ3 I` votes
//! `(λ1−λ2) S(e1) + (λ2−λ3) P(e3) + λ3 B`. Every vote is symmetric positive semi-definite.
//! Expanding `R M R` with `m = M r = (1 − ¾‖p‖²) p` gives the plate vote without matrix
//! products: `P/c = (1 − ‖p‖²/4) P_t − ½ p pᵀ − 2α (r pᵀ + p rᵀ) + 4α‖p‖² r rᵀ`, `α = 1 − ¾‖p‖²`.
//!
//! Votes reach `2.5σ` (weight `e^−6.25 ≈ 1.9e−3` there; the paper's `3σ` adds a ring that
//! holds 0.2 % of a flat neighbourhood's weight at 44 % more pairs). A voter at the receiver's own position
//! casts nothing: the direction `r` is undefined.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};

use glam::DVec3;
use rayon::prelude::*;

use crate::checks::{check_distance, check_points, check_sigma};
use crate::cloud::Cloud;
use crate::eigen::{eigh3_batch, Eigen3};
use crate::kernel::{Parts, VoterLanes};
use crate::order::{compute_in_order, spatial_order, to_input_order};
use crate::sym3::Sym3;
use crate::token::Token;
use crate::tree::KdTree;
use crate::{Error, Result};

/// Votes reach this many `σ`. Against the paper's 3 the field is 25-30 % faster, while normals
/// on noisy analytic shapes differ by at most 0.011°, the edge signature `λ2/λ1` by 1e-4, and
/// Fandisk's boundary points, holes and Table 3 errors (to 0.001 d) are the same.
pub const REACH: f64 = 2.5;
/// Default scale: `σ = DEFAULT_SIGMA_PER_SPACING · d`, the paper's best σ on Fandisk. On
/// analytic shapes with 0.01 d noise (`benchmarks/sigma_sweep.py`, docs/benchmarks.md) it is
/// the smallest scale that keeps the edge signature `λ2/λ1 > 0.9` on a 90° edge with margin.
pub const DEFAULT_SIGMA_PER_SPACING: f64 = 2.8;
/// Upper bound on the votes one call may cast (a few minutes of work on two cores):
/// a `σ` so large that it reaches most of the cloud is a mistake, not a wish to wait hours.
pub const MAX_VOTES: f64 = 2e10;

/// Settings of the voting passes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VoteParams {
    /// Scale `σ` in model units; `None`: [`DEFAULT_SIGMA_PER_SPACING`] times the spacing.
    pub sigma: Option<f64>,
    /// Also compute [`TensorField::stick_field`].
    pub stick_field: bool,
    /// Unoriented points: stop after the first (ball) pass, whose tensors are returned; with
    /// `stick_field`, the second pass casts only the unit sticks. For feature and hole
    /// detection alone, which read only the stick field.
    pub first_pass_only: bool,
}

/// The voted tensor of every point, in input order (decompose with [`crate::eigh3_batch`] or
/// [`crate::eigh3_columns`]).
#[derive(Debug, Clone)]
pub struct TensorField {
    pub tensors: Vec<Sym3>,
    /// When asked for ([`VoteParams::stick_field`]) and the points were unoriented: the votes
    /// every point receives when every point votes as a unit stick along its first-pass normal.
    /// Its `λ2/λ1` is about 0 on faces and `tan²(φ/2)` on an edge of angle `φ`, free of the
    /// plate parts that the refined tokens keep (feature detection reads it). With normals
    /// given, the tokens are unit sticks already and this is `None`: the tensors are it.
    pub stick_field: Option<Vec<Sym3>>,
    /// The scale used.
    pub sigma: f64,
    /// The cloud's spacing `d`.
    pub spacing: f64,
    /// The surface area per point, from the distance to the 8th nearest neighbour (see
    /// `kdtree::Sampled`): against `d²` it tells an even sampling from a random one.
    pub area_per_point: f64,
    /// The share of the points with a duplicate (from points spread over the cloud).
    pub duplicate_share: f64,
}

/// Refuses a `σ` whose votes would take hours: estimates the votes per receiver from a
/// sample of receivers spread over the tree.
fn check_workload(voters: &KdTree, receivers: &[DVec3], radius: f64) -> Result<()> {
    if receivers.is_empty() {
        return Ok(());
    }
    let samples = receivers.len().min(64);
    let cap = MAX_VOTES / receivers.len() as f64; // per receiver, on average
    let mut counted = 0.0;
    for s in 0..samples {
        let mut count = 0usize;
        voters.for_each_within(receivers[s * receivers.len() / samples], radius, |_, _| count += 1);
        counted += count as f64;
    }
    let per_receiver = counted / samples as f64;
    if per_receiver > cap {
        return Err(Error::TooMuchWork {
            message: format!(
                "sigma is too large for this cloud: each vote would reach about {per_receiver:.0} \
             points ({:.1e} votes in all, limit {MAX_VOTES:.0e}); choose a sigma of a few spacings",
                per_receiver * receivers.len() as f64
            ),
        });
    }
    Ok(())
}

/// Receivers handled together share one neighbour search.
const RECEIVER_BLOCK: usize = 16;

/// The sphere one search covers for a block of `receivers` whose votes reach `radius`: the
/// centre of their bounding box, and `radius` plus half its diagonal.
fn block_search(receivers: &[DVec3], radius: f64) -> (DVec3, f64) {
    let (lo, hi) =
        receivers.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    (0.5 * (lo + hi), radius + 0.5 * (hi - lo).length())
}

/// Whether the leaf spanning tree positions `range` is to be voted: always without a mask.
fn wanted_leaf(wanted: Option<&[bool]>, range: &std::ops::Range<usize>) -> bool {
    wanted.is_none_or(|w| w[range.clone()].contains(&true))
}

/// The votes that the tree's points with `tokens` (in tree order) cast at each of the
/// `receivers` within `REACH · σ`, given to `emit(i, votes, unit_stick_votes)`; the second is
/// zero unless `unit_sticks` (see [`VoterLanes::vote`]).
///
/// The receivers are near each other (one leaf, or a run of queries along a space-filling
/// curve), so one search around their bounding sphere finds every voter any of them needs;
/// each receiver then filters that list by its own distance. The list is in increasing tree
/// position, so each sum is taken in an order that does not depend on the threads.
fn vote_block(
    tree: &KdTree,
    tokens: &[Token],
    parts: Parts,
    unit_sticks: bool,
    sigma: f64,
    receivers: &[DVec3],
    mut emit: impl FnMut(usize, Sym3, Sym3),
) {
    let radius = REACH * sigma;
    let (centre, search) = block_search(receivers, radius);
    // Buffers kept per thread: allocating them per block costs 9 % of a pass. Nothing inside
    // the borrow hands work to rayon, so a thread cannot re-enter it.
    thread_local! {
        static BUFFERS: RefCell<(Vec<u32>, VoterLanes)> = RefCell::default();
    }
    BUFFERS.with_borrow_mut(|(candidates, voters)| {
        candidates.clear();
        tree.for_each_within(centre, search, |j, _| candidates.push(j as u32));
        voters.gather(tree.points(), tokens, candidates);
        for (i, &receiver) in receivers.iter().enumerate() {
            let (votes, units) = voters.vote(parts, unit_sticks, receiver, radius, sigma);
            emit(i, votes, units);
        }
    });
}

/// Sparse votes among the tree's points: the tensor at each tree position; with `wanted`
/// (per tree position), only in the leaves holding a wanted point, zero elsewhere.
fn sparse_pass(tree: &KdTree, tokens: &[Token], sigma: f64, wanted: Option<&[bool]>) -> Vec<Sym3> {
    let parts = Parts::of(tokens);
    let mut sums = vec![Sym3::ZERO; tree.len()];
    tree.for_each_leaf(&mut sums, &|range, out| {
        if wanted_leaf(wanted, &range) {
            vote_block(tree, tokens, parts, false, sigma, &tree.points()[range], |i, votes, _| out[i] = votes)
        }
    });
    sums
}

/// [`sparse_pass`], and the votes of the same voters cast as unit sticks along their normals.
/// The tokens are dropped once cast, before the pairs of votes are split in two.
fn sparse_pass_with_unit_sticks(tree: &KdTree, tokens: Vec<Token>, sigma: f64) -> (Vec<Sym3>, Vec<Sym3>) {
    let parts = Parts::of(&tokens);
    let mut pairs = vec![[Sym3::ZERO; 2]; tree.len()];
    tree.for_each_leaf(&mut pairs, &|range, out| {
        vote_block(tree, &tokens, parts, true, sigma, &tree.points()[range], |i, votes, units| {
            out[i] = [votes, units]
        })
    });
    drop(tokens);
    pairs.into_par_iter().with_min_len(1024).map(|[votes, units]| (votes, units)).unzip()
}

/// The votes of the tokens cast as unit sticks along their normals only (their strengths,
/// plates and balls ignored); `wanted` as in [`sparse_pass`].
fn unit_stick_pass(tree: &KdTree, tokens: &[Token], sigma: f64, wanted: Option<&[bool]>) -> Vec<Sym3> {
    let none = Parts { stick: false, plate: false, ball: false };
    let mut sums = vec![Sym3::ZERO; tree.len()];
    tree.for_each_leaf(&mut sums, &|range, out| {
        if wanted_leaf(wanted, &range) {
            vote_block(tree, tokens, none, true, sigma, &tree.points()[range], |i, _, units| out[i] = units)
        }
    });
    sums
}

/// Every tree position that some wanted leaf's search gathers as a voter (see [`vote_block`]):
/// the points whose tokens a pass restricted to `wanted` reads.
fn voters_of(tree: &KdTree, wanted: &[bool], sigma: f64) -> Vec<bool> {
    let gathered: Vec<AtomicBool> = (0..tree.len()).map(|_| AtomicBool::new(false)).collect();
    let mut unused = vec![(); tree.len()];
    tree.for_each_leaf(&mut unused, &|range, _| {
        if wanted_leaf(Some(wanted), &range) {
            let (centre, search) = block_search(&tree.points()[range], REACH * sigma);
            tree.for_each_within(centre, search, |j, _| gathered[j].store(true, Ordering::Relaxed));
        }
    });
    gathered.into_iter().map(AtomicBool::into_inner).collect()
}

/// Pass-2 token of a pass-1 tensor: its stick and plate parts normalised by `λ1`, so that
/// every token has strength at most 1; the ball part carries no orientation and is dropped.
fn refined_token(eigen: &Eigen3) -> Token {
    let l1 = eigen.values[0];
    if l1 <= 0.0 || l1.is_nan() {
        return Token::default();
    }
    let token = Token::from_eigen(eigen);
    Token { stick: token.stick / l1, plate: token.plate / l1, ball: 0.0, ..token }
}

/// The tensor field of a cloud by sparse voting (docs/method.md §2).
///
/// Unoriented points (`normals = None`) start as unit balls; a second pass re-encodes each
/// point by the stick and plate parts of its first-pass tensor. Points with normals start as
/// unit sticks and vote once. Tensors come back in input order.
pub fn tensor_field(cloud: &Cloud, normals: Option<&[DVec3]>, params: VoteParams) -> Result<TensorField> {
    let points = cloud.points();
    if points.len() < 2 {
        return Err(Error::too_few(format!("tensor voting needs at least 2 points, got {}", points.len())));
    }
    if let Some(normals) = normals {
        if normals.len() != points.len() {
            return Err(Error::mismatch(format!(
                "normals has {} rows but points has {}",
                normals.len(),
                points.len()
            )));
        }
        check_points(normals, "normals")?;
        if let Some(row) = normals.iter().position(|n| n.length_squared() == 0.0) {
            return Err(Error::value(format!("normals has a zero vector at row {row}")));
        }
    }
    let tree = cloud.tree();
    let sampling = cloud.sampling();
    let spacing = cloud.spacing()?;
    let sigma = match params.sigma {
        Some(s) => s,
        None if spacing > 0.0 => DEFAULT_SIGMA_PER_SPACING * spacing,
        None => return Err(Error::value("all points coincide: the spacing is 0, so no scale can be chosen")),
    };
    check_sigma(sigma)?;
    check_workload(tree, tree.points(), REACH * sigma)?;

    let (by_position, sticks_by_position) = match normals {
        Some(normals) => {
            let tokens: Vec<Token> =
                tree.original().iter().map(|&i| Token::stick(normals[i as usize].normalize(), 1.0)).collect();
            (sparse_pass(tree, &tokens, sigma, None), None)
        }
        None => {
            let balls = vec![Token::ball(1.0); tree.len()];
            let first = sparse_pass(tree, &balls, sigma, None);
            drop(balls);
            // Decomposed in chunks, so that no full-size list of decompositions is ever held.
            let refined = |first: &[Sym3]| -> Vec<Token> {
                first
                    .par_chunks(1024)
                    .flat_map_iter(|chunk| eigh3_batch(chunk).into_iter().map(|eigen| refined_token(&eigen)))
                    .collect()
            };
            if params.first_pass_only {
                // The refined tokens only for the unit sticks, when those are asked for.
                let sticks = params.stick_field.then(|| unit_stick_pass(tree, &refined(&first), sigma, None));
                (first, sticks)
            } else if params.stick_field {
                let tokens = refined(&first);
                drop(first);
                // One pass for both: the unit sticks share each pair's decay and transported normal.
                let (votes, sticks) = sparse_pass_with_unit_sticks(tree, tokens, sigma);
                (votes, Some(sticks))
            } else {
                let tokens = refined(&first);
                drop(first);
                (sparse_pass(tree, &tokens, sigma, None), None)
            }
        }
    };
    let tensors = to_input_order(tree.original(), 1, &by_position);
    drop(by_position);
    let stick_field = sticks_by_position.map(|sticks| to_input_order(tree.original(), 1, &sticks));
    Ok(TensorField {
        tensors,
        stick_field,
        sigma,
        spacing,
        area_per_point: sampling.area_per_point,
        duplicate_share: sampling.duplicate_share,
    })
}

/// The stick field that [`tensor_field`] gives (with `first_pass_only` and `stick_field`),
/// voted only in the kd-tree leaves holding a point within `reach` of one of the points
/// `around` (input indices): there the same tensors to the last bit (each leaf's sums do not
/// depend on which other leaves are voted), zero elsewhere; in input order. Hole detection
/// reads the features only beside its candidate rims: on a 1M-point scan with 20 holes, a
/// tenth of the cloud.
pub fn stick_field_near(cloud: &Cloud, around: &[u32], reach: f64, sigma: f64) -> Result<Vec<Sym3>> {
    let (tree, points) = (cloud.tree(), cloud.points());
    if points.len() < 2 {
        return Err(Error::too_few(format!("tensor voting needs at least 2 points, got {}", points.len())));
    }
    if let Some(&i) = around.iter().find(|&&i| i as usize >= points.len()) {
        return Err(Error::value(format!("index {i} is out of range for {} points", points.len())));
    }
    check_distance(reach, "reach")?;
    check_sigma(sigma)?;
    check_workload(tree, tree.points(), REACH * sigma)?;
    let marks: Vec<AtomicBool> = (0..tree.len()).map(|_| AtomicBool::new(false)).collect();
    around.par_iter().with_min_len(64).for_each(|&i| {
        tree.for_each_within(points[i as usize], reach, |p, _| marks[p].store(true, Ordering::Relaxed))
    });
    let wanted: Vec<bool> = marks.into_iter().map(AtomicBool::into_inner).collect();
    // The unit sticks at the wanted leaves read the first-pass tensors of every voter their
    // searches gather, so the first pass is voted in the leaves holding those.
    let voters = voters_of(tree, &wanted, sigma);
    let first = sparse_pass(tree, &vec![Token::ball(1.0); tree.len()], sigma, Some(&voters));
    let voted: Vec<usize> = (0..tree.len()).filter(|&p| voters[p]).collect();
    let decomposed = eigh3_batch(&voted.iter().map(|&p| first[p]).collect::<Vec<_>>());
    drop(first);
    let mut tokens = vec![Token::default(); tree.len()];
    for (&p, eigen) in voted.iter().zip(&decomposed) {
        tokens[p] = refined_token(eigen);
    }
    let sticks = unit_stick_pass(tree, &tokens, sigma, Some(&wanted));
    Ok(to_input_order(tree.original(), 1, &sticks))
}

/// Dense voting: the tensor that `voters` (with their `tokens`) cast at each query location.
/// Queries receive but do not vote; a voter exactly at a query casts nothing there.
/// Results are in query order.
pub fn vote_at(voters: &Cloud, tokens: &[Token], queries: &[DVec3], sigma: f64) -> Result<Vec<Sym3>> {
    let tree = voters.tree();
    if tokens.len() != tree.len() {
        return Err(Error::mismatch(format!(
            "tokens has {} entries but voters has {}",
            tokens.len(),
            tree.len()
        )));
    }
    check_sigma(sigma)?;
    check_points(queries, "queries")?;
    check_workload(tree, queries, REACH * sigma)?;
    let tokens_by_position: Vec<Token> = tree.original().iter().map(|&i| tokens[i as usize]).collect();
    let parts = Parts::of(tokens);
    let order = spatial_order(queries);
    Ok(compute_in_order(&order, 1, RECEIVER_BLOCK, Sym3::ZERO, |first, out| {
        let receivers: Vec<DVec3> =
            order[first..first + out.len()].iter().map(|&i| queries[i as usize]).collect();
        vote_block(tree, &tokens_by_position, parts, false, sigma, &receivers, |i, votes, _| out[i] = votes);
    }))
}
