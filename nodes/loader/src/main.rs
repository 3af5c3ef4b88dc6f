//! `loader`: a wall force controller for the simulator. For every Walls
//! state at t_k >= 0 it publishes the WallCommand valid from t_k for the
//! loaded walls, y_lo and y_hi in 2D, z_lo and z_hi in 3D (model.md 3; from
//! Walls.dim); the side walls keep f0 from the preparation.
//!
//! Protocols (`protocol`):
//! - `linear`: f = f0 + alpha t with the parabolic start of model.md sec. 5
//!   (`granular_dem2d::protocol::LoadingProtocol::Linear`);
//! - `cyclic`: f = f0 + A (1 - cos(2 pi t / T));
//! - `hold`: f = hold_force;
//! - `strain_rate`: PI feedback on the deviatoric strain of the Walls
//!   messages (computed by the simulator from the wall positions) so that it
//!   follows eps_ref(t) = strain_rate t; see [`StrainRateController`].
//!
//! Each command carries the force at t_k and its rate, so the simulator
//! follows the protocol to first order within the control period.

use granular_dem2d::protocol::LoadingProtocol;
use granular_msgs::builtin_interfaces::Time;
use granular_msgs::msg::{RunDescription, WallCommand, Walls};
use granular_msgs::topics;
use granular_ros::{qos, Declarations, Params, Startup};
use std::time::Duration;

const ABOUT: &str = "loader: answers each simulator state (walls) with the wall force command for the next control period \
(protocols linear, cyclic, hold, strain_rate).";

fn declarations() -> Declarations {
    let mut d = Declarations::new();
    d.choice(
        "protocol",
        "linear",
        &["linear", "cyclic", "hold", "strain_rate"],
        "loading protocol of the loaded walls (y in 2D, z in 3D)",
    );
    d.float("f0", 0.8, "p L", "initial force (as the simulator's f0)")
        .greater_than(0.0);
    d.float("alpha", 0.0, "p L / T", "linear: df/dt; 0: 1.28e-3 for N <= 100, else 1.28e-2 (N from the simulator's run description)").at_least(0.0);
    d.optional_float(
        "ramp_time",
        "T",
        "linear: length of the parabolic start; null: 0.025 f0 / alpha",
    )
    .greater_than(0.0);
    d.float(
        "amplitude",
        2.0,
        "p L",
        "cyclic: A in f0 + A (1 - cos(2 pi t / T))",
    )
    .at_least(0.0);
    d.float("period", 500.0, "T", "cyclic: T").greater_than(0.0);
    d.optional_float("hold_force", "p L", "hold: the force; null: f0")
        .at_least(0.0);
    d.float(
        "strain_rate",
        1e-5,
        "1/T",
        "strain_rate: target d eps / dt of the deviatoric strain",
    )
    .at_least(0.0);
    d.float(
        "kp",
        20.0,
        "p L",
        "strain_rate: proportional gain, force per unit strain error",
    )
    .at_least(0.0);
    d.float(
        "ki",
        2.0,
        "p L / T",
        "strain_rate: integral gain, force rate per unit strain error",
    )
    .at_least(0.0);
    d.float(
        "max_force",
        100.0,
        "p L",
        "strain_rate: upper bound of the force (integration stops at the bounds)",
    )
    .greater_than(0.0);
    d.optional_float(
        "min_force",
        "p L",
        "strain_rate: lower bound of the force; null: f0 (never below the confining force)",
    )
    .at_least(0.0);
    d
}

/// PI control of the deviatoric strain eps toward eps_ref(t) = rate t:
///
/// e = eps_ref - eps; f = f0 + kp e + ki I, with I the integral of e over
/// sim time (rectangle rule between states), clamped to [min_force,
/// max_force]; the command's rate is ki e, so the integral action goes on
/// within the control period. Anti-windup: I is not advanced while f sits
/// at a bound in the direction of e.
///
/// In steady state the strain rate equals `rate` and the strain lags eps_ref
/// by rate K / ki, where K = df/deps is the packing's stiffness in force per
/// unit strain (about 120 p L for the N = 16 thesis system, seed 1).
/// Gains: the loop settles with time constant about K / ki (60 T for
/// ki = 2), far above the 0.1 T control period and the wall's ringing, and
/// kp = 20 < K adds damping without letting the proportional part
/// over-correct. Larger gains (kp = 100, ki = 20) were tried on N = 16 at
/// rate 1e-4: they track closely while the packing is stiff but start a
/// growing force oscillation once K drops near failure. min_force defaults
/// to f0, so the loaded walls never push less than the side walls.
#[derive(Clone, Debug)]
pub struct StrainRateController {
    pub f0: f64,
    pub rate: f64,
    pub kp: f64,
    pub ki: f64,
    /// (min_force, max_force).
    pub bounds: (f64, f64),
    integral: f64,
    last_t: Option<f64>,
}

impl StrainRateController {
    pub fn new(f0: f64, rate: f64, kp: f64, ki: f64, bounds: (f64, f64)) -> Self {
        StrainRateController {
            f0,
            rate,
            kp,
            ki,
            bounds,
            integral: 0.0,
            last_t: None,
        }
    }

    /// Force and force rate from t on, given the strain at t.
    pub fn update(&mut self, t: f64, eps: f64) -> (f64, f64) {
        let (lo, hi) = self.bounds;
        let e = self.rate * t - eps;
        if let Some(t0) = self.last_t {
            let candidate = self.integral + e * (t - t0);
            let f = self.f0 + self.kp * e + self.ki * candidate;
            let saturated = (f > hi && e > 0.0) || (f < lo && e < 0.0);
            if !saturated {
                self.integral = candidate;
            }
        }
        self.last_t = Some(t);
        let f = self.f0 + self.kp * e + self.ki * self.integral;
        let clamped = f.clamp(lo, hi);
        let rate = if clamped == f { self.ki * e } else { 0.0 };
        (clamped, rate)
    }
}

enum Protocol {
    Open(LoadingProtocol),
    StrainRate(StrainRateController),
}

fn protocol(p: &Params, n: Option<u32>) -> Protocol {
    let f0 = p.f64("f0");
    match p.str("protocol") {
        "linear" => {
            let alpha = match p.f64("alpha") {
                a if a > 0.0 => a,
                _ if n.is_some_and(|n| n <= 100) => 1.28e-3,
                _ => 1.28e-2,
            };
            let ramp_time = p.opt_f64("ramp_time").unwrap_or(0.025 * f0 / alpha);
            Protocol::Open(LoadingProtocol::Linear {
                f0,
                alpha,
                ramp_time,
            })
        }
        "cyclic" => Protocol::Open(LoadingProtocol::Cyclic {
            f0,
            amplitude: p.f64("amplitude"),
            period: p.f64("period"),
        }),
        "hold" => Protocol::Open(LoadingProtocol::Hold {
            force: p.opt_f64("hold_force").unwrap_or(f0),
        }),
        _ => Protocol::StrainRate(StrainRateController::new(
            f0,
            p.f64("strain_rate"),
            p.f64("kp"),
            p.f64("ki"),
            (p.opt_f64("min_force").unwrap_or(f0), p.f64("max_force")),
        )),
    }
}

/// The walls the load is raised on: the pair along y in 2D, along z in 3D
/// (model.md 3).
fn loaded_walls(dim: u8) -> [&'static str; 2] {
    if dim == 3 {
        ["z_lo", "z_hi"]
    } else {
        ["y_lo", "y_hi"]
    }
}

fn main() {
    let startup = Startup::from_env("loader", ABOUT, &declarations());
    let params = startup.params.clone();
    let mut ros = startup.start().unwrap_or_else(|e| {
        eprintln!("loader: error: {e}");
        std::process::exit(1)
    });
    let log = ros.log.clone();
    let result = (|| -> Result<(), Box<dyn std::error::Error>> {
        let walls = granular_ros::forward(
            ros.subscription::<Walls>(topics::WALLS.trim_start_matches('/'), qos::reliable(100))?,
        );
        let run =
            granular_ros::forward(ros.subscription::<RunDescription>(
                topics::RUN.trim_start_matches('/'),
                qos::latched(),
            )?);
        let commands = ros.publisher::<WallCommand>(
            topics::WALL_COMMAND.trim_start_matches('/'),
            qos::reliable(100),
        )?;
        let needs_n = params.str("protocol") == "linear" && params.f64("alpha") == 0.0;
        let mut control: Option<Protocol> = None;
        let mut last: Option<(u64, WallCommand)> = None;
        let mut sequence = 0u64;
        let mut last_log = std::time::Instant::now();
        log.info(format!(
            "protocol {}; waiting for the simulator's walls on {}",
            params.str("protocol"),
            ros.resolve_topic("walls")
        ));
        while !ros.shutdown_requested() {
            let Ok(w) = walls.recv_timeout(Duration::from_millis(100)) else {
                continue;
            };
            if w.time < 0.0 {
                continue; // preparation: nothing to command
            }
            if let Some((step, cmd)) = &last {
                if *step == w.step {
                    // The simulator re-published a state: repeat the answer.
                    commands.publish(WallCommand {
                        stamp: Time::now(),
                        ..cmd.clone()
                    })?;
                    continue;
                }
            }
            if control.is_none() {
                let n = if needs_n {
                    match run.recv_timeout(Duration::from_secs(5)) {
                        Ok(r) => Some(r.n),
                        Err(_) => {
                            log.warn(
                                "no run description yet (needed for the default alpha); waiting",
                            );
                            continue;
                        }
                    }
                } else {
                    None
                };
                let p = protocol(&params, n);
                if let Protocol::Open(lp) = &p {
                    log.info(format!("loading: {lp:?}"));
                }
                control = Some(p);
            }
            let (force, rate) = match control.as_mut().unwrap() {
                Protocol::Open(lp) => lp.force_and_rate(w.time),
                Protocol::StrainRate(c) => c.update(w.time, w.deviatoric_strain),
            };
            sequence += 1;
            let cmd = WallCommand {
                stamp: Time::now(),
                sequence,
                valid_from: w.time,
                wall: loaded_walls(w.dim).map(String::from).to_vec(),
                force: vec![force; 2],
                force_rate: vec![rate; 2],
            };
            commands.publish(cmd.clone())?;
            last = Some((w.step, cmd));
            if last_log.elapsed() > Duration::from_secs(10) {
                last_log = std::time::Instant::now();
                log.info(format!(
                    "t = {:.3}: f = {force:.5}, eps = {:.4e}",
                    w.time, w.deviatoric_strain
                ));
            }
        }
        Ok(())
    })();
    if let Err(e) = result {
        log.error(format!("{e}"));
        std::process::exit(1);
    }
    log.info("shutting down");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strain_rate_controller_tracks_a_linear_plant() {
        // Quasi-static plant: eps = (f - f0) / K.
        let k = 120.0;
        let mut c = StrainRateController::new(0.8, 1e-4, 20.0, 2.0, (0.8, 100.0));
        let (mut f, dt) = (0.8, 0.1);
        let mut history = vec![];
        for step in 0..5000 {
            let t = step as f64 * dt;
            let eps = (f - 0.8) / k;
            history.push(eps);
            (f, _) = c.update(t, eps);
        }
        // The rate is held; the strain lags eps_ref by rate K / ki.
        let rate = (history[4999] - history[3999]) / (1000.0 * dt);
        assert!((rate - 1e-4).abs() < 1e-6, "rate {rate}");
        let lag = 1e-4 * 499.9 - history[4999];
        assert!((lag - 1e-4 * k / 2.0).abs() < 1e-5, "lag {lag}");
    }

    #[test]
    fn the_load_goes_on_y_in_2d_and_on_z_in_3d() {
        assert_eq!(loaded_walls(2), ["y_lo", "y_hi"]);
        assert_eq!(loaded_walls(3), ["z_lo", "z_hi"]);
    }

    #[test]
    fn defaults_and_auto_alpha() {
        let p = declarations()
            .resolve::<&str>(&[], &[], "loader", "/loader")
            .unwrap();
        match protocol(&p, Some(16)) {
            Protocol::Open(LoadingProtocol::Linear { alpha, .. }) => assert_eq!(alpha, 1.28e-3),
            _ => panic!(),
        }
        match protocol(&p, Some(256)) {
            Protocol::Open(LoadingProtocol::Linear { alpha, .. }) => assert_eq!(alpha, 1.28e-2),
            _ => panic!(),
        }
    }

    #[test]
    fn shipped_config_files_are_valid() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "yaml") {
                let p = declarations()
                    .resolve(&[&path], &[], "loader", "/loader")
                    .unwrap_or_else(|e| panic!("{e}"));
                protocol(&p, Some(16));
            }
        }
    }
}
