//! The cubic spline's fit on fuzzed centres, values, smoothing and base sphere: never panics;
//! non-finite centres are refused; a fit's weights solve its system to a backward error of
//! 1e-9 of the system's scale (Gaussian elimination with partial pivoting is backward stable),
//! checked against the system rebuilt here from its definition; projections never panic.
#![no_main]

use glam::DVec3;
use libfuzzer_sys::fuzz_target;
use tvfill_core::CubicSpline;

mod common;

fuzz_target!(|data: &[u8]| {
    let Some((&head, rest)) = data.split_first() else { return };
    let count = (rest.len() / 4).min(48);
    let (coordinates, rest) = rest.split_at(3 * count);
    let centres = common::cloud(coordinates, 1.0);
    let values: Vec<f64> = rest.iter().take(count).map(|&b| (b as f64 - 128.0) / 64.0).collect();
    if values.len() < count {
        return;
    }
    let regularisation = [0.0, 1e-6, 1e-2, 1.0][(head & 3) as usize];
    let base = if head & 4 != 0 { [-0.5, 0.1, 0.0, -0.2, 0.5] } else { [0.0; 5] };
    let fit = CubicSpline::fit(&centres, &values, regularisation, base);
    if !centres.iter().all(|c| c.is_finite()) {
        assert!(fit.is_err(), "non-finite centres were fitted");
        return;
    }
    let Ok(spline) = fit else { return };
    // The system, rebuilt: kernel ‖cᵢ − cⱼ‖³ (+ smoothing on its diagonal) and the affine
    // columns; the unknowns the weights and the affine part less the base's.
    let n = centres.len();
    let row = |i: usize| -> Vec<f64> {
        if i < n {
            let mut entries: Vec<f64> = centres.iter().map(|c| centres[i].distance(*c).powi(3)).collect();
            entries[i] += regularisation;
            entries.extend([1.0, centres[i].x, centres[i].y, centres[i].z]);
            entries
        } else {
            let mut entries: Vec<f64> = centres.iter().map(|c| [1.0, c.x, c.y, c.z][i - n]).collect();
            entries.extend([0.0; 4]);
            entries
        }
    };
    let unknowns: Vec<f64> =
        spline.weights.iter().copied().chain((0..4).map(|k| spline.affine[k] - base[k])).collect();
    let sphere =
        |c: DVec3| base[0] + base[1] * c.x + base[2] * c.y + base[3] * c.z + base[4] * c.length_squared();
    let mut scale = 0.0f64;
    let mut worst = 0.0f64;
    for i in 0..n + 4 {
        let entries = row(i);
        let target = if i < n { values[i] - sphere(centres[i]) } else { 0.0 };
        let product: f64 = entries.iter().zip(&unknowns).map(|(a, x)| a * x).sum();
        let size: f64 = entries.iter().zip(&unknowns).map(|(a, x)| (a * x).abs()).sum();
        scale = scale.max(size).max(target.abs());
        worst = worst.max((product - target).abs());
    }
    assert!(worst <= 1e-9 * scale.max(1e-300), "residual {worst} of {scale}");
    let probes: Vec<DVec3> = centres.iter().map(|c| *c + DVec3::new(0.1, -0.2, 0.3)).collect();
    let moved = spline.project(&probes, 4).expect("finite probes");
    assert_eq!(moved.len(), probes.len());
});
