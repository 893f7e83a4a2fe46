//! The tensor field of small degenerate clouds: an error or a field, never a panic; a field's
//! tensors are finite and positive semi-definite to rounding.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tvfill_core::{eigh3, stick_field_near, tensor_field, Cloud, Sym3, VoteParams};

mod common;

fuzz_target!(|data: &[u8]| {
    let Some((&choice, rest)) = data.split_first() else { return };
    let points = common::cloud(rest, 1.0);
    let sigma = match choice % 4 {
        0 => None,
        1 => Some(0.5),
        2 => Some(f64::from(choice) / 16.0),
        _ => Some(-1.0),
    };
    let params = VoteParams { sigma, stick_field: choice & 4 != 0, first_pass_only: choice & 8 != 0 };
    let Ok(field) = Cloud::new(&points).and_then(|cloud| tensor_field(&cloud, None, params)) else { return };
    // Voted near two of the points: the stick field there, zero or the same elsewhere.
    if params.stick_field && params.first_pass_only {
        let around = [0, points.len() as u32 / 2];
        let near = Cloud::new(&points)
            .and_then(|cloud| stick_field_near(&cloud, &around, f64::from(choice % 7), field.sigma))
            .expect("valid input");
        let whole = field.stick_field.as_ref().expect("asked for");
        assert!(near.iter().zip(whole).all(|(a, b)| a == b || *a == Sym3::ZERO));
    }
    let tensors: Vec<_> = field.tensors.iter().chain(field.stick_field.iter().flatten()).collect();
    assert!(tensors.iter().all(|t| t.to_rows().iter().all(|v| v.is_finite())));
    // Each vote is PSD; a sum of them may go negative only by rounding, relative to the votes.
    let scale = tensors.iter().flat_map(|t| t.to_rows()).fold(0.0f64, |m, v| m.max(v.abs()));
    for tensor in tensors {
        let values = eigh3(tensor).values;
        assert!(values[2] >= -1e-12 * scale, "{values:?} at scale {scale}");
    }
});
