//! The dense votes behind the saliency search (`vote_at`, stick tokens) against the stick vote
//! by its definition, summed directly over every voter within reach (no tree, no SIMD, the
//! library's `exp`), and the normalised saliency `(λ1 − λ2)/λ1` of both against nalgebra's
//! eigenvalues, wherever a voter is not on the edge of the reach.
#![no_main]

use glam::DVec3;
use libfuzzer_sys::fuzz_target;
use nalgebra::{Matrix3, SymmetricEigen};
use tvfill_core::vote::REACH;
use tvfill_core::{eigh3, vote_at, Cloud, Sym3, Token};

mod common;

fuzz_target!(|data: &[u8]| {
    let Some((&head, rest)) = data.split_first() else { return };
    let (query_bytes, rest) = rest.split_at(rest.len().min(12));
    let queries = common::cloud(query_bytes, 1.0);
    let voters = common::cloud(rest, 1.0);
    if queries.is_empty() || voters.is_empty() || !voters.iter().chain(&queries).all(|p| p.is_finite()) {
        return;
    }
    let sigma = 0.25 + f64::from(head % 32) / 8.0;
    // A stick per voter: its normal and strength from the voter's own bytes, another voter's
    // offset where that is zero.
    let tokens: Vec<Token> = voters
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let n = voters[(i * 7 + 3) % voters.len()] - *p + DVec3::new(0.0, 0.0, 1e-3 * i as f64);
            let strength = 0.1 + f64::from(rest[i % rest.len()] % 10) / 10.0;
            Token::stick(if n.length() > 0.0 { n.normalize() } else { DVec3::Z }, strength)
        })
        .collect();
    let cloud = Cloud::new(&voters).expect("finite voters");
    let Ok(votes) = vote_at(&cloud, &tokens, &queries, sigma) else { return };
    let reach2 = (REACH * sigma) * (REACH * sigma);
    for (q, got) in queries.iter().zip(&votes) {
        let mut expected = Matrix3::<f64>::zeros();
        let mut total = 0.0; // the votes' decays times strengths: the scale of their rounding
        for (p, token) in voters.iter().zip(&tokens) {
            let v = *q - *p;
            let l2 = v.length_squared();
            if (l2 - reach2).abs() <= 1e-9 * reach2 {
                return; // on the edge of the reach: counted or not, either is right
            }
            if l2 == 0.0 || l2 > reach2 {
                continue;
            }
            // The stick vote: the normal turned along the arc to the receiver, n − 2 (n·r̂) r̂,
            // weighted by the decay and by 1 − (n·r̂)².
            let n = token.normal;
            let r = v / l2.sqrt();
            let turned = n - r * (2.0 * n.dot(r));
            let scale = (-l2 / (sigma * sigma)).exp() * token.stick;
            let t = nalgebra::Vector3::new(turned.x, turned.y, turned.z);
            expected += t * t.transpose() * (scale * (1.0 - n.dot(r) * n.dot(r)));
            total += scale;
        }
        let tolerance = 1e-10 * total + 1e-300;
        let got_matrix = matrix(got);
        assert!((got_matrix - expected).abs().max() <= tolerance, "{got:?} against {expected}");
        // The saliency from nalgebra's eigenvalues of the reference against eigh3's of the votes.
        let values = SymmetricEigen::new(expected).eigenvalues;
        if !values.iter().all(|v| v.is_finite()) {
            continue;
        }
        let mut sorted = [values[0], values[1], values[2]];
        sorted.sort_by(|a, b| b.total_cmp(a));
        if sorted[0] <= 1e-4 * total {
            continue; // no surface vote to speak of: the ratio is rounding over rounding
        }
        let reference = (sorted[0] - sorted[1]) / sorted[0];
        let decomposed = eigh3(got).values;
        let saliency = (decomposed[0] - decomposed[1]) / decomposed[0];
        assert!((saliency - reference).abs() <= 1e-6, "saliency {saliency} against {reference}");
    }
});

fn matrix(s: &Sym3) -> Matrix3<f64> {
    Matrix3::new(s.xx, s.xy, s.xz, s.xy, s.yy, s.yz, s.xz, s.yz, s.zz)
}
