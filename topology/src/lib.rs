//! Deployments built on the kernel.
//!
//! - [`flight`]: the robot's flight deployment (hardware, arm driver, F/T sensor, hybrid
//!   controller, registration, teleop player and the kernel's services), generic over the
//!   hardware. The test bed (`testbed/`) runs it closed loop on the simulated hardware
//!   (its `flight` binary); nothing here links the simulator.
//! - [`example`]: a small toy deployment (three toy components with every kernel service),
//!   the kernel's living example.
// Flight code: an index that can fail or a cast that can truncate must be rewritten or
// allowed with its reason.
#![cfg_attr(
    not(test),
    warn(clippy::indexing_slicing, clippy::cast_possible_truncation)
)]

pub mod example;
pub mod flight;
