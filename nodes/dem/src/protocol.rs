//! Loading protocols (model.md sec. 5): the force on the loaded walls as a
//! function of time, turned into wall force commands. The simulator only
//! obeys commands; these are what the loader node (or a test) sends.

use crate::walls::ForceCommand;
use serde::{Deserialize, Serialize};

/// Force on the loaded walls over time, for t >= 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LoadingProtocol {
    /// f(t) = f0 + alpha t after a parabolic start over `ramp_time`:
    /// f = f0 + alpha t^2 / (2 ramp) for t < ramp, so that f and df/dt are
    /// continuous at t = 0 and at the end of the ramp.
    Linear { f0: f64, alpha: f64, ramp_time: f64 },
    /// f(t) = f0 + A (1 - cos(2 pi t / T)).
    Cyclic {
        f0: f64,
        amplitude: f64,
        period: f64,
    },
    /// f(t) = force.
    Hold { force: f64 },
}

impl LoadingProtocol {
    /// The thesis' linear protocol: ramp over 2.5 % of the time the force
    /// takes to double.
    pub fn linear(f0: f64, alpha: f64) -> Self {
        LoadingProtocol::Linear {
            f0,
            alpha,
            ramp_time: 0.025 * f0 / alpha,
        }
    }

    /// Force and its rate at time `t`.
    pub fn force_and_rate(&self, t: f64) -> (f64, f64) {
        let t = t.max(0.0);
        match *self {
            LoadingProtocol::Linear {
                f0,
                alpha,
                ramp_time,
            } => {
                if t < ramp_time {
                    (
                        f0 + alpha * t * t / (2.0 * ramp_time),
                        alpha * t / ramp_time,
                    )
                } else {
                    (f0 + alpha * (t - 0.5 * ramp_time), alpha)
                }
            }
            LoadingProtocol::Cyclic {
                f0,
                amplitude,
                period,
            } => {
                let w = 2.0 * std::f64::consts::PI / period;
                (
                    f0 + amplitude * (1.0 - (w * t).cos()),
                    amplitude * w * (w * t).sin(),
                )
            }
            LoadingProtocol::Hold { force } => (force, 0.0),
        }
    }

    /// The command valid from `t`: the force at `t` and its rate, so that
    /// the simulator follows the protocol to first order between commands.
    pub fn command_at(&self, t: f64) -> ForceCommand {
        let (force, rate) = self.force_and_rate(t);
        ForceCommand {
            valid_from: t,
            force,
            rate,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_start_is_smooth() {
        let p = LoadingProtocol::linear(0.8, 1.28e-3);
        let LoadingProtocol::Linear { ramp_time, .. } = p else {
            unreachable!()
        };
        let (f, r) = p.force_and_rate(0.0);
        assert_eq!((f, r), (0.8, 0.0));
        let e = 1e-9 * ramp_time;
        let (a, ra) = p.force_and_rate(ramp_time - e);
        let (b, rb) = p.force_and_rate(ramp_time + e);
        let LoadingProtocol::Linear { alpha, .. } = p else {
            unreachable!()
        };
        assert!((a - b).abs() <= 3.0 * alpha * e && (ra - rb).abs() < 1e-9);
    }
}
