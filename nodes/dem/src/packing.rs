//! A packing on disk (JSON): grains, walls and parameters, enough to start
//! this engine or another code (LAMMPS) from the same state. Arrays are
//! flattened row-major. Tangential springs are not stored: a packing is
//! taken at the moment friction is switched on, when they are all zero.

use crate::contact_law::LinearSpringDashpot;
use crate::grains::GrainSet;
use crate::math::{ang_components, ang_from_slice, Vector, DIM, N_WALLS, ROT_DIM};
use crate::simulation::Simulation;
use crate::walls::WallSet;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackingParams {
    pub kn: f64,
    pub kt: f64,
    pub gamma_n: f64,
    pub gamma_t: f64,
    pub mu: f64,
    pub mu_wall: f64,
    pub density: f64,
    pub dt: f64,
    pub m_wall: f64,
    pub f0: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackingWalls {
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackingGrains {
    pub radius: Vec<f64>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub angular_velocity: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackingFile {
    pub dim: usize,
    pub time: f64,
    pub params: PackingParams,
    pub walls: PackingWalls,
    pub grains: PackingGrains,
}

/// A packing file that does not describe a valid state.
#[derive(Debug, thiserror::Error)]
pub enum PackingError {
    #[error("packing is {found}D, this engine is {DIM}D")]
    Dimension { found: usize },
    #[error("packing field `{0}` has the wrong length")]
    Length(&'static str),
    #[error("packing: {0}")]
    Json(#[from] serde_json::Error),
    #[error("packing: {0}")]
    Io(#[from] std::io::Error),
}

impl PackingFile {
    /// The state of `sim` with friction `mu` and force `f0`.
    pub fn of(sim: &Simulation, mu: f64, f0: f64, density: f64) -> Self {
        let g = &sim.grains;
        PackingFile {
            dim: DIM,
            time: sim.time(),
            params: PackingParams {
                kn: sim.law.kn,
                kt: sim.law.kt,
                gamma_n: sim.law.gamma_n,
                gamma_t: sim.law.gamma_t,
                mu,
                mu_wall: 0.0,
                density,
                dt: sim.dt,
                m_wall: sim.walls.mass,
                f0,
            },
            walls: PackingWalls {
                position: sim.walls.position.to_vec(),
                velocity: sim.walls.velocity.to_vec(),
            },
            grains: PackingGrains {
                radius: g.radius.clone(),
                position: g.position.iter().flat_map(|x| x.iter().copied()).collect(),
                velocity: g.velocity.iter().flat_map(|x| x.iter().copied()).collect(),
                angular_velocity: g
                    .angular_velocity
                    .iter()
                    .flat_map(|w| ang_components(w).to_vec())
                    .collect(),
            },
        }
    }

    pub fn read(path: &std::path::Path) -> Result<Self, PackingError> {
        let p: PackingFile =
            serde_json::from_reader(std::io::BufReader::new(std::fs::File::open(path)?))?;
        p.check()?;
        Ok(p)
    }

    pub fn write(&self, path: &std::path::Path) -> Result<(), PackingError> {
        serde_json::to_writer(std::io::BufWriter::new(std::fs::File::create(path)?), self)?;
        Ok(())
    }

    fn check(&self) -> Result<(), PackingError> {
        if self.dim != DIM {
            return Err(PackingError::Dimension { found: self.dim });
        }
        let n = self.grains.radius.len();
        let checks = [
            ("grains.position", self.grains.position.len() == n * DIM),
            ("grains.velocity", self.grains.velocity.len() == n * DIM),
            (
                "grains.angular_velocity",
                self.grains.angular_velocity.len() == n * ROT_DIM,
            ),
            ("walls.position", self.walls.position.len() == N_WALLS),
            ("walls.velocity", self.walls.velocity.len() == N_WALLS),
        ];
        match checks.iter().find(|(_, ok)| !ok) {
            Some((name, _)) => Err(PackingError::Length(name)),
            None => Ok(()),
        }
    }

    /// The contact law stored in the file.
    pub fn law(&self) -> LinearSpringDashpot {
        let p = &self.params;
        LinearSpringDashpot {
            kn: p.kn,
            kt: p.kt,
            gamma_n: p.gamma_n,
            gamma_t: p.gamma_t,
        }
    }

    /// Grains and walls of the file (walls commanded with f0).
    pub fn sets(&self) -> (GrainSet, WallSet) {
        let g = &self.grains;
        let position = g
            .position
            .chunks(DIM)
            .map(Vector::from_column_slice)
            .collect();
        let mut grains = GrainSet::new(g.radius.clone(), position, self.params.density);
        grains.velocity = g
            .velocity
            .chunks(DIM)
            .map(Vector::from_column_slice)
            .collect();
        grains.angular_velocity = g
            .angular_velocity
            .chunks(ROT_DIM)
            .map(ang_from_slice)
            .collect();
        let mut walls = WallSet::unit_box(self.params.m_wall, self.params.f0);
        walls.position.copy_from_slice(&self.walls.position);
        walls.velocity.copy_from_slice(&self.walls.velocity);
        (grains, walls)
    }

    /// A simulation starting from this packing.
    pub fn simulation(&self, skin_factor: f64, threads: usize) -> Simulation {
        let (grains, walls) = self.sets();
        let skin = skin_factor * grains.r_max();
        Simulation::new(
            grains,
            walls,
            self.law(),
            self.params.mu,
            self.params.dt,
            skin,
            self.time,
            threads,
        )
    }
}
