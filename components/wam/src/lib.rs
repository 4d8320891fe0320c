//! The WAM's nominal model (kinematics, differential IK, the JR3's scaling) and the robot's
//! port types: the typed data the flight components (arm driver, F/T sensor,
//! hybrid controller, registration, teleop player) and the hardware side (the real WAM and
//! JR3 drivers, or the simulator) exchange each cycle. Plain `Copy` data, no allocation.
//!
//! Frames (the conventions every component shares): the base frame of the WAM; the cutter
//! frame at the tool tip, `x_c` the cutting direction, `z_c` the cutter axis pointing away
//! from the surface (the tool presses along `-z_c`), `y_c = z_c x x_c`. A [`Wrench`] is the
//! load the environment puts on the tool, in the cutter frame at the tip, so pressing into the
//! surface gives a positive `f.z` (the normal force).

// An index out of bounds or a truncating cast is a latent panic or a silent wrong value on
// the run path: each one left is allowed where it is, with the reason it cannot fail.
#![warn(clippy::indexing_slicing, clippy::cast_possible_truncation)]

pub mod hw;
pub mod ik;
pub mod jr3;
pub mod kinematics;
pub mod ports;
pub mod trig;

pub use hw::{ArmHardware, Refusal};
pub use jr3::{Jr3Scaling, ToolMass};
pub use kinematics::{Pose, WamModel};
pub use ports::*;
