//! Times the sparse voting passes on a jittered plane: `cargo run --release --example vote_speed`.
use std::time::Instant;

use glam::DVec3;
use tvfill_core::{tensor_field, Cloud, VoteParams};

fn main() {
    let side = 1000;
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut jitter = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        0.2 * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
    };
    let points: Vec<DVec3> = (0..side * side)
        .map(|i| DVec3::new((i / side) as f64 + jitter(), (i % side) as f64 + jitter(), 0.0))
        .collect();
    for sigma in [2.0, 2.8] {
        let start = Instant::now();
        let field = Cloud::new(&points)
            .and_then(|cloud| {
                tensor_field(&cloud, None, VoteParams { sigma: Some(sigma), ..Default::default() })
            })
            .expect("valid input");
        println!("sigma {sigma}: {:.2} s for {} points", start.elapsed().as_secs_f64(), field.tensors.len());
    }
}
