//! Wall force commands: validation of a WallCommand message, the reasons a
//! command is rejected (counted per reason for /diagnostics), and the
//! schedule of accepted commands by the time they become valid.

use super::dem::{ForceCommand, WallId};
use granular_msgs::msg::WallCommand;

/// Why a command was rejected. Each kind is counted apart in /diagnostics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reason {
    /// A force, rate or valid_from that is NaN or infinite.
    NotFinite,
    /// A negative force (walls push, they never pull).
    Negative,
    /// A force above `max_wall_force`.
    AboveLimit,
    /// A wall name the box does not have.
    UnknownWall,
    /// valid_from before the earliest time a command may take effect.
    Past,
    /// Arrays of unequal length, no wall, or a wall named twice.
    Malformed,
}

impl Reason {
    pub const ALL: [Reason; 6] = [
        Reason::NotFinite,
        Reason::Negative,
        Reason::AboveLimit,
        Reason::UnknownWall,
        Reason::Past,
        Reason::Malformed,
    ];

    /// The key in logs and in /diagnostics (`rejected.<key>`).
    pub fn key(self) -> &'static str {
        match self {
            Reason::NotFinite => "not_finite",
            Reason::Negative => "negative",
            Reason::AboveLimit => "above_limit",
            Reason::UnknownWall => "unknown_wall",
            Reason::Past => "in_the_past",
            Reason::Malformed => "malformed",
        }
    }
}

/// A rejected command: the kind and a sentence naming the offending field.
#[derive(Clone, Debug, PartialEq)]
pub struct Rejection {
    pub reason: Reason,
    pub detail: String,
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.reason.key(), self.detail)
    }
}

/// What a command must satisfy besides being well formed.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Largest accepted force (`max_wall_force`).
    pub max_force: f64,
    /// Earliest accepted valid_from (rounding tolerance included): the state
    /// being waited for in lockstep, `t - max_command_age` in free mode.
    pub not_before: f64,
}

fn reject(reason: Reason, detail: String) -> Rejection {
    Rejection { reason, detail }
}

/// Checks a command: arrays of one length naming known, distinct walls;
/// finite numbers; 0 <= force <= `max_force`; valid_from not before
/// `not_before`. Returns the per-wall engine commands.
pub fn validate(
    c: &WallCommand,
    limits: &Limits,
) -> Result<Vec<(WallId, ForceCommand)>, Rejection> {
    use Reason::*;
    if c.wall.len() != c.force.len() || c.wall.len() != c.force_rate.len() {
        return Err(reject(
            Malformed,
            format!(
                "array lengths differ: wall {}, force {}, force_rate {}",
                c.wall.len(),
                c.force.len(),
                c.force_rate.len()
            ),
        ));
    }
    if c.wall.is_empty() {
        return Err(reject(Malformed, "names no wall".into()));
    }
    if !c.valid_from.is_finite() {
        return Err(reject(
            NotFinite,
            format!("valid_from = {} is not finite", c.valid_from),
        ));
    }
    if c.valid_from < limits.not_before {
        return Err(reject(
            Past,
            format!(
                "valid_from = {} is before the earliest accepted time {}",
                c.valid_from, limits.not_before
            ),
        ));
    }
    let mut out: Vec<(WallId, ForceCommand)> = Vec::with_capacity(c.wall.len());
    for k in 0..c.wall.len() {
        let name = &c.wall[k];
        let wall = WallId::from_name(name)
            .ok_or_else(|| reject(UnknownWall, format!("unknown wall {name:?}")))?;
        if out.iter().any(|(w, _)| *w == wall) {
            return Err(reject(Malformed, format!("wall {name:?} named twice")));
        }
        let (force, rate) = (c.force[k], c.force_rate[k]);
        if !force.is_finite() || !rate.is_finite() {
            return Err(reject(
                NotFinite,
                format!("{name}: force {force} / force_rate {rate} not finite"),
            ));
        }
        if force < 0.0 {
            return Err(reject(Negative, format!("{name}: negative force {force}")));
        }
        if force > limits.max_force {
            return Err(reject(
                AboveLimit,
                format!(
                    "{name}: force {force} beyond max_wall_force {}",
                    limits.max_force
                ),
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

/// Commands received, accepted and rejected per reason (for /diagnostics).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tally {
    pub received: u64,
    pub accepted: u64,
    pub rejected: [u64; Reason::ALL.len()],
    /// The last rejection, as logged.
    pub last_rejection: Option<String>,
}

impl Tally {
    pub fn count(&mut self, result: &Result<Vec<(WallId, ForceCommand)>, Rejection>, logged: &str) {
        self.received += 1;
        match result {
            Ok(_) => self.accepted += 1,
            Err(r) => {
                self.rejected[r.reason as usize] += 1;
                self.last_rejection = Some(logged.to_string());
            }
        }
    }

    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }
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

    const LIMITS: Limits = Limits {
        max_force: 10.0,
        not_before: 0.5,
    };

    #[test]
    fn rejects_bad_commands() {
        let ok = validate(&cmd(&["y_lo", "y_hi"], &[1.0, 1.0], &[0.1, 0.1]), &LIMITS).unwrap();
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
        let bad = |c: WallCommand| {
            let r = validate(&c, &LIMITS).unwrap_err();
            (r.reason, r.detail)
        };
        let is = |(reason, detail): (Reason, String), want: Reason, text: &str| {
            assert_eq!(reason, want, "{detail}");
            assert!(detail.contains(text), "{detail}");
        };
        use Reason::*;
        is(
            bad(cmd(&["y_lo"], &[f64::NAN], &[0.0])),
            NotFinite,
            "not finite",
        );
        is(
            bad(cmd(&["y_lo"], &[1.0], &[f64::INFINITY])),
            NotFinite,
            "not finite",
        );
        is(bad(cmd(&["y_lo"], &[-1.0], &[0.0])), Negative, "negative");
        // z_lo is a wall of the 3D box only.
        let z = validate(&cmd(&["z_lo"], &[1.0], &[0.0]), &LIMITS);
        assert_eq!(z.is_ok(), super::super::dem::math::DIM == 3, "{z:?}");
        is(
            bad(cmd(&["w_lo"], &[1.0], &[0.0])),
            UnknownWall,
            "unknown wall",
        );
        is(
            bad(cmd(&["y_lo"], &[1.0, 2.0], &[0.0])),
            Malformed,
            "lengths",
        );
        is(
            bad(cmd(&["y_lo", "y_lo"], &[1.0, 2.0], &[0.0, 0.0])),
            Malformed,
            "twice",
        );
        is(
            bad(cmd(&["y_lo"], &[11.0], &[0.0])),
            AboveLimit,
            "max_wall_force",
        );
        is(bad(cmd(&[], &[], &[])), Malformed, "no wall");
        let mut c = cmd(&["y_lo"], &[1.0], &[0.0]);
        c.valid_from = f64::NAN;
        is(bad(c.clone()), NotFinite, "valid_from");
        c.valid_from = 0.25;
        is(bad(c.clone()), Past, "earliest");
        c.valid_from = 0.5;
        assert!(
            validate(&c, &LIMITS).is_ok(),
            "valid_from == not_before is in time"
        );
    }

    #[test]
    fn tally_counts_per_reason() {
        let mut t = Tally::default();
        t.count(&validate(&cmd(&["y_lo"], &[1.0], &[0.0]), &LIMITS), "");
        t.count(&validate(&cmd(&["y_lo"], &[-1.0], &[0.0]), &LIMITS), "neg");
        t.count(&validate(&cmd(&["y_lo"], &[-2.0], &[0.0]), &LIMITS), "neg2");
        assert_eq!((t.received, t.accepted, t.rejected_total()), (3, 1, 2));
        assert_eq!(t.rejected[Reason::Negative as usize], 2);
        assert_eq!(t.last_rejection.as_deref(), Some("neg2"));
        for (i, r) in Reason::ALL.iter().enumerate() {
            assert_eq!(*r as usize, i, "ALL is in discriminant order");
        }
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

    mod fuzz {
        use super::*;
        use proptest::prelude::*;

        fn number() -> impl Strategy<Value = f64> {
            prop_oneof![
                any::<f64>(),
                -2.0..12.0f64,
                prop::sample::select(
                    &[
                        f64::NAN,
                        f64::INFINITY,
                        f64::NEG_INFINITY,
                        -0.0,
                        0.0,
                        10.0,
                        0.5,
                        f64::MAX,
                        f64::MIN_POSITIVE,
                    ][..]
                ),
            ]
        }

        fn command() -> impl Strategy<Value = WallCommand> {
            let name = prop_oneof![
                prop::sample::select(
                    &["x_lo", "x_hi", "y_lo", "y_hi", "z_lo", "z_hi", "", "Y_LO"][..]
                )
                .prop_map(String::from),
                any::<String>(),
            ];
            (
                number(),
                prop::collection::vec(name, 0..5),
                prop::collection::vec(number(), 0..5),
                prop::collection::vec(number(), 0..5),
                any::<u64>(),
            )
                .prop_map(|(valid_from, wall, force, force_rate, sequence)| {
                    WallCommand {
                        valid_from,
                        wall,
                        force,
                        force_rate,
                        sequence,
                        ..Default::default()
                    }
                })
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(256))]

            /// No panic; an accepted command satisfies every rule, a rejected
            /// one breaks the rule its reason names.
            #[test]
            fn validation_never_panics_and_keeps_its_rules(c in command()) {
                let mut tally = Tally::default();
                let result = validate(&c, &LIMITS);
                tally.count(&result, "x");
                prop_assert_eq!(tally.received, 1);
                match result {
                    Ok(v) => {
                        prop_assert_eq!(v.len(), c.wall.len());
                        prop_assert!(c.valid_from >= LIMITS.not_before);
                        for (k, (wall, fc)) in v.iter().enumerate() {
                            prop_assert_eq!(wall.name(), c.wall[k].as_str());
                            prop_assert!(fc.force.is_finite() && fc.rate.is_finite());
                            prop_assert!((0.0..=LIMITS.max_force).contains(&fc.force));
                            prop_assert!(v[..k].iter().all(|(w, _)| w != wall));
                        }
                        let mut s = Schedule::default();
                        s.push(v);
                        prop_assert_eq!(s.take_due(c.valid_from, 0.0).len(), c.wall.len());
                    }
                    Err(r) => {
                        let numbers = || c.force.iter().chain(&c.force_rate).chain([&c.valid_from]);
                        match r.reason {
                            Reason::NotFinite => prop_assert!(numbers().any(|x| !x.is_finite())),
                            Reason::Negative => prop_assert!(c.force.iter().any(|f| *f < 0.0)),
                            Reason::AboveLimit => {
                                prop_assert!(c.force.iter().any(|f| *f > LIMITS.max_force))
                            }
                            Reason::UnknownWall => {
                                prop_assert!(c.wall.iter().any(|w| WallId::from_name(w).is_none()))
                            }
                            Reason::Past => prop_assert!(c.valid_from < LIMITS.not_before),
                            Reason::Malformed => {}
                        }
                        prop_assert!(!r.detail.is_empty());
                    }
                }
            }
        }
    }
}
