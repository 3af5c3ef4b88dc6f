//! Continuity of the simulator's state stream. The simulator publishes one
//! Walls per control period during loading (copies re-sent while lockstep
//! waits share a step), so consecutive steps differ by `control_period / dt`
//! steps (RunDescription). An analyzer started late, or restarted, sees its
//! first state after t = 0; a lost stretch shows as a larger jump. Both are
//! reported (alert, log, summary.json `step_gaps`), never papered over.

use serde::Serialize;

/// States the analyzer never saw.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Gap {
    /// Last state seen before the gap; None when the first state seen came
    /// after t = 0 (started late or restarted).
    pub after_step: Option<u64>,
    /// First state seen after the gap, and its time.
    pub at_step: u64,
    pub at_time: f64,
    /// Control periods missed.
    pub missed_states: u64,
}

#[derive(Default)]
pub struct StepGaps {
    last: Option<u64>,
    pub gaps: Vec<Gap>,
}

impl StepGaps {
    /// The Walls state `step` at `time` (t >= 0); `control_period` and
    /// `steps_per_period` from the RunDescription. Returns the gap it
    /// reveals, if any; repeats and older steps reveal nothing.
    pub fn observe(
        &mut self,
        step: u64,
        time: f64,
        control_period: f64,
        steps_per_period: u64,
    ) -> Option<Gap> {
        let gap = match self.last {
            None if time > 0.5 * control_period => Some(Gap {
                after_step: None,
                at_step: step,
                at_time: time,
                missed_states: (time / control_period).round() as u64,
            }),
            Some(last) if step > last + steps_per_period => Some(Gap {
                after_step: Some(last),
                at_step: step,
                at_time: time,
                missed_states: (step - last) / steps_per_period.max(1) - 1,
            }),
            Some(last) if step <= last => return None,
            _ => None,
        };
        self.last = Some(step);
        self.gaps.extend(gap.clone());
        gap
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn late_start_jumps_and_repeats() {
        let mut g = StepGaps::default();
        // Joined at t = 2.5 with 0.1 per period, 100 steps each.
        let late = g.observe(10_000, 2.5, 0.1, 100).unwrap();
        assert_eq!((late.after_step, late.missed_states), (None, 25));
        assert_eq!(g.observe(10_100, 2.6, 0.1, 100), None);
        assert_eq!(g.observe(10_100, 2.6, 0.1, 100), None, "a re-sent state");
        let jump = g.observe(10_500, 3.0, 0.1, 100).unwrap();
        assert_eq!((jump.after_step, jump.missed_states), (Some(10_100), 3));
        assert_eq!(g.gaps.len(), 2);
        // From the start: no gap.
        let mut h = StepGaps::default();
        assert_eq!(h.observe(50, 0.0, 0.1, 100), None);
        assert_eq!(h.observe(150, 0.1, 0.1, 100), None);
    }
}
