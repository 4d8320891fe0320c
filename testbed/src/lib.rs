//! The test bed of the flight software: everything that is not flight code.
//!
//! - [`hardware`]: [`SimHardware`], the simulator behind [`wam::ArmHardware`], with the
//!   truth and the fault injection only a test bed has (its own [`hardware::dictionary`]).
//! - [`run`]: the closed-loop runner: the flight deployment
//!   ([`topology::flight::Flight`]) on the simulated hardware, the operator's motion sent
//!   up the link, the telemetry CSV and the run summary.
//! - the `flight` binary (`flight --sim S ...`, `flight dictionary`,
//!   `flight testbed-dictionary`).

pub mod gds;
pub mod hardware;
pub mod run;

pub use hardware::{FaultKind, SimHardware};

/// The flight deployment on the simulated hardware.
pub type SimFlight = topology::flight::Flight<SimHardware>;
