//! Deployments built on the kernel.
//!
//! - [`flight`]: the robot's flight deployment (sim, arm driver, F/T sensor, hybrid
//!   controller, registration, teleop player and the kernel's services), run closed loop on
//!   the simulator by the `flight` binary.
//! - [`example`]: a small toy deployment (three toy components with every kernel service),
//!   the kernel's living example.

pub mod example;
pub mod flight;
pub mod run;
