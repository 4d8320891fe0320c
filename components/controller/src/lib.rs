//! The hybrid position/force controller of the cutter (Raibert and Craig 1981), in the cutter
//! frame, as a passive flight component scheduled at 1 kHz.
//!
//! The WAM is position-servoed at joint level, so the controller is admittance-style: it keeps
//! a *commanded cutter pose* and integrates a commanded twist into it each cycle:
//! - along `z_c`, force control: a PI law on the normal-force error with anti-windup, a
//!   feed-forward of the desired force's rate, and a speed limit;
//! - along `x_c`, the operator's speed (or the `START_CUT` speed);
//! - along `y_c`, the operator's speed held inside a virtual fixture (a band around the cut line,
//!   a spring pulling back outside it);
//! - orientation held, plus the registration's correction rate (about `y_c`, and `x_c` when
//!   given) and the operator's yaw rate (corners).
//!
//! The commanded pose goes to joint targets by damped least squares with pose-error feedback
//! against the forward kinematics of the commanded joints, joint-limit avoidance and a
//! comfortable posture in the null space (bounded work per cycle: one FK, one 6x6 Cholesky).
//!
//! Modules: [`defs`] (commands, events, telemetry, parameters, modes), [`law`] (the pure
//! control-law pieces), [`controller`] (the component), [`model`] (the one place the kinematic
//! model and the IK solver are imported from).

// An index out of bounds or a truncating cast is a latent panic or a silent wrong value on
// the run path: each one left is allowed where it is, with the reason it cannot fail.
#![warn(clippy::indexing_slicing, clippy::cast_possible_truncation)]

pub mod controller;
pub mod defs;
pub mod law;

/// The nominal kinematic model and the IK rate solver: imported here and only here, so that
/// their move from `sim` to `wam` is a one-line change.
pub mod model {
    pub use wam::ik::{pose_error, rate_solve};
    pub use wam::kinematics::{FkFrames, Pose, WamModel};
}

pub use controller::{ControllerOut, HybridController};
pub use defs::{
    Cause, ControllerCmd, ControllerEvent, ControllerParam, ControllerParams, ControllerTlm,
    DigInSource, Mode,
};
