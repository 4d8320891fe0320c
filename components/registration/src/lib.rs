//! Online task-frame registration for the MLI-cutting task (Li and Kazanzides, §II): from the
//! cutter's position, orientation and normal force alone, estimate the misalignment between the
//! cutter frame and the plate and compute the correction angular velocity.
//!
//! - [`Estimator`]: Algorithm 1 sampling, stiffness compensation (eq. 1), PCA of the window by a
//!   bounded one-sided Jacobi SVD ([`Method::Svd`], the paper exactly) or by running sums and a
//!   bounded 3x3 Jacobi eigen solver ([`Method::Incremental`], O(1) per sample), alpha_e, the full
//!   plate normal once the window is not collinear, an uncertainty, and Algorithm 2.
//! - [`replay`]: CSV parsing and the batch run behind the `replay` binary.
//!
//! No allocation in [`Estimator::push`]; fixed capacity [`MAX_WINDOW`]; every solver has a sweep
//! bound. See README.md for the conventions.

pub mod estimator;
pub mod math;
pub mod params;
pub mod replay;
mod sums;

pub use estimator::{
    Compensation, Counters, Estimate, Estimator, NoEstimateReason, Observability, RejectCounts,
    RejectReason, Sample, SampleField, Update, correction_velocity,
};
pub use params::{DistanceMode, MAX_WINDOW, MIN_WINDOW, Method, ParamError, Params};
