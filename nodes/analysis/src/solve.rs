//! Pseudo-inverse, kernel and least-squares solves of `k` [2.59-2.62].

use crate::stiffness::StiffnessMatrix;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::solvers::SolveLstsq;
use faer::sparse::linalg::qr::{factorize_symbolic_qr, QrSymbolicParams};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMat, SparseColMatRef, Triplet};
use faer::{Conj, Mat, MatRef, Par};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::fmt;

/// A linear-algebra failure.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SolveError {
    /// The SVD did not converge.
    Svd,
    /// The sparse QR factorization failed (out of memory).
    SparseQr,
}

impl fmt::Display for SolveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Svd => write!(f, "the SVD of the stiffness matrix did not converge"),
            Self::SparseQr => write!(
                f,
                "the sparse QR factorization of the stiffness matrix failed"
            ),
        }
    }
}

impl std::error::Error for SolveError {}

/// Singular value decomposition `k = U S V^T` of a dense `k` (faer).
///
/// `k` is not symmetric when contacts slide, so singular values rather than
/// eigenvalues decide rank and kernel (model.md section 7). Singular values
/// are sorted in decreasing order; a singular value is *zero* if it is at
/// most `relative_cut * sigma_max`.
#[derive(Clone, Debug)]
pub struct SingularDecomposition {
    values: Vec<f64>,
    u: Mat<f64>,
    v: Mat<f64>,
}

impl SingularDecomposition {
    pub fn new(k: &DMatrix<f64>) -> Result<Self, SolveError> {
        let view = MatRef::from_column_major_slice(k.as_slice(), k.nrows(), k.ncols());
        let svd = view.svd().map_err(|_| SolveError::Svd)?;
        let s = svd.S().column_vector();
        Ok(Self {
            values: (0..s.nrows()).map(|i| s[i]).collect(),
            u: svd.U().to_owned(),
            v: svd.V().to_owned(),
        })
    }

    /// Singular values, largest first.
    pub fn singular_values(&self) -> &[f64] {
        &self.values
    }

    /// Number of singular values above `relative_cut * sigma_max`.
    pub fn rank(&self, relative_cut: f64) -> usize {
        let cut = relative_cut * self.values.first().copied().unwrap_or(0.0);
        self.values.iter().filter(|&&s| s > cut).count()
    }

    /// `k^+ f` with the singular values below the cut dropped [2.59-2.62].
    pub fn pseudo_inverse_apply(&self, f: &[f64], relative_cut: f64) -> Vec<f64> {
        let n = self.v.nrows();
        let mut x = vec![0.0; n];
        for i in 0..self.rank(relative_cut) {
            let coef = (0..n).map(|r| self.u[(r, i)] * f[r]).sum::<f64>() / self.values[i];
            for (r, xr) in x.iter_mut().enumerate() {
                *xr += coef * self.v[(r, i)];
            }
        }
        x
    }

    /// Orthogonal projection of `f` on the range of `k`.
    pub fn range_projection(&self, f: &[f64], relative_cut: f64) -> Vec<f64> {
        let n = self.u.nrows();
        let mut p = vec![0.0; n];
        for i in 0..self.rank(relative_cut) {
            let coef: f64 = (0..n).map(|r| self.u[(r, i)] * f[r]).sum();
            for (r, pr) in p.iter_mut().enumerate() {
                *pr += coef * self.u[(r, i)];
            }
        }
        p
    }

    /// Orthonormal basis of the (right) kernel: velocities with `k v = 0`.
    pub fn null_space(&self, relative_cut: f64) -> Vec<Vec<f64>> {
        let n = self.v.nrows();
        (self.rank(relative_cut)..self.v.ncols())
            .map(|i| (0..n).map(|r| self.v[(r, i)]).collect())
            .collect()
    }
}

/// How `v_th = k^+ df_ext/dt` was obtained.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum ThresholdMethod {
    /// Dense SVD pseudo-inverse with a relative singular-value cut.
    PseudoInverse { relative_cut: f64 },
    /// Sparse damped least squares with damping `lambda`.
    DampedLeastSquares { lambda: f64 },
}

/// Damped (Tikhonov) least squares for a large sparse `k`:
/// `v = argmin |k v - f|^2 + lambda^2 |v|^2`, `lambda = damping * sigma_bound`.
///
/// Why: `k` is singular (trivial modes, null modes) and a sparse QR without
/// column pivoting is not rank revealing, so `k` itself cannot be solved
/// safely. Stacking `[k; lambda I]` gives a matrix of full column rank whose
/// sparse QR (faer, fill-reducing ordering) is backward stable and does not
/// square the condition number as normal equations would. In terms of the
/// SVD of `k` the solution is `sum_i sigma_i / (sigma_i^2 + lambda^2) (u_i.f) v_i`:
/// the pseudo-inverse with a smooth cut at `sigma ~ lambda` instead of the
/// dense path's sharp one, no component on the kernel, and a relative
/// deviation `(lambda / sigma_i)^2` on the rest. With `damping` a few orders
/// of magnitude below the smallest relevant `sigma_i / sigma_max` both paths
/// agree. `sigma_bound = sqrt(|k|_1 |k|_inf) >= sigma_max` is cheap to evaluate.
/// Returns the solution and `lambda`.
pub fn damped_least_squares(
    k: &SparseColMat<usize, f64>,
    f: &[f64],
    damping: f64,
) -> Result<(Vec<f64>, f64), SolveError> {
    let n = k.ncols();
    let mut col_sum = vec![0.0; n];
    let mut row_sum = vec![0.0; n];
    let mut triplets: Vec<Triplet<usize, usize, f64>> = Vec::with_capacity(k.compute_nnz() + n);
    for t in k.as_ref().triplet_iter() {
        col_sum[t.col] += t.val.abs();
        row_sum[t.row] += t.val.abs();
        triplets.push(Triplet::new(t.row, t.col, *t.val));
    }
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let lambda = damping * (max(&col_sum) * max(&row_sum)).sqrt();
    triplets.extend((0..n).map(|i| Triplet::new(n + i, i, lambda)));
    let augmented = SparseColMat::<usize, f64>::try_new_from_triplets(2 * n, n, &triplets)
        .expect("indices in range");
    let mut rhs = Mat::<f64>::zeros(2 * n, 1);
    for (i, fi) in f.iter().enumerate() {
        rhs[(i, 0)] = *fi;
    }
    // faer 0.22's supernodal least-squares solve can fail an internal bounds
    // assertion on some stiffness matrices (seen at N = 4096, t = 2.1 of
    // biaxial_4096: `nrows <= full_nrows - row_start` in
    // sparse/linalg/qr.rs, in the solve, not the factorization). The
    // simplicial QR of the same matrix is a different code path with the same
    // mathematics; it is used when the supernodal one panics.
    let supernodal = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let qr = augmented.sp_qr().map_err(|_| SolveError::SparseQr)?;
        Ok(qr.solve_lstsq(&rhs))
    }));
    let x = match supernodal {
        Ok(result) => result?,
        Err(_) => simplicial_lstsq(augmented.as_ref(), rhs)?,
    };
    Ok(((0..n).map(|i| x[(i, 0)]).collect(), lambda))
}

/// Least squares `min |a x - rhs|` by faer's simplicial sparse QR (column
/// ordering as in `sp_qr`, supernodes never formed); `a` must have at least as
/// many rows as columns. Returns the solution in the first `ncols` rows.
pub fn simplicial_lstsq(
    a: SparseColMatRef<'_, usize, f64>,
    mut rhs: Mat<f64>,
) -> Result<Mat<f64>, SolveError> {
    let params = QrSymbolicParams {
        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
        ..Default::default()
    };
    let symbolic = factorize_symbolic_qr(a.symbolic(), params).map_err(|_| SolveError::SparseQr)?;
    let mut indices = vec![0usize; symbolic.len_idx()];
    let mut values = vec![0.0f64; symbolic.len_val()];
    let par = Par::Seq;
    let scratch = StackReq::any_of(&[
        symbolic.factorize_numeric_qr_scratch::<f64>(par, Default::default()),
        symbolic.solve_in_place_scratch::<f64>(rhs.ncols(), par),
    ]);
    let mut buffer = MemBuffer::try_new(scratch).map_err(|_| SolveError::SparseQr)?;
    let qr = symbolic.factorize_numeric_qr(
        &mut indices,
        &mut values,
        a,
        par,
        MemStack::new(&mut buffer),
        Default::default(),
    );
    qr.solve_in_place_with_conj(Conj::No, rhs.as_mut(), par, MemStack::new(&mut buffer));
    Ok(rhs)
}

/// `v_th = k^+ f`: dense SVD pseudo-inverse or sparse damped least squares,
/// by the representation of `k`. Returns the velocities and the method.
pub fn threshold_velocity(
    k: &StiffnessMatrix,
    svd: Option<&SingularDecomposition>,
    f: &[f64],
    relative_cut: f64,
    damping: f64,
) -> Result<(Vec<f64>, ThresholdMethod), SolveError> {
    match k {
        StiffnessMatrix::Dense(m) => {
            let owned;
            let svd = match svd {
                Some(s) => s,
                None => {
                    owned = SingularDecomposition::new(m)?;
                    &owned
                }
            };
            Ok((
                svd.pseudo_inverse_apply(f, relative_cut),
                ThresholdMethod::PseudoInverse { relative_cut },
            ))
        }
        StiffnessMatrix::Sparse(m) => {
            let (v, lambda) = damped_least_squares(m, f, damping)?;
            Ok((v, ThresholdMethod::DampedLeastSquares { lambda }))
        }
    }
}
