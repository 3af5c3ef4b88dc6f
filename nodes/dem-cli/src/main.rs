//! `dem`: the 2D engine from the command line, without ROS.
//!
//! - `dem prepare --n N --seed S --out packing.json`
//! - `dem bench --packing P --steps K --threads T` (one JSON line)
//! - `dem trajectory --packing P --steps K --every M [--fixed-walls] --out traj.json`
//! - `dem run --n N --seed S [--alpha A]`: prepare, load linearly to failure

use clap::{Parser, Subcommand};
use granular_dem2d::failure::FailureDetector;
use granular_dem2d::observables::Observables;
use granular_dem2d::packing::PackingFile;
use granular_dem2d::preparation::prepare;
use granular_dem2d::protocol::LoadingProtocol;
use granular_dem2d::{SimParams, Simulation, WallId};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(name = "dem", about = "Quasi-static 2D DEM engine (no ROS)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Prepare a packing (model.md sec. 4) and write it as JSON.
    Prepare {
        #[arg(long)]
        n: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
        /// Start of preparation (default -50).
        #[arg(long, allow_hyphen_values = true)]
        t_start: Option<f64>,
        #[arg(long, default_value_t = 1)]
        threads: usize,
    },
    /// Time K steps from a packing, walls pushed with f0; prints one JSON line.
    Bench {
        #[arg(long)]
        packing: PathBuf,
        #[arg(long)]
        steps: u64,
        #[arg(long, default_value_t = 1)]
        threads: usize,
    },
    /// Run K steps from a packing, writing states and contacts every M steps.
    Trajectory {
        #[arg(long)]
        packing: PathBuf,
        #[arg(long)]
        steps: u64,
        #[arg(long, default_value_t = 100)]
        every: u64,
        /// Hold every wall in place.
        #[arg(long)]
        fixed_walls: bool,
        #[arg(long)]
        out: PathBuf,
    },
    /// Prepare, then load the y walls linearly until failure.
    Run {
        #[arg(long, default_value_t = 16)]
        n: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Loading rate df/dt (default 1.28e-3 for N <= 100, else 1.28e-2).
        #[arg(long)]
        alpha: Option<f64>,
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Longest loading time.
        #[arg(long, default_value_t = 1e5)]
        t_max: f64,
    },
}

const SKIN_FACTOR: f64 = 0.3;

fn main() -> ExitCode {
    match run(Cli::parse().command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dem: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(command: Command) -> Result<(), Box<dyn std::error::Error>> {
    match command {
        Command::Prepare { n, seed, out, t_start, threads } => {
            let mut params = SimParams { n, seed, threads, ..Default::default() };
            if let Some(t) = t_start {
                params.preparation.t_start = t;
                params.preparation.t_global_end = t * 0.8;
            }
            let start = Instant::now();
            let (sim, report) = prepare(&params)?;
            let o = Observables::measure(&sim, &lengths(&sim));
            PackingFile::of(&sim, params.mu, params.f0, params.density).write(&out)?;
            let summary = json!({
                "n": n, "seed": seed, "packing_fraction": o.packing_fraction,
                "contacts_per_grain": o.contacts_per_grain, "coordination": o.coordination,
                "rattlers": o.rattlers, "kinetic_energy_start": report.kinetic_energy_start,
                "kinetic_energy_end": report.kinetic_energy_end, "steps": report.steps,
                "radius_scale": report.radius_scale, "wall_time_s": start.elapsed().as_secs_f64(),
                "wall_contact_force": o.contact_force, "applied_force": o.applied_force,
            });
            println!("{summary}");
        }
        Command::Bench { packing, steps, threads } => {
            let p = PackingFile::read(&packing)?;
            let mut sim = p.simulation(SKIN_FACTOR, threads);
            let n = sim.grains.len();
            sim.run(steps.min(100)); // warm up caches and the pair list
            let rebuilds = sim.contacts.rebuilds;
            let start = Instant::now();
            sim.run(steps);
            let seconds = start.elapsed().as_secs_f64();
            println!(
                "{}",
                json!({"n": n, "threads": threads, "steps": steps, "seconds": seconds,
                       "ns_per_particle_step": seconds * 1e9 / (steps as f64 * n as f64),
                       "pairs": sim.contacts.pairs.len(), "rebuilds": sim.contacts.rebuilds - rebuilds})
            );
        }
        Command::Trajectory { packing, steps, every, fixed_walls, out } => {
            let p = PackingFile::read(&packing)?;
            let mut sim = p.simulation(SKIN_FACTOR, 1);
            if fixed_walls {
                sim.walls.fixed = [true; 4];
                sim.walls.velocity = [0.0; 4];
            }
            let mut records = vec![record(&sim)];
            let mut done = 0;
            while done < steps {
                let k = every.min(steps - done);
                sim.run(k);
                done += k;
                records.push(record(&sim));
            }
            serde_json::to_writer(std::io::BufWriter::new(std::fs::File::create(&out)?), &json!({"records": records}))?;
        }
        Command::Run { n, seed, alpha, threads, t_max } => {
            let params = SimParams { n, seed, threads, ..Default::default() };
            let alpha = alpha.unwrap_or(if n <= 100 { 1.28e-3 } else { 1.28e-2 });
            let start = Instant::now();
            let (mut sim, _) = prepare(&params)?;
            let prep_s = start.elapsed().as_secs_f64();
            let reference = lengths(&sim);
            let protocol = LoadingProtocol::linear(params.f0, alpha);
            let mut detector = FailureDetector::new(params.failure.clone());
            // A command per control period of 0.1 time units, as the loader sends.
            let period = (0.1 / sim.dt).round().max(1.0) as u64;
            let failure = loop {
                let cmd = protocol.command_at(sim.time());
                sim.set_command(WallId(2), cmd);
                sim.set_command(WallId(3), cmd);
                sim.run(period);
                let o = Observables::measure(&sim, &reference);
                if let Some(f) = detector.observe(&o, &sim.walls) {
                    break Some(f);
                }
                if sim.time() > t_max {
                    break None;
                }
            };
            let f0 = params.f0;
            println!(
                "{}",
                json!({"n": n, "seed": seed, "alpha": alpha, "steps": sim.step_count(),
                       "f_fail_over_f0": failure.map(|f| f.f_fail / f0), "t_fail": failure.map(|f| f.t_fail),
                       "failure": failure, "preparation_s": prep_s, "wall_time_s": start.elapsed().as_secs_f64()})
            );
        }
    }
    Ok(())
}

fn lengths(sim: &Simulation) -> [f64; 2] {
    [sim.walls.length(0), sim.walls.length(1)]
}

fn record(sim: &Simulation) -> serde_json::Value {
    let g = &sim.grains;
    let c = &sim.contacts;
    let (mut ci, mut cj, mut fnorm, mut ftan) = (vec![], vec![], vec![], vec![]);
    for (p, s) in c.status.iter().enumerate() {
        if s.is_touching() {
            let [i, j] = c.pairs[p];
            let n = (g.position[i as usize] - g.position[j as usize]).normalize();
            let t = granular_dem2d::math::Vector::new(-n.y, n.x);
            let load = &c.load[p];
            ci.push(i);
            cj.push(j);
            fnorm.push(load.normal_force);
            ftan.push((load.force - n * load.normal_force).dot(&t));
        }
    }
    let ke = granular_dem2d::observables::grain_kinetic_energy(g);
    json!({
        "step": sim.step_count(), "time": sim.time(),
        "position": g.position.iter().flat_map(|x| [x.x, x.y]).collect::<Vec<_>>(),
        "velocity": g.velocity.iter().flat_map(|x| [x.x, x.y]).collect::<Vec<_>>(),
        "angular_velocity": g.angular_velocity,
        "kinetic_energy": ke,
        "contacts": {"i": ci, "j": cj, "normal_force": fnorm, "tangential_force": ftan},
    })
}
