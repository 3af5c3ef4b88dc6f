//! `dem`: the 2D engine from the command line, without ROS.
//!
//! - `dem prepare --n N --seed S --out packing.json`
//! - `dem bench --packing P --steps K --threads T` (one JSON line)
//! - `dem trajectory --packing P --steps K --every M [--fixed-walls] --out traj.json`
//! - `dem run --n N --seed S [--alpha A] [--packing P] [--boundary membrane --k-mem K]`:
//!   prepare (or start from a packing), load linearly to failure

use clap::{Parser, Subcommand};
use granular_dem2d::failure::FailureDetector;
use granular_dem2d::observables::{Observables, TIMESERIES_COLUMNS};
use granular_dem2d::packing::PackingFile;
use granular_dem2d::preparation::{prepare, settle as settle_under};
use granular_dem2d::protocol::LoadingProtocol;
use granular_dem2d::{Boundary, SimParams, Simulation, WallId};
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
        /// Start from this packing (t = 0) instead of preparing one; N is the file's.
        #[arg(long)]
        packing: Option<PathBuf>,
        /// Side boundary from t = 0 on: `walls` or `membrane` (model.md sec. 3).
        #[arg(long, default_value = "walls")]
        boundary: String,
        /// Membrane stiffness (with `--boundary membrane`).
        #[arg(long, default_value_t = Boundary::DEFAULT_K_MEM)]
        k_mem: f64,
        /// Let the packing settle this long under the boundary, friction
        /// off, before loading from t = 0 (0: switch at t = 0 and load).
        #[arg(long, default_value_t = 0.0)]
        settle: f64,
        /// Loading rate df/dt (default 1.28e-3 for N <= 100, else 1.28e-2).
        #[arg(long)]
        alpha: Option<f64>,
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Longest loading time.
        #[arg(long, default_value_t = 1e5)]
        t_max: f64,
        /// Keep loading this long after failure is detected.
        #[arg(long, default_value_t = 5.0)]
        margin: f64,
        /// Write timeseries.csv, summary.json and final_packing.json here.
        #[arg(long)]
        out: Option<PathBuf>,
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
        Command::Prepare {
            n,
            seed,
            out,
            t_start,
            threads,
        } => {
            let mut params = SimParams {
                n,
                seed,
                threads,
                ..Default::default()
            };
            if let Some(t) = t_start {
                params.preparation.t_start = t;
                params.preparation.t_global_end = t * 0.8;
            }
            let start = Instant::now();
            let (sim, report) = prepare(&params)?;
            let o = Observables::measure(&sim, &sim.origin_box());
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
        Command::Bench {
            packing,
            steps,
            threads,
        } => {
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
        Command::Trajectory {
            packing,
            steps,
            every,
            fixed_walls,
            out,
        } => {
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
            serde_json::to_writer(
                std::io::BufWriter::new(std::fs::File::create(&out)?),
                &json!({"records": records}),
            )?;
        }
        Command::Run {
            n,
            seed,
            packing,
            boundary,
            k_mem,
            settle,
            alpha,
            threads,
            t_max,
            margin,
            out,
        } => {
            let boundary = Boundary::from_name(&boundary, k_mem)?;
            let start = Instant::now();
            let (sim, params) = match &packing {
                Some(path) => {
                    let p = PackingFile::read(path)?;
                    let params = SimParams {
                        n: p.grains.radius.len(),
                        seed,
                        threads,
                        mu: p.params.mu,
                        f0: p.params.f0,
                        ..Default::default()
                    };
                    (p.simulation(SKIN_FACTOR, threads), params)
                }
                None => {
                    let params = SimParams {
                        n,
                        seed,
                        threads,
                        ..Default::default()
                    };
                    (prepare(&params)?.0, params)
                }
            };
            let n = params.n;
            let alpha = alpha.unwrap_or(if n <= 100 { 1.28e-3 } else { 1.28e-2 });
            // Prepared in the rigid box; the boundary changes at t = 0 (or
            // at -settle, for the packing to settle under it).
            let mut sim = settle_under(&params, sim, boundary, settle, u64::MAX, |_| true)?
                .expect("progress never stops it");
            let prep_s = start.elapsed().as_secs_f64();
            let membrane_grains_start = sim.membrane().map(|m| m.grain_count());
            let reference = sim.origin_box();
            let protocol = LoadingProtocol::linear(params.f0, alpha);
            let mut detector = FailureDetector::new(params.failure.clone());
            // A command per control period of 0.1 time units, as the loader sends.
            let period = (0.1 / sim.dt).round().max(1.0) as u64;
            let mut rows = vec![timeseries_row(
                &Observables::measure(&sim, &reference),
                params.f0,
            )];
            let mut stop_at = t_max;
            let (mut max_sliding_fraction, mut failure) = (0.0f64, None);
            while sim.time() < stop_at {
                let cmd = protocol.command_at(sim.time());
                sim.set_command(WallId(2), cmd);
                sim.set_command(WallId(3), cmd);
                sim.run(period);
                let o = Observables::measure(&sim, &reference);
                if o.contacts > 0 && failure.is_none() {
                    max_sliding_fraction =
                        max_sliding_fraction.max(o.sliding_contacts as f64 / o.contacts as f64);
                }
                if let Some(f) = detector.observe(&o, &sim.walls) {
                    failure = Some(f);
                    stop_at = o.time + margin;
                }
                rows.push(timeseries_row(&o, params.f0));
                if rows.len() % 1000 == 0 {
                    eprintln!(
                        "t {:.1}: f/f0 {:.4}, strain {:.4}, E_kin {:.3e}",
                        o.time,
                        rows.last().unwrap()["f_over_f0"],
                        o.deviatoric_strain,
                        o.kinetic_grains()
                    );
                }
            }
            let f0 = params.f0;
            let o0 = &rows[0];
            let summary = json!({
                "n": n, "seed": seed, "dim": 2, "boundary": boundary.name(),
                "k_mem": membrane_grains_start.map(|_| k_mem), "settle": settle,
                "membrane_grains_start": membrane_grains_start,
                "membrane_grains_end": sim.membrane().map(|m| m.grain_count()),
                "packing": packing, "mu": params.mu, "kn": sim.law.kn,
                "alpha": alpha, "packing_fraction": o0["packing_fraction"],
                "contacts_per_grain": o0["contacts_per_grain"], "rattlers": o0["rattlers"],
                "f_fail_over_f0": failure.map(|f| f.f_fail / f0), "t_fail": failure.map(|f| f.t_fail),
                "max_sliding_fraction": max_sliding_fraction, "precursors": null,
                "steps": sim.step_count(), "wall_time_s": start.elapsed().as_secs_f64(),
                "preparation_s": prep_s, "failure": failure,
            });
            println!("{summary}");
            if let Some(dir) = out {
                std::fs::create_dir_all(&dir)?;
                std::fs::write(
                    dir.join("summary.json"),
                    serde_json::to_string_pretty(&summary)?,
                )?;
                write_csv(&dir.join("timeseries.csv"), &rows)?;
                let mut last = record(&sim);
                last["radius"] = json!(sim.grains.radius);
                last["status"] = json!(sim
                    .contacts
                    .status
                    .iter()
                    .filter(|s| s.is_touching())
                    .map(|s| *s as u8)
                    .collect::<Vec<_>>());
                last["walls"] = json!(sim.walls.position);
                if let Some(m) = sim.membrane() {
                    last["membrane_chains"] = json!(m.chains);
                }
                std::fs::write(dir.join("final_packing.json"), last.to_string())?;
            }
        }
    }
    Ok(())
}

fn timeseries_row(o: &Observables, f0: f64) -> serde_json::Value {
    json!({
        "step": o.step, "time": o.time, "f_over_f0": 0.5 * (o.applied_force[2] + o.applied_force[3]) / f0,
        "sigma_x": o.stress[0], "sigma_y": o.stress[1], "deviatoric_stress": o.deviatoric_stress,
        "deviatoric_strain": o.deviatoric_strain, "L_x": o.length[0], "L_y": o.length[1],
        "packing_fraction": o.packing_fraction, "kinetic_translational": o.kinetic_translational,
        "kinetic_rotational": o.kinetic_rotational, "kinetic_walls": o.kinetic_walls,
        "elastic_energy": o.elastic_energy, "injected_power": o.injected_power, "contacts": o.contacts,
        "sliding_contacts": o.sliding_contacts, "wall_contacts": o.wall_contacts,
        "coordination": o.coordination, "rattlers": o.rattlers, "contacts_per_grain": o.contacts_per_grain,
    })
}

fn write_csv(path: &std::path::Path, rows: &[serde_json::Value]) -> std::io::Result<()> {
    use std::io::Write;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "{}", TIMESERIES_COLUMNS.join(","))?;
    for r in rows {
        let line: Vec<String> = TIMESERIES_COLUMNS
            .iter()
            .map(|c| r[*c].to_string())
            .collect();
        writeln!(f, "{}", line.join(","))?;
    }
    Ok(())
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
