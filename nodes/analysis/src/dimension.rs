//! Spatial dimension as a type parameter.
//!
//! Everything dimension dependent in model.md section 7 is collected here: the
//! number of generalized velocities per grain (3 in 2D: `(v_x, v_y, r w)`; 6 in
//! 3D: `(v, r w)`), the tangent basis of a contact, how a grain's spin enters
//! the tangential relative velocity [2.32-2.34], and the constraint counts of
//! the hyperstatic number [2.24-2.26]. The assembly, the solvers and the
//! reports are written once against [`Dimension`], implemented by [`TwoD`]
//! (disks) and [`ThreeD`] (spheres).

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

/// Three dimensions: spheres with generalized velocities `(v, r w)`, six per
/// grain, and two tangent directions per contact.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ThreeD;

fn cross(a: &[f64], b: &[f64]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

impl Dimension for ThreeD {
    const DIM: usize = 3;
    const ROTATIONS: usize = 3;
    type Vector = [f64; 3];
    type Spin = [f64; 3];
    /// The tangential force as a lab-frame vector in the contact plane.
    type Tangential = [f64; 3];

    fn spin_components(w: &[f64; 3]) -> &[f64] {
        w
    }

    /// `t1 = e x n / |e x n|` with `e` the lab axis least aligned with `n`
    /// (so `|e x n| >= sqrt(2/3)`), `t2 = n x t1`: right-handed `(n, t1, t2)`,
    /// a continuous function of `n` away from the switches between axes. Any
    /// orthonormal basis of the plane gives the same `k` up to a rotation of
    /// the tangential rows, hence the same `v.k.v`, `H` and kernel.
    fn tangent_basis(n: &[f64]) -> TangentBasis {
        let a = n.iter().map(|x| x.abs()).collect::<Vec<_>>();
        let axis = if a[0] <= a[1] && a[0] <= a[2] {
            0
        } else if a[1] <= a[2] {
            1
        } else {
            2
        };
        let mut e = [0.0; 3];
        e[axis] = 1.0;
        let t1 = cross(&e, n);
        let norm = t1.iter().map(|x| x * x).sum::<f64>().sqrt();
        let t1 = t1.map(|x| x / norm);
        let t2 = cross(n, &t1);
        [t1, t2]
    }

    /// The surface velocity of `i` at the contact point is `v_i + w_i x (r_i
    /// n)`, that of `j` is `v_j - w_j x (r_j n)`, so `r w` component `k` of
    /// either grain enters `V_t . t` with `(e_k x n) . t` [2.32-2.34].
    fn spin_coupling(n: &[f64], t: &[f64]) -> [f64; MAX_DIM] {
        let mut out = [0.0; MAX_DIM];
        for (k, o) in out.iter_mut().enumerate() {
            let mut e = [0.0; 3];
            e[k] = 1.0;
            *o = cross(&e, n).iter().zip(t).map(|(a, b)| a * b).sum();
        }
        out
    }

    fn tangential_components(f: &[f64; 3], basis: &TangentBasis) -> [f64; MAX_TANGENTS] {
        basis.map(|t| t.iter().zip(f).map(|(a, b)| a * b).sum())
    }

    fn rigid_rotation(x: &[f64], centre: &[f64], radius: f64) -> [[f64; MAX_GRAIN_DOFS]; MAX_DIM] {
        // About axis e_a: v = e_a x (x - centre), r w = r e_a.
        let rel = [x[0] - centre[0], x[1] - centre[1], x[2] - centre[2]];
        let mut out = [[0.0; MAX_GRAIN_DOFS]; MAX_DIM];
        for (a, row) in out.iter_mut().enumerate() {
            let mut e = [0.0; 3];
            e[a] = 1.0;
            row[..3].copy_from_slice(&cross(&e, &rel));
            row[3 + a] = radius;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    #[test]
    fn three_d_tangent_basis_is_orthonormal_and_right_handed() {
        for n in [
            [1.0, 0.0, 0.0],
            [0.0, 0.0, -1.0],
            [0.6, 0.0, 0.8],
            [1.0 / 3f64.sqrt(), -1.0 / 3f64.sqrt(), 1.0 / 3f64.sqrt()],
        ] {
            let [t1, t2] = ThreeD::tangent_basis(&n);
            for (a, b, want) in [
                (&t1, &t1, 1.0),
                (&t2, &t2, 1.0),
                (&t1, &t2, 0.0),
                (&t1, &n, 0.0),
                (&t2, &n, 0.0),
            ] {
                assert!((dot(a, b) - want).abs() < 1e-14, "n = {n:?}");
            }
            // (n, t1, t2) right-handed: n x t1 = t2.
            let c = cross(&n, &t1);
            assert!(c.iter().zip(&t2).all(|(a, b)| (a - b).abs() < 1e-14));
        }
    }

    #[test]
    fn three_d_spin_coupling_is_the_contact_point_velocity() {
        // w x (r n) . t for w = e_k equals r (e_k x n) . t.
        let n = [0.6, 0.0, 0.8];
        let basis = ThreeD::tangent_basis(&n);
        for t in &basis {
            let c = ThreeD::spin_coupling(&n, t);
            // (e_k x n) . t = e_k . (n x t).
            let nxt = cross(&n, t);
            for k in 0..3 {
                assert!((c[k] - nxt[k]).abs() < 1e-14);
            }
        }
    }
}
