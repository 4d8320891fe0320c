//! The flight deployment: the components of the remote robot and the kernel's services,
//! wired by the static topology, generic over the hardware (`Flight<H: ArmHardware>`: a
//! real WAM/JR3 driver, or the test bed's simulated hardware; flight code never links the
//! simulator). It is built from a named configuration, [`FlightConfig`].
//!
//! Rate groups, each on its own thread in real time (the faster preempts the slower):
//! 1 kHz (teleop player, hardware, arm driver, F/T sensor, controller, and the arm
//! driver's actuation `arm.actuate`, in that order: the reading the hardware takes at tick
//! k gives the joint command of tick k, which the hardware applies at its next cycle, as
//! libbarrett reads, computes and writes in one cycle); 100 Hz (registration, as in the
//! paper; both links' receive and transmit paths, the dispatcher, the sequencer and the
//! event log, so that a command's response goes down in the cycle it is made); 10 Hz
//! (telemetry packing, health, parameters). What crosses between groups is queued as
//! declared: the arm's state and the wrench reach registration as latest values, its
//! correction reaches the controller as a latest value (at the start of the next 1 kHz
//! cycle), the pongs and the telemetry packets through FIFOs, the motion segments and the
//! pings through the async inputs' FIFOs; commands, events and responses through the
//! kernel's channels between groups (`kernel::cross`).
//!
//! Operator motion enters through the uplink path, as over the real link: each segment is
//! an uplink data product (`Body::Data`, see [`kernel::packet::DataPacket`]) that the
//! deframer routes from its data port [`MOTION_DATA_PORT`] to the teleop player's async
//! input. Not the `QUEUE_SEGMENT` command: at 50 segments per second its responses would
//! fill the downlink and the dispatcher's queue for nothing.
//!
//! The ground link (`components/link`, `ground/LINK.md`): every uplink frame goes through
//! the secure uplink (`uplink`: key id, MAC, freshness, anti-replay; refused frames counted
//! by reason, loss of signal holds with `ctrl.STOP` and `teleop.CLEAR`) to the deframer;
//! the framer's packets go to the secure downlink (`downlink`: responses and events before
//! telemetry, within a byte budget, sealed) whose transmit queue the transport drains. The
//! transport itself (LCM) is the runner's, outside the deployment.
//!
//! The F Prime link (`kernel::svc::fprime`), for the F Prime GDS: the event log and the
//! telemetry service feed the F Prime framer (`fp_framer`), which frames them for the GDS
//! once a transport attaches and passes them on to the native framer; bytes from the GDS go
//! to the F Prime deframer (`fp_deframer`), whose commands enter the dispatcher on its port
//! 2 (responses counted by `fp_framer`: the GDS reads the dispatcher's `OpCodeCompleted` /
//! `OpCodeError` events). Both links run together; the runner attaches the transports.

use arm_driver::ArmDriver;
use arm_io::ArmIo;
use controller::HybridController;
use ft_sensor::FtSensor;
use kernel::svc::dispatcher::Dispatcher;
use kernel::svc::event_log::EventLog;
use kernel::svc::fprime::{FprimeDeframer, FprimeFramer};
use kernel::svc::health::Health;
use kernel::svc::link::{Deframer, Framer};
use kernel::svc::param_db::ParamDb;
use kernel::svc::rate_group::RateGroups;
use kernel::svc::sequencer::Sequencer;
use kernel::svc::tlm_chan::TlmChan;
use link::{DownlinkConfig, LinkKey, SecureDownlink, SecureUplink, UplinkConfig};
use registration::component::RegistrationComponent;
use teleop::TeleopPlayer;
use wam::ArmHardware;
use wam::kinematics::WamModel;
use wam::{Jr3Scaling, ToolMass};

/// The deframer's data port whose products are the operator's motion segments (wired to
/// the teleop player's `seg_in`).
pub const MOTION_DATA_PORT: u8 = 0;

/// The deframer's data port whose products are steps of a sequence the ground uplinks
/// (wired to the sequencer's `on_load`, see `kernel::svc::sequencer::UploadStep`).
pub const SEQUENCE_DATA_PORT: u8 = 1;

/// The most distinct fault events the downlink keeps for the run summary.
pub const MAX_FAULT_KINDS: usize = link::downlink::MAX_FAULT_KINDS;

kernel::topology! {
    /// The flight deployment of the robot.
    pub struct Flight<H: ArmHardware> {
        instances {
            hw: ArmIo<H> = 0x1000 {
                Feedback[0] -> arm.on_feedback[0],
                Ft[0] -> ft.on_counts[0],
            },
            arm: ArmDriver = 0x2000 {
                Command[0] -> hw.on_joint_cmd[0] feedback,
                State[0] -> ft.on_arm_state[0],
                State[0] -> ctrl.on_arm_state[0],
                State[0] -> reg.on_arm_state[0] latest,
            },
            ft: FtSensor = 0x3000 {
                Wrench[0] -> ctrl.on_wrench[0],
                Wrench[1] -> reg.on_wrench[0] latest,
            },
            ctrl: HybridController = 0x4000 { Target[0] -> arm.on_target[0] },
            reg: RegistrationComponent = 0x5000 { Correction[0] -> ctrl.on_correction[0] latest },
            teleop: TeleopPlayer = 0x6000 {
                Motion[0] -> ctrl.on_motion[0],
                Pong[0] -> health.on_pong[0] fifo(4),
            },
            cmd_disp: Dispatcher = 0x0100_0000 {
                Status[0] -> framer.on_response[0],
                Status[1] -> seq.on_status[0],
                Status[2] -> fp_framer.on_response[0],
            },
            seq: Sequencer = 0x0101_0000 { Command[0] => cmd_disp.cmd_in[1] },
            evlog: EventLog = 0x0102_0000 { Event[0] -> fp_framer.on_event[0] },
            tlm_chan: TlmChan = 0x0103_0000 { Packet[0] -> fp_framer.on_tlm[0] fifo(64) },
            prm_db: ParamDb = 0x0104_0000 {},
            rg: RateGroups = 0x0105_0000 {},
            health: Health = 0x0106_0000 { Ping[0] => teleop.ping_in[0] },
            framer: Framer = 0x0107_0000 { Frame[0] -> downlink.on_frame[0] },
            uplink: SecureUplink = 0x010A_0000 {
                Packet[0] -> deframer.on_frame[0],
                Command[0] => cmd_disp.cmd_in[0],
            },
            deframer: Deframer = 0x0108_0000 {
                Command[0] -> cmd_disp.on_command[0],
                Data[0] => teleop.seg_in[0],
                Data[1] -> seq.on_load[0],
            },
            downlink: SecureDownlink = 0x0109_0000 {},
            fp_framer: FprimeFramer = 0x010B_0000 {
                Event[0] -> framer.on_event[0],
                Tlm[0] -> framer.on_tlm[0],
            },
            fp_deframer: FprimeDeframer = 0x010C_0000 { Command[0] -> cmd_disp.on_command[2] },
        }
        services {
            dispatcher: cmd_disp,
            event_log: evlog,
            telemetry: tlm_chan,
            params: prm_db,
            rate_groups: rg,
        }
        rate_groups(base_period_us = 1000) {
            1: [teleop, hw, arm, ft, ctrl, arm.actuate],
            10: [reg, uplink, deframer, fp_deframer, cmd_disp, seq, evlog, fp_framer, framer, downlink],
            100: [tlm_chan, health, prm_db],
        }
    }
}

/// The flight's telemetry channel groups for the downlink scheduler (`ground/LINK.md`):
/// group 0 (fast, control): every `ctrl` channel, `arm.Q`, `arm.TIP_POSE`, `ft.WRENCH`,
/// `reg.ALPHA_E_DEG`; group 2 (housekeeping): every service's channels (health, counters,
/// link: instance bases from `0x0100_0000`); group 1: the rest. Ids are instance base plus
/// local id, as in the deployment above.
pub fn flight_tlm_groups() -> link::TlmGroups {
    use link::GroupRule;
    const fn one(id: u32, group: u8) -> GroupRule {
        GroupRule {
            first: id,
            last: id,
            group,
        }
    }
    let rules = [
        GroupRule {
            first: 0x4000,
            last: 0x4fff,
            group: 0,
        },
        one(0x2000, 0), // arm.Q
        one(0x2007, 0), // arm.TIP_POSE
        one(0x3000, 0), // ft.WRENCH
        one(0x5000, 0), // reg.ALPHA_E_DEG
        GroupRule {
            first: 0x0100_0000,
            last: 0x01ff_ffff,
            group: 2,
        },
    ];
    link::TlmGroups::new(&rules, 1).unwrap_or_default()
}

/// The commands the secure uplink sends on loss of signal: (instance, command name).
pub const LOS_HOLD_COMMANDS: [(&str, &str); 2] = [("ctrl", "STOP"), ("teleop", "CLEAR")];

/// What the flight deployment is built from: the hardware and the robot's configuration
/// (its nominal model, the sensor's calibration and tool, the start-up sequence).
pub struct FlightConfig<H: ArmHardware> {
    /// The arm and its wrist sensor.
    pub hardware: H,
    /// The arm's nominal kinematic model (the arm driver's limits and kinematics, the
    /// controller's IK).
    pub model: WamModel,
    /// The JR3's calibration (counts to newtons and newton-metres).
    pub scaling: Jr3Scaling,
    /// The tool's mass properties (gravity compensation).
    pub tool: ToolMass,
    /// The cutter tip's distance from the sensor along the tool axis (m).
    pub tip_m: f64,
    /// The on-board sequencer's start-up sequence (text, one command a line), run by
    /// `seq.RUN`.
    pub startup_sequence: String,
    /// The health service's cycles without an answer to a ping that raise `PING_LATE`
    /// (it watches the components its ping ports are wired to).
    pub health_warn_cycles: u32,
    /// The ground link: its key and the state that survives restarts.
    pub link: LinkConfig,
}

/// The ground link's configuration (see `ground/LINK.md`).
#[derive(Clone, Debug)]
pub struct LinkConfig {
    /// The link key (both directions).
    pub key: LinkKey,
    /// The highest uplink sequence number accepted before (persisted): refused from now.
    pub uplink_floor: u64,
    /// The first downlink sequence number (above every one sent before).
    pub downlink_first_seq: u64,
    /// The Unix time (microseconds) of flight time zero.
    pub utc_offset_us: u64,
}

impl LinkConfig {
    /// The closed loop's in-process link: a fixed key (no bus outside the process, so no
    /// secret to keep), flight time zero at the Unix epoch, nothing persisted.
    pub fn in_process() -> Self {
        Self {
            key: LinkKey::new(*b"in-process closed-loop link key!"),
            uplink_floor: 0,
            downlink_first_seq: 1,
            utc_offset_us: 0,
        }
    }
}

impl<H: ArmHardware> FlightConfig<H> {
    /// A configuration with the defaults: the tip at the sensor, an empty start-up
    /// sequence, the health service warning after 3 cycles without an answer.
    pub fn new(hardware: H, model: WamModel, scaling: Jr3Scaling, tool: ToolMass) -> Self {
        Self {
            hardware,
            model,
            scaling,
            tool,
            tip_m: 0.0,
            startup_sequence: String::new(),
            health_warn_cycles: 3,
            link: LinkConfig::in_process(),
        }
    }
}

impl<H: ArmHardware> Flight<H> {
    /// Builds the deployment from its configuration (not started: call
    /// [`Flight::start`]). Fails if the start-up sequence does not parse or the
    /// registration estimator cannot be built.
    pub fn build(config: FlightConfig<H>) -> Result<Self, String> {
        // No start-up sequence (blank): an empty one, not an error.
        let parsed = if config.startup_sequence.trim().is_empty() {
            Ok(kernel::svc::sequencer::Sequence::new())
        } else {
            kernel::svc::sequencer::parse(&config.startup_sequence, Self::INSTANCES)
        };
        let seq = Sequencer::new(parsed);
        if let Some(e) = seq.load_error() {
            return Err(format!("start-up sequence: {e:?}"));
        }
        let reg = RegistrationComponent::new().map_err(|e| format!("registration: {e:?}"))?;
        let model = config.model;
        let op = |inst: &str, cmd: &str| {
            Self::INSTANCES
                .iter()
                .find(|i| i.name == inst)
                .and_then(|i| {
                    i.commands
                        .iter()
                        .find(|c| kernel::dictionary::screaming(c.name) == cmd)
                        .map(|c| i.base + c.local)
                })
                .ok_or_else(|| format!("no command {inst}.{cmd} for the loss-of-signal hold"))
        };
        let mut hold = heapless::Vec::new();
        for (inst, cmd) in LOS_HOLD_COMMANDS {
            let _ = hold.push(op(inst, cmd)?);
        }
        let l = config.link;
        Ok(Self::new(FlightParts {
            hw: ArmIo::new(config.hardware),
            arm: ArmDriver::new(model),
            ft: FtSensor::new(config.scaling, config.tool, config.tip_m),
            ctrl: HybridController::new(model),
            reg,
            teleop: TeleopPlayer::new(),
            cmd_disp: Dispatcher::new(),
            seq,
            evlog: EventLog::new(),
            tlm_chan: TlmChan::new(),
            prm_db: ParamDb::new(),
            rg: RateGroups::new(),
            health: Health::new(config.health_warn_cycles),
            framer: Framer::new(),
            uplink: SecureUplink::new(UplinkConfig {
                key: l.key.clone(),
                floor: l.uplink_floor,
                utc_offset_us: l.utc_offset_us,
                hold_opcodes: hold,
            }),
            deframer: Deframer::new(),
            downlink: SecureDownlink::new(DownlinkConfig {
                key: l.key,
                first_seq: l.downlink_first_seq,
                utc_offset_us: l.utc_offset_us,
                groups: flight_tlm_groups(),
            })
            .with_dictionary_hash(Self::dictionary_hash()),
            fp_framer: FprimeFramer::new(),
            fp_deframer: FprimeDeframer::new(Self::INSTANCES),
        }))
    }

    /// The deployment's dictionary, as JSON.
    pub fn dictionary() -> serde_json::Value {
        kernel::dictionary::deployment_json(&Self::DEPLOYMENT)
    }

    /// The deployment's dictionary as an F Prime JSON dictionary (for the F Prime GDS).
    pub fn fprime_dictionary() -> serde_json::Value {
        kernel::fprime_dict::to_json(&Self::DEPLOYMENT, env!("CARGO_PKG_VERSION"))
    }

    /// The hash of [`Flight::dictionary`] (`kernel::dictionary::hash`), downlinked on
    /// `downlink.DICTIONARY_HASH`. Computed at start-up (it allocates), never on the run
    /// path.
    pub fn dictionary_hash() -> u32 {
        kernel::dictionary::hash(&Self::dictionary())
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
