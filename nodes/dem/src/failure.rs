//! Failure of the sample (model.md sec. 6): the first time the deviatoric
//! strain passes a threshold or the loaded walls separate faster than a
//! threshold speed; f_fail is the load at the maximum deviatoric stress.

use crate::math::{DIM, N_WALLS};
use crate::observables::Observables;
use crate::params::FailureParams;
use crate::walls::WallSet;
use serde::Serialize;

/// Why failure was declared.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureCause {
    StrainThreshold,
    WallSpeed,
}

/// The failure of a run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Failure {
    pub cause: FailureCause,
    /// When it was detected.
    pub detected_at: f64,
    pub detected_step: u64,
    /// Time of the maximum deviatoric stress before detection.
    pub t_fail: f64,
    /// Force on the loaded walls at `t_fail`.
    pub f_fail: f64,
    pub max_deviatoric_stress: f64,
}

/// Watches observations for failure.
#[derive(Clone, Debug)]
pub struct FailureDetector {
    params: FailureParams,
    max_sigma_d: f64,
    t_at_max: f64,
    f_at_max: f64,
    pub failure: Option<Failure>,
}

impl FailureDetector {
    pub fn new(params: FailureParams) -> Self {
        FailureDetector {
            params,
            max_sigma_d: f64::NEG_INFINITY,
            t_at_max: 0.0,
            f_at_max: 0.0,
            failure: None,
        }
    }

    /// Update with a new observation; returns the failure when it is first
    /// detected.
    pub fn observe(&mut self, o: &Observables, walls: &WallSet) -> Option<Failure> {
        if self.failure.is_some() {
            return None;
        }
        let loaded = 0.5 * (o.applied_force[N_WALLS - 2] + o.applied_force[N_WALLS - 1]);
        if o.deviatoric_stress > self.max_sigma_d {
            self.max_sigma_d = o.deviatoric_stress;
            self.t_at_max = o.time;
            self.f_at_max = loaded;
        }
        let separation_speed = (walls.velocity[2 * DIM - 1] - walls.velocity[2 * DIM - 2]).abs();
        let cause = if o.deviatoric_strain.abs() >= self.params.strain_threshold {
            Some(FailureCause::StrainThreshold)
        } else if separation_speed >= self.params.wall_speed_threshold {
            Some(FailureCause::WallSpeed)
        } else {
            None
        }?;
        self.failure = Some(Failure {
            cause,
            detected_at: o.time,
            detected_step: o.step,
            t_fail: self.t_at_max,
            f_fail: self.f_at_max,
            max_deviatoric_stress: self.max_sigma_d,
        });
        self.failure
    }
}
