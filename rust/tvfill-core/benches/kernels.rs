//! The core's kernels on fixed synthetic clouds: `cargo bench -p tvfill-core`.
//!
//! Points are shuffled because scans rarely arrive in a cache-friendly order. Each kernel runs on
//! one thread (per-core cost) and, for the field, on the machine's threads (the parallel speed-up).
use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use glam::DVec3;
use tvfill_core::{boundary_criteria, eigh3_batch, tensor_field, with_threads, Cloud, Sym3, VoteParams};

/// xorshift64: the same numbers on every machine, no dependency.
struct Random(u64);

impl Random {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

/// A unit-spaced `side` x `side` plane, jittered by 0.2 of the spacing, in shuffled order.
fn jittered_plane(side: usize) -> Vec<DVec3> {
    let mut random = Random(0x2545_f491_4f6c_dd1d);
    let mut points: Vec<DVec3> = (0..side * side)
        .map(|i| {
            DVec3::new((i / side) as f64 + 0.2 * random.next(), (i % side) as f64 + 0.2 * random.next(), 0.0)
        })
        .collect();
    for i in (1..points.len()).rev() {
        points.swap(i, (i * 2_654_435_761) % (i + 1));
    }
    points
}

fn eigensolver(c: &mut Criterion) {
    let mut random = Random(0x9e37_79b9_7f4a_7c15);
    let tensors: Vec<Sym3> = (0..100_000)
        .map(|_| Sym3 {
            xx: random.next(),
            xy: random.next(),
            xz: random.next(),
            yy: random.next(),
            yz: random.next(),
            zz: random.next(),
        })
        .collect();
    c.bench_function("eigh3_batch 100k tensors, 1 thread", |b| {
        b.iter(|| with_threads(Some(1), || eigh3_batch(black_box(&tensors))).unwrap())
    });
}

fn neighbours(c: &mut Criterion) {
    let points = jittered_plane(316);
    let cloud = Cloud::new(&points).unwrap();
    c.bench_function("Cloud::new (kd-tree) 100k points", |b| b.iter(|| Cloud::new(black_box(&points))));
    let mut group = c.benchmark_group("neighbours");
    group.sample_size(20);
    group.bench_function("knn 16 of 100k points, 1 thread", |b| {
        b.iter(|| with_threads(Some(1), || cloud.knn(16, None)).unwrap())
    });
    group.finish();
}

fn field(c: &mut Criterion) {
    let points = jittered_plane(316);
    let cloud = Cloud::new(&points).unwrap();
    let mut group = c.benchmark_group("tensor_field 100k points");
    group.sample_size(10).measurement_time(Duration::from_secs(10));
    for sigma in [2.0, 2.8] {
        let params = VoteParams { sigma: Some(sigma), ..Default::default() };
        for threads in [Some(1), None] {
            let label =
                format!("sigma {sigma} d, {} threads", threads.map_or("all".into(), |t| t.to_string()));
            group.bench_function(label, |b| {
                b.iter(|| with_threads(threads, || tensor_field(&cloud, None, params)).unwrap())
            });
        }
    }
    group.finish();
}

fn boundary(c: &mut Criterion) {
    let points = jittered_plane(316);
    let cloud = Cloud::new(&points).unwrap();
    let mut group = c.benchmark_group("boundary_criteria 100k points");
    group.sample_size(10);
    group.bench_function("k 16, 1 thread", |b| {
        b.iter(|| with_threads(Some(1), || boundary_criteria(&cloud, 16)).unwrap())
    });
    group.finish();
}

criterion_group!(kernels, eigensolver, neighbours, field, boundary);
criterion_main!(kernels);
