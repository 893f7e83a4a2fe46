//! knn on small clouds full of duplicates and ties: never panics, and the distances equal
//! brute force.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tvfill_core::Cloud;

mod common;

fuzz_target!(|data: &[u8]| {
    let Some((&k, rest)) = data.split_first() else { return };
    let points = common::cloud(rest, 1.0);
    let k = k as usize % 12;
    let Ok(found) = Cloud::new(&points).and_then(|cloud| cloud.knn(k, None)) else { return };
    for (i, p) in points.iter().enumerate() {
        let mut brute: Vec<f64> =
            points.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, q)| p.distance(*q)).collect();
        brute.sort_by(f64::total_cmp);
        for (slot, expected) in brute.iter().take(k).enumerate() {
            let got = found.distances[i * k + slot];
            assert!(
                (got - expected).abs() <= 1e-12 * expected.max(1.0),
                "point {i} slot {slot}: {got} vs {expected}"
            );
        }
    }
});
