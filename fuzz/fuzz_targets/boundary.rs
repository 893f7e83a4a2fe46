//! Boundary criteria of small degenerate clouds: an error or criteria in [0, 1], never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tvfill_core::{boundary_criteria, Cloud};

mod common;

fuzz_target!(|data: &[u8]| {
    let Some((&k, rest)) = data.split_first() else { return };
    let points = common::cloud(rest, 1.0);
    let Ok(criteria) = Cloud::new(&points).and_then(|cloud| boundary_criteria(&cloud, k as usize % 20))
    else {
        return;
    };
    for values in [&criteria.angle, &criteria.half_disc, &criteria.shape] {
        assert!(values.iter().all(|v| (0.0..=1.0).contains(v)), "{values:?}");
    }
    assert!(criteria.spacing.is_finite() && criteria.spacing >= 0.0);
});
