//! The vote kernel: the votes of a list of voters at one receiver, four voters per SIMD step.
//!
//! The formulas are those of [`Token::cast`] (the reference, which the tests compare against),
//! regrouped so that every vote is a sum of a few outer products:
//!
//! ```text
//! vote = s·(m mᵀ) + a·I − a·(t tᵀ) + b·(p pᵀ) + e·(v pᵀ + p vᵀ) + f·(v vᵀ)
//! ```
//!
//! with `m = R n` (stick), `p = P_t v` (plate) and the ball's `(I − ½ r rᵀ)` folded into the
//! `I` and `v vᵀ` terms: in SSE2 lanes, the baseline every x86-64 has, 11-15 % faster than the
//! scalar loop over [`Token::cast`]. Where the processor has AVX2 the same code runs
//! with four lanes per instruction ([`crate::simd::fastest`]), to the same results. Lanes never
//! interact and every receiver sums its voters in the same order, so results do not depend on
//! the thread count.

use glam::DVec3;
use wide::f64x4;

use crate::simd::{fastest, Lanes3, Simd, Simd4, Work};
use crate::sym3::Sym3;
use crate::token::Token;

/// The six upper-triangle entries of four symmetric tensors, one per lane.
#[derive(Clone, Copy)]
struct SymLanes<F>([F; 6]);

impl<F: Simd4> SymLanes<F> {
    #[inline(always)]
    fn zero() -> Self {
        SymLanes([F::splat(0.0); 6])
    }

    /// `self += w · a aᵀ`.
    #[inline(always)]
    fn add_outer(&mut self, a: Lanes3<F>, w: F) {
        let (x, y, z) = (a.x * w, a.y * w, a.z * w);
        let s = &mut self.0;
        s[0] += x * a.x;
        s[1] += x * a.y;
        s[2] += x * a.z;
        s[3] += y * a.y;
        s[4] += y * a.z;
        s[5] += z * a.z;
    }

    /// `self += w · (a bᵀ + b aᵀ)`.
    #[inline(always)]
    fn add_sym_outer(&mut self, a: Lanes3<F>, b: Lanes3<F>, w: F) {
        let (x, y, z) = (a.x * w, a.y * w, a.z * w);
        let (bx, by) = (b.x * w, b.y * w);
        let s = &mut self.0;
        s[0] += (x * b.x) * 2.0;
        s[1] += x * b.y + bx * a.y;
        s[2] += x * b.z + bx * a.z;
        s[3] += (y * b.y) * 2.0;
        s[4] += y * b.z + by * a.z;
        s[5] += (z * b.z) * 2.0;
    }

    /// `self += w · I`.
    #[inline(always)]
    fn add_identity(&mut self, w: F) {
        self.0[0] += w;
        self.0[3] += w;
        self.0[5] += w;
    }

    /// The sum of the four lanes.
    #[inline(always)]
    fn reduce(&self) -> Sym3 {
        // Not `map` with a closure: it would be compiled without AVX2 (see simd::Work).
        let [xx, xy, xz, yy, yz, zz] = self.0;
        let [xx, xy, xz, yy, yz, zz] = [
            xx.reduce_add(),
            xy.reduce_add(),
            xz.reduce_add(),
            yy.reduce_add(),
            yz.reduce_add(),
            zz.reduce_add(),
        ];
        Sym3 { xx, xy, xz, yy, yz, zz }
    }
}

/// `exp(x)` for `x` in `[−REACH², 0]` (the decay at every reached voter): `exp(x/32)` by its
/// Taylor series to degree 11 (truncation below 1e-15 there), then squared five times
/// (relative error below 3e-14, the rounding of the squarings). The generic
/// `wide::f64x4::exp` (not inlined, and general-range) costs 29 % of a pass.
#[inline(always)]
fn exp_within_reach<F: Simd>(x: F) -> F {
    let y = x * (1.0 / 32.0);
    // Horner, written out so that the coefficients are constants: 1 + y (1 + y/2 (… (1 + y/11)))
    let one = F::splat(1.0);
    let e = one + y * (1.0 / 11.0);
    let e = one + y * e * (1.0 / 10.0);
    let e = one + y * e * (1.0 / 9.0);
    let e = one + y * e * (1.0 / 8.0);
    let e = one + y * e * (1.0 / 7.0);
    let e = one + y * e * (1.0 / 6.0);
    let e = one + y * e * (1.0 / 5.0);
    let e = one + y * e * (1.0 / 4.0);
    let e = one + y * e * (1.0 / 3.0);
    let e = one + y * e * (1.0 / 2.0);
    let e = one + y * e;
    let e = e * e;
    let e = e * e;
    let e = e * e;
    let e = e * e;
    e * e
}

/// Which parts of the tokens are present, so that the kernel skips the others entirely.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Parts {
    pub stick: bool,
    pub plate: bool,
    pub ball: bool,
}

impl Parts {
    pub(crate) fn of(tokens: &[Token]) -> Parts {
        Parts {
            stick: tokens.iter().any(|t| t.stick != 0.0),
            plate: tokens.iter().any(|t| t.plate != 0.0),
            ball: tokens.iter().any(|t| t.ball != 0.0),
        }
    }
}

/// Four voters and their tokens, one per lane.
#[derive(Clone, Copy)]
struct VoterGroup {
    position: Lanes3<f64x4>,
    normal: Lanes3<f64x4>,
    stick: f64x4,
    tangent: Lanes3<f64x4>,
    plate: f64x4,
    ball: f64x4,
}

/// Lanes kept as `f64x4`, read as `F`.
#[inline(always)]
fn load<F: Simd4>(v: f64x4) -> F {
    F::from_array(v.to_array())
}

#[inline(always)]
fn load3<F: Simd4>(v: Lanes3<f64x4>) -> Lanes3<F> {
    Lanes3 { x: load(v.x), y: load(v.y), z: load(v.z) }
}

/// Voters in groups of four; the last group is padded with voters at infinity, which are out
/// of reach of every receiver.
#[derive(Default)]
pub(crate) struct VoterLanes {
    groups: Vec<VoterGroup>,
}

impl VoterLanes {
    /// Replaces the contents by the voters `which` (indices into `points` and `tokens`).
    pub(crate) fn gather(&mut self, points: &[DVec3], tokens: &[Token], which: &[u32]) {
        let none = Token::default();
        self.groups.clear();
        self.groups.extend(which.chunks(4).map(|chunk| {
            let four: [(DVec3, &Token); 4] = std::array::from_fn(|lane| {
                chunk
                    .get(lane)
                    .map_or((DVec3::INFINITY, &none), |&j| (points[j as usize], &tokens[j as usize]))
            });
            VoterGroup {
                position: Lanes3::from_array(four.map(|(p, _)| p)),
                normal: Lanes3::from_array(four.map(|(_, t)| t.normal)),
                stick: f64x4::new(four.map(|(_, t)| t.stick)),
                tangent: Lanes3::from_array(four.map(|(_, t)| t.tangent)),
                plate: f64x4::new(four.map(|(_, t)| t.plate)),
                ball: f64x4::new(four.map(|(_, t)| t.ball)),
            }
        }));
    }

    /// The votes every voter within `radius` (and not at the receiver) casts at `receiver`;
    /// with `unit_sticks`, also the votes the voters would cast there as unit sticks along
    /// their normals (else zero): the orientation-only field that feature detection reads.
    pub(crate) fn vote(
        &self,
        parts: Parts,
        unit_sticks: bool,
        receiver: DVec3,
        radius: f64,
        sigma: f64,
    ) -> (Sym3, Sym3) {
        let (r2, inv_sigma2) = (radius * radius, 1.0 / (sigma * sigma));
        fastest(Votes { voters: self, parts, unit_sticks, receiver, r2, inv_sigma2 })
    }

    /// The votes at `receiver`, and the unit-stick votes when `UNITS`.
    #[inline(always)]
    fn votes<F: Simd4, const STICK: bool, const PLATE: bool, const BALL: bool, const UNITS: bool>(
        &self,
        receiver: DVec3,
        r2: f64,
        inv_sigma2: f64,
    ) -> (Sym3, Sym3) {
        let q = Lanes3::<F>::splat(receiver);
        let (r2, neg_inv_sigma2) = (F::splat(r2), F::splat(-inv_sigma2));
        let (one, zero) = (F::splat(1.0), F::splat(0.0));
        let mut acc = SymLanes::<F>::zero();
        let mut units = SymLanes::<F>::zero();
        for group in &self.groups {
            let v = q.sub(load3(group.position));
            let l2 = v.dot(v);
            let reached = l2.simd_le(r2) & l2.simd_gt(zero);
            if !F::any(reached) {
                continue;
            }
            // Out-of-reach lanes get v = 0, l² = 1 and weight 0, so every term is a finite 0.
            let v = Lanes3::splat(DVec3::ZERO).replace_where(reached, v);
            let l2 = F::select(reached, l2, one);
            let inv_l2 = one / l2;
            let c = F::select(reached, exp_within_reach(l2 * neg_inv_sigma2), zero);
            if STICK || UNITS {
                let n = load3(group.normal);
                let nv = n.dot(v);
                let across = c * (one - nv * nv * inv_l2); // c (1 − (n·r)²)
                let m = n.add_scaled(v, -(nv + nv) * inv_l2); // R n
                if STICK {
                    acc.add_outer(m, across * load::<F>(group.stick));
                }
                if UNITS {
                    units.add_outer(m, across);
                }
            }
            let mut identity = zero;
            let mut along_v = zero;
            if PLATE {
                let t = load3(group.tangent);
                let tv = t.dot(v);
                let pv = v.add_scaled(t, -tv); // l · p
                let p2 = pv.dot(pv) * inv_l2; // ‖p‖²
                let alpha = one - p2 * 0.75;
                let w = c * load::<F>(group.plate);
                let a = w * (one - p2 * 0.25);
                identity += a;
                acc.add_outer(t, -a);
                acc.add_outer(pv, w * inv_l2 * -0.5);
                acc.add_sym_outer(v, pv, w * alpha * inv_l2 * -2.0);
                along_v += w * alpha * p2 * inv_l2 * 4.0;
            }
            if BALL {
                let w = c * load::<F>(group.ball) * 0.8;
                identity += w;
                along_v -= w * inv_l2 * 0.5;
            }
            if PLATE || BALL {
                acc.add_identity(identity);
                acc.add_outer(v, along_v);
            }
        }
        (acc.reduce(), units.reduce())
    }
}

/// [`VoterLanes::vote`]'s work, as a [`Work`] for [`fastest`].
struct Votes<'a> {
    voters: &'a VoterLanes,
    parts: Parts,
    unit_sticks: bool,
    receiver: DVec3,
    r2: f64,
    inv_sigma2: f64,
}

impl Work for Votes<'_> {
    type Output = (Sym3, Sym3);

    #[inline(always)]
    fn run<F: Simd4>(self) -> (Sym3, Sym3) {
        let Votes { voters, parts, unit_sticks, receiver, r2, inv_sigma2 } = self;
        macro_rules! dispatch {
            ($($s:literal $p:literal $b:literal),*) => {
                match (parts.stick, parts.plate, parts.ball, unit_sticks) {
                    $(
                        ($s, $p, $b, false) => voters.votes::<F, $s, $p, $b, false>(receiver, r2, inv_sigma2),
                        ($s, $p, $b, true) => voters.votes::<F, $s, $p, $b, true>(receiver, r2, inv_sigma2),
                    )*
                }
            };
        }
        dispatch!(
            false false false, false false true, false true false, false true true,
            true false false, true false true, true true false, true true true
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_within_reach_is_exp_to_3e_14() {
        let worst = (0..=90_000)
            .map(|i| -9.0 * i as f64 / 90_000.0)
            .map(|x| (exp_within_reach(f64x4::splat(x)).to_array()[0] / x.exp() - 1.0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 3e-14, "{worst}"); // measured 2.5e-14
    }

    /// A small deterministic generator, so the test needs no dependency.
    fn uniform(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn fastest_lanes_give_the_baselines_votes_to_the_last_bit() {
        let mut state = 7;
        let unit = |s: &mut u64| DVec3::new(uniform(s) - 0.5, uniform(s) - 0.5, uniform(s) - 0.5).normalize();
        let points: Vec<DVec3> = (0..203).map(|_| unit(&mut state) * 3.0 * uniform(&mut state)).collect();
        let tokens: Vec<Token> = (0..203)
            .map(|_| Token {
                normal: unit(&mut state),
                stick: uniform(&mut state),
                tangent: unit(&mut state),
                plate: uniform(&mut state),
                ball: uniform(&mut state),
            })
            .collect();
        let which: Vec<u32> = (0..203).collect();
        let mut voters = VoterLanes::default();
        voters.gather(&points, &tokens, &which);
        let all = Parts { stick: true, plate: true, ball: true };
        for receiver in points.iter().take(40) {
            let work = || Votes {
                voters: &voters,
                parts: all,
                unit_sticks: true,
                receiver: *receiver,
                r2: 4.0,
                inv_sigma2: 0.5,
            };
            let (fast, base) = (fastest(work()), crate::simd::baseline(work()));
            assert!(fast.0.xx != 0.0 && fast.1.xx != 0.0);
            assert_eq!(fast, base); // exactly: the same operations in the same order
        }
    }
}
