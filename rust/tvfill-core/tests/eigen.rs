//! The eigen-solver against nalgebra and against its defining properties.
mod common;

use common::Rng;
use glam::DVec3;
use nalgebra::{Matrix3, SymmetricEigen};
use tvfill_core::{eigh3, eigh3_rows, Sym3};

fn reconstruction_error(a: &Sym3) -> f64 {
    let e = eigh3(a);
    let mut r = Sym3::ZERO;
    for i in 0..3 {
        r.add_scaled(&Sym3::outer(e.vectors[i], 1.0), e.values[i]);
    }
    let diff = a.to_rows().iter().zip(r.to_rows()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let scale = a.to_rows().iter().map(|x| x.abs()).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    diff / scale
}

fn check(a: &Sym3) {
    let e = eigh3(a);
    assert!(reconstruction_error(a) < 1e-12, "{a:?}: reconstruction error {}", reconstruction_error(a));
    for i in 0..3 {
        assert!((e.vectors[i].length() - 1.0).abs() < 1e-13, "{a:?}");
        for j in i + 1..3 {
            assert!(e.vectors[i].dot(e.vectors[j]).abs() < 1e-13, "{a:?}");
        }
    }
    assert!(e.values[0] >= e.values[1] && e.values[1] >= e.values[2], "{a:?}");
}

/// `Q diag(l) Qᵀ` for a random rotation `Q`.
fn with_eigenvalues(rng: &mut Rng, l: [f64; 3]) -> Sym3 {
    let a = rng.unit();
    let b = (rng.unit() - a * a.dot(rng.unit())).normalize();
    let b = (b - a * a.dot(b)).normalize();
    let c = a.cross(b);
    let mut t = Sym3::ZERO;
    for (v, w) in [a, b, c].into_iter().zip(l) {
        t.add_scaled(&Sym3::outer(v, 1.0), w);
    }
    t
}

#[test]
fn agrees_with_nalgebra_on_random_matrices() {
    let mut rng = Rng::new(1);
    for _ in 0..20_000 {
        let a = Sym3 {
            xx: rng.signed(),
            xy: rng.signed(),
            xz: rng.signed(),
            yy: rng.signed(),
            yz: rng.signed(),
            zz: rng.signed(),
        };
        check(&a);
        let m = Matrix3::from_row_slice(&a.to_rows());
        let mut oracle: Vec<f64> = SymmetricEigen::new(m).eigenvalues.iter().copied().collect();
        oracle.sort_by(|x, y| y.partial_cmp(x).unwrap());
        for (ours, theirs) in eigh3(&a).values.iter().zip(&oracle) {
            assert!((ours - theirs).abs() < 1e-13, "{a:?}: {ours} vs {theirs}");
        }
    }
}

#[test]
fn repeated_and_zero_eigenvalues() {
    let mut rng = Rng::new(2);
    let special = [
        [1.0, 1.0, 1.0],
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [2.0, 1.0, 1.0],
        [1.0, 1.0, 1.0 - 1e-9],
        [1.0, 1.0 - 1e-12, 0.0],
        [1.0, 1e-9, 0.0],
        [1.0, 1e-15, 1e-16],
        [1e-300, 1e-300, 0.0],
        [1e300, 2e300, -1e300],
        [-1.0, -1.0, 3.0],
    ];
    for l in special {
        for _ in 0..200 {
            let a = with_eigenvalues(&mut rng, l);
            check(&a);
            let mut expected = l;
            expected.sort_by(|x, y| y.partial_cmp(x).unwrap());
            let scale = l.iter().map(|x| x.abs()).fold(f64::MIN_POSITIVE, f64::max);
            for (ours, want) in eigh3(&a).values.iter().zip(expected) {
                assert!((ours - want).abs() <= 1e-13 * scale, "{l:?}: {ours} vs {want}");
            }
        }
    }
    // Exactly diagonal and exactly zero matrices.
    check(&Sym3::IDENTITY);
    check(&Sym3::ZERO);
    let e = eigh3(&Sym3 { xx: 1.0, yy: 3.0, zz: 2.0, ..Sym3::ZERO });
    assert_eq!(e.values, [3.0, 2.0, 1.0]);
    assert_eq!(e.vectors, [DVec3::Y, DVec3::Z, DVec3::X]);
}

#[test]
fn eigenvectors_have_a_canonical_sign() {
    let mut rng = Rng::new(4);
    for _ in 0..1000 {
        let a = with_eigenvalues(&mut rng, [3.0, 2.0, 1.0]);
        for v in eigh3(&a).vectors {
            let dominant = if v.x.abs() >= v.y.abs() && v.x.abs() >= v.z.abs() {
                v.x
            } else if v.y.abs() >= v.z.abs() {
                v.y
            } else {
                v.z
            };
            assert!(dominant > 0.0);
        }
    }
}

#[test]
fn rows_interface_reports_non_finite_input() {
    let mut rows = vec![0.0; 18];
    rows[9 + 4] = f64::NAN;
    let (mut values, mut vectors) = (vec![0.0; 6], vec![0.0; 18]);
    let error = eigh3_rows(&rows, &mut values, &mut vectors).unwrap_err().to_string();
    assert!(error.contains("row 1"), "{error}");
    assert!(eigh3_rows(&rows[..10], &mut values, &mut vectors).is_err());
}
