//! The set of grains: per-grain data in flat arrays (structure of arrays),
//! apart from the pipeline stages that act on it.

use crate::math::{ang_zero, grain_volume, AngVector, Vector, INERTIA_FACTOR};

/// Disks (2D) or spheres (3D) of one density.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GrainSet {
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub inv_mass: Vec<f64>,
    pub inv_inertia: Vec<f64>,
    pub position: Vec<Vector>,
    pub velocity: Vec<Vector>,
    pub angular_velocity: Vec<AngVector>,
    /// Total force at the last force evaluation.
    pub force: Vec<Vector>,
    /// Total torque at the last force evaluation.
    pub torque: Vec<AngVector>,
}

impl GrainSet {
    /// Grains at rest with the given radii and positions, density `density`.
    pub fn new(radius: Vec<f64>, position: Vec<Vector>, density: f64) -> Self {
        assert_eq!(radius.len(), position.len());
        let n = radius.len();
        let mass: Vec<f64> = radius.iter().map(|&r| density * grain_volume(r)).collect();
        let inv_mass = mass.iter().map(|m| 1.0 / m).collect();
        let inv_inertia = mass
            .iter()
            .zip(&radius)
            .map(|(m, r)| 1.0 / (INERTIA_FACTOR * m * r * r))
            .collect();
        GrainSet {
            radius,
            mass,
            inv_mass,
            inv_inertia,
            position,
            velocity: vec![Vector::zeros(); n],
            angular_velocity: vec![ang_zero(); n],
            force: vec![Vector::zeros(); n],
            torque: vec![ang_zero(); n],
        }
    }

    pub fn len(&self) -> usize {
        self.radius.len()
    }

    pub fn is_empty(&self) -> bool {
        self.radius.is_empty()
    }

    /// Moment of inertia of grain `i`.
    pub fn inertia(&self, i: usize) -> f64 {
        1.0 / self.inv_inertia[i]
    }

    pub fn r_min(&self) -> f64 {
        self.radius.iter().cloned().fold(f64::INFINITY, f64::min)
    }

    pub fn r_max(&self) -> f64 {
        self.radius.iter().cloned().fold(0.0, f64::max)
    }

    pub fn m_min(&self) -> f64 {
        self.mass.iter().cloned().fold(f64::INFINITY, f64::min)
    }

    pub fn m_mean(&self) -> f64 {
        self.mass.iter().sum::<f64>() / self.len() as f64
    }

    /// Total grain volume (area in 2D).
    pub fn volume(&self) -> f64 {
        self.radius.iter().map(|&r| grain_volume(r)).sum()
    }
}
