//! The arm and its wrist sensor as a flight component, generic over the hardware behind
//! [`wam::ArmHardware`] (a real WAM/JR3 driver, or the test bed's simulated hardware).
//!
//! Each cycle ([`Component::schedule`], 1 kHz) runs [`ArmHardware::cycle`] with the latest
//! joint command (the arm driver's, stored by [`ArmIo::on_joint_cmd`]), then sends the
//! encoder feedback on `Feedback[0]` and the raw F/T counts on `Ft[0]`. A refused command
//! is counted and reported (`COMMAND_REFUSED`); the hardware holds its previous
//! set-points. Nothing else crosses: no simulator truth, no fault injection, no dig-in
//! report; the flight software sees only what the hardware measures.
//!
//! Before the arm driver's first command the hardware is cycled with a hold at the
//! position it reported when the component was built.

// An index out of bounds or a truncating cast is a latent panic or a silent wrong value on
// the run path: each one left is allowed where it is, with the reason it cannot fail.
#![warn(clippy::indexing_slicing, clippy::cast_possible_truncation)]

use kernel::component::{Ctx, PortNum};
use kernel::{Component, ComponentKind, NoCommands, NoParams};
use wam::{ArmHardware, FtCounts, JointCmd, JointFeedback, N_JOINTS};

kernel::events! {
    /// Events of the hardware component.
    pub enum ArmIoEvent {
        /// The hardware refused a joint command (reason: 1 NaN/inf, 2 out of range,
        /// 3 too fast); it holds its previous set-points.
        CommandRefused = 0x00 { reason: u8 } WarningLo "hardware refused a joint command (reason {})" throttle 10,
    }
}

kernel::telemetry! {
    /// Telemetry of the hardware component.
    pub enum ArmIoTlm {
        /// Joint commands the hardware refused.
        Refused = 0x00: u32 [on_change],
    }
}

kernel::ports! {
    impl<H: ArmHardware> ArmIo<H> {
        sched [schedule],
        inputs {
            /// The arm driver's servo set-points, applied at the next cycle.
            sync on_joint_cmd: JointCmd [1],
        }
        /// Output ports of the hardware component.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs ArmIoOut {
            /// Encoder feedback, every cycle (to the arm driver).
            Feedback: JointFeedback [1],
            /// Raw F/T counts, every cycle (to the F/T sensor).
            Ft: FtCounts [1],
        }
    }
}

/// The hardware component: owns the hardware `H`.
pub struct ArmIo<H: ArmHardware> {
    hw: H,
    cmd: JointCmd,
    refused: u32,
}

impl<H: ArmHardware> ArmIo<H> {
    /// The component over `hw`; until the first command it holds where `hw` reports the
    /// arm.
    pub fn new(hw: H) -> Self {
        let q = hw.feedback().q;
        Self {
            hw,
            cmd: JointCmd {
                q,
                qd: [0.0; N_JOINTS],
            },
            refused: 0,
        }
    }

    /// The hardware (for the test bed that built it: its truth and its fault injection;
    /// flight code reads only the ports).
    pub fn hardware(&self) -> &H {
        &self.hw
    }

    /// The hardware, mutably (see [`ArmIo::hardware`]).
    pub fn hardware_mut(&mut self) -> &mut H {
        &mut self.hw
    }

    /// The joint command the next cycle applies.
    pub fn command(&self) -> &JointCmd {
        &self.cmd
    }

    /// Commands refused so far.
    pub fn refused(&self) -> u32 {
        self.refused
    }

    /// Input port: the arm driver's servo set-points, applied at the next cycle. Only
    /// stored (the arm driver runs after this component in the cycle: a feedback
    /// connection).
    pub fn on_joint_cmd(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, c: &JointCmd) {
        self.cmd = *c;
    }
}

impl<H: ArmHardware> Component for ArmIo<H> {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = ArmIoOut;
    type Cmd = NoCommands;
    type Event = ArmIoEvent;
    type Tlm = ArmIoTlm;
    type Param = NoParams;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        if let Err(refusal) = self.hw.cycle(&self.cmd) {
            self.refused = self.refused.saturating_add(1);
            ctx.event(ArmIoEvent::CommandRefused {
                reason: refusal.code(),
            });
        }
        ctx.send(ArmIoOut::Feedback(0, self.hw.feedback()));
        ctx.send(ArmIoOut::Ft(0, self.hw.ft_counts()));
        ctx.tlm(ArmIoTlm::Refused(self.refused));
    }
}
