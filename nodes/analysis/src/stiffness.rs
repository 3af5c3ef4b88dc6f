//! Assembly of the stiffness matrix `k = c K S c^T` [2.36], dense or sparse.

use crate::dimension::Dimension;
use crate::system::StiffnessSystem;
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Accum, MatMut, MatRef, Par};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Storage of `k`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Representation {
    Dense,
    Sparse,
}

/// The stiffness matrix `k`: `k v = df/dt`, the rate of the force that the
/// dofs exert on the contacts (in quasi-static equilibrium, `df_ext/dt`),
/// for dof velocities `v` in the active layout. Not symmetric when contacts
/// slide.
#[derive(Clone, Debug)]
pub enum StiffnessMatrix {
    /// For small systems: nalgebra, column-major.
    Dense(DMatrix<f64>),
    /// Compressed sparse columns (faer).
    Sparse(SparseColMat<usize, f64>),
}

impl StiffnessMatrix {
    pub fn dofs(&self) -> usize {
        match self {
            Self::Dense(m) => m.nrows(),
            Self::Sparse(m) => m.nrows(),
        }
    }

    pub fn representation(&self) -> Representation {
        match self {
            Self::Dense(_) => Representation::Dense,
            Self::Sparse(_) => Representation::Sparse,
        }
    }

    /// `k v`.
    pub fn apply(&self, v: &[f64]) -> Vec<f64> {
        let n = self.dofs();
        assert_eq!(v.len(), n, "velocity vector has the wrong length");
        let mut out = vec![0.0; n];
        let rhs = MatRef::from_column_major_slice(v, n, 1);
        let dst = MatMut::from_column_major_slice_mut(&mut out, n, 1);
        match self {
            Self::Dense(m) => {
                let lhs = MatRef::from_column_major_slice(m.as_slice(), n, n);
                faer::linalg::matmul::matmul(dst, Accum::Replace, lhs, rhs, 1.0, Par::Seq);
            }
            Self::Sparse(m) => {
                sparse_dense_matmul(dst, Accum::Replace, m.as_ref(), rhs, 1.0, Par::Seq)
            }
        }
        out
    }

    /// `v.k.v`.
    pub fn quadratic_form(&self, v: &[f64]) -> f64 {
        dot(v, &self.apply(v))
    }
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl<D: Dimension> StiffnessSystem<'_, D> {
    /// Dense `k` if it has at most `dense_max_dofs` rows, sparse otherwise.
    pub fn assemble(&self, dense_max_dofs: usize) -> StiffnessMatrix {
        if self.dofs() <= dense_max_dofs {
            StiffnessMatrix::Dense(self.assemble_dense())
        } else {
            StiffnessMatrix::Sparse(self.assemble_sparse())
        }
    }

    /// Dense `k`: each contact adds `c_a (K S)_a c_a^T`.
    pub fn assemble_dense(&self) -> DMatrix<f64> {
        let n = self.dofs();
        let mut k = DMatrix::zeros(n, n);
        for b in self.blocks() {
            b.for_each_entry(|p, q, val| k[(p, q)] += val);
        }
        k
    }

    /// Sparse `k` from triplets (duplicates summed).
    pub fn assemble_sparse(&self) -> SparseColMat<usize, f64> {
        let n = self.dofs();
        let mut triplets = Vec::with_capacity(self.block_count() * 36);
        for b in self.blocks() {
            b.for_each_entry(|p, q, val| triplets.push(Triplet::new(p, q, val)));
        }
        SparseColMat::try_new_from_triplets(n, n, &triplets).expect("indices are in range")
    }
}
