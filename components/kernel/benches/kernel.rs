//! Benchmarks of the kernel's control path: a sync port call through a topology (against a
//! direct call), a queued port call, command dispatch, an event, a telemetry update with
//! packing, and a packet encode + decode. `cargo bench -p kernel --bench kernel`.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use kernel::bus::{Bus, EventRecord};
use kernel::component::{AsyncPort, Ctx, Outbox, PortNum, Slot};
use kernel::packet::{Body, CommandPacket, MAX_PACKET, Packet, TlmEntry, TlmPacket};
use kernel::svc::TelemetryService;
use kernel::svc::dispatcher::Dispatcher;
use kernel::svc::event_log::EventLog;
use kernel::svc::param_db::ParamDb;
use kernel::svc::rate_group::{NoOut, RateGroups};
use kernel::svc::tlm_chan::{TlmChan, TlmChanOut};
use kernel::time::{Time, TimeBase};
use kernel::{
    Component, ComponentKind, NoChannels, NoCommands, NoEvents, NoParams, Pose, Quat, Severity,
    Vec3,
};
use std::time::Duration;

// ------------------------------------------------------------- a minimal deployment

kernel::ports! {
    impl Src {
        sched [schedule],
        inputs {}
        /// Output ports of the source.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs SrcOut {
            /// To a sync input.
            Sync: u64 [1],
            /// To an async input.
            Queued: u64 [1],
        }
    }
}

kernel::events! {
    /// Events of the source.
    pub enum SrcEvent {
        /// Something happened.
        Happened = 0x00 { a: u32, b: f64 } ActivityLo "happened {} {}",
    }
}

kernel::commands! {
    /// Commands of the source.
    pub enum SrcCmd {
        /// Adds to a counter.
        Add = 0x00 { n: u32 },
    }
}

#[derive(Default)]
pub struct Src {
    pub total: u64,
}

impl Component for Src {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = SrcOut;
    type Cmd = SrcCmd;
    type Event = SrcEvent;
    type Tlm = NoChannels;
    type Param = NoParams;

    fn command(
        &mut self,
        _ctx: &mut Ctx<'_, Self>,
        cmd: SrcCmd,
        _t: kernel::component::CmdToken,
    ) -> kernel::CmdReply {
        match cmd {
            SrcCmd::Add { n } => self.total += u64::from(n),
        }
        kernel::CmdReply::Done(kernel::CmdStatus::Ok)
    }
}

#[derive(Default)]
pub struct Dst {
    pub sum: u64,
    pub input: AsyncPort<u64, 16>,
}

impl Dst {
    /// Sync input port.
    #[inline]
    pub fn on_value(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, v: &u64) {
        self.sum = self.sum.wrapping_add(*v);
    }
}

kernel::ports! {
    impl Dst {
        sched [schedule],
        inputs {
            /// Sync input.
            sync on_value: u64 [1],
            /// Async input.
            async input: u64 [1] depth(16),
        }
        /// Output ports of the destination (none).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs DstOut {}
    }
}

impl Component for Dst {
    const KIND: ComponentKind = ComponentKind::Queued;
    type Out = DstOut;
    type Cmd = NoCommands;
    type Event = NoEvents;
    type Tlm = NoChannels;
    type Param = NoParams;

    fn dispatch(&mut self, _ctx: &mut Ctx<'_, Self>) {
        while let Some((_, v)) = self.input.pop() {
            self.sum = self.sum.wrapping_add(v);
        }
    }
}

#[derive(Default)]
pub struct Null {
    pub n: u64,
}

impl Null {
    /// Swallows events.
    pub fn on_event(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, _e: &EventRecord) {
        self.n += 1;
    }
    /// Swallows responses.
    pub fn on_response(
        &mut self,
        _ctx: &mut Ctx<'_, Self>,
        _port: PortNum,
        _r: &kernel::bus::CmdResponse,
    ) {
        self.n += 1;
    }
    /// Swallows telemetry.
    pub fn on_tlm(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, _t: &TlmPacket) {
        self.n += 1;
    }
}

kernel::ports! {
    impl Null {
        sched [],
        inputs {
            /// Events.
            sync on_event: EventRecord [1],
            /// Responses.
            sync on_response: kernel::bus::CmdResponse [1],
            /// Telemetry.
            sync on_tlm: TlmPacket [1],
        }
        /// Output ports of the sink (none).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs NullOut {}
    }
}

impl Component for Null {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = NullOut;
    type Cmd = NoCommands;
    type Event = NoEvents;
    type Tlm = NoChannels;
    type Param = NoParams;
}

kernel::topology! {
    /// Two components and the services.
    pub struct Pair {
        instances {
            src: Src = 0x1000 { Sync[0] -> dst.on_value[0], Queued[0] => dst.input[0] },
            dst: Dst = 0x2000 {},
            null: Null = 0x3000 {},
            cmd_disp: Dispatcher = 0x0100_0000 { Status[0] -> null.on_response[0] },
            evlog: EventLog = 0x0101_0000 { Event[0] -> null.on_event[0] },
            tlm_chan: TlmChan = 0x0102_0000 { Packet[0] -> null.on_tlm[0] },
            prm_db: ParamDb = 0x0103_0000 {},
            rg: RateGroups = 0x0104_0000 {},
        }
        services {
            dispatcher: cmd_disp,
            event_log: evlog,
            telemetry: tlm_chan,
            params: prm_db,
            rate_groups: rg,
        }
        rate_groups(base_period_us = 1000) {
            1: [src, dst],
            1000: [cmd_disp, evlog, tlm_chan, prm_db],
        }
    }
}

fn pair() -> Box<Pair> {
    let mut p = Box::new(Pair::new(PairParts {
        src: Src::default(),
        dst: Dst::default(),
        null: Null::default(),
        cmd_disp: Dispatcher::new(),
        evlog: EventLog::new(),
        tlm_chan: TlmChan::new(),
        prm_db: ParamDb::new(),
        rg: RateGroups::new(),
    }));
    p.start();
    p
}

/// The baseline: the same work as `Dst::on_value`, as a plain function.
#[inline(never)]
fn direct_add(sum: &mut u64, v: u64) {
    *sum = sum.wrapping_add(v);
}

fn ports(c: &mut Criterion) {
    let mut g = c.benchmark_group("port");
    g.bench_function("direct function call (baseline)", |b| {
        let mut sum = 0u64;
        b.iter(|| direct_add(&mut sum, black_box(3)));
        black_box(sum);
    });
    g.bench_function("direct handler call with its Ctx", |b| {
        let mut p = pair();
        b.iter(|| {
            let (c, mut ctx) = p.dst.split(&mut p.bus);
            c.on_value(&mut ctx, 0, &black_box(3));
        });
    });
    g.bench_function("sync port: send + routing after the member", |b| {
        // What the schedule does after `src` runs: its outbox, what that made `dst` send,
        // and the services only if anything waits for them.
        let mut p = pair();
        {
            // The 1 kHz group's view: what its thread owns.
            let (mut g0, _) = p.groups();
            b.iter(|| {
                {
                    let (_, mut ctx) = g0.src.split(&mut *g0.bus);
                    ctx.send(SrcOut::Sync(0, black_box(3)));
                }
                g0.route_after_src();
            });
        }
        assert!(p.dst.comp.sum > 0 && p.total_dropped() == 0);
    });
    g.bench_function(
        "sync port: send + full routing (every outbox and service)",
        |b| {
            let mut p = pair();
            b.iter(|| {
                {
                    let (_, mut ctx) = p.src.split(&mut p.bus);
                    ctx.send(SrcOut::Sync(0, black_box(3)));
                }
                p.propagate();
            });
            assert!(p.dst.comp.sum > 0 && p.total_dropped() == 0);
        },
    );
    g.throughput(criterion::Throughput::Elements(16));
    g.bench_function(
        "sync port: 16 sends + one routing pass (per 16 calls)",
        |b| {
            let mut p = pair();
            b.iter(|| {
                {
                    let (_, mut ctx) = p.src.split(&mut p.bus);
                    for i in 0..16 {
                        ctx.send(SrcOut::Sync(0, black_box(i)));
                    }
                }
                p.propagate();
            });
            assert!(p.dst.comp.sum > 0 && p.total_dropped() == 0);
        },
    );
    g.bench_function("direct function calls (16, baseline)", |b| {
        let mut sum = 0u64;
        b.iter(|| {
            for i in 0..16 {
                direct_add(&mut sum, black_box(i));
            }
        });
        black_box(sum);
    });
    g.throughput(criterion::Throughput::Elements(1));
    g.bench_function("queued port: send + route onto queue + dispatch", |b| {
        let mut p = pair();
        b.iter(|| {
            {
                let (_, mut ctx) = p.src.split(&mut p.bus);
                ctx.send(SrcOut::Queued(0, black_box(3)));
            }
            p.propagate();
            let (c, mut ctx) = p.dst.split(&mut p.bus);
            c.dispatch(&mut ctx);
        });
        assert!(p.dst.comp.sum > 0 && p.total_dropped() == 0);
    });
    g.finish();
}

fn commands(c: &mut Criterion) {
    let mut g = c.benchmark_group("command");
    g.bench_function(
        "dispatch: dispatcher -> component -> response, 2 events logged",
        |b| {
            let mut p = pair();
            let cmd = CommandPacket::new(0x1000, 1, &[5]).unwrap();
            b.iter(|| p.command(0, black_box(cmd.clone())));
            assert!(p.src.comp.total > 0 && p.total_dropped() == 0);
        },
    );
    g.bench_function(
        "uplink frame -> deframe -> dispatch -> response framed down",
        |b| {
            let mut d = common::started();
            let f = common::frame(common::TOY_SET, 1, &[5]);
            b.iter(|| d.uplink(black_box(&f)));
            assert!(d.toy.comp.sets > 0 && d.bus.total_dropped() == 0);
        },
    );
    g.finish();
}

fn events(c: &mut Criterion) {
    let mut g = c.benchmark_group("event");
    g.bench_function("emit (onto the bus)", |b| {
        let mut p = pair();
        b.iter(|| {
            let (_, mut ctx) = p.src.split(&mut p.bus);
            ctx.event(SrcEvent::Happened {
                a: black_box(1),
                b: 2.0,
            });
            // Take it off the bus again (in place), so the bus never fills.
            let e = p.bus.events.pop();
            black_box(&e);
        });
    });
    g.bench_function("emit + route to the event log + forward", |b| {
        let mut p = pair();
        b.iter(|| {
            {
                let (_, mut ctx) = p.src.split(&mut p.bus);
                ctx.event(SrcEvent::Happened {
                    a: black_box(1),
                    b: 2.0,
                });
            }
            p.propagate();
        });
        assert!(p.null.comp.n > 0 && p.total_dropped() == 0);
    });
    g.finish();
}

kernel::telemetry! {
    /// Eight channels.
    pub enum EightTlm {
        /// 0
        C0 = 0x00: f64,
        /// 1
        C1 = 0x01: f64,
        /// 2
        C2 = 0x02: f64,
        /// 3
        C3 = 0x03: f64,
        /// 4
        C4 = 0x04: f64,
        /// 5
        C5 = 0x05: f64,
        /// 6
        C6 = 0x06: u32 [on_change],
        /// 7
        C7 = 0x07: u32 [on_change],
    }
}

kernel::telemetry! {
    /// Structured channels, as an arm's.
    pub enum ArmTlm {
        /// Joint positions.
        Q = 0x00: [f64; 7],
        /// Tip pose.
        Tip = 0x01: Pose,
        /// Joint positions, on change.
        QChanged = 0x02: [f64; 7] [on_change],
    }
}

pub struct Arm;

impl Component for Arm {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = NoOut;
    type Cmd = NoCommands;
    type Event = NoEvents;
    type Tlm = ArmTlm;
    type Param = NoParams;
}

pub struct Eight;

impl Component for Eight {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = NoOut;
    type Cmd = NoCommands;
    type Event = NoEvents;
    type Tlm = EightTlm;
    type Param = NoParams;
}

fn telemetry(c: &mut Criterion) {
    let mut g = c.benchmark_group("telemetry");
    g.bench_function("one channel write", |b| {
        let mut slot: Slot<Eight> = Slot::new(Eight, 0x1000);
        let mut bus = Bus::new();
        b.iter(|| {
            let (_, mut ctx) = slot.split(&mut bus);
            ctx.tlm(EightTlm::C0(black_box(1.5)));
        });
    });
    g.bench_function(
        "[f64; 7] + Pose + unchanged on-change [f64; 7] writes",
        |b| {
            let mut slot: Slot<Arm> = Slot::new(Arm, 0x1000);
            let mut bus = Bus::new();
            let mut x = 0.0f64;
            b.iter(|| {
                x += 1.0;
                let (_, mut ctx) = slot.split(&mut bus);
                ctx.tlm(ArmTlm::Q(black_box([x; 7])));
                let p = Pose::new(Vec3::new(x, 0.5, 0.25), Quat::IDENTITY);
                ctx.tlm(ArmTlm::Tip(black_box(p)));
                ctx.tlm(ArmTlm::QChanged(black_box([1.0; 7])));
            });
        },
    );
    g.bench_function("8 channel writes + packing into a packet", |b| {
        let mut slot: Slot<Eight> = Slot::new(Eight, 0x1000);
        let mut bus = Bus::new();
        let mut chan = TlmChan::new();
        let mut out: Outbox<TlmChanOut> = Outbox::new();
        let mut x = 0.0f64;
        b.iter(|| {
            x += 1.0;
            {
                let (_, mut ctx) = slot.split(&mut bus);
                ctx.tlm(EightTlm::C0(x));
                ctx.tlm(EightTlm::C1(x));
                ctx.tlm(EightTlm::C2(x));
                ctx.tlm(EightTlm::C3(x));
                ctx.tlm(EightTlm::C4(x));
                ctx.tlm(EightTlm::C5(x));
                ctx.tlm(EightTlm::C6(x as u32));
                ctx.tlm(EightTlm::C7(7));
            }
            chan.pack(&mut out, bus.now, slot.tlm.iter_mut());
            black_box(out.pop())
        });
    });
    g.finish();
}

fn packets(c: &mut Criterion) {
    let mut g = c.benchmark_group("packet");
    let t = Time::from_micros(TimeBase::Sim, 12_345_678);
    let cmd = Packet::new(
        7,
        t,
        Body::Command(CommandPacket::new(0x0100_1000, 42, &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap()),
    );
    let ev = Packet::new(
        8,
        t,
        Body::Event(EventRecord {
            id: 0x0104_0000,
            severity: Severity::WarningHi,
            time: t,
            args: heapless::Vec::from_slice(&[
                kernel::Value::U8(0),
                kernel::Value::U64(1500),
                kernel::Value::U64(1000),
            ])
            .unwrap(),
        }),
    );
    let mut tp = TlmPacket::default();
    for i in 0..8 {
        tp.entries
            .push(TlmEntry {
                id: 0x1000 + i,
                time: t,
                value: kernel::Value::F64(f64::from(i) * 0.5).into(),
            })
            .unwrap();
    }
    let tlm = Packet::new(9, t, Body::Telemetry(tp));
    for (name, p) in [
        ("command (8 arg bytes)", &cmd),
        ("event (3 args)", &ev),
        ("telemetry (8 f64 values)", &tlm),
    ] {
        let mut buf = [0u8; MAX_PACKET];
        let n = p.encode(&mut buf).unwrap();
        g.bench_function(format!("encode + decode: {name}, {n} bytes"), |b| {
            let mut buf = [0u8; MAX_PACKET];
            // Decoded in place (`decode_from`) into a packet kept across packets.
            let m = p.encode(&mut buf).unwrap();
            let mut q = Packet::decode(&buf[..m]).unwrap();
            b.iter(|| {
                let n = black_box(p).encode(&mut buf).unwrap();
                q.decode_from(black_box(&buf[..n])).unwrap();
                black_box(&q);
            });
            assert_eq!(&q, p);
        });
    }
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(50)
}

criterion_group! {
    name = benches;
    config = config();
    targets = ports, commands, events, telemetry, packets
}
criterion_main!(benches);
