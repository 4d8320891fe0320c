//! Online task-frame registration for the MLI-cutting task (Li and Kazanzides, §II): from the
//! cutter's position, orientation and normal force alone, estimate the misalignment between the
//! cutter frame and the plate and compute the correction angular velocity.
//!
//! - [`Estimator`]: Algorithm 1 sampling, stiffness compensation (eq. 1), PCA of the window by a
//!   bounded one-sided Jacobi SVD ([`Method::Svd`], the paper exactly) or by running sums and a
//!   bounded 3x3 Jacobi eigen solver ([`Method::Incremental`], O(1) per sample), alpha_e, the full
//!   plate normal once the window is not collinear, an uncertainty, and Algorithm 2.
//! - [`PlateFit`]: the plate in the world (base) frame, fitted through every sampled point since
//!   start, so that it outlives a side: both misalignments of the current cutter frame, each
//!   with its uncertainty and observability, at once after a corner.
//! - `replay` (feature `std`, on by default): CSV parsing and the batch run behind the `replay`
//!   binary.
//!
//! Without the `std` feature the library is `no_std` (math through libm, so results are the
//! same bits with or without std).
//!
//! No allocation in [`Estimator::push`]; fixed capacity [`MAX_WINDOW`]; every solver has a sweep
//! bound. See README.md for the conventions.
//!
//! ```
//! use registration::{Estimator, Method, Params, Sample, Update};
//!
//! let params = Params { method: Method::Incremental, ..Params::default() }; // Table I
//! let mut est = Box::new(Estimator::new(params).expect("valid parameters"));
//! let alpha = 5f64.to_radians(); // the plate is x_c turned by 5 deg about y_c
//! let mut last = None;
//! for i in 0..1000 {
//!     let s = i as f64 * 5e-4; // 0.5 mm steps along the plate
//!     let update = est.push(Sample {
//!         t_s: i as f64 * 0.01,
//!         p_base: [s * alpha.cos(), 0.0, -s * alpha.sin()],
//!         fz_n: 5.0,
//!         q_cutter_to_base: [1.0, 0.0, 0.0, 0.0], // cutter frame = base frame
//!     });
//!     if let Update::Estimate(e) = update {
//!         last = Some(e);
//!     }
//! }
//! let e = last.expect("estimates once the window holds N_min samples");
//! assert!((e.alpha_e_deg() - 5.0).abs() < 1e-9);
//! assert!(e.corr_y_deg_s > 0.0); // a positive rotation about y_c reduces alpha_e
//! ```

// An index out of bounds or a truncating cast is a latent panic or a silent wrong value on
// the run path: each one left is allowed where it is, with the reason it cannot fail.
#![warn(clippy::indexing_slicing, clippy::cast_possible_truncation)]
#![cfg_attr(not(feature = "std"), no_std)]

#[cfg(feature = "component")]
pub mod component;
pub mod estimator;
pub mod math;
pub mod params;
pub mod plate;
#[cfg(feature = "std")]
pub mod replay;
mod sums;

pub use estimator::{
    Compensation, Counters, Estimate, Estimator, NoEstimateReason, Observability, RejectCounts,
    RejectReason, Sample, SampleField, Update, correction_velocity,
};
pub use params::{
    DistanceMode, EstimationMethod, MAX_WINDOW, MIN_WINDOW, Method, ParamError, Params,
};
pub use plate::{PlateConfig, PlateFit, PlateView};
