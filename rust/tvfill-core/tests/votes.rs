//! The closed-form votes against numerical integration of the stick vote, and the voting
//! passes' invariants.
mod common;

use common::Rng;
use glam::DVec3;
use tvfill_core::vote::REACH;
use tvfill_core::{
    eigh3, stick_field_near, tensor_field, vote_at, with_threads, Cloud, Sym3, Token, VoteParams,
};

const SIGMA: f64 = 1.3;

fn cast(token: Token, v: DVec3) -> Sym3 {
    let mut sum = Sym3::ZERO;
    token.cast(v, v.length_squared(), 1.0 / (SIGMA * SIGMA), &mut sum);
    sum
}

fn max_diff(a: &Sym3, b: &Sym3) -> f64 {
    a.to_rows().iter().zip(b.to_rows()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Nodes and weights of n-point Gauss–Legendre quadrature on [-1, 1] (Newton on P_n).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (1..=n)
        .map(|i| {
            let mut x = (std::f64::consts::PI * (i as f64 - 0.25) / (n as f64 + 0.5)).cos();
            loop {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                let derivative = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let step = p1 / derivative;
                x -= step;
                if step.abs() < 1e-16 {
                    let w = 2.0 / ((1.0 - x * x) * derivative * derivative);
                    return (x, w);
                }
            }
        })
        .collect()
}

/// Unit vectors a, b spanning the plane orthogonal to t.
fn frame(t: DVec3) -> (DVec3, DVec3) {
    let a = t.any_orthonormal_vector();
    (a, t.cross(a))
}

#[test]
fn plate_vote_is_the_integral_of_stick_votes_over_the_normal_circle() {
    let mut rng = Rng::new(21);
    for _ in 0..300 {
        let t = rng.unit();
        let v = rng.point() * 3.0;
        let (a, b) = frame(t);
        // PV = (1/π) ∫ SV dφ; the integrand is a trigonometric polynomial of degree 4, so the
        // uniform rule with 32 nodes is exact up to rounding.
        let nodes = 32;
        let mut integral = Sym3::ZERO;
        for k in 0..nodes {
            let phi = 2.0 * std::f64::consts::PI * k as f64 / nodes as f64;
            let n = a * phi.cos() + b * phi.sin();
            integral.add_scaled(&cast(Token::stick(n, 1.0), v), 2.0 / nodes as f64);
        }
        let closed = cast(Token::plate(t, 1.0), v);
        assert!(max_diff(&closed, &integral) < 1e-13, "{:?} vs {:?}", closed, integral);
    }
}

#[test]
fn ball_vote_is_the_integral_of_stick_votes_over_the_sphere() {
    let mut rng = Rng::new(22);
    let gl = gauss_legendre(8);
    for _ in 0..100 {
        let v = rng.point() * 3.0;
        // BV = (3/4π) ∫ SV dΩ by a Gauss–Legendre (in z) × uniform (in φ) product rule.
        let mut integral = Sym3::ZERO;
        let around = 24;
        for &(z, w) in &gl {
            let r = (1.0 - z * z).sqrt();
            for k in 0..around {
                let phi = 2.0 * std::f64::consts::PI * k as f64 / around as f64;
                let n = DVec3::new(r * phi.cos(), r * phi.sin(), z);
                let weight =
                    3.0 / (4.0 * std::f64::consts::PI) * w * 2.0 * std::f64::consts::PI / around as f64;
                integral.add_scaled(&cast(Token::stick(n, 1.0), v), weight);
            }
        }
        let closed = cast(Token::ball(1.0), v);
        assert!(max_diff(&closed, &integral) < 1e-13, "{:?} vs {:?}", closed, integral);
    }
}

#[test]
fn votes_are_symmetric_positive_semidefinite() {
    let mut rng = Rng::new(23);
    for _ in 0..2000 {
        let token = Token {
            normal: rng.unit(),
            stick: rng.uniform(),
            tangent: rng.unit(),
            plate: rng.uniform(),
            ball: rng.uniform(),
        };
        let vote = cast(token, rng.point() * 4.0);
        let e = tvfill_core::eigh3(&vote);
        assert!(e.values[2] >= -1e-15 * e.values[0].abs().max(1e-300), "{e:?}");
    }
}

#[test]
fn stick_and_plate_votes_in_special_directions() {
    let n = DVec3::Z;
    let l: f64 = 0.7;
    let c = (-l * l / (SIGMA * SIGMA)).exp();
    // In the voter's tangent plane: the full stick c n nᵀ; along the normal: nothing.
    let in_plane = cast(Token::stick(n, 1.0), DVec3::new(l, 0.0, 0.0));
    assert!(max_diff(&in_plane, &Sym3::outer(n, c)) < 1e-15);
    let along = cast(Token::stick(n, 1.0), DVec3::new(0.0, 0.0, l));
    assert!(max_diff(&along, &Sym3::ZERO) < 1e-15);
    // Along a plate's tangent: c P_t; perpendicular to it: c (3/4 e⊥e⊥ᵀ + 1/4 r rᵀ).
    let t = DVec3::X;
    let tangential = cast(Token::plate(t, 1.0), t * l);
    let mut expected = Sym3::IDENTITY;
    expected.add_scaled(&Sym3::outer(t, 1.0), -1.0);
    assert!(max_diff(&tangential, &expected.scale(c)) < 1e-15);
    let across = cast(Token::plate(t, 1.0), DVec3::Y * l);
    let expected = Sym3::outer(DVec3::Z, 0.75 * c) + Sym3::outer(DVec3::Y, 0.25 * c);
    assert!(max_diff(&across, &expected) < 1e-15);
}

fn noisy_plane(rng: &mut Rng, side: usize) -> Vec<DVec3> {
    (0..side * side)
        .map(|i| {
            DVec3::new(
                (i % side) as f64 + 0.1 * rng.signed(),
                (i / side) as f64 + 0.1 * rng.signed(),
                0.01 * rng.signed(),
            )
        })
        .collect()
}

#[test]
fn field_is_the_same_on_one_and_two_threads_and_under_permutation() {
    let mut rng = Rng::new(31);
    let points = noisy_plane(&mut rng, 60);
    let params = VoteParams::default();
    let one =
        with_threads(Some(1), || Cloud::new(&points).and_then(|cloud| tensor_field(&cloud, None, params)))
            .unwrap()
            .unwrap();
    let two =
        with_threads(Some(2), || Cloud::new(&points).and_then(|cloud| tensor_field(&cloud, None, params)))
            .unwrap()
            .unwrap();
    assert_eq!(one.tensors, two.tensors);
    let permutation: Vec<usize> = (0..points.len()).map(|i| (i * 7919) % points.len()).collect();
    let permuted: Vec<DVec3> = permutation.iter().map(|&i| points[i]).collect();
    let field = Cloud::new(&permuted).and_then(|cloud| tensor_field(&cloud, None, params)).unwrap();
    for (k, &i) in permutation.iter().enumerate() {
        assert_eq!(field.tensors[k], one.tensors[i]);
    }
}

/// Largest entry difference relative to the largest entry of `expected`.
fn relative_diff(actual: &[Sym3], expected: &[Sym3]) -> f64 {
    assert_eq!(actual.len(), expected.len());
    let scale = expected.iter().flat_map(|t| t.to_rows()).fold(0.0f64, |m, v| m.max(v.abs()));
    actual.iter().zip(expected).map(|(a, b)| max_diff(a, b)).fold(0.0, f64::max) / scale
}

/// The votes at each query by the reference formula, one voter at a time.
fn reference_votes(voters: &[DVec3], tokens: &[Token], queries: &[DVec3], sigma: f64) -> Vec<Sym3> {
    let reach2 = (REACH * sigma) * (REACH * sigma);
    queries
        .iter()
        .map(|&q| {
            let mut sum = Sym3::ZERO;
            for (&p, token) in voters.iter().zip(tokens) {
                let v = q - p;
                let l2 = v.length_squared();
                if l2 > 0.0 && l2 <= reach2 {
                    token.cast(v, l2, 1.0 / (sigma * sigma), &mut sum);
                }
            }
            sum
        })
        .collect()
}

#[test]
fn lane_kernel_equals_the_reference_formula() {
    // Tokens with every part, and each part alone (the kernel specialises on the parts present).
    let mut rng = Rng::new(31);
    let voters: Vec<DVec3> = (0..300).map(|_| rng.point() * 5.0).collect();
    let queries: Vec<DVec3> =
        (0..200).map(|_| rng.point() * 5.0).chain(voters[..20].iter().copied()).collect();
    let mixed: Vec<Token> = voters
        .iter()
        .map(|_| Token {
            normal: rng.unit(),
            stick: rng.uniform(),
            tangent: rng.unit(),
            plate: rng.uniform(),
            ball: rng.uniform(),
        })
        .collect();
    let only = |part: usize| -> Vec<Token> {
        mixed
            .iter()
            .map(|t| match part {
                0 => Token { plate: 0.0, ball: 0.0, ..*t },
                1 => Token { stick: 0.0, ball: 0.0, ..*t },
                _ => Token { stick: 0.0, plate: 0.0, ..*t },
            })
            .collect()
    };
    for tokens in [mixed.clone(), only(0), only(1), only(2)] {
        let lanes = Cloud::new(&voters).and_then(|cloud| vote_at(&cloud, &tokens, &queries, 1.7)).unwrap();
        let reference = reference_votes(&voters, &tokens, &queries, 1.7);
        assert!(relative_diff(&lanes, &reference) < 1e-13, "{}", relative_diff(&lanes, &reference));
    }
}

#[test]
fn oriented_pass_equals_dense_votes_of_unit_sticks() {
    let mut rng = Rng::new(32);
    let points = noisy_plane(&mut rng, 30);
    let normals: Vec<DVec3> = points.iter().map(|_| (DVec3::Z + 0.05 * rng.point()).normalize()).collect();
    let field = Cloud::new(&points)
        .and_then(|cloud| {
            tensor_field(&cloud, Some(&normals), VoteParams { sigma: Some(2.0), ..Default::default() })
        })
        .unwrap();
    let tokens: Vec<Token> = normals.iter().map(|&n| Token::stick(n.normalize(), 1.0)).collect();
    let dense = Cloud::new(&points).and_then(|cloud| vote_at(&cloud, &tokens, &points, 2.0)).unwrap();
    // The same votes, summed in lanes grouped differently: equal up to rounding.
    assert!(relative_diff(&field.tensors, &dense) < 1e-13);
    assert!(field.stick_field.is_none());
}

#[test]
fn stick_field_is_the_unit_stick_vote_along_first_pass_normals() {
    let mut rng = Rng::new(34);
    let points = noisy_plane(&mut rng, 30);
    let params = VoteParams { sigma: Some(2.0), stick_field: true, ..Default::default() };
    let field = Cloud::new(&points).and_then(|cloud| tensor_field(&cloud, None, params)).unwrap();
    let first = Cloud::new(&points)
        .and_then(|cloud| vote_at(&cloud, &vec![Token::ball(1.0); points.len()], &points, 2.0))
        .unwrap();
    let sticks: Vec<Token> = first.iter().map(|t| Token::stick(eigh3(t).vectors[0], 1.0)).collect();
    let expected = Cloud::new(&points).and_then(|cloud| vote_at(&cloud, &sticks, &points, 2.0)).unwrap();
    assert!(relative_diff(field.stick_field.as_ref().unwrap(), &expected) < 1e-12);
    // Asking for it leaves the field itself unchanged.
    let plain = Cloud::new(&points)
        .and_then(|cloud| tensor_field(&cloud, None, VoteParams { sigma: Some(2.0), ..Default::default() }))
        .unwrap();
    assert_eq!(plain.tensors, field.tensors);
    // The first pass alone: its own tensors, and the same stick field to the last bit.
    let detection = Cloud::new(&points)
        .and_then(|cloud| tensor_field(&cloud, None, VoteParams { first_pass_only: true, ..params }))
        .unwrap();
    assert_eq!(detection.stick_field, field.stick_field);
    assert!(relative_diff(&detection.tensors, &first) < 1e-12);
}

#[test]
fn the_stick_field_near_chosen_points_is_the_whole_fields_there_to_the_last_bit() {
    let mut rng = Rng::new(35);
    let points = noisy_plane(&mut rng, 120);
    let params = VoteParams { sigma: Some(2.0), stick_field: true, first_pass_only: true };
    let whole = Cloud::new(&points)
        .and_then(|cloud| tensor_field(&cloud, None, params))
        .unwrap()
        .stick_field
        .unwrap();
    // Around a point in the middle of the plane and one at its edge.
    let around = [60 * 120 + 60, 7];
    let sticks = Cloud::new(&points).and_then(|cloud| stick_field_near(&cloud, &around, 6.0, 2.0)).unwrap();
    let near = |i: usize| around.iter().any(|&a| points[i].distance(points[a as usize]) <= 6.0);
    assert!((0..points.len()).filter(|&i| near(i)).all(|i| sticks[i] == whole[i]));
    // Voted in a part of the cloud only (the leaves holding those points): zero elsewhere.
    let voted: Vec<usize> = (0..points.len()).filter(|&i| sticks[i] != Sym3::ZERO).collect();
    assert!(
        voted.iter().all(|&i| sticks[i] == whole[i]) && voted.len() < points.len() / 10,
        "{}",
        voted.len()
    );
    assert!(Cloud::new(&points)
        .and_then(|cloud| stick_field_near(&cloud, &[points.len() as u32], 6.0, 2.0))
        .is_err());
    assert!(Cloud::new(&points).and_then(|cloud| stick_field_near(&cloud, &around, f64::NAN, 2.0)).is_err());
    assert!(Cloud::new(&points).and_then(|cloud| stick_field_near(&cloud, &around, 6.0, 0.0)).is_err());
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let points = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::ONE];
    let sigma = |s: f64| VoteParams { sigma: Some(s), ..Default::default() };
    assert!(Cloud::new(&points[..1])
        .and_then(|cloud| tensor_field(&cloud, None, VoteParams::default()))
        .is_err());
    assert!(Cloud::new(&points).and_then(|cloud| tensor_field(&cloud, None, sigma(0.0))).is_err());
    assert!(Cloud::new(&points).and_then(|cloud| tensor_field(&cloud, None, sigma(-1.0))).is_err());
    assert!(Cloud::new(&points).and_then(|cloud| tensor_field(&cloud, None, sigma(f64::NAN))).is_err());
    assert!(Cloud::new(&points)
        .and_then(|cloud| tensor_field(&cloud, Some(&points[..2]), VoteParams::default()))
        .is_err());
    let zero_normal = vec![DVec3::Z, DVec3::Z, DVec3::ZERO, DVec3::Z];
    assert!(Cloud::new(&points)
        .and_then(|cloud| tensor_field(&cloud, Some(&zero_normal), VoteParams::default()))
        .is_err());
    assert!(Cloud::new(&[DVec3::ONE; 5])
        .and_then(|cloud| tensor_field(&cloud, None, VoteParams::default()))
        .is_err()); // spacing 0
    let tokens = vec![Token::ball(1.0); 4];
    assert!(Cloud::new(&points).and_then(|cloud| vote_at(&cloud, &tokens[..3], &points, 1.0)).is_err());
    assert!(Cloud::new(&[]).and_then(|cloud| vote_at(&cloud, &[], &points, 1.0)).is_err());
    assert!(Cloud::new(&points)
        .and_then(|cloud| vote_at(&cloud, &tokens, &[DVec3::splat(f64::NAN)], 1.0))
        .is_err());
    // A sigma that reaches the whole of a large cloud is refused instead of running for hours.
    let mut rng = Rng::new(33);
    let big = noisy_plane(&mut rng, 400);
    let error =
        Cloud::new(&big).and_then(|cloud| tensor_field(&cloud, None, sigma(1e4))).unwrap_err().to_string();
    assert!(error.contains("sigma is too large"), "{error}");
}
