//! Wall force commands: validation of a WallCommand message and the schedule
//! of accepted commands by the time they become valid.

use granular_dem2d::{ForceCommand, WallId};
use granular_msgs::msg::WallCommand;

/// Checks a command: finite numbers, known and distinct walls, arrays of one
/// length, 0 <= force <= `max_force`. Returns the per-wall engine commands.
pub fn validate(c: &WallCommand, max_force: f64) -> Result<Vec<(WallId, ForceCommand)>, String> {
    if c.wall.len() != c.force.len() || c.wall.len() != c.force_rate.len() {
        return Err(format!(
            "array lengths differ: wall {}, force {}, force_rate {}",
            c.wall.len(),
            c.force.len(),
            c.force_rate.len()
        ));
    }
    if c.wall.is_empty() {
        return Err("names no wall".into());
    }
    if !c.valid_from.is_finite() {
        return Err(format!("valid_from = {} is not finite", c.valid_from));
    }
    let mut out: Vec<(WallId, ForceCommand)> = Vec::with_capacity(c.wall.len());
    for k in 0..c.wall.len() {
        let name = &c.wall[k];
        let wall = WallId::from_name(name).ok_or_else(|| format!("unknown wall {name:?}"))?;
        if out.iter().any(|(w, _)| *w == wall) {
            return Err(format!("wall {name:?} named twice"));
        }
        let (force, rate) = (c.force[k], c.force_rate[k]);
        if !force.is_finite() || !rate.is_finite() {
            return Err(format!(
                "{name}: force {force} / force_rate {rate} not finite"
            ));
        }
        if force < 0.0 {
            return Err(format!("{name}: negative force {force}"));
        }
        if force > max_force {
            return Err(format!(
                "{name}: force {force} beyond max_wall_force {max_force}"
            ));
        }
        out.push((
            wall,
            ForceCommand {
                valid_from: c.valid_from,
                force,
                rate,
            },
        ));
    }
    Ok(out)
}

/// Accepted commands not yet in force, in order of `valid_from` (stable for ties).
#[derive(Debug, Default)]
pub struct Schedule {
    pending: Vec<(WallId, ForceCommand)>,
}

impl Schedule {
    pub fn push(&mut self, commands: Vec<(WallId, ForceCommand)>) {
        for c in commands {
            let at = self
                .pending
                .partition_point(|p| p.1.valid_from <= c.1.valid_from);
            self.pending.insert(at, c);
        }
    }

    /// The earliest pending `valid_from`.
    pub fn next_time(&self) -> Option<f64> {
        self.pending.first().map(|c| c.1.valid_from)
    }

    /// Removes and returns the commands valid at or before `t` (with a
    /// tolerance `eps` for rounding of step times), in order.
    pub fn take_due(&mut self, t: f64, eps: f64) -> Vec<(WallId, ForceCommand)> {
        let n = self.pending.partition_point(|p| p.1.valid_from <= t + eps);
        self.pending.drain(..n).collect()
    }

    /// Stops every pending force ramp (free mode after a command timeout).
    pub fn clear(&mut self) {
        self.pending.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(walls: &[&str], force: &[f64], rate: &[f64]) -> WallCommand {
        WallCommand {
            valid_from: 1.0,
            wall: walls.iter().map(|s| s.to_string()).collect(),
            force: force.to_vec(),
            force_rate: rate.to_vec(),
            ..Default::default()
        }
    }

    #[test]
    fn rejects_bad_commands() {
        let ok = validate(&cmd(&["y_lo", "y_hi"], &[1.0, 1.0], &[0.1, 0.1]), 10.0).unwrap();
        assert_eq!(
            ok[1],
            (
                WallId(3),
                ForceCommand {
                    valid_from: 1.0,
                    force: 1.0,
                    rate: 0.1
                }
            )
        );
        let bad = |c: WallCommand| validate(&c, 10.0).unwrap_err();
        assert!(bad(cmd(&["y_lo"], &[f64::NAN], &[0.0])).contains("not finite"));
        assert!(bad(cmd(&["y_lo"], &[1.0], &[f64::INFINITY])).contains("not finite"));
        assert!(bad(cmd(&["y_lo"], &[-1.0], &[0.0])).contains("negative"));
        assert!(bad(cmd(&["z_lo"], &[1.0], &[0.0])).contains("unknown wall"));
        assert!(bad(cmd(&["y_lo"], &[1.0, 2.0], &[0.0])).contains("lengths"));
        assert!(bad(cmd(&["y_lo", "y_lo"], &[1.0, 2.0], &[0.0, 0.0])).contains("twice"));
        assert!(bad(cmd(&["y_lo"], &[11.0], &[0.0])).contains("max_wall_force"));
        assert!(bad(cmd(&[], &[], &[])).contains("no wall"));
        let mut c = cmd(&["y_lo"], &[1.0], &[0.0]);
        c.valid_from = f64::NAN;
        assert!(bad(c).contains("valid_from"));
    }

    #[test]
    fn schedule_orders_by_time() {
        let mut s = Schedule::default();
        let c = |t: f64, f: f64| {
            (
                WallId(2),
                ForceCommand {
                    valid_from: t,
                    force: f,
                    rate: 0.0,
                },
            )
        };
        s.push(vec![c(2.0, 1.0), c(1.0, 2.0)]);
        s.push(vec![c(1.0, 3.0)]);
        assert_eq!(s.next_time(), Some(1.0));
        let due = s.take_due(1.0, 1e-12);
        assert_eq!(
            due.iter().map(|d| d.1.force).collect::<Vec<_>>(),
            [2.0, 3.0]
        );
        assert_eq!(s.next_time(), Some(2.0));
    }
}
