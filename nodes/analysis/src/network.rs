//! One snapshot of the contact network: the plain input data of the analysis.
//!
//! The library does not depend on the simulator; whoever has a snapshot fills
//! these types. Sign conventions (model.md section 7, [2.32-2.34]):
//!
//! * A contact joins grain `i` to a partner (grain `j` or a wall). Its unit
//!   normal `n` points **from `i` towards the partner**; in 2D the tangent is
//!   `t = (-n_y, n_x)`, in 3D the plane has the basis of
//!   [`Dimension::tangent_basis`].
//! * `V_n = (v_i - v_j) . n` is the rate of approach (positive when the
//!   contact is compressed) and `V_t = (v_i - v_j) . t + r_i w_i + r_j w_j` the
//!   slip of `i`'s surface relative to `j`'s along `t`; in 3D, per tangent
//!   `t`, `V_t = (v_i - v_j) . t + (r_i w_i + r_j w_j) x n . t`.
//! * `F_n >= 0` is the normal force that `i` exerts on the partner along `n`,
//!   `F_t` the tangential force `i` exerts on `j` along `t` (the tangential
//!   spring's tension). With these signs `dF_n = kn V_n`, `dF_t = kt V_t`, as
//!   in model.md. A sliding contact has `F_t = s mu F_n`; `s = sign(F_t)`
//!   (3D: the unit vector along `F_t`, and `dF_t = s mu kn V_n`).
//! * A wall moves only along its normal axis. Its degree of freedom is its
//!   velocity along its **inward** normal (positive = pushing into the box),
//!   and its external force (rate) is the inward push, so that loading both
//!   walls of a pair gives equal positive entries of `df_ext/dt`.
//! * A [`Membrane`] (model.md section 3) is a string of constant tension
//!   `T = k_mem` (energy `k_mem L`) from a point fixed on one wall through
//!   the centres of its grains to a point on another wall. The force that
//!   grain `b` exerts on the segment from `a` to `b` is `T n` (`n` the unit
//!   vector from `a` to `b`), and its rate is `(T / l) (I - n n^T) (v_b - v_a)`.

use crate::dimension::{Dimension, ThreeD, TwoD, MAX_DIM};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fmt;

/// A grain (disk in 2D).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Grain<D: Dimension> {
    pub position: D::Vector,
    pub velocity: D::Vector,
    pub angular_velocity: D::Spin,
    pub radius: f64,
    pub mass: f64,
    /// Moment of inertia (uniform disk: `m r^2 / 2`; sphere: `2 m r^2 / 5`).
    pub inertia: f64,
}

/// A movable, frictionless wall moving only along its normal axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// Index of the coordinate axis the wall is normal to (0 = x, 1 = y, ...).
    pub axis: usize,
    /// +1 if the inward normal is `+e_axis` (left, bottom wall), -1 otherwise.
    pub inward_sign: f64,
    /// Wall coordinate along `axis`.
    pub position: f64,
    /// Velocity along the inward normal.
    pub velocity: f64,
    pub mass: f64,
    /// Rate of the external (inward) force on the wall, `df_ext/dt`.
    pub external_force_rate: f64,
}

/// A point fixed on a wall (a membrane's end), moving with it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Anchor<D: Dimension> {
    /// Index into [`ContactNetwork::walls`].
    pub wall: usize,
    pub position: D::Vector,
}

/// A membrane's taut part (model.md section 3, 2D): from `start` through
/// the centres of `grains`, in order, to `end`, under tension `tension`
/// (`k_mem`); each listed grain receives `k_mem (n_{i+1} - n_i)`. List only
/// the grains the membrane touches (its convex part), as the simulator's
/// membranes do.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Membrane<D: Dimension> {
    pub start: Anchor<D>,
    /// Indices into [`ContactNetwork::grains`].
    pub grains: Vec<usize>,
    pub end: Anchor<D>,
    pub tension: f64,
}

impl<D: Dimension> Membrane<D> {
    /// The points it runs through: its start, the centres of its grains
    /// (indices into `grains`), its end.
    pub fn points(&self, grains: &[Grain<D>]) -> Vec<D::Vector> {
        std::iter::once(self.start.position)
            .chain(self.grains.iter().map(|&g| grains[g].position))
            .chain(std::iter::once(self.end.position))
            .collect()
    }

    /// The force on each of its grains, `tension (n_{i+1} - n_i)` with
    /// `n_i` the unit vector from point `i - 1` to point `i`, in the order
    /// of `self.grains` (`D::DIM` components used).
    pub fn grain_forces(&self, grains: &[Grain<D>]) -> Vec<[f64; MAX_DIM]> {
        let points = self.points(grains);
        let unit = |a: &D::Vector, b: &D::Vector| {
            let (a, b) = (a.as_ref(), b.as_ref());
            let mut v = [0.0; MAX_DIM];
            for k in 0..D::DIM {
                v[k] = b[k] - a[k];
            }
            let l = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            v.map(|x| x / l)
        };
        points
            .windows(3)
            .map(|p| {
                let (n_in, n_out) = (unit(&p[0], &p[1]), unit(&p[1], &p[2]));
                std::array::from_fn(|k| self.tension * (n_out[k] - n_in[k]))
            })
            .collect()
    }
}

/// The other side of a contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Partner {
    /// Index into [`ContactNetwork::grains`].
    Grain(usize),
    /// Index into [`ContactNetwork::walls`].
    Wall(usize),
}

/// Status of a closed contact (model.md section 2; open contacts are not listed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ContactStatus {
    /// Non-sliding (**C**): `|F_t| < mu F_n`.
    Closed,
    /// Sliding (**S**): `F_t = s mu F_n` with `s = sign(F_t)`.
    Sliding,
    /// Contact with a frictionless wall: normal part only.
    Wall,
}

/// A contact between grain `i` and a partner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Contact<D: Dimension> {
    pub i: usize,
    pub partner: Partner,
    /// Unit normal from `i` towards the partner.
    pub normal: D::Vector,
    pub status: ContactStatus,
    /// `F_n >= 0`.
    pub normal_force: f64,
    /// `F_t` (2D: along `t = (-n_y, n_x)`; 3D: a lab-frame vector in the
    /// contact plane); ignored at wall contacts.
    pub tangential_force: D::Tangential,
    pub kn: f64,
    pub kt: f64,
    pub mu: f64,
}

/// Accelerations of every grain and wall, for the force-imbalance term of
/// the energy balance [2.66].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Accelerations<D: Dimension> {
    /// `(dv/dt, dw/dt)` per grain.
    pub grains: Vec<(D::Vector, D::Spin)>,
    /// Inward acceleration per wall.
    pub walls: Vec<f64>,
}

/// One snapshot of the contact network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct ContactNetwork<D: Dimension> {
    pub time: f64,
    pub grains: Vec<Grain<D>>,
    pub walls: Vec<Wall>,
    pub contacts: Vec<Contact<D>>,
    /// Membranes in place of side walls (none in a rigid box).
    #[serde(default)]
    pub membranes: Vec<Membrane<D>>,
    pub accelerations: Option<Accelerations<D>>,
}

/// The 2D network.
pub type ContactNetwork2 = ContactNetwork<TwoD>;

/// The 3D network.
pub type ContactNetwork3 = ContactNetwork<ThreeD>;

/// Why a snapshot cannot be analysed.
#[derive(Clone, Debug, PartialEq)]
pub enum NetworkError {
    GrainIndex {
        contact: usize,
    },
    WallIndex {
        contact: usize,
    },
    WallAxis {
        wall: usize,
    },
    SelfContact {
        contact: usize,
    },
    StatusMismatch {
        contact: usize,
    },
    NotUnitNormal {
        contact: usize,
    },
    AccelerationLength,
    /// A membrane with an index out of range, a segment of zero length or a
    /// tension that is negative or not finite.
    Membrane {
        membrane: usize,
    },
}

impl fmt::Display for NetworkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::GrainIndex { contact } => {
                write!(f, "contact {contact}: grain index out of range")
            }
            Self::WallIndex { contact } => write!(f, "contact {contact}: wall index out of range"),
            Self::WallAxis { wall } => {
                write!(f, "wall {wall}: axis out of range or inward_sign not +-1")
            }
            Self::SelfContact { contact } => write!(f, "contact {contact}: grain touches itself"),
            Self::StatusMismatch { contact } => {
                write!(
                    f,
                    "contact {contact}: status Wall must go with a wall partner and only with one"
                )
            }
            Self::NotUnitNormal { contact } => {
                write!(f, "contact {contact}: normal is not a unit vector")
            }
            Self::AccelerationLength => {
                write!(f, "accelerations do not match the grains and walls")
            }
            Self::Membrane { membrane } => write!(
                f,
                "membrane {membrane}: index out of range, zero-length segment or bad tension"
            ),
        }
    }
}

impl std::error::Error for NetworkError {}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

impl<D: Dimension> ContactNetwork<D> {
    /// Checks indices, unit normals, wall axes and that `ContactStatus::Wall`
    /// is used exactly for wall partners.
    pub fn validate(&self) -> Result<(), NetworkError> {
        for (w, wall) in self.walls.iter().enumerate() {
            if wall.axis >= D::DIM || wall.inward_sign.abs() != 1.0 {
                return Err(NetworkError::WallAxis { wall: w });
            }
        }
        for (c, contact) in self.contacts.iter().enumerate() {
            if contact.i >= self.grains.len() {
                return Err(NetworkError::GrainIndex { contact: c });
            }
            match contact.partner {
                Partner::Grain(j) if j >= self.grains.len() => {
                    return Err(NetworkError::GrainIndex { contact: c })
                }
                Partner::Grain(j) if j == contact.i => {
                    return Err(NetworkError::SelfContact { contact: c })
                }
                Partner::Wall(w) if w >= self.walls.len() => {
                    return Err(NetworkError::WallIndex { contact: c })
                }
                _ => {}
            }
            let wall_partner = matches!(contact.partner, Partner::Wall(_));
            if wall_partner != (contact.status == ContactStatus::Wall) {
                return Err(NetworkError::StatusMismatch { contact: c });
            }
            if (norm(contact.normal.as_ref()) - 1.0).abs() > 1e-6 {
                return Err(NetworkError::NotUnitNormal { contact: c });
            }
        }
        for (m, membrane) in self.membranes.iter().enumerate() {
            let bad = NetworkError::Membrane { membrane: m };
            if !(membrane.tension.is_finite() && membrane.tension >= 0.0)
                || membrane.start.wall >= self.walls.len()
                || membrane.end.wall >= self.walls.len()
                || membrane.grains.iter().any(|&g| g >= self.grains.len())
            {
                return Err(bad);
            }
            let points = self.membrane_points(membrane);
            if points.windows(2).any(|p| p[0] == p[1]) {
                return Err(bad);
            }
        }
        if let Some(acc) = &self.accelerations {
            if acc.grains.len() != self.grains.len() || acc.walls.len() != self.walls.len() {
                return Err(NetworkError::AccelerationLength);
            }
        }
        Ok(())
    }

    /// The points a membrane runs through: its start, its grains' centres,
    /// its end.
    pub fn membrane_points(&self, membrane: &Membrane<D>) -> Vec<D::Vector> {
        membrane.points(&self.grains)
    }

    /// Kinetic energy of the grains (translation + rotation) and the walls.
    pub fn kinetic_energy(&self) -> f64 {
        let grains: f64 = self
            .grains
            .iter()
            .map(|g| {
                let v2: f64 = g.velocity.as_ref().iter().map(|x| x * x).sum();
                let w2: f64 = D::spin_components(&g.angular_velocity)
                    .iter()
                    .map(|x| x * x)
                    .sum();
                0.5 * g.mass * v2 + 0.5 * g.inertia * w2
            })
            .sum();
        let walls: f64 = self
            .walls
            .iter()
            .map(|w| 0.5 * w.mass * w.velocity * w.velocity)
            .sum();
        grains + walls
    }
}

/// Number of contacts whose status differs between two snapshots of the same
/// grains, counting contacts that open or close (a contact is identified by
/// its unordered pair of grains, or grain and wall).
pub fn contact_status_changes<D: Dimension>(
    before: &ContactNetwork<D>,
    after: &ContactNetwork<D>,
) -> usize {
    fn key<D: Dimension>(c: &Contact<D>) -> (usize, Partner) {
        match c.partner {
            Partner::Grain(j) if j < c.i => (j, Partner::Grain(c.i)),
            p => (c.i, p),
        }
    }
    let old: HashMap<_, _> = before.contacts.iter().map(|c| (key(c), c.status)).collect();
    let new: HashMap<_, _> = after.contacts.iter().map(|c| (key(c), c.status)).collect();
    let changed_or_opened = old.iter().filter(|(k, s)| new.get(*k) != Some(*s)).count();
    let formed = new.keys().filter(|k| !old.contains_key(*k)).count();
    changed_or_opened + formed
}
