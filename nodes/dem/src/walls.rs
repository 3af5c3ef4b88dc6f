//! The rigid box: 2 D light, frictionless walls, each moving along its
//! normal under its commanded force and the grains' contact forces
//! (model.md sec. 3).

use crate::math::{DIM, N_WALLS};
use serde::{Deserialize, Serialize};
use std::fmt;

/// One wall of the box: wall `2a` is the low side of axis `a`, `2a + 1` the
/// high side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct WallId(pub usize);

impl WallId {
    /// All walls in index order.
    pub fn all() -> impl Iterator<Item = WallId> {
        (0..N_WALLS).map(WallId)
    }

    pub fn axis(self) -> usize {
        self.0 / 2
    }

    pub fn is_high(self) -> bool {
        self.0 % 2 == 1
    }

    /// Component of the inward normal along the wall's axis (+1 or -1).
    pub fn inward(self) -> f64 {
        if self.is_high() {
            -1.0
        } else {
            1.0
        }
    }

    /// Name used in commands and messages: "x_lo", "x_hi", "y_lo", ...
    pub fn name(self) -> &'static str {
        ["x_lo", "x_hi", "y_lo", "y_hi", "z_lo", "z_hi"][self.0]
    }

    /// The wall with this name, if any in this dimension.
    pub fn from_name(name: &str) -> Option<WallId> {
        WallId::all().find(|w| w.name() == name)
    }

    /// The walls that are loaded: the pair along y (2D) or z (3D).
    pub fn is_loading_axis(self) -> bool {
        self.axis() == DIM - 1
    }
}

impl fmt::Display for WallId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A force command for one wall: the inward force is `force + rate (t -
/// valid_from)` from `valid_from` until the next command.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ForceCommand {
    pub valid_from: f64,
    pub force: f64,
    pub rate: f64,
}

impl ForceCommand {
    pub fn constant(force: f64) -> Self {
        ForceCommand {
            valid_from: f64::NEG_INFINITY,
            force,
            rate: 0.0,
        }
    }

    /// The commanded force at time `t`.
    #[inline]
    pub fn force_at(&self, t: f64) -> f64 {
        if self.rate == 0.0 {
            self.force
        } else {
            self.force + self.rate * (t - self.valid_from)
        }
    }
}

/// The walls' state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WallSet {
    /// Coordinate of each wall plane along its axis.
    pub position: [f64; N_WALLS],
    /// Velocity of each wall along its axis.
    pub velocity: [f64; N_WALLS],
    /// Mass of each wall.
    pub mass: f64,
    /// A fixed wall does not move (used for tests and cross-checks).
    pub fixed: [bool; N_WALLS],
    /// The command in force for each wall.
    pub command: [ForceCommand; N_WALLS],
    /// Outward force of the grains on each wall at the last evaluation
    /// (under membranes, less the inward pull of the membranes' fixed ends).
    pub contact_force: [f64; N_WALLS],
}

impl WallSet {
    /// The unit box [0, 1]^D at rest, every wall pushed inward with `f0`.
    pub fn unit_box(mass: f64, f0: f64) -> Self {
        let mut position = [0.0; N_WALLS];
        for w in WallId::all() {
            position[w.0] = if w.is_high() { 1.0 } else { 0.0 };
        }
        WallSet {
            position,
            velocity: [0.0; N_WALLS],
            mass,
            fixed: [false; N_WALLS],
            command: [ForceCommand::constant(f0); N_WALLS],
            contact_force: [0.0; N_WALLS],
        }
    }

    /// Box length along `axis`.
    pub fn length(&self, axis: usize) -> f64 {
        self.position[2 * axis + 1] - self.position[2 * axis]
    }

    /// Box volume (area in 2D).
    pub fn volume(&self) -> f64 {
        (0..DIM).map(|a| self.length(a)).product()
    }

    /// Commanded inward force on each wall at time `t`.
    pub fn applied_force(&self, t: f64) -> [f64; N_WALLS] {
        std::array::from_fn(|k| self.command[k].force_at(t))
    }

    /// Acceleration of wall `k` along its axis at time `t`.
    #[inline]
    pub fn acceleration(&self, k: usize, t: f64) -> f64 {
        if self.fixed[k] {
            return 0.0;
        }
        let net_inward = self.command[k].force_at(t) - self.contact_force[k];
        WallId(k).inward() * net_inward / self.mass
    }
}
