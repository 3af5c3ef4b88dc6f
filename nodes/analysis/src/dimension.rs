//! Spatial dimension as a type parameter.
//!
//! Everything dimension dependent in model.md section 7 is collected here: the
//! number of generalized velocities per grain (3 in 2D: `(v_x, v_y, r w)`; 6 in
//! 3D: `(v, r w)`), the tangent basis of a contact, how a grain's spin enters
//! the tangential relative velocity [2.32-2.34], and the constraint counts of
//! the hyperstatic number [2.24-2.26]. The assembly, the solvers and the
//! reports are written once against [`Dimension`]; only [`TwoD`] is
//! implemented today, a `ThreeD` implementing the same trait slots in without
//! touching them.

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fmt::Debug;

/// Largest spatial dimension any implementation may have.
pub const MAX_DIM: usize = 3;
/// Largest number of generalized velocities of one grain (3D: 3 + 3).
pub const MAX_GRAIN_DOFS: usize = 6;
/// Largest number of tangent directions at a contact (3D: 2).
pub const MAX_TANGENTS: usize = MAX_DIM - 1;

/// Orthonormal tangent basis of a contact plane; only the first
/// `DIM - 1` vectors, and the first `DIM` components of each, are used.
pub type TangentBasis = [[f64; MAX_DIM]; MAX_TANGENTS];

/// A spatial dimension: vector types and the geometric rules of a contact.
pub trait Dimension: Copy + Clone + Debug + Default + PartialEq + Send + Sync + 'static {
    /// Spatial dimension d.
    const DIM: usize;
    /// Rotational degrees of freedom of a grain (1 in 2D, 3 in 3D).
    const ROTATIONS: usize;
    /// Generalized velocities per grain: translations plus `r w` components.
    const GRAIN_DOFS: usize = Self::DIM + Self::ROTATIONS;

    /// A position or velocity in the lab frame.
    type Vector: Copy + Debug + PartialEq + Serialize + DeserializeOwned + AsRef<[f64]>;
    /// An angular velocity or acceleration (a scalar in 2D).
    type Spin: Copy + Debug + PartialEq + Serialize + DeserializeOwned;
    /// A tangential contact force: in 2D the component `F_t` along the
    /// contact tangent `t` (see [`Dimension::tangent_basis`]).
    type Tangential: Copy + Debug + PartialEq + Serialize + DeserializeOwned;

    /// Components of a spin.
    fn spin_components(w: &Self::Spin) -> &[f64];

    /// Tangent basis of the contact with unit normal `n`. 2D: `t = (-n_y, n_x)`,
    /// `n` turned by +90 degrees.
    fn tangent_basis(n: &[f64]) -> TangentBasis;

    /// Coefficient of the `k`-th component of `r w` (of either grain) in the
    /// tangential relative velocity along `t`: `(e_k x n) . t` [2.32-2.34].
    /// 2D: `e_z x n = t`, so the coefficient is 1.
    fn spin_coupling(n: &[f64], t: &[f64]) -> [f64; MAX_DIM];

    /// Components of a tangential force in the tangent basis.
    fn tangential_components(f: &Self::Tangential, basis: &TangentBasis) -> [f64; MAX_TANGENTS];

    /// The rigid rotations about `centre` as generalized velocities of a grain
    /// at `x`: entry `[a][k]` is dof `k` of the grain for unit rotation rate
    /// about axis `a` (`ROTATIONS` of them).
    fn rigid_rotation(x: &[f64], centre: &[f64], radius: f64) -> [[f64; MAX_GRAIN_DOFS]; MAX_DIM];
}

/// Two dimensions: disks with generalized velocities `(v_x, v_y, r w)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TwoD;

impl Dimension for TwoD {
    const DIM: usize = 2;
    const ROTATIONS: usize = 1;
    type Vector = [f64; 2];
    type Spin = f64;
    type Tangential = f64;

    fn spin_components(w: &f64) -> &[f64] {
        std::slice::from_ref(w)
    }

    fn tangent_basis(n: &[f64]) -> TangentBasis {
        [[-n[1], n[0], 0.0], [0.0; MAX_DIM]]
    }

    fn spin_coupling(_n: &[f64], _t: &[f64]) -> [f64; MAX_DIM] {
        [1.0, 0.0, 0.0]
    }

    fn tangential_components(f: &f64, _basis: &TangentBasis) -> [f64; MAX_TANGENTS] {
        [*f, 0.0]
    }

    fn rigid_rotation(x: &[f64], centre: &[f64], radius: f64) -> [[f64; MAX_GRAIN_DOFS]; MAX_DIM] {
        // v = omega e_z x (x - centre), r w = omega r.
        let mut out = [[0.0; MAX_GRAIN_DOFS]; MAX_DIM];
        out[0][0] = -(x[1] - centre[1]);
        out[0][1] = x[0] - centre[0];
        out[0][2] = radius;
        out
    }
}
