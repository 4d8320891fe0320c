//! Unit tests of the kernel's services, each component alone in the harness with its
//! ports mocked: dispatcher, event log, telemetry service, parameter database, rate
//! groups, health, framer and deframer, sequencer, the kernel's per-component commands
//! and the wall-clock driver.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{TestDeployment, Toy, ToyCmd, ToyEvent, ToyParam, ToyTlm};
use kernel::bus::{CmdResponse, EventRecord, ParamUpdate, TlmSlot};
use kernel::component::Outbox;
use kernel::harness::{Harness, Record};
use kernel::packet::{Body, CommandPacket, MAX_TLM_ENTRIES, Packet};
use kernel::svc::dispatcher::{
    Dispatcher, DispatcherCmd, DispatcherEvent, DispatcherOut, DispatcherTlm, QUEUE_DEPTH,
};
use kernel::svc::event_log::{EventLog, EventLogCmd, EventLogEvent, EventLogOut, EventLogTlm};
use kernel::svc::health::{Health, HealthCmd, HealthEvent, HealthOut, HealthTlm};
use kernel::svc::link::{
    Deframer, DeframerEvent, DeframerOut, DeframerTlm, Frame, Framer, FramerOut, FramerTlm,
};
use kernel::svc::param_db::{FileError, ParamDb, ParamDbCmd, ParamDbEvent};
use kernel::svc::rate_group::{RateGroupEvent, RateGroupTlm, RateGroups};
use kernel::svc::sequencer::{
    self, SEQ_BASE, SeqErrorKind, SeqState, Sequencer, SequencerCmd, SequencerEvent, SequencerOut,
    SequencerParam, SequencerTlm, When,
};
use kernel::svc::tlm_chan::{TlmChan, TlmChanEvent, TlmChanOut, TlmChanTlm};
use kernel::svc::{
    DispatchService, EventService, ParamService, RateGroupService, TelemetryService,
};
use kernel::time::{Time, TimeBase};
use kernel::{CmdStatus, EventSet, Severity, Value};

fn cmd(opcode: u32, seq: u32) -> CommandPacket {
    CommandPacket::new(opcode, seq, &[]).unwrap()
}

fn resp(opcode: u32, seq: u32, status: CmdStatus) -> CmdResponse {
    CmdResponse {
        opcode,
        seq,
        status,
    }
}

fn event(id: u32, severity: Severity) -> EventRecord {
    EventRecord {
        id,
        severity,
        time: Time::zero(TimeBase::Sim),
        args: heapless::Vec::new(),
    }
}

fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("kernel-svc-{}-{name}", std::process::id()))
}

// ---------------------------------------------------------------- dispatcher

/// Runs the dispatcher's side of the routing the topology does: takes the next queued
/// command and reports it dispatched (`found`: some instance owns it).
fn dispatch_next(h: &mut Harness<Dispatcher>, found: bool) -> (usize, CommandPacket) {
    let (port, c) = h.comp.next().expect("a queued command");
    h.invoke(|d, ctx| d.dispatched(ctx, port, &c, found));
    (port, c)
}

#[test]
fn dispatcher_routes_commands_and_returns_each_response_on_its_input_port() {
    let mut h = Harness::with_base(Dispatcher::new(), 0x0100_0000);
    assert!(h.comp.accept(0, cmd(0x1000, 1)));
    assert!(h.comp.accept(1, cmd(0x2000, 2)));
    assert_eq!(dispatch_next(&mut h, true), (0, cmd(0x1000, 1)));
    assert_eq!(dispatch_next(&mut h, true), (1, cmd(0x2000, 2)));
    assert!(h.comp.next().is_none());
    assert_eq!(
        h.emitted(),
        [
            DispatcherEvent::OpCodeDispatched {
                opcode: 0x1000,
                port: 0
            },
            DispatcherEvent::OpCodeDispatched {
                opcode: 0x2000,
                port: 1
            }
        ]
    );
    h.clear_history();

    // Answers come back in any order and go out on the port their command came in on.
    h.invoke(|d, ctx| d.on_response(ctx, &resp(0x2000, 2, CmdStatus::Ok)));
    h.invoke(|d, ctx| d.on_response(ctx, &resp(0x1000, 1, CmdStatus::ExecutionError)));
    assert_eq!(
        h.sent(),
        [
            &DispatcherOut::Status(1, resp(0x2000, 2, CmdStatus::Ok)),
            &DispatcherOut::Status(0, resp(0x1000, 1, CmdStatus::ExecutionError)),
        ]
    );
    assert!(matches!(
        h.emitted()[..],
        [
            DispatcherEvent::OpCodeCompleted { opcode: 0x2000 },
            DispatcherEvent::OpCodeError { .. }
        ]
    ));
    assert_eq!(
        kernel::assert_event!(h, DispatcherEvent::OpCodeError { .. }),
        DispatcherEvent::OpCodeError {
            opcode: 0x1000,
            status: 4
        }
    );
    // A response nobody is waiting for is not forwarded.
    h.clear_history();
    h.invoke(|d, ctx| d.on_response(ctx, &resp(0x1000, 1, CmdStatus::Ok)));
    assert!(h.sent().is_empty());

    h.schedule();
    assert_eq!(h.tlm(DispatcherTlm::Dispatched), Some(2));
    assert_eq!(h.tlm(DispatcherTlm::Errors), Some(1));
    assert_eq!(h.tlm(DispatcherTlm::Refused), Some(0));
}

#[test]
fn dispatcher_answers_an_unowned_opcode_invalid_opcode() {
    let mut h = Harness::with_base(Dispatcher::new(), 0x0100_0000);
    h.comp.accept(0, cmd(0x0777_0000, 9));
    dispatch_next(&mut h, false);
    kernel::assert_event!(h, DispatcherEvent::InvalidOpcode { .. });
    assert_eq!(
        h.responses(),
        [&resp(0x0777_0000, 9, CmdStatus::InvalidOpcode)]
    );
    // When the topology hands that response back, it goes down port 0.
    let r = *h.responses()[0];
    h.invoke(|d, ctx| d.on_response(ctx, &r));
    assert_eq!(h.sent(), [&DispatcherOut::Status(0, r)]);
}

#[test]
fn dispatcher_queue_overflow_is_refused_counted_and_reported_once() {
    let mut h = Harness::with_base(Dispatcher::new(), 0x0100_0000);
    for s in 0..QUEUE_DEPTH as u32 {
        assert!(h.comp.accept(0, cmd(0x1000, s)));
    }
    assert!(!h.comp.accept(0, cmd(0x1000, 99)), "the queue is full");
    assert!(!h.comp.accept(1, cmd(0x1000, 100)));
    h.schedule();
    let e = kernel::assert_event!(h, DispatcherEvent::QueueFull { .. });
    assert_eq!(e.severity(), Severity::WarningHi);
    assert_eq!(e, DispatcherEvent::QueueFull { dropped: 2 });
    assert_eq!(h.tlm(DispatcherTlm::Refused), Some(2));
    // Reported once per growth, not every cycle.
    h.clear_history();
    h.schedule();
    kernel::assert_no_event!(h, DispatcherEvent::QueueFull { .. });
    // The queued commands are all still there, in order.
    let seqs: Vec<u32> = std::iter::from_fn(|| h.comp.next().map(|(_, c)| c.seq)).collect();
    assert_eq!(seqs, (0..QUEUE_DEPTH as u32).collect::<Vec<_>>());
}

#[test]
fn dispatcher_forgets_the_oldest_command_in_flight_rather_than_stall() {
    use kernel::svc::dispatcher::MAX_PENDING;
    let mut h = Harness::with_base(Dispatcher::new(), 0x0100_0000);
    for s in 0..=MAX_PENDING as u32 {
        assert!(h.comp.accept(1, cmd(0x1000, s)));
        dispatch_next(&mut h, true);
    }
    let e = kernel::assert_event!(h, DispatcherEvent::Forgotten { .. });
    assert_eq!(
        e,
        DispatcherEvent::Forgotten {
            opcode: 0x1000,
            seq: 0
        }
    );
    assert_eq!(
        kernel::count_events!(h, DispatcherEvent::Forgotten { .. }),
        1
    );
    // The forgotten command's late answer is not forwarded; the others' are.
    h.invoke(|d, ctx| d.on_response(ctx, &resp(0x1000, 0, CmdStatus::Ok)));
    h.invoke(|d, ctx| d.on_response(ctx, &resp(0x1000, 1, CmdStatus::Ok)));
    h.invoke(|d, ctx| d.on_response(ctx, &resp(0x1000, 32, CmdStatus::Ok)));
    assert_eq!(
        h.sent(),
        [
            &DispatcherOut::Status(1, resp(0x1000, 1, CmdStatus::Ok)),
            &DispatcherOut::Status(1, resp(0x1000, 32, CmdStatus::Ok))
        ]
    );
}

#[test]
fn dispatcher_noop_answers_ok_and_unknown_local_opcodes_are_invalid() {
    let mut h = Harness::new(Dispatcher::new());
    assert_eq!(h.command(DispatcherCmd::Noop {}), Some(CmdStatus::Ok));
    assert_eq!(h.command_raw(0x42, &[]), Some(CmdStatus::InvalidOpcode));
    assert_eq!(h.command_raw(0x00, &[1]), Some(CmdStatus::FormatError));
}

// ---------------------------------------------------------------- event log

#[test]
fn event_log_counts_by_severity_and_forwards_everything_by_default() {
    let mut h = Harness::new(EventLog::new());
    for (i, s) in Severity::ALL.iter().enumerate() {
        for _ in 0..=i {
            h.invoke(|c, ctx| c.on_event(ctx, &event(0x5000 + i as u32, *s)));
        }
    }
    assert_eq!(h.comp.counts(), [1, 2, 3, 4, 5, 6, 7]);
    assert_eq!(h.sent().len(), 28);
    assert_eq!(
        h.sent()[0],
        &EventLogOut::Event(0, event(0x5000, Severity::Fatal))
    );
    h.schedule();
    assert_eq!(h.tlm(EventLogTlm::Fatal), Some(1));
    assert_eq!(h.tlm(EventLogTlm::WarningLo), Some(3));
    assert_eq!(h.tlm(EventLogTlm::Diagnostic), Some(7));
    assert_eq!(h.comp.recent().count(), 28);
}

#[test]
fn event_log_filter_forwards_only_events_at_least_as_severe() {
    let mut h = Harness::new(EventLog::new());
    assert_eq!(
        h.command(EventLogCmd::SetFilter { least_severe: 2 }),
        Some(CmdStatus::Ok)
    );
    for s in Severity::ALL {
        h.invoke(|c, ctx| c.on_event(ctx, &event(0x5000, s)));
    }
    let forwarded: Vec<Severity> = h
        .sent()
        .iter()
        .map(|EventLogOut::Event(_, e)| e.severity)
        .collect();
    assert_eq!(
        forwarded,
        [Severity::Fatal, Severity::WarningHi, Severity::WarningLo]
    );
    assert_eq!(h.comp.counts(), [1; 7], "everything is still counted");
    assert_eq!(
        h.command(EventLogCmd::SetFilter { least_severe: 7 }),
        Some(CmdStatus::ValidationError)
    );
}

#[test]
fn event_log_keeps_the_latest_events_and_reports_bus_losses() {
    let mut h = Harness::new(EventLog::new());
    for i in 0..40u32 {
        h.invoke(|c, ctx| c.on_event(ctx, &event(i, Severity::ActivityLo)));
    }
    let kept: Vec<u32> = h.comp.recent().map(|e| e.id).collect();
    assert_eq!(kept, (8..40).collect::<Vec<_>>());
    // 70 events onto a 64-deep bus before anyone drains it: 6 lost.
    for i in 0..70u32 {
        h.bus.events.push(event(i, Severity::ActivityLo));
    }
    while h.bus.events.pop().is_some() {}
    h.schedule();
    let e = kernel::assert_event!(h, EventLogEvent::EventsDropped { .. });
    assert_eq!(e, EventLogEvent::EventsDropped { total: 6 });
    assert_eq!(h.tlm(EventLogTlm::Dropped), Some(6));
}

// ---------------------------------------------------------------- telemetry

fn slots(n: u32) -> Vec<TlmSlot> {
    (0..n)
        .map(|i| {
            let mut s = TlmSlot::new(0x1000 + i);
            s.value = Value::U32(i * 10).into();
            s.time = Time::from_micros(TimeBase::Sim, u64::from(i));
            s.valid = true;
            s.updated = true;
            s
        })
        .collect()
}

#[test]
fn telemetry_service_packs_updated_channels_splitting_past_24_per_packet() {
    let mut h = Harness::new(TlmChan::new());
    assert!(!h.comp.wants_pack(), "packing waits for its rate group");
    h.schedule();
    assert!(h.comp.wants_pack());
    let mut s = slots(30);
    s[3].updated = false; // not written since the last packing
    let mut out: Outbox<TlmChanOut> = Outbox::new();
    h.comp
        .pack(&mut out, Time::zero(TimeBase::Sim), s.iter_mut());
    assert!(!h.comp.wants_pack());
    let pkts: Vec<_> = std::iter::from_fn(|| out.pop()).collect();
    assert_eq!(pkts.len(), 2);
    let TlmChanOut::Packet(0, a) = &pkts[0] else {
        panic!()
    };
    let TlmChanOut::Packet(0, b) = &pkts[1] else {
        panic!()
    };
    assert_eq!(a.entries.len(), MAX_TLM_ENTRIES);
    assert_eq!(b.entries.len(), 29 - MAX_TLM_ENTRIES);
    let ids: Vec<u32> = a.entries.iter().chain(&b.entries).map(|e| e.id).collect();
    let want: Vec<u32> = (0..30).filter(|&i| i != 3).map(|i| 0x1000 + i).collect();
    assert_eq!(ids, want, "every updated channel once, in order");
    // Channel 3 was skipped: the fourth entry is channel 4, with its value and time.
    assert_eq!(a.entries[3].value, Value::U32(40));
    assert_eq!(a.entries[3].time, Time::from_micros(TimeBase::Sim, 4));
    assert!(
        s.iter().all(|x| !x.updated),
        "packed channels are marked sent"
    );
    // Nothing new: nothing sent.
    h.schedule();
    h.comp
        .pack(&mut out, Time::zero(TimeBase::Sim), s.iter_mut());
    assert!(out.is_empty());
    h.schedule();
    assert_eq!(h.tlm(TlmChanTlm::Packets), Some(2));
    assert_eq!(h.tlm(TlmChanTlm::Values), Some(29));
}

#[test]
fn telemetry_service_counts_and_reports_packets_lost_to_a_full_outbox() {
    let mut h = Harness::new(TlmChan::new());
    h.schedule();
    let mut s = slots(17 * MAX_TLM_ENTRIES as u32);
    let mut out: Outbox<TlmChanOut> = Outbox::new();
    h.comp
        .pack(&mut out, Time::zero(TimeBase::Sim), s.iter_mut());
    assert_eq!(out.len(), out.capacity());
    h.schedule();
    assert_eq!(
        kernel::assert_event!(h, TlmChanEvent::PacketsDropped { .. }),
        TlmChanEvent::PacketsDropped { total: 1 }
    );
    assert_eq!(h.tlm(TlmChanTlm::Dropped), Some(1));
}

#[test]
fn on_change_channels_record_only_changes_and_others_every_write() {
    let mut h = Harness::new(Toy::default());
    h.schedule();
    h.schedule();
    h.command(ToyCmd::Set { value: 4 });
    h.schedule();
    // `Value` is on_change, `Ticks` is written every time.
    assert_eq!(h.tlm_history(ToyTlm::Value), [0, 4]);
    assert_eq!(h.tlm_history(ToyTlm::Ticks), [1, 2, 3]);
}

// ---------------------------------------------------------------- parameters

#[test]
fn prm_set_validates_range_and_format_before_the_component_sees_it() {
    let mut h = Harness::new(Toy::default());
    h.load_defaults();
    assert_eq!(h.comp.gain, 1.0);
    assert_eq!(h.set_param(ToyParam::Gain(2.5)), CmdStatus::Ok);
    assert_eq!(h.comp.gain, 2.5);
    assert_eq!(
        h.param_updates(),
        [&ParamUpdate {
            id: 0x1000,
            value: Value::F64(2.5)
        }]
    );
    assert_eq!(
        h.set_param(ToyParam::Gain(10.5)),
        CmdStatus::ValidationError
    );
    assert_eq!(
        h.set_param(ToyParam::Gain(-0.1)),
        CmdStatus::ValidationError
    );
    assert_eq!(
        h.set_param(ToyParam::Gain(f64::NAN)),
        CmdStatus::ValidationError
    );
    // Four bytes are an f32, not the f64 the parameter is: wrong bytes.
    assert_eq!(
        h.set_param_value(ToyParam::Gain, Value::F32(2.0)),
        CmdStatus::FormatError
    );
    let base = kernel::defs::PRM_SET_BASE;
    assert_eq!(h.command_raw(base, &[0; 9]), Some(CmdStatus::FormatError));
    assert_eq!(h.command_raw(base, &[]), Some(CmdStatus::FormatError));
    assert_eq!(
        h.command_raw(base + 1, &[0; 8]),
        Some(CmdStatus::InvalidOpcode),
        "the toy has one parameter"
    );
    assert_eq!(h.comp.gain, 2.5, "refused values change nothing");
    assert_eq!(h.param_updates().len(), 1);
}

#[test]
fn param_db_saves_and_loads_its_file_round_trip() {
    let path = temp_path("prm-roundtrip.bin");
    let mut h = Harness::with_base(ParamDb::with_file(&path), 0x0103_0000);
    for (id, v) in [
        (0x1000, Value::F64(2.5)),
        (0x2000, Value::U8(7)),
        (0x1000, Value::F64(3.5)),
    ] {
        h.invoke(|c, ctx| c.stage(ctx, ParamUpdate { id, value: v }));
    }
    assert_eq!(h.command(ParamDbCmd::SaveFile {}), Some(CmdStatus::Ok));
    assert_eq!(
        kernel::assert_event!(h, ParamDbEvent::Saved { .. }),
        ParamDbEvent::Saved { count: 2 }
    );

    let mut h2 = Harness::new(ParamDb::with_file(&path));
    h2.invoke(|c, ctx| c.load(ctx));
    assert_eq!(
        kernel::assert_event!(h2, ParamDbEvent::Loaded { .. }),
        ParamDbEvent::Loaded { count: 2 }
    );
    assert_eq!(h2.comp.value(0x1000), Some(Value::F64(3.5)));
    assert_eq!(h2.comp.value(0x2000), Some(Value::U8(7)));
    assert_eq!(h2.comp.value(0x3000), None);
    let _ = std::fs::remove_file(path);
}

#[test]
fn param_db_refuses_every_corruption_of_its_file_with_a_warning() {
    let good = ParamDb::encode_file(&[(0x1000, Value::F64(2.5)), (0x2000, Value::I16(-3))]);
    assert_eq!(ParamDb::decode_file(&good).unwrap().len(), 2);
    // Every single-bit flip is caught (CRC32 detects them all).
    for bit in 0..good.len() * 8 {
        let mut b = good.clone();
        b[bit / 8] ^= 1 << (bit % 8);
        let e = ParamDb::decode_file(&b).unwrap_err();
        let want = if bit < 32 {
            FileError::BadMagic
        } else {
            FileError::BadCrc
        };
        assert_eq!(e, want, "bit {bit}");
    }
    // Every truncation too.
    for n in 0..good.len() {
        assert!(ParamDb::decode_file(&good[..n]).is_err(), "{n} bytes");
    }
    // And a valid CRC over entries that do not decode.
    let mut junk = b"PRM1\xff\xff\xff".to_vec();
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&junk);
    junk.extend_from_slice(&crc.to_le_bytes());
    assert_eq!(ParamDb::decode_file(&junk), Err(FileError::Format));

    // Through the component: defaults (nothing stored) and a WARNING_HI event.
    let path = temp_path("prm-corrupt.bin");
    for (bytes, reason) in [
        (good[..good.len() - 1].to_vec(), FileError::BadCrc),
        (b"XXXX0000".to_vec(), FileError::BadMagic),
        (vec![1, 2], FileError::TooShort),
        (junk.clone(), FileError::Format),
    ] {
        std::fs::write(&path, &bytes).unwrap();
        let mut h = Harness::new(ParamDb::with_file(&path));
        h.invoke(|c, ctx| c.load(ctx));
        let e = kernel::assert_event!(h, ParamDbEvent::FileCorrupt { .. });
        assert_eq!(e.severity(), Severity::WarningHi);
        assert_eq!(
            e,
            ParamDbEvent::FileCorrupt {
                reason: reason as u8
            }
        );
        assert!(h.comp.entries().is_empty());
    }
    let _ = std::fs::remove_file(path);
}

#[test]
fn param_db_missing_file_warns_and_save_without_file_fails_cleanly() {
    let mut h = Harness::new(ParamDb::with_file(temp_path("prm-never-written.bin")));
    h.invoke(|c, ctx| c.load(ctx));
    assert_eq!(
        kernel::assert_event!(h, ParamDbEvent::FileMissing { .. }).severity(),
        Severity::WarningLo
    );
    assert!(h.comp.entries().is_empty());

    let mut h = Harness::new(ParamDb::new());
    assert_eq!(
        h.command(ParamDbCmd::SaveFile {}),
        Some(CmdStatus::ExecutionError)
    );
    kernel::assert_event!(h, ParamDbEvent::SaveFailed { .. });
    let mut h = Harness::new(ParamDb::with_file("/nonexistent-dir/x/params.bin"));
    assert_eq!(
        h.command(ParamDbCmd::SaveFile {}),
        Some(CmdStatus::ExecutionError)
    );
    kernel::assert_event!(h, ParamDbEvent::SaveFailed { .. });
}

// ---------------------------------------------------------------- rate groups

#[test]
fn rate_groups_record_max_time_and_raise_a_slip_for_an_overrun() {
    // Each group records into its shared record (its own thread in real time); the service
    // reports what every group recorded, once a cycle of its own group.
    let g0 = kernel::cross::SharedStats::new();
    let g1 = kernel::cross::SharedStats::new();
    let mut h = Harness::new(RateGroups::new());
    let report = |h: &mut Harness<RateGroups>| {
        let (s0, s1) = (g0.load(1_000_000), g1.load(10_000_000));
        h.invoke(|c, ctx| c.report(ctx, 0, s0));
        h.invoke(|c, ctx| c.report(ctx, 1, s1));
    };
    g0.record(400_000, 1_000_000);
    g1.record(2_000_000, 10_000_000);
    report(&mut h);
    kernel::assert_no_event!(h, RateGroupEvent::CycleSlip { .. });
    assert_eq!(h.tlm_last(RateGroupTlm::MaxTimeUs), [400, 2000, 0, 0]);
    g0.record(1_500_000, 1_000_000);
    g0.record(700_000, 1_000_000);
    report(&mut h);
    let e = kernel::assert_event!(h, RateGroupEvent::CycleSlip { .. });
    assert_eq!(e.severity(), Severity::WarningHi);
    assert_eq!(
        e,
        RateGroupEvent::CycleSlip {
            group: 0,
            elapsed_us: 1500,
            period_us: 1000
        }
    );
    assert_eq!(
        kernel::count_events!(h, RateGroupEvent::CycleSlip { .. }),
        1
    );
    assert_eq!(h.comp.slips(), [1, 0, 0, 0]);
    assert_eq!(h.tlm(RateGroupTlm::Slips), Some(1));
    assert_eq!(
        h.tlm_last(RateGroupTlm::MaxTimeUs),
        [1500, 2000, 0, 0],
        "the max stays"
    );
    assert_eq!(h.tlm(RateGroupTlm::Cycles), Some(4));
    // Nothing new: no new event, no new telemetry.
    let before = h.tlm_history(RateGroupTlm::Cycles).len();
    report(&mut h);
    assert_eq!(h.tlm_history(RateGroupTlm::Cycles).len(), before);
    assert_eq!(
        kernel::count_events!(h, RateGroupEvent::CycleSlip { .. }),
        1
    );
}

#[test]
fn rate_groups_report_missed_deadlines_and_a_refused_priority_once() {
    let g0 = kernel::cross::SharedStats::new();
    let mut h = Harness::new(RateGroups::new());
    g0.missed(3);
    g0.set_realtime_refused(1);
    h.invoke(|c, ctx| c.report(ctx, 0, g0.load(1_000_000)));
    let e = kernel::assert_event!(h, RateGroupEvent::NoRealtime { .. });
    assert_eq!(e, RateGroupEvent::NoRealtime { group: 0, errno: 1 });
    assert_eq!(e.severity(), Severity::WarningLo);
    assert_eq!(
        kernel::assert_event!(h, RateGroupEvent::DeadlinesMissed { .. }),
        RateGroupEvent::DeadlinesMissed {
            group: 0,
            missed: 3
        }
    );
    assert_eq!(h.tlm(RateGroupTlm::DeadlineMisses), Some(3));
    h.invoke(|c, ctx| c.report(ctx, 0, g0.load(1_000_000)));
    assert_eq!(
        kernel::count_events!(h, RateGroupEvent::NoRealtime { .. }),
        1,
        "said once"
    );
}

// ---------------------------------------------------------------- health

#[test]
fn health_warns_of_a_late_ping_and_reports_recovery() {
    let mut h = Harness::new(Health::new(3).watching(2));
    h.schedule();
    let pings = h.take_sent();
    assert_eq!(pings, [HealthOut::Ping(0, 1), HealthOut::Ping(1, 2)]);
    // Port 0 answers at once, port 1 never.
    h.port(Health::on_pong, 0, &1);
    for _ in 0..3 {
        h.schedule();
    }
    h.port(Health::on_pong, 0, &3); // answering the second ping of port 0
    assert_eq!(
        kernel::count_events!(h, HealthEvent::PingLate { .. }),
        1,
        "{:?}",
        h.event_summary()
    );
    assert_eq!(
        kernel::assert_event!(h, HealthEvent::PingLate { .. }),
        HealthEvent::PingLate { port: 1, cycles: 3 }
    );
    assert_eq!(h.tlm(HealthTlm::LatePings), Some(1));
    // A pong with the wrong key is not an answer.
    h.port(Health::on_pong, 1, &99);
    kernel::assert_no_event!(h, HealthEvent::PingRecovered { .. });
    h.port(Health::on_pong, 1, &2);
    assert_eq!(
        kernel::assert_event!(h, HealthEvent::PingRecovered { .. }),
        HealthEvent::PingRecovered { port: 1 }
    );
    h.schedule();
    assert!(
        h.take_sent().contains(&HealthOut::Ping(1, 5)),
        "port 1 is pinged again"
    );
}

#[test]
fn health_reports_drop_counters_when_they_grow() {
    let mut h = Harness::new(Health::new(3));
    h.schedule();
    kernel::assert_no_event!(h, HealthEvent::Drops { .. });
    h.bus.drops.async_queue = 2;
    h.bus.drops.unconnected = 1;
    h.schedule();
    let e = kernel::assert_event!(h, HealthEvent::Drops { .. });
    assert_eq!(
        e,
        HealthEvent::Drops {
            outbox: 0,
            unconnected: 1,
            async_queue: 2,
            routing: 0
        }
    );
    assert_eq!(h.tlm(HealthTlm::QueueDrops), Some(2));
    assert_eq!(h.tlm(HealthTlm::UnconnectedDrops), Some(1));
    h.schedule();
    assert_eq!(
        kernel::count_events!(h, HealthEvent::Drops { .. }),
        1,
        "only when a counter grows"
    );
    h.bus.drops.throttled = 5;
    h.schedule();
    assert_eq!(
        kernel::count_events!(h, HealthEvent::Drops { .. }),
        1,
        "throttling is not a loss"
    );
    assert_eq!(h.tlm(HealthTlm::Throttled), Some(5));
}

#[test]
fn health_disabled_sends_no_pings() {
    let mut h = Harness::new(Health::new(1).watching(1));
    assert_eq!(
        h.command(HealthCmd::Enable { enabled: false }),
        Some(CmdStatus::Ok)
    );
    for _ in 0..5 {
        h.schedule();
    }
    assert!(h.sent().is_empty());
    kernel::assert_no_event!(h, HealthEvent::PingLate { .. });
}

// ---------------------------------------------------------------- framer, deframer

#[test]
fn framer_encodes_each_input_as_a_packet_with_growing_sequence_numbers() {
    let mut h = Harness::new(Framer::new());
    h.set_time_s(1.25);
    let r = resp(0x1000, 4, CmdStatus::Ok);
    h.port(Framer::on_response, 0, &r);
    let e = event(0x2000, Severity::WarningHi);
    h.port(Framer::on_event, 0, &e);
    let frames = h.take_sent();
    assert_eq!(frames.len(), 2);
    let FramerOut::Frame(_, f0) = &frames[0];
    let FramerOut::Frame(_, f1) = &frames[1];
    let p0 = Packet::decode(f0).unwrap();
    let p1 = Packet::decode(f1).unwrap();
    assert_eq!(p0.body, Body::Response(r));
    assert_eq!(p1.body, Body::Event(e));
    assert_eq!((p0.header.seq, p1.header.seq), (0, 1));
    assert_eq!(p0.header.time, Time::from_micros(TimeBase::Sim, 1_250_000));
    h.schedule();
    assert_eq!(h.tlm(FramerTlm::Frames), Some(2));
    assert_eq!(h.tlm(FramerTlm::Bytes), Some((f0.len() + f1.len()) as u64));
}

fn encoded(p: &Packet) -> Frame {
    let mut f = Frame::new();
    f.resize_default(kernel::packet::MAX_PACKET).unwrap();
    let n = p.encode(&mut f).unwrap();
    f.truncate(n);
    f
}

#[test]
fn deframer_refuses_bad_packets_with_events_and_loses_no_good_one() {
    let mut h = Harness::new(Deframer::new());
    let t = Time::zero(TimeBase::Sim);
    let good = encoded(&Packet::new(0, t, Body::Command(cmd(0x1000, 1))));
    let mut bad_crc = good.clone();
    bad_crc[2] ^= 1;
    let tlm = encoded(&Packet::new(1, t, Body::Telemetry(Default::default())));
    let mut bad_version = Packet::new(0, t, Body::Command(cmd(0x1000, 1)));
    bad_version.header.version = 9;
    let bad_version = encoded(&bad_version);
    let mut mismatch = Packet::new(0, t, Body::Command(cmd(0x1000, 1)));
    mismatch.header.kind = kernel::packet::PacketKind::Event;
    let mismatch = encoded(&mismatch);
    let too_long = [0u8; 600];
    let inputs: [&[u8]; 8] = [
        &good[..],
        &[],
        &too_long[..],
        &bad_crc[..],
        &bad_version[..],
        &mismatch[..],
        &tlm[..], // valid, but not a command
        &good[..],
    ];
    for bytes in inputs {
        h.port(Deframer::on_bytes, 0, bytes);
    }
    assert_eq!(
        h.sent(),
        [
            &DeframerOut::Command(0, cmd(0x1000, 1)),
            &DeframerOut::Command(0, cmd(0x1000, 1))
        ]
    );
    let reasons: Vec<u8> = h
        .emitted()
        .iter()
        .filter_map(|e| match e {
            DeframerEvent::BadPacket { reason, .. } => Some(*reason),
            _ => None,
        })
        .collect();
    assert_eq!(reasons, [1, 2, 3, 4, 6]);
    assert_eq!(
        kernel::assert_event!(h, DeframerEvent::NotACommand { .. }),
        DeframerEvent::NotACommand {
            kind: kernel::packet::PacketKind::Telemetry as u8
        }
    );
    h.schedule();
    assert_eq!(h.tlm(DeframerTlm::Commands), Some(2));
    assert_eq!(h.tlm(DeframerTlm::Refused), Some(6));
}

#[test]
fn deframer_routes_data_products_to_the_port_they_name_and_refuses_other_ports() {
    use kernel::packet::DataPacket;
    use kernel::svc::link::DATA_PORTS;
    let mut h = Harness::new(Deframer::new());
    let t = Time::zero(TimeBase::Sim);
    let d1 = DataPacket::new(1, &[7, 8, 9]).unwrap();
    let bad_port = DataPacket::new(DATA_PORTS as u8, &[1]).unwrap();
    for p in [
        Packet::new(0, t, Body::Data(d1.clone())),
        Packet::new(1, t, Body::Data(bad_port)),
        Packet::new(2, t, Body::Command(cmd(0x1000, 1))),
    ] {
        let bytes = encoded(&p);
        h.port(Deframer::on_bytes, 0, &bytes);
    }
    assert_eq!(
        h.sent(),
        [
            &DeframerOut::Data(1, d1),
            &DeframerOut::Command(0, cmd(0x1000, 1))
        ]
    );
    assert_eq!(
        kernel::assert_event!(h, DeframerEvent::BadDataPort { .. }),
        DeframerEvent::BadDataPort {
            port: DATA_PORTS as u8
        }
    );
    // A data product gets no command response and is not a command.
    assert!(h.responses().is_empty());
    kernel::assert_no_event!(h, DeframerEvent::NotACommand { .. });
    h.schedule();
    assert_eq!(h.tlm(DeframerTlm::DataProducts), Some(1));
    assert_eq!(h.tlm(DeframerTlm::Refused), Some(1));
    assert!(DataPacket::new(0, &[0; kernel::packet::MAX_DATA + 1]).is_none());
}

// ---------------------------------------------------------------- kernel commands

#[test]
fn event_throttle_suppresses_counts_and_clears_by_command() {
    let mut h = Harness::new(Toy::default());
    assert_eq!(h.command(ToyCmd::Spam { count: 5 }), Some(CmdStatus::Ok));
    assert_eq!(kernel::count_events!(h, ToyEvent::Noise { .. }), 3);
    assert_eq!(h.bus.drops.throttled, 2);
    // A throttle does not affect other events.
    h.command(ToyCmd::Set { value: 1 });
    kernel::assert_event!(h, ToyEvent::ValueSet { .. });
    assert_eq!(h.clear_throttles(), Some(CmdStatus::Ok));
    h.command(ToyCmd::Spam { count: 1 });
    assert_eq!(kernel::count_events!(h, ToyEvent::Noise { .. }), 4);
    assert_eq!(
        h.command_raw(kernel::defs::THROTTLE_CLEAR, &[0]),
        Some(CmdStatus::FormatError)
    );
}

#[test]
fn commands_decode_by_type_and_refuse_unknown_or_malformed_ones() {
    let mut h = Harness::new(Toy::default());
    assert_eq!(h.command(ToyCmd::Set { value: 7 }), Some(CmdStatus::Ok));
    assert_eq!(
        h.command(ToyCmd::Set { value: 700 }),
        Some(CmdStatus::ValidationError)
    );
    assert_eq!(h.command(ToyCmd::Fail {}), Some(CmdStatus::ExecutionError));
    assert_eq!(h.command(ToyCmd::Hold {}), None, "left pending");
    assert_eq!(h.command_raw(0x0400, &[]), Some(CmdStatus::InvalidOpcode));
    assert_eq!(h.command_raw(0x00, &[]), Some(CmdStatus::FormatError));
    assert_eq!(h.comp.value, 7);
    let statuses: Vec<CmdStatus> = h.responses().iter().map(|r| r.status).collect();
    assert_eq!(
        statuses,
        [
            CmdStatus::Ok,
            CmdStatus::ValidationError,
            CmdStatus::ExecutionError,
            CmdStatus::InvalidOpcode,
            CmdStatus::FormatError
        ]
    );
}

// ---------------------------------------------------------------- sequencer

const SEQ_TEXT: &str = "\
# a comment line
R0        toy.SET 5            # trailing comment
R1.5      toy.GAIN_PRM_SET 2.5
A12.000001 0x1001
R0        4096 0a

R0.25     toy.EVENT_THROTTLE_CLEAR
r2        toy.Set 0x10
";

#[test]
fn sequencer_parses_names_times_and_raw_opcodes_against_the_dictionary() {
    let s = sequencer::parse(SEQ_TEXT, TestDeployment::INSTANCES).unwrap();
    let got: Vec<(When, u32, &[u8], u32)> = s
        .iter()
        .map(|st| (st.when, st.cmd.opcode, &st.cmd.args[..], st.line))
        .collect();
    let gain = 2.5f64.to_le_bytes();
    assert_eq!(
        got,
        [
            (When::Relative(0), 0x1000, &[5u8][..], 2),
            (When::Relative(1_500_000), 0x1E00, &gain[..], 3),
            (When::Absolute(12_000_001), 0x1001, &[][..], 4),
            (When::Relative(0), 0x1000, &[0x0a][..], 5),
            (When::Relative(250_000), 0x1FFF, &[][..], 7),
            (When::Relative(2_000_000), 0x1000, &[0x10][..], 8),
        ]
    );
}

#[test]
fn sequencer_refuses_a_bad_sequence_naming_the_line() {
    let i = TestDeployment::INSTANCES;
    let err = |t: &str| sequencer::parse(t, i).unwrap_err();
    let cases = [
        ("", 0, SeqErrorKind::Empty),
        ("# only a comment\n", 0, SeqErrorKind::Empty),
        ("X1 toy.SET 1", 1, SeqErrorKind::BadTime),
        ("R-1 toy.SET 1", 1, SeqErrorKind::BadTime),
        ("R1.0000001 toy.SET 1", 1, SeqErrorKind::BadTime),
        ("R1", 1, SeqErrorKind::UnknownCommand),
        (
            "R0 toy.SET 1\nR0 nobody.SET 1",
            2,
            SeqErrorKind::UnknownInstance,
        ),
        ("R0 toy.BLOW_UP", 1, SeqErrorKind::UnknownCommand),
        ("R0 toy.SET", 1, SeqErrorKind::ArgCount),
        ("R0 toy.SET 1 2", 1, SeqErrorKind::ArgCount),
        ("R0 toy.SET -1", 1, SeqErrorKind::BadArg),
        ("R0 toy.SET 1.5", 1, SeqErrorKind::BadArg),
        ("R0 toy.GAIN_PRM_SET x", 1, SeqErrorKind::BadArg),
        ("R0 toy.FAIL 1", 1, SeqErrorKind::ArgCount),
        ("R0 0x10 abc", 1, SeqErrorKind::BadRaw),
        ("R0 0x10 zz", 1, SeqErrorKind::BadRaw),
        ("R0 0x10 00 00", 1, SeqErrorKind::BadRaw),
        (
            "R0 sink.EVENT_THROTTLE_CLEAR",
            1,
            SeqErrorKind::UnknownCommand,
        ),
    ];
    for (text, line, kind) in cases {
        let e = err(text);
        assert_eq!((e.line, e.kind), (line, kind), "{text:?}");
    }
    let long: String = std::iter::repeat_n("R0 toy.FAIL\n", sequencer::MAX_STEPS + 1).collect();
    assert_eq!(
        err(&long).kind,
        SeqErrorKind::TooManySteps,
        "a sequence is bounded"
    );
    let hex = format!("R0 0x10 {}", "00".repeat(kernel::packet::MAX_CMD_ARGS + 1));
    assert_eq!(err(&hex).kind, SeqErrorKind::BadRaw);
}

fn seq_harness(text: &str) -> Harness<Sequencer> {
    let mut h = Harness::with_base(
        Sequencer::from_text(text, TestDeployment::INSTANCES),
        0x3000,
    );
    h.load_defaults();
    h
}

/// The command the sequencer sent last (clearing the record of sent messages).
fn sent_cmd(h: &mut Harness<Sequencer>) -> Option<CommandPacket> {
    h.take_sent().into_iter().last().map(|o| match o {
        SequencerOut::Command(0, c) => c,
        other => panic!("sent {other:?}"),
    })
}

fn answer(h: &mut Harness<Sequencer>, c: &CommandPacket, status: CmdStatus) {
    let r = resp(c.opcode, c.seq, status);
    h.port(Sequencer::on_status, 1, &r);
}

#[test]
fn sequencer_sends_each_command_at_its_time_and_waits_for_its_response() {
    let mut h = seq_harness("R0 toy.SET 5\nR1.5 toy.FAIL\nA3 toy.SET 6\n");
    h.schedule();
    assert!(h.sent().is_empty(), "nothing before RUN");
    assert_eq!(h.command(SequencerCmd::Run {}), Some(CmdStatus::Ok));
    assert_eq!(
        kernel::assert_event!(h, SequencerEvent::Started { .. }),
        SequencerEvent::Started { steps: 3 }
    );
    h.schedule();
    let c0 = sent_cmd(&mut h).unwrap();
    assert_eq!((c0.opcode, &c0.args[..]), (0x1000, &[5u8][..]));
    assert!(c0.seq >= SEQ_BASE);
    assert_eq!(h.tlm(SequencerTlm::State), Some(2));
    // Waiting for the response: nothing more is sent.
    h.advance_us(2_000_000);
    h.schedule();
    assert!(sent_cmd(&mut h).is_none());
    answer(&mut h, &c0, CmdStatus::Ok); // completes at t = 2 s
    h.advance_us(1_499_000);
    h.schedule();
    assert!(
        sent_cmd(&mut h).is_none(),
        "1.5 s after completion, not before"
    );
    h.advance_us(1_000);
    h.schedule();
    let c1 = sent_cmd(&mut h).unwrap();
    assert_eq!(c1.opcode, 0x1001);
    assert_ne!(c1.seq, c0.seq);
    // A response to another command is not this one's.
    answer(&mut h, &c0, CmdStatus::Ok);
    let mut other = c1.clone();
    other.seq += 1;
    answer(&mut h, &other, CmdStatus::Ok);
    assert!(matches!(
        h.comp.state(),
        SeqState::Awaiting { index: 1, .. }
    ));
    answer(&mut h, &c1, CmdStatus::Ok);
    // A3 is absolute: at t = 3 s, already past (3.5 s): right away.
    h.schedule();
    let c2 = sent_cmd(&mut h).unwrap();
    assert_eq!(&c2.args[..], &[6u8][..]);
    answer(&mut h, &c2, CmdStatus::Ok);
    assert_eq!(
        kernel::assert_event!(h, SequencerEvent::Completed { .. }),
        SequencerEvent::Completed { steps: 3 }
    );
    h.schedule();
    assert_eq!(h.tlm(SequencerTlm::State), Some(0));
    assert_eq!(h.tlm(SequencerTlm::Completed), Some(1));
    assert_eq!(h.tlm(SequencerTlm::Index), Some(3));
    kernel::assert_no_event!(h, SequencerEvent::Failed { .. });
}

#[test]
fn sequencer_stops_on_the_first_failure_with_a_warning_hi_event() {
    let mut h = seq_harness("R0 toy.SET 5\nR0 toy.FAIL\nR0 toy.SET 6\n");
    h.command(SequencerCmd::Run {});
    h.schedule();
    let c0 = sent_cmd(&mut h).unwrap();
    answer(&mut h, &c0, CmdStatus::Ok);
    h.schedule();
    let c1 = sent_cmd(&mut h).unwrap();
    answer(&mut h, &c1, CmdStatus::ExecutionError);
    let e = kernel::assert_event!(h, SequencerEvent::Failed { .. });
    assert_eq!(e.severity(), Severity::WarningHi);
    assert_eq!(
        e,
        SequencerEvent::Failed {
            index: 1,
            opcode: 0x1001,
            status: 4
        }
    );
    for _ in 0..10 {
        h.advance_us(100_000);
        h.schedule();
    }
    assert!(sent_cmd(&mut h).is_none(), "the third command never goes");
    assert_eq!(h.comp.state(), SeqState::Idle);
    assert_eq!(h.tlm(SequencerTlm::Failed), Some(1));
    kernel::assert_no_event!(h, SequencerEvent::Completed { .. });
    // It can be run again from the start.
    assert_eq!(h.command(SequencerCmd::Run {}), Some(CmdStatus::Ok));
    h.schedule();
    assert_eq!(sent_cmd(&mut h).unwrap().opcode, 0x1000);
}

#[test]
fn sequencer_times_out_waiting_for_a_response() {
    let mut h = seq_harness("R0 toy.HOLD\nR0 toy.SET 1\n");
    assert_eq!(h.set_param(SequencerParam::TimeoutMs(200)), CmdStatus::Ok);
    assert_eq!(
        h.set_param(SequencerParam::TimeoutMs(0)),
        CmdStatus::ValidationError
    );
    h.command(SequencerCmd::Run {});
    h.schedule();
    let c = sent_cmd(&mut h).unwrap();
    h.advance_us(199_999);
    h.schedule();
    kernel::assert_no_event!(h, SequencerEvent::Timeout { .. });
    h.advance_us(1);
    h.schedule();
    let e = kernel::assert_event!(h, SequencerEvent::Timeout { .. });
    assert_eq!(e.severity(), Severity::WarningHi);
    assert_eq!(
        e,
        SequencerEvent::Timeout {
            index: 0,
            opcode: 0x1002
        }
    );
    assert_eq!(h.comp.state(), SeqState::Idle);
    // The late answer changes nothing.
    answer(&mut h, &c, CmdStatus::Ok);
    h.schedule();
    assert!(sent_cmd(&mut h).is_none());
}

#[test]
fn sequencer_cancel_busy_and_not_loaded() {
    let mut h = seq_harness("R5 toy.SET 1\n");
    assert_eq!(
        h.command(SequencerCmd::Cancel {}),
        Some(CmdStatus::ExecutionError),
        "nothing to cancel"
    );
    h.command(SequencerCmd::Run {});
    assert_eq!(h.command(SequencerCmd::Run {}), Some(CmdStatus::Busy));
    assert_eq!(h.command(SequencerCmd::Cancel {}), Some(CmdStatus::Ok));
    assert_eq!(
        kernel::assert_event!(h, SequencerEvent::Cancelled { .. }),
        SequencerEvent::Cancelled { index: 0 }
    );
    h.advance_us(10_000_000);
    h.schedule();
    assert!(h.sent().is_empty());

    let mut h = seq_harness("R0 toy.SET 1 2\n");
    assert_eq!(
        h.command(SequencerCmd::Run {}),
        Some(CmdStatus::ExecutionError)
    );
    assert_eq!(
        kernel::assert_event!(h, SequencerEvent::NotLoaded { .. }),
        SequencerEvent::NotLoaded {
            line: 1,
            reason: SeqErrorKind::ArgCount as u8
        }
    );
}

// ---------------------------------------------------------------- the driver

#[test]
fn the_wall_clock_driver_runs_every_tick_in_order_and_accounts_for_each_slot() {
    use kernel::svc::driver::{DriverConfig, monotonic_ns, run};
    use std::time::Duration;
    let mut slots = Vec::with_capacity(200);
    let stats = run(DriverConfig::new(Duration::from_millis(1)), 200, |k| {
        slots.push(k)
    });
    assert_eq!(stats.ticks, 200);
    assert_eq!(slots.len(), 200);
    assert!(slots.windows(2).all(|w| w[0] < w[1]), "slots increase");
    // Every slot is either run or counted as a slip: none vanish, none run twice.
    assert_eq!(*slots.last().unwrap(), 199 + stats.slips);
    let hist: u64 = stats.histogram.iter().map(|&c| u64::from(c)).sum();
    assert_eq!(hist, 200, "one lateness sample per tick");
    assert!(stats.late_percentile_us(0.5) <= stats.late_percentile_us(0.99));
    assert!(stats.achieved_hz() > 0.0);
    let a = monotonic_ns();
    let b = monotonic_ns();
    assert!(b >= a, "monotonic");
}

#[test]
fn the_driver_counts_slips_and_resynchronises_instead_of_bursting() {
    use kernel::svc::driver::{DriverConfig, run};
    use std::time::Duration;
    let mut slots = Vec::new();
    // Every 10th tick takes 3.5 periods: the next 2 slots' windows pass entirely; the
    // third slot's window holds the end of the long tick, so it runs at once, late.
    let stats = run(DriverConfig::new(Duration::from_millis(1)), 30, |k| {
        slots.push(k);
        if slots.len() % 10 == 0 {
            std::thread::sleep(Duration::from_micros(3_500));
        }
    });
    assert_eq!(stats.ticks, 30);
    assert!(
        stats.slips >= 4,
        "at least 2 per long tick: {}",
        stats.slips
    );
    assert_eq!(*slots.last().unwrap(), 29 + stats.slips);
    // After a long tick the next one runs in a later slot, never in the missed ones.
    let gap = slots[10] - slots[9];
    assert!(gap >= 3, "gap {gap}");
}

// ---------------------------------------------------------------- harness records

#[test]
fn the_harness_history_keeps_port_numbers_and_order() {
    let mut h = Harness::new(Toy::default());
    assert!(h.push(|c| &mut c.ping_in, 1, 77));
    assert!(h.push(|c| &mut c.ping_in, 0, 78));
    h.dispatch();
    assert_eq!(
        h.history(),
        [
            Record::Sent(common::ToyOut::Pong(1, 77)),
            Record::Sent(common::ToyOut::Pong(0, 78))
        ]
    );
}

#[test]
fn the_harness_speaks_the_components_types() {
    let mut h = Harness::with_base(Toy::default(), 0x0200_0000);
    // A command argument outside its declared range: refused before the handler, with the
    // kernel's event decoded.
    assert_eq!(
        h.command(ToyCmd::Set { value: 101 }),
        Some(CmdStatus::ValidationError)
    );
    assert_eq!(
        h.arg_invalid(),
        [kernel::harness::ArgInvalid {
            opcode: 0x0200_0000,
            arg: 0,
            value: 101.0,
            min: 0.0,
            max: 100.0
        }]
    );
    kernel::assert_no_event!(h, ToyEvent::ValueSet { .. });
    assert_eq!(
        h.event_summary(),
        ["COMMAND_ARG_INVALID(33554432, 0, 101, 0, 100)"]
    );
    // Events decode back into the enum, in order.
    h.command(ToyCmd::Set { value: 7 });
    h.command(ToyCmd::Spam { count: 2 });
    assert_eq!(
        h.emitted(),
        [
            ToyEvent::ValueSet { value: 7 },
            ToyEvent::Noise { n: 0 },
            ToyEvent::Noise { n: 1 }
        ]
    );
    assert_eq!(
        kernel::assert_event!(h, ToyEvent::Noise { n } if n > 0 => n),
        1
    );
    assert_eq!(kernel::count_events!(h, ToyEvent::Noise { .. }), 2);
    assert_eq!(h.event_name(&ToyEvent::Noise { n: 0 }), "NOISE");
    // Parameters by their enum, through PRM_SET's checks.
    assert_eq!(h.set_param(ToyParam::Gain(2.5)), CmdStatus::Ok);
    assert_eq!(
        h.set_param(ToyParam::Gain(11.0)),
        CmdStatus::ValidationError
    );
    assert_eq!(
        h.set_param_value(ToyParam::Gain, Value::U8(1)),
        CmdStatus::FormatError
    );
    h.schedule();
    assert_eq!(h.tlm(ToyTlm::Gain), Some(2.5));
    assert_eq!(h.tlm(ToyTlm::Value), Some(7));
    assert_eq!(
        h.tlm_named("GAIN").and_then(|v| v.as_scalar()),
        Some(Value::F64(2.5))
    );
}

#[test]
#[should_panic(expected = "events were [\"VALUE_SET(3)\"]")]
fn a_failed_event_assertion_lists_the_events_by_their_dictionary_names() {
    let mut h = Harness::new(Toy::default());
    h.command(ToyCmd::Set { value: 3 });
    kernel::assert_event!(h, ToyEvent::Noise { .. });
}

#[test]
fn event_decoding_inverts_the_arguments() {
    use kernel::EventSet;
    for e in [ToyEvent::ValueSet { value: 9 }, ToyEvent::Noise { n: 4 }] {
        assert_eq!(ToyEvent::decode(e.index(), &e.args()), Some(e));
    }
    assert_eq!(ToyEvent::decode(0, &[Value::U8(1)]), None, "another type");
    assert_eq!(ToyEvent::decode(0, &[]), None, "missing");
    assert_eq!(
        ToyEvent::decode(0, &[Value::U32(1), Value::U32(2)]),
        None,
        "extra"
    );
    assert_eq!(ToyEvent::decode(2, &[Value::U32(1)]), None, "no such event");
}

fn upload(h: &mut Harness<Sequencer>, text: &str, skip: Option<usize>) -> usize {
    let steps = sequencer::parse(text, TestDeployment::INSTANCES).unwrap();
    for (i, s) in steps.iter().enumerate() {
        if Some(i) == skip {
            continue;
        }
        let d = sequencer::UploadStep::from_step(s, i, steps.len())
            .unwrap()
            .encode(1)
            .unwrap();
        h.port(Sequencer::on_load, 0, &d);
    }
    steps.len()
}

#[test]
fn sequencer_takes_a_sequence_uplinked_step_by_step_and_runs_it() {
    let mut h = seq_harness("R0 toy.SET 1\n");
    assert_eq!(upload(&mut h, "R0 toy.SET 5\nA3 toy.SET 6\n", None), 2);
    assert_eq!(
        kernel::assert_event!(h, SequencerEvent::Loaded { .. }),
        SequencerEvent::Loaded { steps: 2 }
    );
    // The uplinked sequence replaced the loaded one, times and arguments kept.
    assert_eq!(h.comp.steps().len(), 2);
    assert_eq!(h.comp.steps()[1].when, When::Absolute(3_000_000));
    assert_eq!(h.command(SequencerCmd::Run {}), Some(CmdStatus::Ok));
    h.schedule();
    let c0 = sent_cmd(&mut h).unwrap();
    assert_eq!((c0.opcode, &c0.args[..]), (0x1000, &[5u8][..]));
    answer(&mut h, &c0, CmdStatus::Ok);
    h.advance_us(3_000_000);
    h.schedule();
    let c1 = sent_cmd(&mut h).unwrap();
    assert_eq!(&c1.args[..], &[6u8][..]);
    // While it runs, an upload is refused (busy) and changes nothing.
    upload(&mut h, "R0 toy.FAIL\n", None);
    assert_eq!(
        kernel::assert_event!(h, SequencerEvent::LoadRefused { .. }),
        SequencerEvent::LoadRefused {
            index: 0,
            reason: 1
        }
    );
    assert_eq!(h.comp.steps().len(), 2);
    answer(&mut h, &c1, CmdStatus::Ok);
    kernel::assert_event!(h, SequencerEvent::Completed { .. });
}

#[test]
fn an_incomplete_or_malformed_upload_is_refused_and_does_not_run() {
    let mut h = seq_harness("");
    // Step 1 of 3 lost: step 2 is out of order, and RUN refuses the incomplete upload.
    upload(
        &mut h,
        "R0 toy.SET 5\nR0 toy.SET 6\nR0 toy.SET 7\n",
        Some(1),
    );
    assert_eq!(
        kernel::assert_event!(h, SequencerEvent::LoadRefused { .. }),
        SequencerEvent::LoadRefused {
            index: 2,
            reason: 3
        }
    );
    kernel::assert_no_event!(h, SequencerEvent::Loaded { .. });
    assert_eq!(
        h.command(SequencerCmd::Run {}),
        Some(CmdStatus::ExecutionError)
    );
    h.schedule();
    assert!(sent_cmd(&mut h).is_none());
    // Bytes that are not a step.
    let d = kernel::packet::DataPacket::new(1, &[0xFF; 9]).unwrap();
    h.port(Sequencer::on_load, 0, &d);
    assert!(h.emitted().contains(&SequencerEvent::LoadRefused {
        index: 0,
        reason: 2
    }));
    // A whole upload afterwards loads and runs.
    upload(&mut h, "R0 toy.SET 5\n", None);
    kernel::assert_event!(h, SequencerEvent::Loaded { .. });
    assert_eq!(h.command(SequencerCmd::Run {}), Some(CmdStatus::Ok));
}
