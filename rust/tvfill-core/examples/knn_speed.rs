//! Times knn (k = 16) on a random-order sphere: `cargo run --release --example knn_speed`.
use std::time::Instant;

use glam::DVec3;
use tvfill_core::knn;

fn main() {
    let n = 1_000_000usize;
    let mut points: Vec<DVec3> = (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let phi = std::f64::consts::PI * (1.0 + 5f64.sqrt()) * (i as f64 + 0.5);
            let r = (1.0 - z * z).sqrt();
            DVec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect();
    // A fixed pseudo-random shuffle: scans rarely arrive in a cache-friendly order.
    for i in (1..n).rev() {
        points.swap(i, (i * 2_654_435_761) % (i + 1));
    }
    for _ in 0..3 {
        let start = Instant::now();
        let found = knn(&points, 16, None).unwrap();
        println!("knn 16: {:.3} s ({} rows)", start.elapsed().as_secs_f64(), found.indices.len() / 16);
    }
}
