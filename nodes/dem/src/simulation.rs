//! The time-stepping pipeline: velocity Verlet over grains and walls, with
//! the contact forces of a swappable [`ContactLaw`].
//!
//! One step, as LAMMPS's `fix nve/sphere` (model.md [2.69-2.70]):
//! 1. half kick and drift of walls and grains, v(t + dt/2), x(t + dt);
//! 2. rebuild of the candidate pairs if a grain moved more than skin/2;
//! 3. pair forces at x(t + dt), with the half-step velocities v(t + dt/2)
//!    as the velocity estimate for the dashpots;
//! 4. per grain: gather of the pair forces in a fixed order, wall contacts,
//!    drag, second half kick, v(t + dt);
//! 5. walls: contact forces summed over fixed blocks of grains, half kick.
//!
//! Phases 1, 3 and 4 run on a pool of persistent threads. Every sum of
//! floating-point numbers runs in an order fixed by the data alone, never by
//! the thread count: a run is bitwise the same on 1 and on 2 threads.

use crate::contact_law::{ContactLaw, ContactStatus, LinearSpringDashpot, PairKinematics};
use crate::contacts::{ContactSet, PairLoad, Transitions};
use crate::grains::GrainSet;
use crate::math::{ang_cross, moment, AngVector, Vector, N_WALLS};
use crate::pool::{split_range, SharedSlice, WorkerPool};
use crate::walls::{ForceCommand, WallId, WallSet};

/// Grains per block in the wall-force reduction: the partial sums of a
/// block are added in block order.
const BLOCK: usize = 256;

/// Viscous drag on the grains, used during preparation (model.md sec. 4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GrainDamping {
    None,
    /// -rate m v on every grain.
    Global(f64),
    /// -rate m v on grains without any contact.
    Contactless(f64),
}

/// A running simulation: the data sets, the law, and the clock.
pub struct Simulation<L: ContactLaw = LinearSpringDashpot> {
    pub grains: GrainSet,
    pub walls: WallSet,
    pub contacts: ContactSet,
    pub law: L,
    /// Grain-grain friction coefficient in force.
    pub mu: f64,
    pub damping: GrainDamping,
    pub dt: f64,
    /// Transitions counted since the last reset.
    pub transitions: Transitions,
    step: u64,
    origin_step: u64,
    origin_time: f64,
    /// Bit `k` set when grain `i` touches wall `k`.
    pub wall_touch: Vec<u8>,
    pool: WorkerPool,
    block_wall_force: Vec<[f64; N_WALLS]>,
}

impl<L: ContactLaw> Simulation<L> {
    /// A simulation starting at time `t` with the given sets; evaluates the
    /// forces of the initial state.
    pub fn new(
        grains: GrainSet,
        walls: WallSet,
        law: L,
        mu: f64,
        dt: f64,
        skin: f64,
        t: f64,
        threads: usize,
    ) -> Self {
        let n = grains.len();
        let mut sim = Simulation {
            contacts: ContactSet::new(skin),
            wall_touch: vec![0; n],
            grains,
            walls,
            law,
            mu,
            damping: GrainDamping::None,
            dt,
            transitions: Transitions::default(),
            step: 0,
            origin_step: 0,
            origin_time: t,
            pool: WorkerPool::new(threads),
            block_wall_force: vec![[0.0; N_WALLS]; n.div_ceil(BLOCK)],
        };
        sim.contacts.rebuild(&sim.grains);
        sim.pair_forces();
        sim.grain_forces(false);
        sim.sum_wall_forces();
        sim
    }

    /// Steps taken since the start.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Simulated time; computed from the step count, so it does not drift.
    pub fn time(&self) -> f64 {
        self.origin_time + (self.step - self.origin_step) as f64 * self.dt
    }

    /// Make the current step time `t` (friction switched on at t = 0).
    pub fn set_time(&mut self, t: f64) {
        self.origin_time = t;
        self.origin_step = self.step;
    }

    /// Number of threads in use.
    pub fn threads(&self) -> usize {
        self.pool.n_threads()
    }

    /// Switch friction to `mu` with fresh (zero) tangential springs.
    pub fn set_friction(&mut self, mu: f64) {
        self.mu = mu;
        self.contacts.reset_springs();
    }

    /// Apply a force command to a wall.
    pub fn set_command(&mut self, wall: WallId, command: ForceCommand) {
        self.walls.command[wall.0] = command;
    }

    /// Advance `n` steps.
    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            self.step();
        }
    }

    /// Advance one time step.
    pub fn step(&mut self) {
        let dt = self.dt;
        let t = self.time();
        for k in 0..N_WALLS {
            if !self.walls.fixed[k] {
                self.walls.velocity[k] += 0.5 * dt * self.walls.acceleration(k, t);
                self.walls.position[k] += dt * self.walls.velocity[k];
            }
        }
        let max_disp2 = self.kick_drift();
        let half_skin = 0.5 * self.contacts.skin;
        if max_disp2 > half_skin * half_skin {
            self.contacts.rebuild(&self.grains);
        }
        self.pair_forces();
        self.step += 1;
        self.grain_forces(true);
        self.sum_wall_forces();
        let t = self.time();
        for k in 0..N_WALLS {
            if !self.walls.fixed[k] {
                self.walls.velocity[k] += 0.5 * dt * self.walls.acceleration(k, t);
            }
        }
    }

    /// Phase 1: v += dt/2 F/m, x += dt v. Returns the largest squared
    /// displacement since the last rebuild.
    fn kick_drift(&mut self) -> f64 {
        let n = self.grains.len();
        let nt = self.pool.n_threads();
        let dt = self.dt;
        let g = &mut self.grains;
        let reference = &self.contacts.reference_position;
        let (inv_mass, inv_inertia, force, torque) = (&g.inv_mass, &g.inv_inertia, &g.force, &g.torque);
        let position = SharedSlice::new(&mut g.position);
        let velocity = SharedSlice::new(&mut g.velocity);
        let omega = SharedSlice::new(&mut g.angular_velocity);
        let mut max_per_thread = vec![0.0f64; nt];
        let max_slots = SharedSlice::new(&mut max_per_thread);
        self.pool.run(|t| {
            let r = split_range(n, nt, t);
            // SAFETY: each thread takes its own range.
            let (x, v, w) = unsafe { (position.range(r.clone()), velocity.range(r.clone()), omega.range(r.clone())) };
            let mut max2 = 0.0f64;
            for (k, i) in r.enumerate() {
                v[k] += force[i] * (0.5 * dt * inv_mass[i]);
                w[k] += torque[i] * (0.5 * dt * inv_inertia[i]);
                x[k] += v[k] * dt;
                max2 = max2.max((x[k] - reference[i]).norm_squared());
            }
            unsafe { max_slots.range(t..t + 1)[0] = max2 };
        });
        max_per_thread.into_iter().fold(0.0, f64::max)
    }

    /// Phase 3: the force of every candidate pair, and status transitions.
    fn pair_forces(&mut self) {
        let nt = self.pool.n_threads();
        let (dt, mu) = (self.dt, self.mu);
        let law = &self.law;
        let g = &self.grains;
        let c = &mut self.contacts;
        let pairs = &c.pairs;
        let n_pairs = pairs.len();
        let spring = SharedSlice::new(&mut c.spring);
        let status = SharedSlice::new(&mut c.status);
        let load = SharedSlice::new(&mut c.load);
        let mut counts = vec![Transitions::default(); nt];
        let count_slots = SharedSlice::new(&mut counts);
        self.pool.run(|t| {
            let r = split_range(n_pairs, nt, t);
            // SAFETY: each thread takes its own range of pairs.
            let (spring, status, load) = unsafe { (spring.range(r.clone()), status.range(r.clone()), load.range(r.clone())) };
            let mut tr = Transitions::default();
            for (k, p) in r.enumerate() {
                let [i, j] = pairs[p];
                let (i, j) = (i as usize, j as usize);
                let d = g.position[i] - g.position[j];
                let dist2 = d.norm_squared();
                let (ri, rj) = (g.radius[i], g.radius[j]);
                let rsum = ri + rj;
                let old = status[k];
                if dist2 >= rsum * rsum {
                    if old.is_touching() {
                        tr.record(old, ContactStatus::Open);
                        status[k] = ContactStatus::Open;
                        spring[k] = Vector::zeros();
                        load[k] = PairLoad::default();
                    }
                    continue;
                }
                let dist = dist2.sqrt();
                let normal = d / dist;
                let overlap = dist - rsum;
                let vrel = g.velocity[i] - g.velocity[j];
                let overlap_rate = vrel.dot(&normal);
                let spin: AngVector = g.angular_velocity[i] * ri + g.angular_velocity[j] * rj;
                let tangential_rate =
                    (vrel - normal * overlap_rate) * (1.0 + overlap / rsum) - ang_cross(spin, normal);
                let kin = PairKinematics {
                    normal,
                    overlap,
                    overlap_rate,
                    tangential_rate,
                };
                let f = law.pair_force(&kin, &mut spring[k], mu, dt);
                tr.record(old, f.status);
                status[k] = f.status;
                load[k] = PairLoad {
                    force: normal * f.normal + f.tangential,
                    moment: moment(normal, f.tangential),
                    normal_force: f.normal,
                };
            }
            unsafe { count_slots.range(t..t + 1)[0] = tr };
        });
        for tr in &counts {
            self.transitions.add(tr);
        }
    }

    /// Phase 4: total force on each grain (pairs, walls, drag), and with
    /// `kick` the second half kick. Also the walls' contact forces per block.
    fn grain_forces(&mut self, kick: bool) {
        let n = self.grains.len();
        let nt = self.pool.n_threads();
        let n_blocks = self.block_wall_force.len();
        let half_dt = if kick { 0.5 * self.dt } else { 0.0 };
        let law = &self.law;
        let walls = &self.walls;
        let contacts = &self.contacts;
        let damping = self.damping;
        let g = &mut self.grains;
        let (radius, position, mass, inv_mass, inv_inertia) =
            (&g.radius, &g.position, &g.mass, &g.inv_mass, &g.inv_inertia);
        let force = SharedSlice::new(&mut g.force);
        let torque = SharedSlice::new(&mut g.torque);
        let velocity = SharedSlice::new(&mut g.velocity);
        let omega = SharedSlice::new(&mut g.angular_velocity);
        let touch = SharedSlice::new(&mut self.wall_touch);
        let block_sums = SharedSlice::new(&mut self.block_wall_force);
        let mut counts = vec![[0u64; 2]; nt];
        let count_slots = SharedSlice::new(&mut counts);
        self.pool.run(|t| {
            let blocks = split_range(n_blocks, nt, t);
            let r = blocks.start * BLOCK..(blocks.end * BLOCK).min(n);
            // SAFETY: each thread takes its own blocks of grains.
            let (force, torque, velocity, omega, touch, sums) = unsafe {
                (
                    force.range(r.clone()),
                    torque.range(r.clone()),
                    velocity.range(r.clone()),
                    omega.range(r.clone()),
                    touch.range(r.clone()),
                    block_sums.range(blocks.clone()),
                )
            };
            let mut wall_counts = [0u64; 2];
            for s in sums.iter_mut() {
                *s = [0.0; N_WALLS];
            }
            for (k, i) in r.clone().enumerate() {
                let (mut f, m, touching) = contacts.gather(i);
                let ri = radius[i];
                let tq = m * -ri;
                let x = position[i];
                let v = velocity[k];
                // Frictionless wall contacts: normal force only.
                let mut bits = 0u8;
                let sum = &mut sums[k / BLOCK];
                for (w, sum_w) in sum.iter_mut().enumerate() {
                    let a = w / 2;
                    let (depth, depth_rate) = if w % 2 == 1 {
                        (x[a] + ri - walls.position[w], v[a] - walls.velocity[w])
                    } else {
                        (walls.position[w] + ri - x[a], walls.velocity[w] - v[a])
                    };
                    if depth > 0.0 {
                        let fw = law.wall_force(depth, depth_rate);
                        f[a] += WallId(w).inward() * fw;
                        *sum_w += fw;
                        bits |= 1 << w;
                    }
                }
                let old = touch[k];
                wall_counts[0] += u64::from((bits & !old).count_ones());
                wall_counts[1] += u64::from((old & !bits).count_ones());
                touch[k] = bits;
                match damping {
                    GrainDamping::Global(rate) => f -= v * (rate * mass[i]),
                    GrainDamping::Contactless(rate) if !touching && bits == 0 => f -= v * (rate * mass[i]),
                    _ => {}
                }
                force[k] = f;
                torque[k] = tq;
                velocity[k] += f * (half_dt * inv_mass[i]);
                omega[k] += tq * (half_dt * inv_inertia[i]);
            }
            unsafe { count_slots.range(t..t + 1)[0] = wall_counts };
        });
        for c in &counts {
            self.transitions.wall[0] += c[0];
            self.transitions.wall[1] += c[1];
        }
    }

    /// Phase 5: the grains' push on each wall, summed block by block.
    fn sum_wall_forces(&mut self) {
        let mut total = [0.0; N_WALLS];
        for block in &self.block_wall_force {
            for (t, b) in total.iter_mut().zip(block) {
                *t += b;
            }
        }
        self.walls.contact_force = total;
    }
}
