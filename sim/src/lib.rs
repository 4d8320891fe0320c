//! Simulator of the satellite-servicing test bed: a servoed 7-DOF Barrett WAM, a compliant MLI
//! blanket on a misaligned rigid plate, and a JR3-like wrist force/torque sensor carrying the
//! cutter. Deterministic (seeded ChaCha8), allocation-free per step, driven by TOML scenarios.
//!
//! Plain-library API (a framework component can wrap it):
//! - [`Sim::new`] from a [`Scenario`], [`Sim::step`] with a [`JointCommand`] per 1 ms tick;
//! - hardware-side outputs: [`Sim::joint_state`] (encoders), [`Sim::ft_raw`] (raw counts);
//! - ground truth: [`Sim::truth`].
//!
//! The nominal kinematic model ([`WamModel::nominal`]) and the count scaling ([`Jr3Scaling`])
//! are exported for the flight side. [`driver::ReferenceDriver`] is a test fixture that runs a
//! scenario without the flight software. See `sim/README.md` for conventions.

// Index loops over joints and channels read like the equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod driver;
pub mod hardware;
pub use wam::{ik, kinematics};
pub mod noise;
pub mod plate;
pub mod run;
pub mod scenario;
pub mod sensor;
pub mod sim;

pub use kinematics::{Jacobian, JointVector, N_JOINTS, Pose, ToolTransform, WamModel};
pub use scenario::{Scenario, ScenarioError};
pub use sensor::{COUNTS_FULL_SCALE, FtRaw, Jr3Scaling, ToolMass};
pub use sim::{JointCommand, JointState, Sim, SimError, Truth};
