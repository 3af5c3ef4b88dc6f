//! The full state of a running simulation, saved to a file and resumed bit
//! for bit: grains with their forces, walls with their commands, the pair
//! list with every tangential spring and contact status, the neighbour-list
//! reference positions, the clock and the transition counts. Unlike a
//! packing ([`crate::packing`], the state at t = 0 when all springs are zero),
//! a state can be taken at any step. Only tables derived from these (wall
//! candidates, gather slots) are rebuilt on loading, and they change no
//! result.
//!
//! Files are postcard (compact binary, every f64 bit kept, infinities too)
//! behind a header naming the format, the dimension and the law.

use crate::contact_law::ContactLaw;
use crate::contacts::{ContactSet, Transitions};
use crate::grains::GrainSet;
use crate::math::DIM;
use crate::membrane::Boundary;
use crate::simulation::{GrainDamping, Simulation};
use crate::walls::WallSet;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// First field of every state file.
pub const FORMAT: &str = "granular-dem state 2";

/// Everything a run needs to go on as if never stopped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulationState<L> {
    pub format: String,
    pub dim: usize,
    pub grains: GrainSet,
    pub walls: WallSet,
    pub contacts: ContactSet,
    pub law: L,
    pub mu: f64,
    pub damping: GrainDamping,
    pub dt: f64,
    pub transitions: Transitions,
    pub step: u64,
    pub origin_step: u64,
    pub origin_time: f64,
    pub origin_box: Vec<f64>,
    pub wall_touch: Vec<u8>,
    /// The side boundary, and under membranes the chains (left, right) and
    /// the rebuild they were found at ([`crate::membrane::Membrane`]).
    pub boundary: Boundary,
    pub membrane_chains: [Vec<u32>; 2],
    pub membrane_found_at: Option<u64>,
}

/// The leading fields of [`SimulationState`].
#[derive(Deserialize)]
struct Header {
    format: String,
    dim: usize,
}

/// A state file that cannot be written or read back.
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    #[error("state file: {0}")]
    Io(#[from] std::io::Error),
    #[error("state file: not a state of this engine ({0})")]
    Decode(#[from] postcard::Error),
    #[error("state file is `{found}`, this engine reads `{FORMAT}`")]
    Format { found: String },
    #[error("state file is {found}D, this engine is {DIM}D")]
    Dimension { found: usize },
    #[error("state file: {0} has the wrong length")]
    Length(&'static str),
    #[error("state file: {0}")]
    Boundary(crate::params::ParamError),
}

impl<L: ContactLaw + Serialize + DeserializeOwned> Simulation<L> {
    /// The state now (between steps).
    pub fn state(&self) -> SimulationState<L> {
        SimulationState {
            format: FORMAT.into(),
            dim: DIM,
            grains: self.grains.clone(),
            walls: self.walls.clone(),
            contacts: self.contacts.clone(),
            law: self.law.clone(),
            mu: self.mu,
            damping: self.damping,
            dt: self.dt,
            transitions: self.transitions,
            step: self.step,
            origin_step: self.origin_step,
            origin_time: self.origin_time,
            origin_box: self.origin_box.to_vec(),
            wall_touch: self.wall_touch.clone(),
            boundary: self.boundary,
            membrane_chains: self
                .membrane
                .as_ref()
                .map(|m| m.chains.clone())
                .unwrap_or_default(),
            membrane_found_at: self.membrane.as_ref().and_then(|m| m.found_at),
        }
    }

    /// The simulation of a saved state, on `threads` threads (results do
    /// not depend on it).
    pub fn from_state(s: SimulationState<L>, threads: usize) -> Result<Self, StateError> {
        if s.format != FORMAT {
            return Err(StateError::Format { found: s.format });
        }
        if s.dim != DIM {
            return Err(StateError::Dimension { found: s.dim });
        }
        let n = s.grains.radius.len();
        let c = &s.contacts;
        let lengths = [
            (
                "grains",
                s.grains.position.len() == n && s.grains.velocity.len() == n,
            ),
            (
                "contacts",
                c.spring.len() == c.pairs.len() && c.status.len() == c.pairs.len(),
            ),
            (
                "contacts.reference_position",
                c.reference_position.len() == n,
            ),
            ("wall_touch", s.wall_touch.len() == n),
            ("origin_box", s.origin_box.len() == DIM),
            (
                "membrane_chains",
                s.membrane_chains
                    .iter()
                    .flatten()
                    .all(|&i| (i as usize) < n),
            ),
        ];
        if let Some((what, _)) = lengths.iter().find(|(_, ok)| !ok) {
            return Err(StateError::Length(what));
        }
        let mut sim = Simulation::with_sets(
            s.grains,
            s.walls,
            s.contacts,
            s.law,
            s.mu,
            s.dt,
            s.origin_time,
            threads,
        );
        sim.damping = s.damping;
        sim.transitions = s.transitions;
        sim.step = s.step;
        sim.origin_step = s.origin_step;
        sim.origin_box.copy_from_slice(&s.origin_box);
        sim.wall_touch = s.wall_touch;
        s.boundary.validate().map_err(StateError::Boundary)?;
        // The state's forces stand; the chains and their forces come out
        // as they were (for observers; the next step evaluates them anew).
        sim.restore_boundary(s.boundary, s.membrane_chains, s.membrane_found_at);
        Ok(sim)
    }

    /// Writes the state to `path` (atomically: a temporary file, renamed).
    pub fn save_state(&self, path: &Path) -> Result<(), StateError> {
        let bytes = postcard::to_stdvec(&self.state())?;
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, bytes)?;
        std::fs::rename(tmp, path)?;
        Ok(())
    }

    /// Reads a state written by [`Self::save_state`].
    pub fn load_state(path: &Path, threads: usize) -> Result<Self, StateError> {
        Self::from_state(SimulationState::read(path)?, threads)
    }
}

impl<L: DeserializeOwned> SimulationState<L> {
    /// Reads a state file written by [`Simulation::save_state`].
    pub fn read(path: &Path) -> Result<Self, StateError> {
        let bytes = std::fs::read(path)?;
        // The header first: a file of another format or dimension is named
        // as such rather than failing to decode.
        let (header, _): (Header, _) = postcard::take_from_bytes(&bytes)?;
        if header.format != FORMAT {
            return Err(StateError::Format {
                found: header.format,
            });
        }
        if header.dim != DIM {
            return Err(StateError::Dimension { found: header.dim });
        }
        Ok(postcard::from_bytes(&bytes)?)
    }
}
