//! The flight deployment: the components of the remote robot and the kernel's services,
//! wired by the static topology. Rate groups: 1 kHz (teleop player, sim, arm driver, F/T
//! sensor, controller, in that order, so one cycle carries a reading through to a
//! command), 100 Hz (registration, as in the paper; the sequencer), 10 Hz (telemetry,
//! health, the services' own telemetry).

use arm_driver::ArmDriver;
use controller::HybridController;
use ft_sensor::FtSensor;
use kernel::component::{Ctx, PortNum};
use kernel::packet::{Body, Packet};
use kernel::svc::dispatcher::Dispatcher;
use kernel::svc::event_log::EventLog;
use kernel::svc::health::Health;
use kernel::svc::link::{Deframer, Frame, Framer};
use kernel::svc::param_db::ParamDb;
use kernel::svc::rate_group::RateGroups;
use kernel::svc::sequencer::Sequencer;
use kernel::svc::tlm_chan::TlmChan;
use kernel::{Component, ComponentKind, NoChannels, NoCommands, NoEvents, NoParams, Severity};
use registration::component::RegistrationComponent;
use sim_hw::SimComponent;
use teleop::TeleopPlayer;

/// The most distinct fault events the downlink keeps for the run summary.
pub const MAX_FAULT_KINDS: usize = 32;

/// The end of the downlink inside the deployment: in this closed-loop deployment the
/// frames go nowhere, but the downlink counts them and notes every fault event (WARNING_HI
/// or FATAL) that went down, for the run summary. A ground link (LCM) takes its place on
/// a real link.
#[derive(Debug, Default)]
pub struct Downlink {
    /// Frames sent down.
    pub frames: u64,
    /// Bytes sent down.
    pub bytes: u64,
    /// Fault events seen: (global event id, count).
    pub faults: heapless::Vec<(u32, u32), MAX_FAULT_KINDS>,
}

impl Downlink {
    /// Input port: one frame for the ground.
    pub fn on_frame(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, f: &Frame) {
        self.frames += 1;
        self.bytes += f.len() as u64;
        if let Ok(Packet {
            body: Body::Event(e),
            ..
        }) = Packet::decode(f)
        {
            if e.severity <= Severity::WarningHi {
                match self.faults.iter_mut().find(|x| x.0 == e.id) {
                    Some(x) => x.1 += 1,
                    None => {
                        let _ = self.faults.push((e.id, 1));
                    }
                }
            }
        }
    }
}

kernel::ports! {
    impl Downlink {
        sched [],
        inputs {
            /// One frame for the ground.
            sync on_frame: Frame [1],
        }
        /// Output ports of the downlink end (none).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs DownlinkOut {}
    }
}

impl Component for Downlink {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = DownlinkOut;
    type Cmd = NoCommands;
    type Event = NoEvents;
    type Tlm = NoChannels;
    type Param = NoParams;
}

kernel::topology! {
    /// The flight deployment of the robot.
    pub struct Flight {
        instances {
            sim: SimComponent = 0x1000 {
                Feedback[0] -> arm.on_feedback[0],
                Ft[0] -> ft.on_counts[0],
                DigIn[0] -> ctrl.on_dig_in[0],
            },
            arm: ArmDriver = 0x2000 {
                Command[0] -> sim.on_joint_cmd[0] feedback,
                State[0] -> ft.on_arm_state[0],
                State[1] -> ctrl.on_arm_state[0],
                State[2] -> reg.on_arm_state[0],
            },
            ft: FtSensor = 0x3000 {
                Wrench[0] -> ctrl.on_wrench[0],
                Wrench[1] -> reg.on_wrench[0],
            },
            ctrl: HybridController = 0x4000 { Target[0] -> arm.on_target[0] feedback },
            reg: RegistrationComponent = 0x5000 { Correction[0] -> ctrl.on_correction[0] feedback },
            teleop: TeleopPlayer = 0x6000 {
                Motion[0] -> ctrl.on_motion[0],
                Pong[0] -> health.on_pong[0],
            },
            cmd_disp: Dispatcher = 0x0100_0000 {
                Status[0] -> framer.on_response[0],
                Status[1] -> seq.on_status[0],
            },
            seq: Sequencer = 0x0101_0000 { Command[0] => cmd_disp.cmd_in[1] },
            evlog: EventLog = 0x0102_0000 { Event[0] -> framer.on_event[0] },
            tlm_chan: TlmChan = 0x0103_0000 { Packet[0] -> framer.on_tlm[0] },
            prm_db: ParamDb = 0x0104_0000 {},
            rg: RateGroups = 0x0105_0000 {},
            health: Health = 0x0106_0000 { Ping[0] => teleop.ping_in[0] },
            framer: Framer = 0x0107_0000 { Frame[0] -> downlink.on_frame[0] },
            deframer: Deframer = 0x0108_0000 { Command[0] -> cmd_disp.on_command[0] },
            downlink: Downlink = 0x0109_0000 {},
        }
        services {
            dispatcher: cmd_disp,
            event_log: evlog,
            telemetry: tlm_chan,
            params: prm_db,
            rate_groups: rg,
        }
        rate_groups(base_period_us = 1000) {
            1: [teleop, sim, arm, ft, ctrl],
            10: [reg, deframer, cmd_disp, seq],
            100: [tlm_chan, health, evlog, framer, prm_db],
        }
    }
}

impl Flight {
    /// The deployment's dictionary, as JSON.
    pub fn dictionary() -> serde_json::Value {
        kernel::dictionary::deployment_json(&Self::DEPLOYMENT)
    }

    /// The deployment drawn as a Graphviz graph (`flight topology --dot`).
    pub fn topology_dot() -> String {
        kernel::dictionary::to_dot(&Self::DEPLOYMENT)
    }

    /// The dictionary name of a global event id.
    pub fn event_name(id: u32) -> String {
        Self::INSTANCES
            .iter()
            .find_map(|i| {
                id.checked_sub(i.base)
                    .and_then(|l| i.event(l))
                    .map(|e| format!("{}.{}", i.name, kernel::dictionary::screaming(e.name)))
            })
            .unwrap_or_else(|| format!("{id:#x}"))
    }
}
