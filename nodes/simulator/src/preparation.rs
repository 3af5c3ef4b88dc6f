//! The engine's preparation (`granular_dem2d::preparation::prepare`, model.md
//! sec. 4) run in chunks so the node can report progress and stop on a
//! signal. Same operations in the same order, so the same packing bit for bit
//! (checked by the test below against `prepare`).

use granular_dem2d::preparation::{gas, simulation_of};
use granular_dem2d::{GrainDamping, SimParams, Simulation};

/// The gas at `t_start`, not yet run.
pub fn start(params: &SimParams) -> Simulation {
    let (grains, walls, _, _) = gas(params);
    simulation_of(params, grains, walls, 0.0, params.preparation.t_start)
}

/// Runs `sim` (from [`start`]) to t = 0 in chunks of `chunk` steps,
/// calling `progress` after each; `progress` returning false aborts (None).
/// At the end friction is on with fresh springs, time 0, transitions reset.
pub fn run(
    params: &SimParams,
    mut sim: Simulation,
    chunk: u64,
    mut progress: impl FnMut(&Simulation) -> bool,
) -> Option<Simulation> {
    let q = &params.preparation;
    let total = (-q.t_start / sim.dt).round() as u64;
    let global = ((q.t_global_end - q.t_start) / sim.dt).round() as u64;
    let phases = [
        (global, GrainDamping::Global(q.global_damping)),
        (
            total - global,
            GrainDamping::Contactless(q.individual_damping),
        ),
    ];
    for (steps, damping) in phases {
        sim.damping = damping;
        let mut left = steps;
        while left > 0 {
            let k = left.min(chunk.max(1));
            sim.run(k);
            left -= k;
            if !progress(&sim) {
                return None;
            }
        }
    }
    sim.damping = GrainDamping::None;
    sim.set_time(0.0);
    sim.set_friction(params.mu);
    sim.transitions = Default::default();
    Some(sim)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_packing_as_engine_prepare() {
        let mut params = SimParams {
            n: 16,
            seed: 7,
            ..Default::default()
        };
        params.preparation.t_start = -2.0;
        params.preparation.t_global_end = -1.6;
        let (reference, _) = granular_dem2d::preparation::prepare(&params).unwrap();
        let mut calls = 0;
        let sim = run(&params, start(&params), 997, |_| {
            calls += 1;
            true
        })
        .unwrap();
        assert!(calls > 1);
        assert_eq!(sim.step_count(), reference.step_count());
        assert_eq!(sim.time(), 0.0);
        assert_eq!(sim.grains.position, reference.grains.position);
        assert_eq!(sim.grains.velocity, reference.grains.velocity);
        assert_eq!(sim.walls.position, reference.walls.position);
        assert_eq!(sim.mu, reference.mu);
    }
}
