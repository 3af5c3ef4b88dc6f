//! Macroscopic observables of the packing (model.md sec. 6).

use crate::contact_law::{ContactLaw, ContactStatus};
use crate::contacts::Transitions;
use crate::grains::GrainSet;
use crate::math::{ang_norm_squared, DIM, N_WALLS};
use crate::simulation::Simulation;
use crate::walls::WallId;
use serde::Serialize;

/// A grain with fewer load-bearing contacts than this is a rattler. Two:
/// with friction, two opposed contacts can hold a grain; the rule is
/// applied iteratively, as removing a rattler can unload its neighbours.
pub const RATTLER_MIN_CONTACTS: usize = 2;

/// Columns of a run's timeseries.csv, in order: the observables the dem CLI
/// and the analyzer node write, one row per observation.
pub const TIMESERIES_COLUMNS: [&str; 21] = [
    "step",
    "time",
    "f_over_f0",
    "sigma_x",
    "sigma_y",
    "deviatoric_stress",
    "deviatoric_strain",
    "L_x",
    "L_y",
    "packing_fraction",
    "kinetic_translational",
    "kinetic_rotational",
    "kinetic_walls",
    "elastic_energy",
    "injected_power",
    "contacts",
    "sliding_contacts",
    "wall_contacts",
    "coordination",
    "rattlers",
    "contacts_per_grain",
];

/// One observation of the packing.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Observables {
    pub step: u64,
    pub time: f64,
    /// Box lengths L_x, L_y (, L_z) ([`Simulation::box_lengths`]: L_x from
    /// the membranes under membranes).
    pub length: [f64; DIM],
    /// Normal stresses: force on the walls of an axis over the box
    /// cross-section, sigma_x = f_x / L_y, sigma_y = f_y / L_x (2D); under
    /// membranes, plus the virial of their forces ([`crate::membrane::Membrane::stress`]).
    pub stress: [f64; DIM],
    /// sigma_d = sigma_y - sigma_x [5.2]; 3D: sigma_z - (sigma_x + sigma_y)/2.
    pub deviatoric_stress: f64,
    /// eps = (L_x - L_x0)/L_x0 - (L_y - L_y0)/L_y0 [5.1]; 3D: the mean
    /// lateral strain minus the axial strain.
    pub deviatoric_strain: f64,
    /// Commanded inward force on each wall; under membranes, for the side
    /// walls, the inward force of the left and right membrane on the grains.
    pub applied_force: [f64; N_WALLS],
    /// Grains' outward push on each wall (zero on absent side walls).
    pub contact_force: [f64; N_WALLS],
    pub packing_fraction: f64,
    pub kinetic_translational: f64,
    pub kinetic_rotational: f64,
    pub kinetic_walls: f64,
    pub elastic_energy: f64,
    /// Power of the applied wall forces, sum F v (inward positive), plus
    /// that of the membrane forces on their grains. (The membranes' energy
    /// k_mem L is defined up to a constant and is not in `elastic_energy`.)
    pub injected_power: f64,
    /// M: touching grain-grain contacts.
    pub contacts: usize,
    /// M_s: sliding grain-grain contacts.
    pub sliding_contacts: usize,
    pub wall_contacts: usize,
    /// Rattlers, by the iterative rule of [`RATTLER_MIN_CONTACTS`].
    pub rattlers: usize,
    /// Coordination number z: load-bearing contacts per non-rattler grain,
    /// (2 M' + W') / N~ with M' grain-grain and W' wall contacts among
    /// non-rattlers.
    pub coordination: f64,
    /// 2 M / N over all grains, wall contacts not counted.
    pub contacts_per_grain: f64,
    pub transitions: Transitions,
}

/// Kinetic energy of the grains, translation and rotation.
pub fn grain_kinetic_energy(g: &GrainSet) -> f64 {
    (0..g.len())
        .map(|i| {
            0.5 * g.mass[i] * g.velocity[i].norm_squared()
                + 0.5 * g.inertia(i) * ang_norm_squared(g.angular_velocity[i])
        })
        .sum()
}

/// Box lengths and deviatoric strain relative to `reference` lengths.
pub fn deviatoric_strain(length: &[f64; DIM], reference: &[f64; DIM]) -> f64 {
    let e: [f64; DIM] = std::array::from_fn(|a| (length[a] - reference[a]) / reference[a]);
    let lateral = e[..DIM - 1].iter().sum::<f64>() / (DIM - 1) as f64;
    lateral - e[DIM - 1]
}

/// Iterative rattler removal: returns which grains are rattlers, given each
/// load-bearing grain-grain contact `(i, j)` and each grain's load-bearing
/// wall contacts.
pub fn find_rattlers(
    n: usize,
    pair_contacts: &[(usize, usize)],
    wall_contacts: &[usize],
) -> Vec<bool> {
    let mut count: Vec<usize> = wall_contacts.to_vec();
    for &(i, j) in pair_contacts {
        count[i] += 1;
        count[j] += 1;
    }
    let mut neighbours = vec![Vec::new(); n];
    for &(i, j) in pair_contacts {
        neighbours[i].push(j);
        neighbours[j].push(i);
    }
    let mut rattler = vec![false; n];
    let mut queue: Vec<usize> = (0..n)
        .filter(|&i| count[i] < RATTLER_MIN_CONTACTS)
        .collect();
    while let Some(i) = queue.pop() {
        if rattler[i] {
            continue;
        }
        rattler[i] = true;
        for &j in &neighbours[i] {
            if !rattler[j] {
                count[j] -= 1;
                if count[j] < RATTLER_MIN_CONTACTS {
                    queue.push(j);
                }
            }
        }
    }
    rattler
}

impl Observables {
    /// Observe `sim`; strains are relative to the box lengths `reference`.
    pub fn measure<L: ContactLaw>(sim: &Simulation<L>, reference: &[f64; DIM]) -> Self {
        let g = &sim.grains;
        let w = &sim.walls;
        let t = sim.time();
        let n = g.len();
        let length = sim.box_lengths();
        let mut applied_force = w.applied_force(t);
        if let Some(m) = sim.membrane() {
            applied_force[..2].copy_from_slice(&m.inward_force());
        }
        let mut stress: [f64; DIM] = std::array::from_fn(|a| {
            let f = 0.5 * (applied_force[2 * a] + applied_force[2 * a + 1]);
            let section: f64 = (0..DIM).filter(|&b| b != a).map(|b| length[b]).product();
            f / section
        });
        if let Some(m) = sim.membrane() {
            // Under membranes, the virial of their forces: sigma_x all of
            // it (the side walls are frozen), sigma_y the walls' f_y / L_x
            // plus the membranes' vertical push.
            let s = m.stress(&g.position, w, length.iter().product());
            stress[0] = s[0];
            stress[1] += s[1];
        }
        let lateral = stress[..DIM - 1].iter().sum::<f64>() / (DIM - 1) as f64;

        let mut kinetic_translational = 0.0;
        let mut kinetic_rotational = 0.0;
        for i in 0..n {
            kinetic_translational += 0.5 * g.mass[i] * g.velocity[i].norm_squared();
            kinetic_rotational += 0.5 * g.inertia(i) * ang_norm_squared(g.angular_velocity[i]);
        }
        let kinetic_walls = w
            .velocity
            .iter()
            .enumerate()
            .filter(|(k, _)| !w.fixed[*k])
            .map(|(_, v)| 0.5 * w.mass * v * v)
            .sum();
        let injected_power = WallId::all()
            .filter(|k| sim.wall_active(k.0))
            .map(|k| applied_force[k.0] * k.inward() * w.velocity[k.0])
            .sum::<f64>()
            + sim.membrane().map_or(0.0, |m| m.power(&g.velocity));

        let c = &sim.contacts;
        let mut elastic_energy = 0.0;
        let mut load_bearing = Vec::new();
        let (mut contacts, mut sliding_contacts) = (0, 0);
        for (p, s) in c.status.iter().enumerate() {
            if !s.is_touching() {
                continue;
            }
            let [i, j] = c.pairs[p];
            let (i, j) = (i as usize, j as usize);
            contacts += 1;
            sliding_contacts += usize::from(*s == ContactStatus::Sliding);
            let overlap = (g.position[i] - g.position[j]).norm() - g.radius[i] - g.radius[j];
            elastic_energy += sim.law.pair_energy(overlap, &c.spring[p]);
            if c.load[p].normal_force > 0.0 {
                load_bearing.push((i, j));
            }
        }
        let mut wall_count = vec![0usize; n];
        let mut wall_contacts = 0;
        for (i, wc) in wall_count.iter_mut().enumerate() {
            for k in WallId::all().filter(|k| sim.wall_active(k.0)) {
                let x = g.position[i][k.axis()];
                let depth = g.radius[i] + k.inward() * (w.position[k.0] - x);
                if depth > 0.0 {
                    *wc += 1;
                    wall_contacts += 1;
                    elastic_energy += sim.law.wall_energy(depth);
                }
            }
        }
        let rattler = find_rattlers(n, &load_bearing, &wall_count);
        let rattlers = rattler.iter().filter(|&&r| r).count();
        let kept_pairs = load_bearing
            .iter()
            .filter(|(i, j)| !rattler[*i] && !rattler[*j])
            .count();
        let kept_walls: usize = (0..n).filter(|&i| !rattler[i]).map(|i| wall_count[i]).sum();
        let non_rattlers = n - rattlers;
        Observables {
            step: sim.step_count(),
            time: t,
            length,
            stress,
            deviatoric_stress: stress[DIM - 1] - lateral,
            deviatoric_strain: deviatoric_strain(&length, reference),
            applied_force,
            contact_force: w.contact_force,
            packing_fraction: g.volume() / length.iter().product::<f64>(),
            kinetic_translational,
            kinetic_rotational,
            kinetic_walls,
            elastic_energy,
            injected_power,
            contacts,
            sliding_contacts,
            wall_contacts,
            rattlers,
            coordination: if non_rattlers > 0 {
                (2 * kept_pairs + kept_walls) as f64 / non_rattlers as f64
            } else {
                0.0
            },
            contacts_per_grain: 2.0 * contacts as f64 / n as f64,
            transitions: sim.transitions,
        }
    }

    /// Kinetic energy of the grains.
    pub fn kinetic_grains(&self) -> f64 {
        self.kinetic_translational + self.kinetic_rotational
    }
}
