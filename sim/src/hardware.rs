//! The simulator behind the flight software's hardware boundary: [`Sim`] implements
//! [`wam::ArmHardware`], the narrow trait a real WAM/JR3 driver implements too.

use crate::sim::{JointCommand, Sim, SimError};
use wam::{ArmHardware, FtCounts, JointCmd, JointFeedback, Refusal};

impl ArmHardware for Sim {
    /// Integrates one 1 ms step. A refused command is not integrated: the step runs with
    /// the previous set-points held.
    fn cycle(&mut self, cmd: &JointCmd) -> Result<(), Refusal> {
        match self.step(&JointCommand {
            q: cmd.q,
            qd: cmd.qd,
        }) {
            Ok(()) => Ok(()),
            Err(e) => {
                let hold = JointCommand {
                    q: self.command().q,
                    qd: [0.0; crate::kinematics::N_JOINTS],
                };
                let _ = self.step(&hold);
                Err(match e {
                    SimError::NonFinite { .. } => Refusal::NonFinite,
                    SimError::PositionOutOfRange { .. } => Refusal::OutOfRange,
                    SimError::VelocityOutOfRange { .. } => Refusal::TooFast,
                })
            }
        }
    }

    fn feedback(&self) -> JointFeedback {
        let js = self.joint_state();
        JointFeedback {
            q: js.q,
            qd: js.qd,
            seq: js.seq,
        }
    }

    fn ft_counts(&self) -> FtCounts {
        let raw = self.ft_raw();
        FtCounts {
            counts: raw.counts.map(f64::from),
            saturated: raw.saturated,
            seq: raw.seq,
        }
    }
}
