//! The hardware side of the arm and its wrist sensor, as the flight software sees it: a
//! narrow trait that a real WAM and JR3 driver, or the simulator, implements. Behind it
//! sits whatever talks to the hardware; in front of it, the flight component `arm-io`
//! (`ArmIo<H>`) with the port pair the arm driver and the F/T sensor are wired to. Only
//! what real hardware measures crosses it: no simulator truth, no fault injection.

use crate::ports::{FtCounts, JointCmd, JointFeedback};

/// Why the hardware refused a joint command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// A set-point is NaN or infinite.
    NonFinite,
    /// A position set-point is outside the joint's limits.
    OutOfRange,
    /// A velocity set-point is too fast.
    TooFast,
}

impl Refusal {
    /// A small code for events.
    pub const fn code(self) -> u8 {
        match self {
            Self::NonFinite => 1,
            Self::OutOfRange => 2,
            Self::TooFast => 3,
        }
    }
}

/// The arm and its F/T sensor at the hardware boundary.
pub trait ArmHardware {
    /// Runs one control cycle with these servo set-points (a real driver sends them on its
    /// bus and reads back; the simulator integrates one step). A refused command is not
    /// applied: the hardware holds its previous set-points.
    fn cycle(&mut self, cmd: &JointCmd) -> Result<(), Refusal>;
    /// The latest encoder reading.
    fn feedback(&self) -> JointFeedback;
    /// The latest raw F/T reading.
    fn ft_counts(&self) -> FtCounts;
}
