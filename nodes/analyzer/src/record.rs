//! From messages to the analysis library's inputs: Walls and Observables
//! joined by step into [`Sample`]s, the run description's configuration.

use granular_analysis::precursor::Sample;
use granular_msgs::msg::{Observables, RunDescription, Walls};
use serde_yaml::Value as Yaml;
use std::collections::{BTreeMap, VecDeque};

/// Observables waiting this long (in messages) for their Walls are let go
/// with the nearest earlier Walls (or none): the two are published together,
/// so this only happens if the walls topic is missing.
const MAX_PENDING: usize = 200;

/// Observables with the Walls of the same step (or the nearest earlier one
/// if that never came).
#[derive(Clone, Debug)]
pub struct Joined {
    pub obs: Observables,
    pub walls: Option<Walls>,
}

/// Joins the two reliable streams by step, in step order. An Observables
/// whose step is not after the last one taken is dropped (the simulator may
/// report the last preparation step again as the start of loading).
#[derive(Default)]
pub struct Joiner {
    pending: VecDeque<Observables>,
    walls: BTreeMap<u64, Walls>,
    last_step: Option<u64>,
    /// Observables dropped as repeated or out of order.
    pub dropped: usize,
}

impl Joiner {
    pub fn push_walls(&mut self, w: Walls) -> Vec<Joined> {
        self.walls.insert(w.step, w);
        self.drain(false)
    }

    pub fn push_observables(&mut self, o: Observables) -> Vec<Joined> {
        let newest = self.pending.back().map(|p| p.step).or(self.last_step);
        if newest.is_some_and(|s| o.step <= s) {
            self.dropped += 1;
            return vec![];
        }
        self.pending.push_back(o);
        self.drain(false)
    }

    /// Everything still pending (at shutdown).
    pub fn flush(&mut self) -> Vec<Joined> {
        self.drain(true)
    }

    fn drain(&mut self, flush: bool) -> Vec<Joined> {
        let mut out = vec![];
        while let Some(o) = self.pending.front() {
            let step = o.step;
            let walls = if let Some(w) = self.walls.get(&step) {
                Some(w.clone())
            } else if flush
                || self.pending.len() > MAX_PENDING
                || self.walls.last_key_value().is_some_and(|(&s, _)| s > step)
            {
                self.walls.range(..step).next_back().map(|(_, w)| w.clone())
            } else {
                break;
            };
            let obs = self.pending.pop_front().expect("front exists");
            self.last_step = Some(step);
            // Keep the walls at `step` as the fallback for a later gap.
            self.walls = self.walls.split_off(&step);
            out.push(Joined { obs, walls });
        }
        // Walls run ahead of observables when observables_period > control_period.
        while self.walls.len() > MAX_PENDING {
            self.walls.pop_first();
        }
        out
    }
}

/// Index of wall `name` in a Walls message.
pub fn wall_index(w: &Walls, name: &str) -> Option<usize> {
    w.name.iter().position(|n| n == name)
}

/// The names of the loaded walls: y in 2D, z in 3D (model.md 3).
pub fn loaded_walls(dim: u8) -> (&'static str, &'static str) {
    if dim == 3 {
        ("z_lo", "z_hi")
    } else {
        ("y_lo", "y_hi")
    }
}

/// The analysis sample of one control period.
pub fn sample(j: &Joined) -> Sample {
    let o = &j.obs;
    let mut s = Sample {
        step: o.step,
        time: o.time,
        f_over_f0: o.f_over_f0,
        kinetic_energy: o.kinetic_energy_translational + o.kinetic_energy_rotational,
        contacts: o.contacts,
        sliding_contacts: o.sliding_contacts,
        deviatoric_stress: f64::NAN,
        deviatoric_strain: f64::NAN,
        ..Default::default()
    };
    if let Some(w) = &j.walls {
        s.deviatoric_stress = w.deviatoric_stress;
        s.deviatoric_strain = w.deviatoric_strain;
        let (lo, hi) = loaded_walls(w.dim);
        if let (Some(lo), Some(hi)) = (wall_index(w, lo), wall_index(w, hi)) {
            let at = |v: &[f64], k: usize| v.get(k).copied().unwrap_or(f64::NAN);
            s.loaded_force = Some(0.5 * (at(&w.applied_force, lo) + at(&w.applied_force, hi)));
            s.separation_speed = (at(&w.velocity, hi) - at(&w.velocity, lo)).abs();
        }
    }
    s
}

/// The loading rate alpha = df/dt actually commanded (WallCommand.force_rate
/// of the loaded upper wall), kept as runs of equal rates from t >= 0 on.
#[derive(Default, Debug)]
pub struct LoadingRate {
    /// (rate, first valid_from, last valid_from).
    runs: Vec<(f64, f64, f64)>,
}

impl LoadingRate {
    pub fn push(&mut self, valid_from: f64, rate: f64) {
        if valid_from < 0.0 || !rate.is_finite() {
            return;
        }
        match self.runs.last_mut() {
            Some(r) if (r.0 - rate).abs() <= 1e-9 * r.0.abs().max(rate.abs()) => r.2 = valid_from,
            _ => self.runs.push((rate, valid_from, valid_from)),
        }
    }

    /// The rate held from some time on up to `until`, if it was held for at
    /// least half of the loading before `until` (a linear protocol after its
    /// parabolic start); `None` for a varying rate (cyclic, strain control).
    pub fn alpha(&self, until: f64) -> Option<f64> {
        let start = self.runs.first()?.1;
        let last = self.runs.iter().rev().find(|r| r.1 <= until)?;
        let held = last.2.min(until) - last.1;
        (until > start && held >= 0.5 * (until - start)).then_some(last.0)
    }
}

/// What the analyzer takes from the latched RunDescription.
#[derive(Clone, Debug)]
pub struct RunInfo {
    pub n: u32,
    pub seed: u64,
    pub dim: u8,
    pub boundary: String,
    pub sync_mode: String,
    pub dt: f64,
    pub control_period: f64,
    /// The simulator's parsed configuration (`Yaml::Null` if unreadable).
    pub config: Yaml,
}

impl RunInfo {
    pub fn of(d: &RunDescription) -> Self {
        Self {
            n: d.n,
            seed: d.seed,
            dim: d.dim,
            boundary: d.boundary.clone(),
            sync_mode: d.sync_mode.clone(),
            dt: d.dt,
            control_period: d.control_period,
            config: serde_yaml::from_str(&d.config_yaml).unwrap_or(Yaml::Null),
        }
    }

    /// A number from the configuration by dotted key (`"failure.strain_threshold"`),
    /// nested or flat, at any depth (the YAML may be a ROS params file).
    pub fn number(&self, key: &str) -> Option<f64> {
        let path: Vec<&str> = key.split('.').collect();
        find(&self.config, &path).and_then(Yaml::as_f64)
    }
}

fn find<'a>(v: &'a Yaml, path: &[&str]) -> Option<&'a Yaml> {
    let m = v.as_mapping()?;
    if let Some(x) = m.get(path.join(".").as_str()) {
        return Some(x);
    }
    if let Some(x) = m.get(path[0]) {
        if path.len() == 1 {
            return Some(x);
        }
        if let Some(y) = find(x, &path[1..]) {
            return Some(y);
        }
    }
    m.values().find_map(|child| find(child, path))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walls(step: u64) -> Walls {
        Walls {
            step,
            time: step as f64 * 0.1,
            dim: 2,
            name: ["x_lo", "x_hi", "y_lo", "y_hi"].map(String::from).to_vec(),
            velocity: vec![0.0, 0.0, 0.01, -0.02],
            applied_force: vec![0.8, 0.8, 1.0, 1.2],
            deviatoric_strain: 0.001 * step as f64,
            ..Default::default()
        }
    }

    fn obs(step: u64) -> Observables {
        Observables {
            step,
            time: step as f64 * 0.1,
            ..Default::default()
        }
    }

    #[test]
    fn joins_by_step_in_either_order() {
        let mut j = Joiner::default();
        assert!(j.push_observables(obs(1)).is_empty());
        let out = j.push_walls(walls(1));
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].walls.as_ref().unwrap().step, 1);
        assert!(j.push_walls(walls(2)).is_empty());
        let out = j.push_observables(obs(2));
        assert_eq!(out[0].walls.as_ref().unwrap().step, 2);
        // Walls of step 3 lost: step 4's walls release obs 3 with step 2's walls.
        assert!(j.push_observables(obs(3)).is_empty());
        let out = j.push_walls(walls(4));
        assert_eq!(out.len(), 1);
        assert_eq!(
            (out[0].obs.step, out[0].walls.as_ref().unwrap().step),
            (3, 2)
        );
        assert!(j.push_observables(obs(5)).is_empty());
        let out = j.flush();
        assert_eq!(
            (out[0].obs.step, out[0].walls.as_ref().unwrap().step),
            (5, 4)
        );
        // A repeated step is dropped.
        assert!(j.push_observables(obs(5)).is_empty());
        assert!(j.push_walls(walls(5)).is_empty());
        assert_eq!(j.dropped, 1);
    }

    #[test]
    fn sample_takes_the_loaded_walls() {
        let s = sample(&Joined {
            obs: obs(10),
            walls: Some(walls(10)),
        });
        assert_eq!(s.loaded_force, Some(1.1));
        assert!((s.separation_speed - 0.03).abs() < 1e-15);
        assert!((s.deviatoric_strain - 0.01).abs() < 1e-15);
        let s = sample(&Joined {
            obs: obs(10),
            walls: None,
        });
        assert!(s.loaded_force.is_none() && s.deviatoric_strain.is_nan());
    }

    #[test]
    fn loading_rate_of_a_linear_ramp_and_of_a_cycle() {
        let mut r = LoadingRate::default();
        r.push(-1.0, 0.0); // preparation
        for k in 0..1000 {
            let t = k as f64 * 0.1;
            // Parabolic start over t < 10, then alpha = 1.28e-3.
            r.push(
                t,
                if t < 10.0 {
                    1.28e-3 * t / 10.0
                } else {
                    1.28e-3
                },
            );
        }
        assert_eq!(r.alpha(99.9), Some(1.28e-3));
        assert_eq!(r.alpha(12.0), None, "mostly ramp so far");
        let mut c = LoadingRate::default();
        for k in 0..1000 {
            let t = k as f64 * 0.1;
            c.push(t, (t / 50.0).sin());
        }
        assert_eq!(c.alpha(99.9), None);
        assert_eq!(LoadingRate::default().alpha(5.0), None);
    }

    #[test]
    fn config_numbers_nested_flat_or_in_a_params_file() {
        let mut d = RunDescription {
            config_yaml: "kn: 1600.0\nmu: 0.25\nfailure:\n  strain_threshold: 0.04\n".into(),
            ..Default::default()
        };
        let info = RunInfo::of(&d);
        assert_eq!(info.number("mu"), Some(0.25));
        assert_eq!(info.number("failure.strain_threshold"), Some(0.04));
        assert_eq!(info.number("alpha"), None);
        d.config_yaml =
            "simulator:\n  ros__parameters:\n    kn: 160\n    failure.wall_speed_threshold: 0.1\n"
                .into();
        let info = RunInfo::of(&d);
        assert_eq!(info.number("kn"), Some(160.0));
        assert_eq!(info.number("failure.wall_speed_threshold"), Some(0.1));
        d.config_yaml = ": not yaml [".into();
        assert_eq!(RunInfo::of(&d).number("kn"), None);
    }
}
