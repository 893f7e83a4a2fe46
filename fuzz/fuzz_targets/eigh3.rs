//! eigh3 on arbitrary symmetric matrices: never panics; finite input gives descending
//! eigenvalues, orthonormal eigenvectors and a reconstruction to 1e-12 of the largest entry.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tvfill_core::{eigh3, Sym3};

fuzz_target!(|data: &[u8]| {
    if data.len() < 48 {
        return;
    }
    let v: Vec<f64> = data[..48].chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
    let tensor = Sym3 { xx: v[0], xy: v[1], xz: v[2], yy: v[3], yz: v[4], zz: v[5] };
    let eigen = eigh3(&tensor);
    let scale = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    // Beyond 1e150 the products of the reconstruction overflow; below 1e-150 they underflow.
    if !v.iter().all(|x| x.is_finite()) || !(1e-150..1e150).contains(&scale) {
        return;
    }
    let [l1, l2, l3] = eigen.values;
    assert!(l1 >= l2 && l2 >= l3, "{:?}", eigen.values);
    let [a, b, c] = eigen.vectors;
    for (x, y) in [(a, b), (a, c), (b, c)] {
        assert!(x.dot(y).abs() < 1e-12, "not orthogonal: {eigen:?}");
    }
    for x in [a, b, c] {
        assert!((x.length() - 1.0).abs() < 1e-12, "not unit: {eigen:?}");
    }
    let mut rebuilt = Sym3::ZERO;
    for (value, vector) in eigen.values.iter().zip(eigen.vectors) {
        rebuilt.add_scaled(&Sym3::outer(vector, 1.0), *value);
    }
    let error =
        tensor.to_rows().iter().zip(rebuilt.to_rows()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(error <= 1e-12 * scale, "reconstruction error {error} of {scale}: {tensor:?} -> {eigen:?}");
});
