//! Engine state to granular_msgs messages. `stamp` is the system clock at
//! publication (the simulator is the source of sim time, it does not run on
//! it); `step` and `time` say which simulation state a message describes.

use super::dem::contact_law::{ContactLaw, ContactStatus};
use super::dem::math::{ang_components, DIM, N_WALLS};
use super::dem::membrane::anchors;
use super::dem::observables::Observables as EngineObservables;
use super::dem::{Simulation, WallId};
use granular_msgs::builtin_interfaces::Time;
use granular_msgs::msg::{Contacts, Observables, ParticleStates, Walls};

/// Wall names in canonical order.
pub fn wall_names() -> Vec<String> {
    WallId::all().map(|w| w.name().to_string()).collect()
}

/// Walls: positions, velocities and forces from the engine, lengths, stress and
/// strain from the observation `o` of the same step.
pub fn walls(sim: &Simulation, o: &EngineObservables) -> Walls {
    let w = &sim.walls;
    Walls {
        stamp: Time::now(),
        step: sim.step_count(),
        time: sim.time(),
        dim: DIM as u8,
        name: wall_names(),
        position: w.position.to_vec(),
        velocity: w.velocity.to_vec(),
        applied_force: o.applied_force.to_vec(),
        contact_force: w.contact_force.to_vec(),
        length: o.length.to_vec(),
        stress: o.stress.to_vec(),
        deviatoric_stress: o.deviatoric_stress,
        deviatoric_strain: o.deviatoric_strain,
        ..membrane_fields(sim)
    }
}

/// The `membrane_*` fields of Walls: the taut chains, their ends' x and
/// k_mem (empty and 0 in a rigid box).
fn membrane_fields(sim: &Simulation) -> Walls {
    match sim.membrane() {
        Some(m) => Walls {
            membrane_left: m.taut[0].clone(),
            membrane_right: m.taut[1].clone(),
            membrane_anchor_x: anchors(&sim.walls)[0][0],
            membrane_tension: m.k_mem,
            ..Walls::default()
        },
        None => Walls::default(),
    }
}

/// Observables. `coordination` is 2 M / N over all grains (as the message
/// defines it; the engine's non-rattler coordination is not sent).
pub fn observables(o: &EngineObservables, f0: f64, failed: bool) -> Observables {
    let loaded = 0.5 * (o.applied_force[N_WALLS - 2] + o.applied_force[N_WALLS - 1]);
    let t = &o.transitions;
    let mut wall_transitions = [0u64; 6];
    // Engine order for walls: [O->S, S->O].
    wall_transitions[Observables::O_TO_S as usize] = t.wall[0];
    wall_transitions[Observables::S_TO_O as usize] = t.wall[1];
    Observables {
        stamp: Time::now(),
        step: o.step,
        time: o.time,
        f_over_f0: loaded / f0,
        kinetic_energy_translational: o.kinetic_translational,
        kinetic_energy_rotational: o.kinetic_rotational,
        kinetic_energy_walls: o.kinetic_walls,
        elastic_energy: o.elastic_energy,
        injected_power: o.injected_power,
        contacts: o.contacts as u32,
        sliding_contacts: o.sliding_contacts as u32,
        wall_contacts: o.wall_contacts as u32,
        coordination: o.contacts_per_grain,
        rattlers: o.rattlers as u32,
        packing_fraction: o.packing_fraction,
        // Same order in the engine and the message: C->S, S->C, C->O, O->C, S->O, O->S.
        transitions: t.pair,
        wall_transitions,
        failed,
    }
}

/// Every grain's state.
pub fn particles(sim: &Simulation) -> ParticleStates {
    let g = &sim.grains;
    let n = g.len();
    let ke = (0..n)
        .map(|i| {
            0.5 * g.mass[i] * g.velocity[i].norm_squared()
                + 0.5 * g.inertia(i) * super::dem::math::ang_norm_squared(g.angular_velocity[i])
        })
        .collect();
    ParticleStates {
        stamp: Time::now(),
        step: sim.step_count(),
        time: sim.time(),
        dim: DIM as u8,
        n: n as u32,
        radius: g.radius.clone(),
        position: g
            .position
            .iter()
            .flat_map(|x| x.iter().copied().collect::<Vec<_>>())
            .collect(),
        velocity: g
            .velocity
            .iter()
            .flat_map(|x| x.iter().copied().collect::<Vec<_>>())
            .collect(),
        angular_velocity: g
            .angular_velocity
            .iter()
            .flat_map(|w| ang_components(w).to_vec())
            .collect(),
        kinetic_energy: ke,
    }
}

/// Closed and sliding grain-grain contacts (forces of the last evaluation),
/// then grain-wall contacts with the walls in use (normal force recomputed
/// from the current positions and velocities with the engine's law).
pub fn contacts(sim: &Simulation) -> Contacts {
    let g = &sim.grains;
    let c = &sim.contacts;
    let mut m = Contacts {
        stamp: Time::now(),
        step: sim.step_count(),
        time: sim.time(),
        dim: DIM as u8,
        ..Default::default()
    };
    for (p, s) in c.status.iter().enumerate() {
        if !s.is_touching() {
            continue;
        }
        let [i, j] = c.pairs[p];
        let d = g.position[i as usize] - g.position[j as usize];
        let dist = d.norm();
        let n = d / dist;
        let load = &c.load[p];
        let ft = load.force - n * load.normal_force;
        m.i.push(i);
        m.j.push(j);
        m.is_wall.push(false);
        m.status.push(if *s == ContactStatus::Sliding {
            Contacts::SLIDING
        } else {
            Contacts::CLOSED
        });
        m.normal.extend(n.iter());
        m.normal_force.push(load.normal_force);
        m.tangential_force.extend(ft.iter());
        m.overlap
            .push(g.radius[i as usize] + g.radius[j as usize] - dist);
    }
    let w = &sim.walls;
    for i in 0..g.len() {
        // Frozen side walls under membranes touch no grain.
        for k in WallId::all().filter(|k| sim.wall_active(k.0)) {
            let a = k.axis();
            let depth = g.radius[i] + k.inward() * (w.position[k.0] - g.position[i][a]);
            if depth <= 0.0 {
                continue;
            }
            let depth_rate = k.inward() * (w.velocity[k.0] - g.velocity[i][a]);
            let mut normal = [0.0; DIM];
            normal[a] = k.inward();
            m.i.push(i as u32);
            m.j.push(k.0 as u32);
            m.is_wall.push(true);
            m.status.push(Contacts::SLIDING);
            m.normal.extend(normal);
            m.normal_force.push(sim.law.wall_force(depth, depth_rate));
            m.tangential_force.extend([0.0; DIM]);
            m.overlap.push(depth);
        }
    }
    m
}
