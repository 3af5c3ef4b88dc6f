//! How long a cache line takes to move between two cores: two threads hand
//! a counter back and forth, each waiting for the other's last write. The
//! per-step cost of a thread's seam lines (`granular_dem2d::seam`) and of a
//! pool hand-over follows from it. Prints one JSON line.
//!
//! `cargo run --release --example core_pingpong [-- ROUNDS]`

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

fn main() {
    let rounds: u64 = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("ROUNDS: a whole number"))
        .unwrap_or(1_000_000);
    let ball = AtomicU64::new(0);
    let seconds = std::thread::scope(|s| {
        s.spawn(|| {
            for i in 0..rounds {
                while ball.load(Ordering::Acquire) != 2 * i + 1 {
                    std::hint::spin_loop();
                }
                ball.store(2 * i + 2, Ordering::Release);
            }
        });
        let start = Instant::now();
        for i in 0..rounds {
            ball.store(2 * i + 1, Ordering::Release);
            while ball.load(Ordering::Acquire) != 2 * i + 2 {
                std::hint::spin_loop();
            }
        }
        start.elapsed().as_secs_f64()
    });
    let round_trip_ns = seconds * 1e9 / rounds as f64;
    println!("{{\"rounds\":{rounds},\"round_trip_ns\":{round_trip_ns:.1}}}");
}
