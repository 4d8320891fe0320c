//! The simulator as a framework component: the hardware side of the arm driver and the F/T
//! sensor. Joint commands in; encoder feedback, raw JR3 counts and the dig-in report out;
//! stepped once per 1 kHz cycle of simulated time. The physics stays the plain library
//! ([`Sim`]); this wrapper only moves port data and reports truth as telemetry. Faults can
//! be injected by command, so the flight side's fault handling can be exercised. All of
//! its hardware-side work goes through [`wam::ArmHardware`], the narrow trait a real
//! WAM/JR3 driver implements too.

use kernel::component::{CmdReply, CmdToken, Ctx, PortNum};
use kernel::{CmdStatus, Component, ComponentKind, NoParams};
use sim::{Scenario, ScenarioError, Sim};
use wam::{ArmHardware, FtCounts, JointCmd, JointFeedback};

kernel::commands! {
    /// Commands of the simulator component (test-bed controls, not flight commands).
    pub enum SimCmd {
        /// Injects a fault for a while: 1 sensor NaN, 2 sensor stale, 3 encoder stale,
        /// 4 encoder NaN.
        InjectFault = 0x00 { kind: u8, duration_s: f64 },
        /// Clears every injected fault.
        ClearFaults = 0x01 {},
    }
}

kernel::events! {
    /// Events of the simulator component.
    pub enum SimEvent {
        /// The simulator refused a joint command (not integrated).
        CommandRefused = 0x00 { reason: u8 } WarningLo "sim refused a joint command (reason {})" throttle 10,
        /// The cutter dug into the plate.
        DigIn = 0x01 { t_s: f64 } WarningHi "dig-in at {} s",
        /// A fault was injected.
        FaultInjected = 0x02 { kind: u8, duration_s: f64 } ActivityHi "fault {} injected for {} s",
        /// Injected faults ended.
        FaultsCleared = 0x03 {} ActivityHi "injected faults cleared",
    }
}

kernel::telemetry! {
    /// Truth channels of the simulator (what no flight sensor sees).
    pub enum SimTlm {
        /// True misalignment about y_c.
        TrueAlphaDeg = 0x00: f64 in "deg",
        /// True misalignment about x_c.
        TrueBetaDeg = 0x01: f64 in "deg",
        /// True normal force.
        TrueNormalN = 0x02: f64 in "N",
        /// True friction force.
        TrueFrictionN = 0x03: f64 in "N",
        /// Penetration into the blanket.
        PenetrationMm = 0x04: f64 in "mm",
        /// Local blanket stiffness.
        KLocal = 0x05: f64 in "N/m",
        /// In contact.
        InContact = 0x06: u8 [on_change],
        /// Dug in.
        DugIn = 0x07: u8 [on_change],
        /// True tip x.
        TrueTipX = 0x08: f64 in "m",
        /// True tip y.
        TrueTipY = 0x09: f64 in "m",
        /// True tip z.
        TrueTipZ = 0x0a: f64 in "m",
        /// Commands refused.
        Refused = 0x0b: u32 [on_change],
    }
}

/// Truth telemetry is written on every this many steps (10: 100 Hz at the 1 kHz cycle).
pub const TRUTH_EVERY: u64 = 10;

kernel::ports! {
    impl SimComponent {
        sched [schedule],
        inputs {
            /// The arm driver's servo set-points for the next step.
            sync on_joint_cmd: JointCmd [1],
        }
        /// Output ports of the simulator component.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs SimOut {
            /// Encoder feedback, every cycle.
            Feedback: JointFeedback [1],
            /// Raw F/T counts, every cycle.
            Ft: FtCounts [1],
            /// The dig-in report, every cycle.
            DigIn: bool [1],
        }
    }
}

/// The simulator component.
pub struct SimComponent {
    sim: Box<Sim>,
    cmd: JointCmd,
    refused: u32,
    fault: u8,
    fault_until_s: f64,
    dug_in: bool,
    last_ft: FtCounts,
    last_fb: JointFeedback,
}

impl SimComponent {
    /// The simulator of `scenario`, its arm at the scenario's start posture.
    pub fn new(scenario: &Scenario) -> Result<Self, ScenarioError> {
        let sim = Box::new(Sim::new(scenario)?);
        let q = *sim.start_q();
        let cmd = JointCmd { q, qd: [0.0; 7] };
        let fb = JointFeedback {
            q,
            qd: [0.0; 7],
            seq: 0,
        };
        let ft = FtCounts {
            counts: [0.0; 6],
            saturated: [false; 6],
            seq: 0,
        };
        Ok(Self {
            sim,
            cmd,
            refused: 0,
            fault: 0,
            fault_until_s: 0.0,
            dug_in: false,
            last_ft: ft,
            last_fb: fb,
        })
    }

    /// The simulator (for truth in tests and summaries).
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// Input port: the arm driver's servo set-points for the next step.
    pub fn on_joint_cmd(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, c: &JointCmd) {
        self.cmd = *c;
    }

    fn fault_active(&self, kind: u8) -> bool {
        self.fault == kind && self.sim.time_s() < self.fault_until_s
    }
}

impl Component for SimComponent {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = SimOut;
    type Cmd = SimCmd;
    type Event = SimEvent;
    type Tlm = SimTlm;
    type Param = NoParams;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        // Everything at the hardware boundary goes through the narrow trait.
        if let Err(refusal) = ArmHardware::cycle(&mut *self.sim, &self.cmd) {
            self.refused = self.refused.saturating_add(1);
            ctx.event(SimEvent::CommandRefused {
                reason: refusal.code(),
            });
        }
        let mut fb = ArmHardware::feedback(&*self.sim);
        let mut ft = ArmHardware::ft_counts(&*self.sim);
        if self.fault_active(1) {
            ft.counts[2] = f64::NAN;
        }
        if self.fault_active(2) {
            ft = self.last_ft;
        }
        if self.fault_active(3) {
            fb = self.last_fb;
        }
        if self.fault_active(4) {
            fb.q[3] = f64::NAN;
        }
        self.last_ft = ft;
        self.last_fb = fb;
        let dig_in = ArmHardware::dig_in(&*self.sim);
        if dig_in && !self.dug_in {
            ctx.event(SimEvent::DigIn {
                t_s: self.sim.time_s(),
            });
        }
        self.dug_in = dig_in;
        ctx.send(SimOut::Feedback(0, fb));
        ctx.send(SimOut::Ft(0, ft));
        ctx.send(SimOut::DigIn(0, dig_in));
        // Truth as telemetry at 100 Hz (the fastest anything reads it), on every 10th step.
        if self.sim.steps() % TRUTH_EVERY == 1 % TRUTH_EVERY {
            let truth = self.sim.truth();
            ctx.tlm(SimTlm::TrueAlphaDeg(truth.alpha_deg));
            ctx.tlm(SimTlm::TrueBetaDeg(truth.beta_deg));
            ctx.tlm(SimTlm::TrueNormalN(truth.normal_force_n));
            ctx.tlm(SimTlm::TrueFrictionN(truth.friction_force_n));
            ctx.tlm(SimTlm::PenetrationMm(truth.penetration_m * 1e3));
            ctx.tlm(SimTlm::KLocal(truth.k_local_n_per_m));
            ctx.tlm(SimTlm::InContact(u8::from(truth.in_contact)));
            ctx.tlm(SimTlm::DugIn(u8::from(truth.dig_in)));
            ctx.tlm(SimTlm::TrueTipX(truth.tip.p.x));
            ctx.tlm(SimTlm::TrueTipY(truth.tip.p.y));
            ctx.tlm(SimTlm::TrueTipZ(truth.tip.p.z));
        }
        ctx.tlm(SimTlm::Refused(self.refused));
    }

    fn command(&mut self, ctx: &mut Ctx<'_, Self>, cmd: SimCmd, _t: CmdToken) -> CmdReply {
        match cmd {
            SimCmd::InjectFault { kind, duration_s } => {
                if !(1..=4).contains(&kind)
                    || !duration_s.is_finite()
                    || !(0.0..=3600.0).contains(&duration_s)
                {
                    return CmdReply::Done(CmdStatus::ValidationError);
                }
                self.fault = kind;
                self.fault_until_s = self.sim.time_s() + duration_s;
                ctx.event(SimEvent::FaultInjected { kind, duration_s });
                CmdReply::Done(CmdStatus::Ok)
            }
            SimCmd::ClearFaults {} => {
                self.fault = 0;
                ctx.event(SimEvent::FaultsCleared {});
                CmdReply::Done(CmdStatus::Ok)
            }
        }
    }
}
