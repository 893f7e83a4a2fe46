//! Times the eigen-solver alone on random symmetric tensors: `cargo run --release --example eigh_speed`.
use std::time::Instant;
use tvfill_core::{eigh3_batch, with_threads, Sym3};

fn main() {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let tensors: Vec<Sym3> = (0..1_000_000)
        .map(|_| Sym3 { xx: next(), xy: next(), xz: next(), yy: next(), yz: next(), zz: next() })
        .collect();
    let start = Instant::now();
    let eigen = with_threads(Some(1), || eigh3_batch(&tensors)).expect("a pool of one thread");
    let checksum: f64 = eigen.iter().map(|e| e.values[0]).sum();
    println!(
        "one thread: {:.1} ns per tensor (checksum {checksum:.3})",
        start.elapsed().as_nanos() as f64 / 1e6
    );
}
