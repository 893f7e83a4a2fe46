//! Voting tokens: a tensor split into its stick, plate and ball parts, and the closed-form
//! vote each part casts (the formulas are in `vote`'s module documentation).

use glam::DVec3;
use rayon::prelude::*;

use crate::eigen::{eigh3, eigh3_batch, Eigen3};
use crate::sym3::Sym3;
use crate::{Error, Result};

/// A voting token, split into its stick, plate and ball parts.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Token {
    /// Unit normal of the stick part.
    pub normal: DVec3,
    /// Strength of the stick part (`λ1 − λ2`).
    pub stick: f64,
    /// Unit tangent of the plate part.
    pub tangent: DVec3,
    /// Strength of the plate part (`λ2 − λ3`).
    pub plate: f64,
    /// Strength of the ball part (`λ3`).
    pub ball: f64,
}

impl Token {
    /// A ball of the given strength (an unoriented point).
    pub fn ball(strength: f64) -> Token {
        Token { ball: strength, ..Token::default() }
    }

    /// A stick along the unit `normal` (a surface point with a known normal).
    pub fn stick(normal: DVec3, strength: f64) -> Token {
        Token { normal, stick: strength, ..Token::default() }
    }

    /// A plate about the unit `tangent` (a curve point with a known tangent).
    pub fn plate(tangent: DVec3, strength: f64) -> Token {
        Token { tangent, plate: strength, ..Token::default() }
    }

    /// The token of a decomposed tensor (negative eigenvalues are read as 0).
    pub fn from_eigen(eigen: &Eigen3) -> Token {
        let [l1, l2, l3] = eigen.values.map(|v| v.max(0.0));
        Token {
            normal: eigen.vectors[0],
            stick: l1 - l2,
            tangent: eigen.vectors[2],
            plate: l2 - l3,
            ball: l3,
        }
    }

    /// The token of a tensor.
    pub fn from_tensor(tensor: &Sym3) -> Token {
        Token::from_eigen(&eigh3(tensor))
    }

    /// Adds the vote this token, at offset `v = receiver − voter`, casts at the receiver.
    /// `inv_sigma2 = 1/σ²`; `l2 = ‖v‖² > 0`.
    #[inline]
    pub fn cast(&self, v: DVec3, l2: f64, inv_sigma2: f64, into: &mut Sym3) {
        let c = (-l2 * inv_sigma2).exp();
        let inv_l2 = 1.0 / l2;
        if self.stick != 0.0 {
            let nv = self.normal.dot(v);
            let across = 1.0 - nv * nv * inv_l2; // 1 − (n·r)²
            let transported = self.normal - v * (2.0 * nv * inv_l2); // R n
            into.add_scaled(&Sym3::outer(transported, 1.0), c * self.stick * across);
        }
        if self.plate != 0.0 {
            let t = self.tangent;
            let tv = t.dot(v);
            let pv = v - t * tv; // l · p
            let p2 = pv.length_squared() * inv_l2; // ‖p‖²
            let alpha = 1.0 - 0.75 * p2;
            let w = c * self.plate;
            let mut vote = Sym3::IDENTITY;
            vote.add_scaled(&Sym3::outer(t, 1.0), -1.0);
            let mut vote = vote.scale(1.0 - 0.25 * p2);
            vote.add_scaled(&Sym3::outer(pv, 1.0), -0.5 * inv_l2);
            vote.add_scaled(&Sym3::sym_outer(v, pv, 1.0), -2.0 * alpha * inv_l2);
            vote.add_scaled(&Sym3::outer(v, 1.0), 4.0 * alpha * p2 * inv_l2);
            into.add_scaled(&vote, w);
        }
        if self.ball != 0.0 {
            let w = 0.8 * c * self.ball;
            let mut vote = Sym3::IDENTITY;
            vote.add_scaled(&Sym3::outer(v, 1.0), -0.5 * inv_l2);
            into.add_scaled(&vote, w);
        }
    }
}

/// Tokens of row-major `(n, 3, 3)` tensors (upper triangles read), checked to be finite.
pub fn tokens_from_rows(rows: &[f64]) -> Result<Vec<Token>> {
    if !rows.len().is_multiple_of(9) {
        return Err(Error::mismatch(format!("{} values do not form (n, 3, 3) tensors", rows.len())));
    }
    if let Some(row) = rows.par_chunks_exact(9).position_first(|m| !m.iter().all(|v| v.is_finite())) {
        return Err(Error::NonFinite { name: "tensors".to_string(), row, what: "values" });
    }
    let tensors: Vec<Sym3> =
        rows.par_chunks_exact(9).map(|m| Sym3::from_rows(m.try_into().expect("chunks of 9"))).collect();
    Ok(eigh3_batch(&tensors).iter().map(Token::from_eigen).collect())
}
