//! Stiffness-matrix analysis of a granular contact network, model.md
//! section 7 (2D and 3D; the dimension is a type parameter, see [`Dimension`]).
//!
//! Input is a plain snapshot, [`ContactNetwork`]; [`analyze`] runs the whole
//! analysis and returns a serializable [`StiffnessReport`]. The pieces are
//! available on their own:
//!
//! * [`StiffnessSystem`]: rattler removal ([`RattlerRule`]), the dof layout,
//!   per-contact relative velocities and the sum-over-contacts forms
//!   (`v.k.v`, geometric stiffness [2.53]), the hyperstatic number
//!   [2.24-2.26], and the assembly of `k = c K S c^T` [2.36] as a dense
//!   (nalgebra) or sparse (faer) [`StiffnessMatrix`];
//! * [`SingularDecomposition`] and [`damped_least_squares`]: `v_th = k^+
//!   df_ext/dt` [2.59-2.62];
//! * [`Kernel`], [`NullMode`], [`NullModeTracker`]: null modes and their
//!   appearance between snapshots;
//! * [`classify_trigger`], [`growth_rate`], [`macro_stiffness`]: trigger of
//!   failure, growth rate `beta` of `E_kin`, `k_macro` [3.5].
//!
//! Sign conventions are documented in [`network`].

pub mod dimension;
pub mod kernel;
pub mod network;
pub mod precursor;
pub mod report;
pub mod solve;
pub mod stiffness;
pub mod structure;
pub mod system;
pub mod trigger;

pub use dimension::{Dimension, ThreeD, TwoD};
pub use kernel::{overlap, Kernel, NullMode, NullModeChange, NullModeTracker};
pub use network::{
    contact_status_changes, Accelerations, Anchor, Contact, ContactNetwork, ContactNetwork2,
    ContactNetwork3, ContactStatus, Grain, Membrane, NetworkError, Partner, Wall,
};
pub use report::{
    analyze, AnalysisConfig, AnalysisError, ContactCounts, EnergyBalance, StiffnessReport,
    ThresholdResponse,
};
pub use solve::{
    damped_least_squares, simplicial_lstsq, threshold_velocity, SingularDecomposition, SolveError,
    ThresholdMethod,
};
pub use stiffness::{Representation, StiffnessMatrix};
pub use system::{ContactContribution, DofLayout, RattlerRule, StiffnessSystem};
pub use trigger::{
    classify_trigger, growth_rate, macro_stiffness, Destabilization, MacroObservation,
    TriggerClassification, TriggerCriteria, TriggerKind, TriggerSample,
};
