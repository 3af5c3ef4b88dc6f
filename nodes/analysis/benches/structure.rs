//! Timing of one local-structure report (model.md 8) as the analyzer makes
//! it on its main thread, on a synthetic dense 2D network (jittered
//! triangular lattice, 20 % sliding contacts, random spins): boxes,
//! local sliding, clustering, rolling, sigma_r(Theta) over 180 lines, bands,
//! triangles, local fields and their correlation.
//!
//! Run: `cargo bench -p granular-analysis --bench structure`.

#[path = "../tests/support/lattice.rs"]
mod lattice;

use granular_analysis::structure::{
    local_fields, pearson, rolling_velocity, triangles, Band, BandProfile, BoxLattices, Clustering,
    LocalSliding, BINS,
};
use rand::{Rng, SeedableRng};
use std::time::Instant;

fn main() {
    println!("| grains | contacts in circle | assign ms | report ms |");
    println!("|--------|--------------------|-----------|-----------|");
    for side in [16usize, 32, 64, 128] {
        let mut net = lattice::jittered_triangular(side, side, 0.2, 1);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        for g in &mut net.grains {
            g.angular_velocity = rng.gen_range(-1.0..1.0);
        }
        let n = net.grains.len();
        let start = Instant::now();
        let lattices = BoxLattices::assign(&net);
        let occupancy = lattices.occupancy();
        let assign = start.elapsed().as_secs_f64() * 1e3;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for g in &net.grains {
            for a in 0..2 {
                lo[a] = lo[a].min(g.position[a]);
                hi[a] = hi[a].max(g.position[a]);
            }
        }
        let r_av = net.grains.iter().map(|g| g.radius).sum::<f64>() / n as f64;
        let centre = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        let radius = 0.5 * (hi[0] - lo[0]).min(hi[1] - lo[1]) - 4.0 * r_av;
        let reps = 5;
        let mut times = Vec::new();
        let mut inside = 0;
        for _ in 0..reps {
            let start = Instant::now();
            let local = LocalSliding::of(&lattices, &net);
            let c = Clustering::of(local.sample(&occupancy));
            let rolling = rolling_velocity(&net);
            let profile = BandProfile::of(&rolling, centre, radius, BINS);
            let peak = profile.peak();
            let bands: Vec<usize> = [5, 10, 20, 30, 40]
                .iter()
                .map(|&t| profile.bands(peak, t))
                .collect();
            let band = Band {
                centre,
                angle_deg: ((peak + 90) % 180) as f64,
                half_width: 3.0 * r_av,
            };
            let tri = triangles(&net, Some(&band));
            let (ms, vr) = local_fields(&lattices, &local, &rolling);
            let r = pearson(&ms, &vr);
            std::hint::black_box((c, profile.nu(), bands, tri, r));
            times.push(start.elapsed().as_secs_f64() * 1e3);
            inside = rolling
                .iter()
                .filter(|q| (q.point[0] - centre[0]).hypot(q.point[1] - centre[1]) <= radius)
                .count();
        }
        times.sort_by(f64::total_cmp);
        println!(
            "| {n:>6} | {inside:>18} | {assign:>9.3} | {:>9.3} |",
            times[reps / 2]
        );
    }
}
