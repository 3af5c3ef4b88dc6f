//! The full stiffness analysis of one snapshot (model.md section 7) and its
//! serializable report.

use crate::dimension::Dimension;
use crate::kernel::Kernel;
use crate::network::{ContactNetwork, ContactStatus, NetworkError};
use crate::solve::{threshold_velocity, SingularDecomposition, SolveError, ThresholdMethod};
use crate::stiffness::{dot, Representation, StiffnessMatrix};
use crate::system::{RattlerRule, StiffnessSystem};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Settings of [`analyze`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AnalysisConfig {
    pub rattlers: RattlerRule,
    /// `k` is dense (nalgebra, SVD, kernel analysis) up to this many dofs and
    /// sparse (faer CSC, damped least squares, no kernel) above. Default
    /// 1200 dofs, about 400 disks: the dense SVD costs `O(n^3)`.
    pub dense_max_dofs: usize,
    /// Relative singular-value cut of the pseudo-inverse and the kernel
    /// [2.59-2.62]. Default 1e-9.
    pub singular_value_cut: f64,
    /// Relative damping of the sparse least-squares solve (see
    /// [`crate::solve::damped_least_squares`]). Default 1e-7.
    pub sparse_damping: f64,
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        Self {
            rattlers: RattlerRule::default(),
            dense_max_dofs: 1200,
            singular_value_cut: 1e-9,
            sparse_damping: 1e-7,
        }
    }
}

/// Why an analysis failed.
#[derive(Clone, Debug, PartialEq)]
pub enum AnalysisError {
    Network(NetworkError),
    Solve(SolveError),
}

impl fmt::Display for AnalysisError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Network(e) => write!(f, "invalid contact network: {e}"),
            Self::Solve(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for AnalysisError {}

impl From<NetworkError> for AnalysisError {
    fn from(e: NetworkError) -> Self {
        Self::Network(e)
    }
}

impl From<SolveError> for AnalysisError {
    fn from(e: SolveError) -> Self {
        Self::Solve(e)
    }
}

/// Contacts that enter `k`, by kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ContactCounts {
    pub closed: usize,
    pub sliding: usize,
    pub wall: usize,
}

/// The threshold response `v_th = k^+ df_ext/dt` [2.59-2.62].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ThresholdResponse {
    pub method: ThresholdMethod,
    /// `v_th`, full layout.
    pub velocities: Vec<f64>,
    /// `v_th.k.v_th / v_th.v_th`; `None` if `v_th = 0`.
    pub stiffness: Option<f64>,
    /// `|k v_th - df_ext/dt| / |df_ext/dt|`: zero if the load is in the range
    /// of `k`.
    pub residual: Option<f64>,
}

/// Terms of `d^2 E_kin / dt^2` [2.66], damping neglected.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergyBalance {
    /// `(dv/dt).m.(dv/dt)`; `None` without accelerations in the snapshot.
    pub force_imbalance: Option<f64>,
    /// `v.(df_ext/dt)`.
    pub load: f64,
    /// `-v.k.v`.
    pub mechanical: f64,
    /// `+v.(dc/dt).F`.
    pub geometric: f64,
}

impl EnergyBalance {
    /// The sum of the four terms, if the force imbalance is known.
    pub fn second_derivative(&self) -> Option<f64> {
        self.force_imbalance
            .map(|f| f + self.load + self.mechanical + self.geometric)
    }
}

/// Everything model.md section 7 asks of one snapshot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StiffnessReport {
    pub time: f64,
    pub grains: usize,
    /// Grains removed as rattlers.
    pub rattlers: Vec<usize>,
    /// Size of `k`.
    pub dofs: usize,
    pub contacts: ContactCounts,
    pub representation: Representation,
    /// `H` [2.24-2.26].
    pub hyperstatic_number: i64,
    /// `v.k.v` with the snapshot's velocities, from the assembled `k`.
    pub vkv: f64,
    /// The same as a sum over contacts.
    pub vkv_by_contacts: f64,
    /// `v.k.v / v.v` [6.1]; `None` at rest.
    pub scalar_stiffness: Option<f64>,
    pub threshold: ThresholdResponse,
    /// `v.(dc/dt).F`, sum of [2.53] over contacts.
    pub geometric_stiffness: f64,
    /// `v.k.v - v.(dc/dt).F`.
    pub total_stiffness: f64,
    pub energy_balance: EnergyBalance,
    /// `|df_ext/dt| / |v|` [3.6]; `None` at rest.
    pub k_micro: Option<f64>,
    /// `Delta = |df_ext/dt - k v| / |df_ext/dt|` [3.13]; `None` without load.
    pub response_error: Option<f64>,
    /// Kernel and null modes; only for a dense `k`.
    pub kernel: Option<Kernel>,
}

fn norm(v: &[f64]) -> f64 {
    dot(v, v).sqrt()
}

fn ratio(num: f64, den: f64) -> Option<f64> {
    (den > 0.0).then(|| num / den)
}

/// Runs the stiffness analysis of model.md section 7 on one snapshot:
/// rattler removal, assembly of `k` (dense or sparse by size), scalar and
/// threshold stiffness, geometric and total stiffness, energy balance,
/// `k_micro`, `Delta`, `H`, and for a dense `k` the kernel.
pub fn analyze<D: Dimension>(
    network: &ContactNetwork<D>,
    config: &AnalysisConfig,
) -> Result<StiffnessReport, AnalysisError> {
    let system = StiffnessSystem::new(network, config.rattlers)?;
    let k = system.assemble(config.dense_max_dofs);
    let v = system.velocities();
    let load = system.external_force_rate();
    let svd = match &k {
        StiffnessMatrix::Dense(m) => Some(SingularDecomposition::new(m)?),
        StiffnessMatrix::Sparse(_) => None,
    };
    let (v_th, method) = threshold_velocity(
        &k,
        svd.as_ref(),
        &load,
        config.singular_value_cut,
        config.sparse_damping,
    )?;
    let k_vth = k.apply(&v_th);
    let threshold = ThresholdResponse {
        method,
        stiffness: ratio(dot(&v_th, &k_vth), dot(&v_th, &v_th)),
        residual: ratio(
            norm(
                &k_vth
                    .iter()
                    .zip(&load)
                    .map(|(a, b)| a - b)
                    .collect::<Vec<_>>(),
            ),
            norm(&load),
        ),
        velocities: system.layout().to_full(&v_th),
    };
    let vkv_by_contacts = system.quadratic_form_by_contacts(&v);
    let geometric = system.geometric_stiffness(&v);
    let kv = k.apply(&v);
    let vkv = dot(&v, &kv);
    let mut contacts = ContactCounts::default();
    for c in system.active_contacts() {
        match network.contacts[c].status {
            ContactStatus::Closed => contacts.closed += 1,
            ContactStatus::Sliding => contacts.sliding += 1,
            ContactStatus::Wall => contacts.wall += 1,
        }
    }
    let kernel = svd
        .as_ref()
        .map(|s| system.kernel(&k, s, config.singular_value_cut, &v, &load));
    Ok(StiffnessReport {
        time: network.time,
        grains: network.grains.len(),
        rattlers: system.rattlers().to_vec(),
        dofs: system.dofs(),
        contacts,
        representation: k.representation(),
        hyperstatic_number: system.hyperstatic_number(),
        vkv,
        vkv_by_contacts,
        scalar_stiffness: ratio(vkv, dot(&v, &v)),
        threshold,
        geometric_stiffness: geometric,
        total_stiffness: vkv - geometric,
        energy_balance: EnergyBalance {
            force_imbalance: system.force_imbalance(),
            load: dot(&v, &load),
            mechanical: -vkv,
            geometric,
        },
        k_micro: ratio(norm(&load), norm(&v)),
        response_error: ratio(
            norm(&load.iter().zip(&kv).map(|(a, b)| a - b).collect::<Vec<_>>()),
            norm(&load),
        ),
        kernel,
    })
}
