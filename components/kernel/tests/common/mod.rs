//! A test deployment: one toy component with every kind of port, the sequencer and every
//! kernel service, wired as a flight deployment would be, with a loopback ground that
//! decodes what comes down the link (allocation-free, so the no-allocation test can use it).
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::bus::{CmdResponse, EventRecord};
use kernel::component::{AsyncPort, CmdReply, CmdToken, Ctx, PortNum};
use kernel::packet::{Body, CommandPacket, Packet, TlmEntry};
use kernel::svc::dispatcher::Dispatcher;
use kernel::svc::event_log::EventLog;
use kernel::svc::health::Health;
use kernel::svc::link::{Deframer, Frame, Framer};
use kernel::svc::param_db::ParamDb;
use kernel::svc::rate_group::RateGroups;
use kernel::svc::sequencer::Sequencer;
use kernel::svc::tlm_chan::TlmChan;
use kernel::time::{Time, TimeBase};
use kernel::{CmdStatus, Component, ComponentKind, NoChannels, NoCommands, NoEvents, NoParams};

kernel::commands! {
    /// Commands of the toy.
    pub enum ToyCmd {
        /// Sets the value (at most 100).
        Set = 0x00 { value: u32 [0, 100, "counts"] },
        /// Always fails while executing.
        Fail = 0x01 {},
        /// Never answers (left pending).
        Hold = 0x02 {},
        /// Emits the throttled `Noise` event `count` times.
        Spam = 0x03 { count: u8 },
    }
}

kernel::events! {
    /// Events of the toy.
    pub enum ToyEvent {
        /// The value was set.
        ValueSet = 0x00 { value: u32 } ActivityLo "value set to {}",
        /// Noise, throttled.
        Noise = 0x01 { n: u32 } Diagnostic "noise {}" throttle 3,
    }
}

kernel::telemetry! {
    /// Channels of the toy.
    pub enum ToyTlm {
        /// The value.
        Value = 0x00: u32 [on_change],
        /// Ticks seen.
        Ticks = 0x01: u32,
        /// The gain parameter.
        Gain = 0x02: f64 [on_change],
    }
}

kernel::params! {
    /// Parameters of the toy.
    pub enum ToyParam {
        /// A gain.
        Gain = 0x00: f64 = 1.0, range(0.0, 10.0),
    }
}

kernel::ports! {
    impl Toy {
        sched [schedule],
        inputs {
            /// Health pings.
            async ping_in: u32 [1] depth(2) optional,
            /// Numbers to add up.
            async data_in: u32 [1] depth(8) optional,
        }
        /// Output ports of the toy.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs ToyOut {
            /// Answers to health pings.
            Pong: u32 [1],
            /// The value, every tick.
            Value: u32 [1],
        }
    }
}

/// A queued toy component.
#[derive(Debug, Default)]
pub struct Toy {
    /// Async input: health pings.
    pub ping_in: AsyncPort<u32, 2>,
    /// Async input: numbers to add up.
    pub data_in: AsyncPort<u32, 8>,
    /// The value.
    pub value: u32,
    /// Successful `Set` commands.
    pub sets: u32,
    /// Commands left pending by `Hold`.
    pub held: heapless::Vec<CmdToken, 64>,
    /// The gain parameter.
    pub gain: f64,
    /// Ticks seen.
    pub ticks: u32,
    /// Sum of `data_in`.
    pub sum: u64,
}

impl Component for Toy {
    const KIND: ComponentKind = ComponentKind::Queued;
    type Out = ToyOut;
    type Cmd = ToyCmd;
    type Event = ToyEvent;
    type Tlm = ToyTlm;
    type Param = ToyParam;

    fn dispatch(&mut self, ctx: &mut Ctx<'_, Self>) {
        while let Some((port, key)) = self.ping_in.pop() {
            ctx.send(ToyOut::Pong(port, key));
        }
        while let Some((_, v)) = self.data_in.pop() {
            self.sum += u64::from(v);
        }
    }

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        self.ticks = self.ticks.wrapping_add(1);
        ctx.tlm(ToyTlm::Ticks(self.ticks));
        ctx.tlm(ToyTlm::Value(self.value));
        ctx.tlm(ToyTlm::Gain(self.gain));
        ctx.send(ToyOut::Value(0, self.value));
    }

    fn command(&mut self, ctx: &mut Ctx<'_, Self>, cmd: ToyCmd, token: CmdToken) -> CmdReply {
        match cmd {
            ToyCmd::Set { value } => {
                self.value = value;
                self.sets += 1;
                ctx.event(ToyEvent::ValueSet { value });
                CmdReply::Done(CmdStatus::Ok)
            }
            ToyCmd::Fail {} => CmdReply::Done(CmdStatus::ExecutionError),
            ToyCmd::Hold {} => match self.held.push(token) {
                Ok(()) => CmdReply::Pending,
                Err(_) => CmdReply::Done(CmdStatus::Busy),
            },
            ToyCmd::Spam { count } => {
                for n in 0..u32::from(count) {
                    ctx.event(ToyEvent::Noise { n });
                }
                CmdReply::Done(CmdStatus::Ok)
            }
        }
    }

    fn set_param(&mut self, _ctx: &mut Ctx<'_, Self>, p: ToyParam) -> Result<(), CmdStatus> {
        match p {
            ToyParam::Gain(g) => self.gain = g,
        }
        Ok(())
    }
}

/// A passive sink for the toy's value (a sync connection).
#[derive(Debug, Default)]
pub struct Sink {
    /// Values received.
    pub received: u64,
    /// The last value.
    pub last: u32,
}

impl Sink {
    /// Input port: a value.
    pub fn on_value(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, v: &u32) {
        self.received += 1;
        self.last = *v;
    }
}

kernel::ports! {
    impl Sink {
        sched [schedule],
        inputs {
            /// A value.
            sync on_value: u32 [1],
        }
        /// Output ports of the sink (none).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs SinkOut {}
    }
}

impl Component for Sink {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = SinkOut;
    type Cmd = NoCommands;
    type Event = NoEvents;
    type Tlm = NoChannels;
    type Param = NoParams;
}

/// How many events, responses and channel values the ground keeps.
pub const KEEP: usize = 256;

/// The loopback ground: decodes every frame that comes down (allocation-free).
#[derive(Debug, Default)]
pub struct Ground {
    /// Frames received.
    pub frames: u64,
    /// Frames that did not decode.
    pub bad: u64,
    /// Events, oldest first (the latest [`KEEP`]).
    pub events: heapless::Deque<EventRecord, KEEP>,
    /// Responses, oldest first (the latest [`KEEP`]).
    pub responses: heapless::Deque<CmdResponse, KEEP>,
    /// The latest value of each channel seen.
    pub tlm: heapless::Vec<TlmEntry, KEEP>,
    /// Telemetry packets received.
    pub tlm_packets: u64,
}

impl Ground {
    /// Input port: a downlinked frame.
    pub fn on_frame(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, f: &Frame) {
        self.frames += 1;
        match Packet::decode(f) {
            Ok(Packet {
                body: Body::Event(e),
                ..
            }) => {
                if self.events.is_full() {
                    let _ = self.events.pop_front();
                }
                let _ = self.events.push_back(e);
            }
            Ok(Packet {
                body: Body::Response(r),
                ..
            }) => {
                if self.responses.is_full() {
                    let _ = self.responses.pop_front();
                }
                let _ = self.responses.push_back(r);
            }
            Ok(Packet {
                body: Body::Telemetry(t),
                ..
            }) => {
                self.tlm_packets += 1;
                for e in t.entries {
                    match self.tlm.iter_mut().find(|x| x.id == e.id) {
                        Some(x) => *x = e,
                        None => {
                            let _ = self.tlm.push(e);
                        }
                    }
                }
            }
            _ => self.bad += 1,
        }
    }
}

kernel::ports! {
    impl Ground {
        sched [],
        inputs {
            /// A downlinked frame.
            sync on_frame: Frame [1],
        }
        /// Output ports of the ground (none).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs GroundOut {}
    }
}

impl Component for Ground {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = GroundOut;
    type Cmd = NoCommands;
    type Event = NoEvents;
    type Tlm = NoChannels;
    type Param = NoParams;
}

kernel::topology! {
    /// The test deployment.
    pub struct TestDeployment {
        instances {
            toy: Toy = 0x1000 {
                Pong[0] -> health.on_pong[0] fifo(4),
                Value[0] -> sink.on_value[0] fifo(16),
            },
            sink: Sink = 0x2000 {},
            seq: Sequencer = 0x3000 { Command[0] => cmd_disp.cmd_in[1] },
            cmd_disp: Dispatcher = 0x0100_0000 {
                Status[0] -> framer.on_response[0] fifo(16),
                Status[1] -> seq.on_status[0],
            },
            evlog: EventLog = 0x0101_0000 { Event[0] -> framer.on_event[0] fifo(64) },
            tlm_chan: TlmChan = 0x0102_0000 { Packet[0] -> framer.on_tlm[0] },
            prm_db: ParamDb = 0x0103_0000 {},
            rg: RateGroups = 0x0104_0000 {},
            health: Health = 0x0105_0000 { Ping[0] => toy.ping_in[0] },
            framer: Framer = 0x0106_0000 { Frame[0] -> ground.on_frame[0] },
            deframer: Deframer = 0x0107_0000 { Command[0] => cmd_disp.cmd_in[0] },
            ground: Ground = 0x0108_0000 {},
        }
        services {
            dispatcher: cmd_disp,
            event_log: evlog,
            telemetry: tlm_chan,
            params: prm_db,
            rate_groups: rg,
        }
        rate_groups(base_period_us = 1000) {
            1: [toy, cmd_disp, seq, deframer],
            10: [evlog, health, prm_db, sink],
            100: [tlm_chan, framer],
        }
    }
}

/// Opcode of the toy's `Set`.
pub const TOY_SET: u32 = 0x1000;
/// Opcode of the toy's `Fail`.
pub const TOY_FAIL: u32 = 0x1001;
/// Opcode of the toy's `Hold`.
pub const TOY_HOLD: u32 = 0x1002;
/// Opcode of the toy's `Spam`.
pub const TOY_SPAM: u32 = 0x1003;
/// Opcode of the toy's `GAIN_PRM_SET`.
pub const TOY_GAIN_SET: u32 = 0x1000 + kernel::defs::PRM_SET_BASE;
/// Opcode of the sequencer's `RUN`.
pub const SEQ_RUN: u32 = 0x3000;
/// Opcode of the sequencer's `CANCEL`.
pub const SEQ_CANCEL: u32 = 0x3001;
/// Opcode of the parameter database's `SAVE_FILE`.
pub const PRM_SAVE: u32 = 0x0103_0000;

/// A test deployment running `seq`, with its parameters in `params` (if any).
pub fn deployment(seq: Sequencer, params: Option<&std::path::Path>) -> Box<TestDeployment> {
    let prm_db = match params {
        Some(p) => ParamDb::with_file(p),
        None => ParamDb::new(),
    };
    Box::new(TestDeployment::new(TestDeploymentParts {
        toy: Toy::default(),
        sink: Sink::default(),
        seq,
        cmd_disp: Dispatcher::new(),
        evlog: EventLog::new(),
        tlm_chan: TlmChan::new(),
        prm_db,
        rg: RateGroups::new(),
        health: Health::new(3),
        framer: Framer::new(),
        deframer: Deframer::new(),
        ground: Ground::default(),
    }))
}

/// A deployment without a sequence or parameter file, started.
pub fn started() -> Box<TestDeployment> {
    let mut d = deployment(Sequencer::from_text("", TestDeployment::INSTANCES), None);
    d.start();
    d
}

/// Encodes a command frame as the ground sends it.
pub fn frame(opcode: u32, seq: u32, args: &[u8]) -> Vec<u8> {
    let cmd = CommandPacket::new(opcode, seq, args).expect("arguments fit");
    let pkt = Packet::new(seq, Time::zero(TimeBase::Sim), Body::Command(cmd));
    let mut buf = [0u8; 512];
    let n = pkt.encode(&mut buf).expect("a command packet encodes");
    buf[..n].to_vec()
}

impl TestDeployment {
    /// Hands received bytes to the deframer, as the transport does, and routes.
    pub fn uplink(&mut self, bytes: &[u8]) {
        let (c, mut ctx) = self.deframer.split(&mut self.bus);
        c.on_bytes(&mut ctx, 0, bytes);
        self.propagate();
    }

    /// Sends a command up the link.
    pub fn send(&mut self, opcode: u32, seq: u32, args: &[u8]) {
        let f = frame(opcode, seq, args);
        self.uplink(&f);
    }

    /// Runs `n` ticks of simulated time, going on from the tick count.
    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            let now = Time::from_micros(TimeBase::Sim, self.ticks * Self::BASE_PERIOD_US);
            self.tick(now);
        }
    }

    /// The dictionary name (`instance.EVENT`) of an event record.
    pub fn event_name(e: &EventRecord) -> String {
        for i in Self::INSTANCES {
            if let Some(d) = e.id.checked_sub(i.base).and_then(|l| i.event(l)) {
                return format!("{}.{}", i.name, kernel::dictionary::screaming(d.name));
            }
        }
        format!("unknown {:#x}", e.id)
    }

    /// The names of the events the ground received, in order.
    pub fn ground_events(&self) -> Vec<String> {
        self.ground
            .comp
            .events
            .iter()
            .map(Self::event_name)
            .collect()
    }

    /// The events the ground received with this dictionary name.
    pub fn ground_events_named(&self, name: &str) -> Vec<EventRecord> {
        self.ground
            .comp
            .events
            .iter()
            .filter(|e| Self::event_name(e) == name)
            .cloned()
            .collect()
    }

    /// The response the ground received to the command with sequence number `seq`.
    pub fn response(&self, seq: u32) -> Option<CmdStatus> {
        self.ground
            .comp
            .responses
            .iter()
            .find(|r| r.seq == seq)
            .map(|r| r.status)
    }

    /// The latest value of a scalar channel the ground received, by dictionary name.
    pub fn ground_tlm(&self, name: &str) -> Option<kernel::Value> {
        self.ground_tlm_value(name).and_then(|v| v.as_scalar())
    }

    /// The latest value of a channel (any shape) the ground received, by dictionary name.
    pub fn ground_tlm_value(&self, name: &str) -> Option<kernel::TlmValue> {
        self.ground
            .comp
            .tlm
            .iter()
            .find(|e| {
                kernel::dictionary::channel_name(Self::INSTANCES, e.id).as_deref() == Some(name)
            })
            .map(|e| e.value)
    }
}
