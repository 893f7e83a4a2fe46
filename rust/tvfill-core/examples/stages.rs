//! Times the stages of a tensor field on a Fibonacci sphere in random order (scans rarely
//! arrive in a cache-friendly order): `cargo run --release --example stages`.
use std::time::Instant;

use glam::DVec3;
use tvfill_core::{eigh3_batch, tensor_field, Cloud, KdTree, VoteParams};

fn main() {
    let n = 1_000_000;
    let mut points: Vec<DVec3> = (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let phi = std::f64::consts::PI * (1.0 + 5f64.sqrt()) * (i as f64 + 0.5);
            let r = (1.0 - z * z).sqrt();
            DVec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect();
    for i in (1..n).rev() {
        points.swap(i, (i * 2_654_435_761) % (i + 1));
    }
    let time = |label: &str, start: Instant| println!("{label}: {:.3} s", start.elapsed().as_secs_f64());
    let start = Instant::now();
    let tree = KdTree::new(&points).unwrap();
    time("tree", start);
    let start = Instant::now();
    let d = Cloud::new(&points).and_then(|cloud| cloud.spacing()).unwrap();
    time("spacing (with its own tree)", start);
    let start = Instant::now();
    let _ = Cloud::new(&points).and_then(|cloud| cloud.knn(16, None)).unwrap();
    time("knn 16", start);
    let start = Instant::now();
    let mut count = 0usize;
    for p in tree.points().iter().take(100_000) {
        tree.for_each_within(*p, 2.3 * d, |_, _| count += 1);
    }
    time("100k radius queries of 2.3 d, one thread", start);
    println!("  {} neighbours each", count as f64 / 1e5);
    for s in [0.76, 2.28] {
        let start = Instant::now();
        let field = Cloud::new(&points)
            .and_then(|cloud| {
                tensor_field(&cloud, None, VoteParams { sigma: Some(s * d), ..Default::default() })
            })
            .unwrap();
        time(&format!("field sigma {s} d"), start);
        let start = Instant::now();
        let _ = eigh3_batch(&field.tensors);
        time("eigh3 batch", start);
    }
}
