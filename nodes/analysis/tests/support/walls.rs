//! A wall for hand-built networks (shared by the 2D and 3D tests).

use granular_analysis::Wall;

/// A wall of mass 0.01 at rest along `axis`, pushing towards `inward_sign`.
pub fn wall(axis: usize, inward_sign: f64, position: f64) -> Wall {
    Wall {
        axis,
        inward_sign,
        position,
        velocity: 0.0,
        mass: 0.01,
        external_force_rate: 0.0,
    }
}
