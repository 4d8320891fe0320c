//! Active components: a component on its own thread inside a deployment. Its inputs cross
//! to its thread through bounded channels, its outputs, events, telemetry and command
//! responses come back and are routed like any other's; in lockstep mode a run is
//! deterministic; a full channel refuses work and counts it.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::active::{Active, ActiveComponent};
use kernel::component::{CmdReply, CmdToken, Ctx, PortNum};
use kernel::packet::CommandPacket;
use kernel::svc::dispatcher::Dispatcher;
use kernel::svc::event_log::EventLog;
use kernel::svc::health::Health;
use kernel::svc::param_db::ParamDb;
use kernel::svc::rate_group::RateGroups;
use kernel::svc::tlm_chan::TlmChan;
use kernel::time::{Clock, SimClock};
use kernel::{
    CmdStatus, Component, ComponentKind, NoChannels, NoCommands, NoEvents, NoParams, Value,
};

kernel::commands! {
    /// Commands of the worker.
    pub enum WorkerCmd {
        /// Sets the gain (at most 10).
        SetGain = 0x00 { gain: u32 },
    }
}

kernel::events! {
    /// Events of the worker.
    pub enum WorkerEvent {
        /// The gain changed (emitted on the worker's thread).
        GainSet = 0x00 { gain: u32 } ActivityHi "gain set to {}",
        /// A message was handled (throttled).
        Handled = 0x01 { n: u32 } Diagnostic "handled {}" throttle 2,
    }
}

kernel::telemetry! {
    /// Channels of the worker.
    pub enum WorkerTlm {
        /// Messages handled.
        Handled = 0x00: u32,
    }
}

kernel::ports! {
    impl Worker {
        sched [schedule],
        inputs {}
        /// Output ports of the worker.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs WorkerOut {
            /// gain x input, with a flag: was it computed off the topology's thread?
            Product: (u64, bool) [1],
            /// The answer to a ping.
            Pong: u32 [1],
        }
    }
}

/// Multiplies what it gets by its gain, on its own thread.
pub struct Worker {
    gain: u32,
    handled: u32,
    main: std::thread::ThreadId,
    slow: bool,
}

impl Component for Worker {
    const KIND: ComponentKind = ComponentKind::Active;
    type Out = WorkerOut;
    type Cmd = WorkerCmd;
    type Event = WorkerEvent;
    type Tlm = WorkerTlm;
    type Param = NoParams;

    fn command(&mut self, ctx: &mut Ctx<'_, Self>, cmd: WorkerCmd, _t: CmdToken) -> CmdReply {
        match cmd {
            WorkerCmd::SetGain { gain } if gain <= 10 => {
                self.gain = gain;
                ctx.event(WorkerEvent::GainSet { gain });
                CmdReply::Done(CmdStatus::Ok)
            }
            WorkerCmd::SetGain { .. } => CmdReply::Done(CmdStatus::ValidationError),
        }
    }

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        ctx.tlm(WorkerTlm::Handled(self.handled));
    }
}

impl ActiveComponent for Worker {
    type Msg = u32;

    fn handle(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, msg: u32) {
        if self.slow {
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        self.handled += 1;
        ctx.event(WorkerEvent::Handled { n: self.handled });
        let off_main = std::thread::current().id() != self.main;
        ctx.send(WorkerOut::Product(
            0,
            (u64::from(msg) * u64::from(self.gain), off_main),
        ));
    }

    fn pong(port: PortNum, key: u32) -> Option<WorkerOut> {
        Some(WorkerOut::Pong(port, key))
    }
}

kernel::ports! {
    impl Source {
        sched [schedule],
        inputs {}
        /// Output ports of the source.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs SourceOut {
            /// 1, 2, 3, ... one per tick.
            Value: u32 [1],
        }
    }
}

/// Sends 1, 2, 3, ... one per tick.
#[derive(Default)]
pub struct Source {
    n: u32,
}

impl Component for Source {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = SourceOut;
    type Cmd = NoCommands;
    type Event = NoEvents;
    type Tlm = NoChannels;
    type Param = NoParams;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        self.n += 1;
        ctx.send(SourceOut::Value(0, self.n));
    }
}

/// Collects what the worker sends.
#[derive(Default)]
pub struct Collector {
    /// Products received, in order.
    pub got: Vec<(u64, bool)>,
}

impl Collector {
    /// Input port: a product.
    pub fn on_product(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, v: &(u64, bool)) {
        self.got.push(*v);
    }

    /// Input port: command responses (the ground).
    pub fn on_status(
        &mut self,
        _ctx: &mut Ctx<'_, Self>,
        _port: PortNum,
        _r: &kernel::bus::CmdResponse,
    ) {
    }
}

kernel::ports! {
    impl Collector {
        sched [],
        inputs {
            /// A product.
            sync on_product: (u64, bool) [1],
            /// Command responses (the ground).
            sync on_status: kernel::bus::CmdResponse [1],
        }
        /// Output ports of the collector (none).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs CollectorOut {}
    }
}

impl Component for Collector {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = CollectorOut;
    type Cmd = NoCommands;
    type Event = NoEvents;
    type Tlm = NoChannels;
    type Param = NoParams;
}

kernel::topology! {
    /// A deployment with an active component.
    pub struct WithActive {
        instances {
            source: Source = 0x1000 { Value[0] => worker.input[0] },
            worker: Active<Worker> = 0x2000 {
                Product[0] -> collector.on_product[0],
                Pong[0] -> health.on_pong[0] fifo(4),
            },
            collector: Collector = 0x3000 {},
            cmd_disp: Dispatcher = 0x0100_0000 { Status[0] -> collector.on_status[0] fifo(16) },
            evlog: EventLog = 0x0101_0000 {},
            tlm_chan: TlmChan = 0x0102_0000 {},
            prm_db: ParamDb = 0x0103_0000 {},
            rg: RateGroups = 0x0104_0000 {},
            health: Health = 0x0105_0000 { Ping[0] => worker.ping_in[0] },
        }
        services {
            dispatcher: cmd_disp,
            event_log: evlog,
            telemetry: tlm_chan,
            params: prm_db,
            rate_groups: rg,
        }
        rate_groups(base_period_us = 1000) {
            1: [source, worker],
            10: [health, tlm_chan, evlog, cmd_disp, prm_db],
        }
    }
}

fn deployment(lockstep: bool) -> WithActive {
    deployment_with(lockstep, false)
}

fn deployment_with(lockstep: bool, slow: bool) -> WithActive {
    let w = Worker {
        gain: 3,
        handled: 0,
        main: std::thread::current().id(),
        slow,
    };
    // The topology starts its thread (named `worker`, base 0x2000) when it wires it.
    let active = Active::new(w).lockstep(lockstep);
    let mut t = WithActive::new(WithActiveParts {
        source: Source::default(),
        worker: active,
        collector: Collector::default(),
        cmd_disp: Dispatcher::new(),
        evlog: EventLog::new(),
        tlm_chan: TlmChan::new(),
        prm_db: ParamDb::new(),
        rg: RateGroups::new(),
        health: Health::new(3),
    });
    t.start();
    t
}

fn run(t: &mut WithActive, clock: &mut SimClock, ticks: u64) {
    for _ in 0..ticks {
        t.tick(clock.now());
        clock.step(1000);
    }
}

#[test]
fn inputs_are_handled_on_the_components_own_thread_and_outputs_come_back() {
    let mut t = deployment(true);
    let mut clock = SimClock::new();
    run(&mut t, &mut clock, 200);
    let got = &t.collector.comp.got;
    // In lockstep each value comes back in the tick it was sent.
    assert_eq!(got.len(), 200);
    assert!(
        got.iter().all(|&(_, off_main)| off_main),
        "handled on the topology's thread"
    );
    assert_eq!(
        got.iter().map(|g| g.0).collect::<Vec<_>>(),
        (1..=200u64).map(|n| 3 * n).collect::<Vec<_>>()
    );
    // Its telemetry crossed back too, and it answers health pings.
    let handled = t.telemetry().find(|s| s.id == 0x2000).unwrap();
    assert!(
        matches!(handled.value.as_scalar(), Some(Value::U32(n)) if n >= 199),
        "{handled:?}"
    );
    let late = t.telemetry().find(|s| s.id == 0x0105_0000).unwrap();
    assert_eq!(late.value, Value::U32(0));
}

#[test]
fn commands_are_answered_from_its_thread() {
    let mut t = deployment(true);
    let mut clock = SimClock::new();
    run(&mut t, &mut clock, 5);
    let mut buf = [0u8; 8];
    let n = postcard::to_slice(&5u32, &mut buf).unwrap().len();
    t.command(0, CommandPacket::new(0x2000, 1, &buf[..n]).unwrap());
    let n = postcard::to_slice(&50u32, &mut buf).unwrap().len();
    t.command(0, CommandPacket::new(0x2000, 2, &buf[..n]).unwrap());
    run(&mut t, &mut clock, 20);
    let last = *t.collector.comp.got.last().unwrap();
    assert_eq!(last.0 % 5, 0, "the new gain is in effect: {last:?}");
    // One OK, one VALIDATION_ERROR; the event emitted on the worker's thread was logged.
    assert_eq!(
        t.evlog.comp.counts()[kernel::Severity::ActivityHi as usize],
        1
    );
    let errors = t.telemetry().find(|s| s.id == 0x0100_0001).unwrap();
    assert_eq!(errors.value, Value::U32(1));
}

#[test]
fn lockstep_runs_are_deterministic() {
    let go = || {
        let mut t = deployment(true);
        let mut clock = SimClock::new();
        run(&mut t, &mut clock, 300);
        t.collector.comp.got.clone()
    };
    assert_eq!(go(), go());
}

#[test]
fn a_full_channel_refuses_work_and_counts_it() {
    // A slow worker (2 ms a message) and 100 values at once into a channel of 32.
    let mut t = deployment_with(false, true);
    for k in 0..100 {
        let _ = t.worker.comp.input.push((0, k));
    }
    assert!(t.worker.comp.refused() > 0, "a bounded channel must refuse");
    assert!(t.worker.comp.refused() < 100);
    // And the deployment goes on.
    let mut clock = SimClock::new();
    run(&mut t, &mut clock, 10);
}

#[test]
fn throttle_clear_reaches_the_components_thread() {
    let mut t = deployment(true);
    let mut clock = SimClock::new();
    run(&mut t, &mut clock, 20);
    let diag = |t: &WithActive| t.evlog.comp.counts()[kernel::Severity::Diagnostic as usize];
    assert_eq!(diag(&t), 2, "throttled at 2");
    t.command(0, CommandPacket::new(0x2000 + 0x0FFF, 7, &[]).unwrap());
    run(&mut t, &mut clock, 20);
    assert_eq!(diag(&t), 4, "two more after the clear");
}

/// Run to completion holds for an active member too: in lockstep, what its thread sent is
/// re-emitted and delivered before the next member runs.
#[test]
fn an_active_members_outputs_are_delivered_before_the_next_member_runs() {
    let mut t = deployment(true);
    let mut clock = SimClock::new();
    let mut after_worker = 0u32;
    for _ in 0..200 {
        t.tick_traced(clock.now(), |undelivered, member| {
            assert_eq!(undelivered, 0, "after {member}: messages left undelivered");
            if member == "worker" {
                after_worker += 1;
            }
        });
        clock.step(1000);
    }
    assert_eq!(after_worker, 200);
    assert!(
        t.worker.comp.is_running(),
        "the topology started its thread when it wired it"
    );
    assert!(t.collector.comp.got.len() >= 190, "the products came back");
}
