//! How much cache one core gets on this host: sweeps (read, modify, write)
//! over working sets of 4 to 48 MB. Up to the last-level cache's share the
//! bandwidth is high; beyond it each sweep streams from memory. The step's
//! state of the engine is ~210 B per grain in 2D (grains and their ~2.5
//! pairs), ~14 MB at N = 65536: whether that fits decides whether one thread
//! runs as fast per particle-step at 65536 as at 1024. On a VM the share
//! depends on the neighbours, so run it next to the benchmark.
//!
//! `cargo run --release --example cache_sweep [-- ROUNDS]`: one JSON line per
//! working set, the best of ROUNDS (default 3) rounds over all sizes.

use std::time::Instant;

const SIZES_MB: [usize; 12] = [4, 8, 10, 11, 12, 13, 14, 15, 16, 20, 32, 48];

/// Seconds for `passes` sweeps x <- x c + d over `data`.
fn sweeps(data: &mut [f64], passes: usize) -> f64 {
    let start = Instant::now();
    for _ in 0..passes {
        for x in data.iter_mut() {
            *x = *x * 0.5 + 1.0;
        }
    }
    std::hint::black_box(&data);
    start.elapsed().as_secs_f64()
}

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("ROUNDS: a whole number"))
        .unwrap_or(3);
    let mut sets: Vec<Vec<f64>> = SIZES_MB
        .iter()
        .map(|mb| vec![1.0; mb * (1 << 20) / 8])
        .collect();
    let mut best = [f64::INFINITY; SIZES_MB.len()];
    for _ in 0..rounds {
        for ((data, b), mb) in sets.iter_mut().zip(&mut best).zip(SIZES_MB) {
            // ~0.5 GB per measurement; one pass first to bring the set in.
            let passes = (512 / mb).max(4);
            sweeps(data, 1);
            *b = b.min(sweeps(data, passes) / passes as f64);
        }
    }
    for (b, mb) in best.iter().zip(SIZES_MB) {
        let bytes = (mb << 20) as f64;
        println!(
            "{{\"working_set_mb\":{mb},\"gb_per_s_read_and_written\":{:.1}}}",
            bytes / b / 1e9
        );
    }
}
