//! The simulator's parameters: every `SimParams` field (nested ones as
//! `preparation.t_start`, `failure.strain_threshold`) plus the node's own.

use granular_dem2d::packing::PackingFile;
use granular_dem2d::{SimParams, SimulationState};
use granular_ros::{Declarations, ParamError, Params};
use std::path::PathBuf;

/// Unit, doc and range (as `SimParams::validate` checks it) of each engine parameter.
/// Time unit T = L sqrt(rho/p).
const ENGINE_DOCS: &[(&str, &str, &str)] = &[
    ("n", "", "number of grains N"),
    (
        "seed",
        "",
        "random seed of the gas; the same seed gives the same packing",
    ),
    ("kn", "p", "normal contact stiffness"),
    ("kt", "p", "tangential contact stiffness"),
    (
        "gamma_n",
        "sqrt(rho p) L",
        "normal damping; null: damping_ratio * sqrt(kn m_mean)",
    ),
    (
        "gamma_t",
        "sqrt(rho p) L",
        "tangential damping; null: damping_ratio * sqrt(kn m_mean)",
    ),
    ("damping_ratio", "", "prefactor of the default damping"),
    (
        "mu",
        "",
        "grain-grain Coulomb friction from t = 0 on (0 during preparation)",
    ),
    (
        "f0",
        "p L",
        "inward force on every wall during preparation and on the side walls afterwards",
    ),
    ("m_wall", "rho L^2", "mass of each wall"),
    ("density", "rho", "grain density"),
    ("dt_factor", "", "time step dt = dt_factor sqrt(m_min / kn)"),
    (
        "radius_ratio",
        "",
        "smallest over largest radius; radii uniform in between",
    ),
    (
        "packing_width",
        "L",
        "width the compacted packing should have (sets r_max from n)",
    ),
    ("skin_factor", "r_max", "neighbour-list skin"),
    (
        "threads",
        "",
        "worker threads, the caller included (results do not depend on it)",
    ),
    (
        "preparation.t_start",
        "T",
        "start of the preparation (friction switches on at t = 0)",
    ),
    (
        "preparation.t_global_end",
        "T",
        "end of the global damping phase",
    ),
    (
        "preparation.global_damping",
        "1/T",
        "drag rate on all grains before t_global_end",
    ),
    (
        "preparation.individual_damping",
        "1/T",
        "drag rate on grains without contacts afterwards",
    ),
    (
        "preparation.gas_speed",
        "sqrt(p/rho)",
        "gas velocities uniform in [-gas_speed, gas_speed]",
    ),
    (
        "failure.strain_threshold",
        "",
        "deviatoric strain beyond which the run has failed",
    ),
    (
        "failure.wall_speed_threshold",
        "sqrt(p/rho)",
        "separation speed of the loaded walls beyond which it has failed",
    ),
];

/// How the simulator is paced against its controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SyncMode {
    /// Publish the state at t_k, wait for the command valid from t_k, advance one control period.
    Lockstep,
    /// Run continuously, applying the latest command (extrapolated by its rate).
    Free,
}

impl SyncMode {
    pub fn name(self) -> &'static str {
        match self {
            SyncMode::Lockstep => "lockstep",
            SyncMode::Free => "free",
        }
    }
}

/// Everything the node needs, checked.
#[derive(Clone, Debug)]
pub struct Config {
    pub sim: SimParams,
    pub sync_mode: SyncMode,
    pub control_period: f64,
    pub observables_period: f64,
    pub snapshot_period: f64,
    pub snapshot_max_rate_hz: f64,
    pub preparation_report_period: f64,
    pub command_timeout_s: f64,
    pub pause_limit_s: f64,
    pub t_end: Option<f64>,
    pub stop_after_failure: Option<f64>,
    pub max_wall_force: f64,
    /// A prepared packing to load instead of preparing (its n, law, dt, f0 replace the config's).
    pub packing: Option<PackingFile>,
    /// A saved state to resume instead of preparing.
    pub resume: Option<SimulationState<granular_dem2d::LinearSpringDashpot>>,
    /// Where to save the state, and at which sim time (None: end of preparation).
    pub save_state: Option<(PathBuf, Option<f64>)>,
    pub max_command_age: Option<f64>,
    pub diagnostics_period_s: f64,
}

fn is_engine_key(k: &str) -> bool {
    ENGINE_DOCS.iter().any(|(name, _, _)| *name == k)
}

/// All parameters of the node.
pub fn declarations() -> Declarations {
    let mut d = Declarations::new();
    // Engine parameters, with the engine's defaults.
    let defaults = serde_json::to_value(SimParams::default()).expect("SimParams serializes");
    for &(name, unit, doc) in ENGINE_DOCS {
        let v = name.split('.').fold(&defaults, |v, part| &v[part]);
        let spec = if name == "preparation.t_global_end" {
            d.optional_float(name, unit, doc)
        } else if v.is_u64() {
            d.int(name, v.as_i64().unwrap(), unit, doc).at_least(0.0)
        } else if v.is_null() {
            d.optional_float(name, unit, doc).at_least(0.0)
        } else {
            d.float(
                name,
                v.as_f64().unwrap_or_else(|| panic!("{name}: not a number")),
                unit,
                doc,
            )
        };
        match name {
            "n" => spec.at_least(2.0),
            "threads" => spec.at_least(1.0).at_most(256.0),
            "kn"
            | "kt"
            | "f0"
            | "m_wall"
            | "density"
            | "failure.strain_threshold"
            | "failure.wall_speed_threshold" => spec.greater_than(0.0),
            "damping_ratio"
            | "mu"
            | "preparation.global_damping"
            | "preparation.individual_damping"
            | "preparation.gas_speed" => spec.at_least(0.0),
            "dt_factor" => spec.greater_than(0.0).at_most(0.2),
            "radius_ratio" => spec.greater_than(0.0).at_most(1.0),
            "packing_width" => spec.greater_than(0.0).less_than(1.0),
            "skin_factor" => spec.greater_than(0.0).at_most(2.0),
            "preparation.t_start" => spec.less_than(0.0),
            "preparation.t_global_end" => spec.at_most(0.0),
            _ => spec,
        };
    }
    d.choice("sync_mode", "lockstep", &["lockstep", "free"], "lockstep: wait for the command valid from t_k before advancing; free: run on with the latest command");
    d.float("control_period", 0.1, "T", "sim time per command cycle: /clock, walls and the wait for a command (rounded to whole steps)").greater_than(0.0);
    d.float("observables_period", 0.1, "T", "sim time between Observables messages (published at the first control step at or after each multiple)").greater_than(0.0);
    d.float(
        "snapshot_period",
        1.0,
        "T",
        "sim time between ParticleStates + Contacts snapshots; 0: none",
    )
    .at_least(0.0);
    d.float(
        "snapshot_max_rate_hz",
        10.0,
        "1/s",
        "wall-clock cap on snapshots (a due snapshot waits for the next control step); 0: no cap",
    )
    .at_least(0.0);
    d.float(
        "preparation_report_period",
        1.0,
        "T",
        "sim time between Observables and ParticleStates during preparation (t < 0); 0: none",
    )
    .at_least(0.0);
    d.float("command_timeout_s", 60.0, "s", "lockstep: wall-clock wait for a command before the run pauses (says so on /rosout, resumes at the same step when a command comes; 0: never pauses); free: after this long without commands the wall forces are held (rates set to 0)").at_least(0.0);
    d.float("pause_limit_s", 0.0, "s", "lockstep: stop with status 3 after paused this long; 0: stay paused until a controller answers or shutdown").at_least(0.0);
    d.optional_float(
        "t_end",
        "T",
        "stop after publishing the state at t >= t_end; null: no end",
    )
    .greater_than(0.0);
    d.optional_float(
        "stop_after_failure",
        "T",
        "stop this long (sim time) after failure is detected; null: run on",
    )
    .at_least(0.0);
    d.float(
        "max_wall_force",
        1000.0,
        "p L",
        "commands with a larger force are rejected",
    )
    .greater_than(0.0);
    d.string("save_state", "", "write the full state (springs included) to this file at save_state_at, to resume bit for bit with resume_file; empty: none");
    d.optional_float("save_state_at", "T", "sim time of the save (the first control step at or after it); null: the end of preparation (t = 0)")
        .at_least(0.0);
    d.string("resume_file", "", "resume from a state written by save_state instead of preparing (its grains, walls, commands, law and clock); empty: prepare");
    d.string("packing_file", "", "start loading from this prepared packing (`dem prepare --out`, JSON) instead of preparing: its n, kn, kt, damping, density, m_wall, dt and f0 replace the parameters'; mu and the rest still apply; empty: prepare");
    d.optional_float(
        "max_command_age",
        "T",
        "how far a command's valid_from may lie behind the simulation time; older ones are rejected \
         as in the past; null: 0 in lockstep (a command answers the state being waited for), \
         no limit in free mode (a late command applies from now on)",
    )
    .at_least(0.0);
    d.float(
        "diagnostics_period_s",
        1.0,
        "s",
        "wall-clock period of /diagnostics (also published at once on each rejected command)",
    )
    .greater_than(0.0);
    d
}

impl Config {
    /// Checks the resolved parameters; an error names the key and its source.
    pub fn from_params(p: &Params) -> Result<Config, ParamError> {
        const GLOBAL_END: &str = "preparation.t_global_end";
        let engine = p.nested_json(|k| is_engine_key(k) && k != GLOBAL_END);
        let mut sim: SimParams = serde_json::from_value(engine).map_err(|e| ParamError {
            source: "parameters".into(),
            key: String::new(),
            reason: e.to_string(),
        })?;
        let q = &mut sim.preparation;
        q.t_global_end = p.opt_f64(GLOBAL_END).unwrap_or(0.8 * q.t_start);
        sim.validate()
            .map_err(|e| p.error(e.key, format!("{}: {}", e.value, e.reason)))?;
        let resume = match p.str("resume_file") {
            "" => None,
            path => {
                let s = SimulationState::read(std::path::Path::new(path))
                    .map_err(|e| p.error("resume_file", format!("{path}: {e}")))?;
                sim.n = s.grains.len();
                Some(s)
            }
        };
        let save_state = match p.str("save_state") {
            "" => None,
            path => Some((PathBuf::from(path), p.opt_f64("save_state_at"))),
        };
        if resume.is_some() && !p.str("packing_file").is_empty() {
            return Err(p.error("resume_file", "give resume_file or packing_file, not both"));
        }
        let packing = match p.str("packing_file") {
            "" => None,
            path => {
                let f = PackingFile::read(std::path::Path::new(path))
                    .map_err(|e| p.error("packing_file", format!("{path}: {e}")))?;
                sim.n = f.grains.radius.len();
                sim.f0 = f.params.f0;
                Some(f)
            }
        };
        Ok(Config {
            sim,
            sync_mode: if p.str("sync_mode") == "free" {
                SyncMode::Free
            } else {
                SyncMode::Lockstep
            },
            control_period: p.f64("control_period"),
            observables_period: p.f64("observables_period"),
            snapshot_period: p.f64("snapshot_period"),
            snapshot_max_rate_hz: p.f64("snapshot_max_rate_hz"),
            preparation_report_period: p.f64("preparation_report_period"),
            command_timeout_s: p.f64("command_timeout_s"),
            pause_limit_s: p.f64("pause_limit_s"),
            t_end: p.opt_f64("t_end"),
            stop_after_failure: p.opt_f64("stop_after_failure"),
            max_wall_force: p.f64("max_wall_force"),
            packing,
            resume,
            save_state,
            max_command_age: p.opt_f64("max_command_age"),
            diagnostics_period_s: p.f64("diagnostics_period_s"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_engine_field_is_declared() {
        // A new SimParams field needs a line in ENGINE_DOCS.
        fn leaves(prefix: &str, v: &serde_json::Value, out: &mut Vec<String>) {
            for (k, x) in v.as_object().unwrap() {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                if x.is_object() {
                    leaves(&name, x, out)
                } else {
                    out.push(name)
                }
            }
        }
        let mut names = vec![];
        leaves(
            "",
            &serde_json::to_value(SimParams::default()).unwrap(),
            &mut names,
        );
        for n in &names {
            assert!(
                is_engine_key(n),
                "SimParams field {n} has no entry in ENGINE_DOCS"
            );
        }
        assert_eq!(names.len(), ENGINE_DOCS.len());
    }

    #[test]
    fn defaults_give_engine_defaults() {
        let p = declarations()
            .resolve::<&str>(&[], &[], "simulator", "/simulator")
            .unwrap();
        let c = Config::from_params(&p).unwrap();
        assert_eq!(c.sim, SimParams::default());
        assert_eq!(c.sync_mode, SyncMode::Lockstep);
    }

    #[test]
    fn engine_check_names_key_and_source() {
        let over = vec![("preparation.t_global_end".to_string(), "-60.0".to_string())];
        let p = declarations()
            .resolve::<&str>(&[], &over, "simulator", "/simulator")
            .unwrap();
        let e = Config::from_params(&p).unwrap_err();
        assert_eq!(e.key, "preparation.t_global_end");
        assert_eq!(e.source, "command line (-p)");
        let over = vec![("gamma_n".to_string(), "3.5".to_string())];
        let p = declarations()
            .resolve::<&str>(&[], &over, "simulator", "/simulator")
            .unwrap();
        assert_eq!(Config::from_params(&p).unwrap().sim.gamma_n, Some(3.5));
    }

    #[test]
    fn shipped_config_files_are_valid() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        let mut seen = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "yaml") {
                let p = declarations()
                    .resolve(&[&path], &[], "simulator", "/simulator")
                    .unwrap_or_else(|e| panic!("{e}"));
                Config::from_params(&p).unwrap_or_else(|e| panic!("{e}"));
                seen += 1;
            }
        }
        assert!(seen >= 5, "config files found: {seen}");
    }

    mod fuzz {
        use super::*;
        use proptest::prelude::*;

        /// A params file for the simulator with random keys (declared, nested,
        /// misspelt) and values of any type and edge.
        fn file() -> impl Strategy<Value = String> {
            let keys: Vec<String> = declarations()
                .specs
                .iter()
                .map(|s| s.name.clone())
                .chain(["bogus".to_string(), "preparation.t_strat".to_string()])
                .collect();
            let value = prop::sample::select(
                &[
                    "0",
                    "1",
                    "-1",
                    "2",
                    "16",
                    "0.5",
                    "1.0",
                    "-0.5",
                    "-50",
                    "-60",
                    "1e9",
                    "1e400",
                    ".nan",
                    "-.inf",
                    "~",
                    "true",
                    "free",
                    "lockstep",
                    "\"x\"",
                    "[1]",
                    "{a: 1}",
                    "9223372036854775807",
                    "1e-300",
                ][..],
            );
            let kv = (prop::sample::select(keys), value);
            (prop::collection::vec(kv, 0..8), any::<bool>()).prop_map(|(kv, global)| {
                let mut s = format!(
                    "{}:\n  ros__parameters:\n",
                    if global { "/**" } else { "simulator" }
                );
                for (k, v) in kv {
                    match k.split_once('.') {
                        Some((g, leaf)) => s += &format!("    {g}:\n      {leaf}: {v}\n"),
                        None => s += &format!("    {k}: {v}\n"),
                    }
                }
                s
            })
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(256))]

            /// From params-file text to a checked Config: a result, never a
            /// panic; an error names the file (or the parameters).
            #[test]
            fn params_text_to_config_never_panics(text in file()) {
                let path = std::env::temp_dir()
                    .join(format!("granular-sim-fuzz-{}.yaml", std::process::id()));
                std::fs::write(&path, &text).unwrap();
                match declarations().resolve(&[&path], &[], "simulator", "/simulator") {
                    Ok(p) => {
                        if let Err(e) = Config::from_params(&p) {
                            prop_assert!(!e.reason.is_empty(), "{}", e);
                        }
                    }
                    Err(e) => prop_assert_eq!(e.source, path.display().to_string()),
                }
            }
        }
    }
}
