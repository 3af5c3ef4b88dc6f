//! Timing of the stiffness analysis on a synthetic dense 2D network
//! (jittered triangular lattice, 20 % sliding contacts, four walls):
//! assembly of k, v.k.v, and v_th, dense against sparse where both apply.
//!
//! Run: `cargo bench -p granular-analysis --bench stiffness`.

#[path = "../tests/support/lattice.rs"]
mod lattice;

use granular_analysis::{
    damped_least_squares, RattlerRule, SingularDecomposition, StiffnessMatrix, StiffnessSystem,
};
use std::time::Instant;

/// Median wall time in milliseconds of `reps` runs of `f`.
fn time_ms<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut times = Vec::with_capacity(reps);
    let mut out = None;
    for _ in 0..reps {
        let start = Instant::now();
        out = Some(std::hint::black_box(f()));
        times.push(start.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    (times[reps / 2], out.expect("at least one run"))
}

fn row(n: usize, what: &str, path: &str, ms: f64) {
    println!("| {n:>6} | {what:<26} | {path:<28} | {ms:>12.3} |");
}

fn main() {
    println!(
        "| grains | operation                  | path                         |      time ms |"
    );
    println!(
        "|--------|----------------------------|------------------------------|--------------|"
    );
    for side in [32usize, 128] {
        let net = lattice::jittered_triangular(side, side, 0.2, 1);
        let n = net.grains.len();
        let system = StiffnessSystem::new(&net, RattlerRule::default()).expect("valid network");
        let v = system.velocities();
        let load = system.external_force_rate();
        let reps = if side <= 32 { 20 } else { 5 };

        let (ms, sparse) = time_ms(reps, || system.assemble_sparse());
        row(n, "assemble k", "sparse (faer CSC)", ms);
        let sparse = StiffnessMatrix::Sparse(sparse);
        let (ms, _) = time_ms(reps * 5, || system.quadratic_form_by_contacts(&v));
        row(n, "v.k.v", "sum over contacts", ms);
        let (ms, _) = time_ms(reps * 5, || sparse.quadratic_form(&v));
        row(n, "v.k.v", "sparse k v", ms);
        let StiffnessMatrix::Sparse(k) = &sparse else {
            unreachable!()
        };
        let (ms, (v_sparse, _)) = time_ms(3, || {
            damped_least_squares(k, &load, 1e-7).expect("sparse QR")
        });
        row(n, "v_th = k^+ df_ext/dt", "sparse damped LSQ (QR)", ms);

        if side <= 32 {
            let (ms, dense) = time_ms(reps, || system.assemble_dense());
            row(n, "assemble k", "dense (nalgebra)", ms);
            let dense = StiffnessMatrix::Dense(dense);
            let (ms, _) = time_ms(reps * 5, || dense.quadratic_form(&v));
            row(n, "v.k.v", "dense k v", ms);
            let StiffnessMatrix::Dense(m) = &dense else {
                unreachable!()
            };
            let (ms, svd) = time_ms(1, || SingularDecomposition::new(m).expect("SVD"));
            row(n, "SVD of k", "dense (faer)", ms);
            let (ms, v_dense) = time_ms(reps, || svd.pseudo_inverse_apply(&load, 1e-9));
            row(
                n,
                "v_th = k^+ df_ext/dt",
                "dense pseudo-inverse (SVD'd)",
                ms,
            );
            let diff = v_dense
                .iter()
                .zip(&v_sparse)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
            let norm = v_dense.iter().map(|a| a * a).sum::<f64>().sqrt();
            println!(
                "|        | dense vs sparse v_th: relative difference {:.1e}                |",
                diff / norm
            );
        }
        println!(
            "|        | dofs {}, contacts {}, nnz(k) {}                              |",
            system.dofs(),
            system.active_contacts().count(),
            k.compute_nnz()
        );
    }
}
