//! The example deployment: a counter feeds a queued doubler, which feeds an accumulator;
//! the kernel's services (dispatcher, event log, telemetry, parameters, rate groups,
//! health, framer and deframer) are wired around them, and a loopback "ground" collects
//! the downlinked frames.

use kernel::component::{AsyncPort, CmdReply, CmdToken, Ctx, PortNum};
use kernel::svc::dispatcher::Dispatcher;
use kernel::svc::event_log::EventLog;
use kernel::svc::health::Health;
use kernel::svc::link::{Deframer, Frame, Framer};
use kernel::svc::param_db::ParamDb;
use kernel::svc::rate_group::RateGroups;
use kernel::svc::tlm_chan::TlmChan;
use kernel::{CmdStatus, Component, ComponentKind, NoChannels, NoCommands, NoEvents, NoParams};

kernel::commands! {
    /// Commands of the counter.
    pub enum CounterCmd {
        /// Sets the count back to zero.
        Reset = 0x00 {},
    }
}

kernel::params! {
    /// Parameters of the counter.
    pub enum CounterParam {
        /// How much the count grows each tick.
        Step = 0x00: u32 = 1, range(1, 100),
    }
}

kernel::telemetry! {
    /// Channels of the counter.
    pub enum CounterTlm {
        /// The count.
        Count = 0x00: u32,
    }
}

kernel::events! {
    /// Events of the counter.
    pub enum CounterEvent {
        /// The count was reset.
        WasReset = 0x00 { from: u32 } ActivityHi "count reset from {}",
    }
}

kernel::ports! {
    impl Counter {
        sched [schedule],
        inputs {}
        /// Output ports of the counter.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs CounterOut {
            /// The count, every tick.
            Value: u32 [1],
        }
    }
}

/// Counts by its step each tick and sends the count.
#[derive(Debug, Default)]
pub struct Counter {
    count: u32,
    step: u32,
}

impl Component for Counter {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = CounterOut;
    type Cmd = CounterCmd;
    type Event = CounterEvent;
    type Tlm = CounterTlm;
    type Param = CounterParam;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        self.count = self.count.wrapping_add(self.step);
        ctx.send(CounterOut::Value(0, self.count));
        ctx.tlm(CounterTlm::Count(self.count));
    }

    fn command(&mut self, ctx: &mut Ctx<'_, Self>, cmd: CounterCmd, _t: CmdToken) -> CmdReply {
        match cmd {
            CounterCmd::Reset {} => {
                ctx.event(CounterEvent::WasReset { from: self.count });
                self.count = 0;
                CmdReply::Done(CmdStatus::Ok)
            }
        }
    }

    fn set_param(&mut self, _ctx: &mut Ctx<'_, Self>, p: CounterParam) -> Result<(), CmdStatus> {
        match p {
            CounterParam::Step(s) => self.step = s,
        }
        Ok(())
    }
}

kernel::ports! {
    impl Doubler {
        sched [schedule],
        inputs {
            /// Values to double.
            async input: u32 [1] depth(8),
            /// Health pings.
            async ping_in: u32 [1] depth(2) optional,
        }
        /// Output ports of the doubler.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs DoublerOut {
            /// Twice each input.
            Doubled: u64 [1],
            /// The answer to a health ping.
            Pong: u32 [1],
        }
    }
}

/// A queued component: doubles what arrives on its async input when dispatched.
#[derive(Debug, Default)]
pub struct Doubler {
    /// Async input: values to double.
    pub input: AsyncPort<u32, 8>,
    /// Async input: health pings.
    pub ping_in: AsyncPort<u32, 2>,
}

impl Component for Doubler {
    const KIND: ComponentKind = ComponentKind::Queued;
    type Out = DoublerOut;
    type Cmd = NoCommands;
    type Event = NoEvents;
    type Tlm = NoChannels;
    type Param = NoParams;

    fn dispatch(&mut self, ctx: &mut Ctx<'_, Self>) {
        while let Some((_, v)) = self.input.pop() {
            ctx.send(DoublerOut::Doubled(0, u64::from(v) * 2));
        }
        while let Some((port, key)) = self.ping_in.pop() {
            ctx.send(DoublerOut::Pong(port, key));
        }
    }
}

kernel::telemetry! {
    /// Channels of the accumulator.
    pub enum AccumulatorTlm {
        /// The sum of all inputs.
        Sum = 0x00: u64,
    }
}

kernel::events! {
    /// Events of the accumulator.
    pub enum AccumulatorEvent {
        /// The sum passed the threshold.
        ThresholdPassed = 0x00 { sum: u64, threshold: u64 } WarningLo "sum {} passed {}",
    }
}

kernel::params! {
    /// Parameters of the accumulator.
    pub enum AccumulatorParam {
        /// The sum that raises the event.
        Threshold = 0x00: u64 = 1000, range(1, 1000000000),
    }
}

/// Sums its inputs; tells once when the sum passes a threshold.
#[derive(Debug, Default)]
pub struct Accumulator {
    sum: u64,
    threshold: u64,
    passed: bool,
}

impl Accumulator {
    /// Input port: a value to add.
    pub fn on_value(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, v: &u64) {
        self.sum = self.sum.saturating_add(*v);
        if !self.passed && self.sum > self.threshold {
            self.passed = true;
            ctx.event(AccumulatorEvent::ThresholdPassed {
                sum: self.sum,
                threshold: self.threshold,
            });
        }
        ctx.tlm(AccumulatorTlm::Sum(self.sum));
    }
}

kernel::ports! {
    impl Accumulator {
        sched [schedule],
        inputs {
            /// A value to add.
            sync on_value: u64 [1],
        }
        /// Output ports of the accumulator (none).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs AccumulatorOut {}
    }
}

impl Component for Accumulator {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = AccumulatorOut;
    type Cmd = NoCommands;
    type Event = AccumulatorEvent;
    type Tlm = AccumulatorTlm;
    type Param = AccumulatorParam;

    fn set_param(
        &mut self,
        _ctx: &mut Ctx<'_, Self>,
        p: AccumulatorParam,
    ) -> Result<(), CmdStatus> {
        match p {
            AccumulatorParam::Threshold(t) => self.threshold = t,
        }
        Ok(())
    }
}

/// The loopback ground: keeps the frames the deployment downlinks (bounded).
#[derive(Debug, Default)]
pub struct Ground {
    /// Frames received, oldest first (at most [`Ground::KEEP`]).
    pub frames: heapless::Deque<Frame, 128>,
    /// Frames received in all.
    pub received: u64,
}

impl Ground {
    /// How many frames the ground keeps.
    pub const KEEP: usize = 128;

    /// Input port: one downlinked frame.
    pub fn on_frame(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, f: &Frame) {
        self.received += 1;
        if self.frames.is_full() {
            let _ = self.frames.pop_front();
        }
        let _ = self.frames.push_back(f.clone());
    }
}

kernel::ports! {
    impl Ground {
        sched [],
        inputs {
            /// One downlinked frame.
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
    /// The example deployment.
    pub struct Example {
        instances {
            counter: Counter = 0x1000 { Value[0] => doubler.input[0] },
            doubler: Doubler = 0x2000 {
                Doubled[0] -> acc.on_value[0] fifo(16),
                Pong[0] -> health.on_pong[0] fifo(4),
            },
            acc: Accumulator = 0x3000 {},
            cmd_disp: Dispatcher = 0x0100_0000 { Status[0] -> framer.on_response[0] },
            evlog: EventLog = 0x0101_0000 { Event[0] -> framer.on_event[0] },
            tlm_chan: TlmChan = 0x0102_0000 { Packet[0] -> framer.on_tlm[0] },
            prm_db: ParamDb = 0x0103_0000 {},
            rg: RateGroups = 0x0104_0000 {},
            health: Health = 0x0105_0000 { Ping[0] => doubler.ping_in[0] },
            framer: Framer = 0x0106_0000 { Frame[0] -> ground.on_frame[0] },
            deframer: Deframer = 0x0107_0000 { Command[0] -> cmd_disp.on_command[0] },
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
            1: [counter, doubler],
            10: [acc],
            100: [deframer, health, tlm_chan, evlog, cmd_disp, framer, prm_db],
        }
    }
}

impl Example {
    /// The example deployment with its parameter file at `params` (or none).
    pub fn build(params: Option<&std::path::Path>) -> Self {
        let prm_db = match params {
            Some(p) => ParamDb::with_file(p),
            None => ParamDb::new(),
        };
        Example::new(ExampleParts {
            counter: Counter::default(),
            doubler: Doubler::default(),
            acc: Accumulator::default(),
            cmd_disp: Dispatcher::new(),
            evlog: EventLog::new(),
            tlm_chan: TlmChan::new(),
            prm_db,
            rg: RateGroups::new(),
            health: Health::new(3),
            framer: Framer::new(),
            deframer: Deframer::new(),
            ground: Ground::default(),
        })
    }

    /// The dictionary of the example deployment, as JSON.
    pub fn dictionary() -> serde_json::Value {
        kernel::dictionary::deployment_json(&Self::DEPLOYMENT)
    }
}
