//! System tests of the kernel through a whole deployment (the test deployment in
//! `common`): commands up the link, responses, events and telemetry down it, the
//! sequencer, parameters on file, rate-group slips, throttles and queue overflow.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::*;
use kernel::svc::sequencer::{SeqErrorKind, SeqState, Sequencer};
use kernel::{CmdStatus, Time, TimeBase, Value};

fn postcard<T: serde::Serialize>(v: &T) -> Vec<u8> {
    postcard::to_allocvec(v).unwrap()
}

fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("kernel-test-{}-{name}", std::process::id()))
}

#[test]
fn a_sequence_stops_on_its_first_failing_command() {
    let text = "\
        # set, then an out-of-range set that fails, then a set that must never run\n\
        R0     toy.SET 5\n\
        R0.05  toy.SET 500\n\
        R0     toy.SET 7\n";
    let seq = Sequencer::from_text(text, TestDeployment::INSTANCES);
    assert_eq!(seq.steps().len(), 3);
    let mut d = deployment(seq, None);
    d.start();
    d.run(10);
    d.send(SEQ_RUN, 1, &[]);
    d.run(1000);

    assert_eq!(d.response(1), Some(CmdStatus::Ok), "RUN itself succeeds");
    assert_eq!(d.toy.comp.value, 5, "the first command ran");
    assert_eq!(d.toy.comp.sets, 1, "the third command never ran");
    assert_eq!(d.seq.comp.state(), SeqState::Idle);
    let failed = d.ground_events_named("seq.FAILED");
    assert_eq!(failed.len(), 1, "events: {:?}", d.ground_events());
    assert_eq!(failed[0].severity, kernel::Severity::WarningHi);
    assert_eq!(
        &failed[0].args[..],
        &[
            Value::U32(1),
            Value::U32(TOY_SET),
            Value::U8(CmdStatus::ValidationError as u8)
        ]
    );
    assert!(d.ground_events_named("seq.COMPLETED").is_empty());
    assert_eq!(d.ground_events_named("seq.STARTED").len(), 1);
    assert_eq!(d.ground_events_named("seq.COMMAND_SENT").len(), 2);
    assert_eq!(d.ground_tlm("seq.FAILED"), Some(Value::U32(1)));
    assert_eq!(d.ground_tlm("seq.STATE"), Some(Value::U8(0)));
    assert_eq!(d.ground_tlm("seq.INDEX"), Some(Value::U32(1)));
    // The second command waited its 50 ms after the first completed.
    let sent = d.ground_events_named("seq.COMMAND_SENT");
    let gap = sent[1].time.as_micros() - sent[0].time.as_micros();
    assert_eq!(gap, 50_000);
}

#[test]
fn a_sequence_of_good_commands_completes_in_order_and_at_its_times() {
    let text = "R0 toy.SET 1\nR0.01 toy.GAIN_PRM_SET 2.5\nA0.5 toy.SET 3\n";
    let mut d = deployment(Sequencer::from_text(text, TestDeployment::INSTANCES), None);
    d.start();
    d.send(SEQ_RUN, 1, &[]);
    d.run(400);
    assert_eq!(d.toy.comp.value, 1, "the absolute step waits for t = 0.5 s");
    assert_eq!(d.toy.comp.gain, 2.5);
    d.run(200);
    assert_eq!(d.toy.comp.value, 3);
    assert_eq!(d.toy.comp.sets, 2);
    assert_eq!(d.ground_events_named("seq.COMPLETED").len(), 1);
    let sent = d.ground_events_named("seq.COMMAND_SENT");
    assert_eq!(sent[2].time.as_micros(), 500_000);
    // The staged parameter reached the parameter database.
    assert_eq!(
        kernel::svc::ParamService::value(&d.prm_db.comp, 0x1000),
        Some(Value::F64(2.5))
    );
}

#[test]
fn a_sequence_is_cancelled_by_command_and_refuses_a_second_run_while_running() {
    let mut d = deployment(
        Sequencer::from_text("R0 toy.SET 1\nR10 toy.SET 2\n", TestDeployment::INSTANCES),
        None,
    );
    d.start();
    d.send(SEQ_RUN, 1, &[]);
    d.run(20);
    d.send(SEQ_RUN, 2, &[]);
    d.send(SEQ_CANCEL, 3, &[]);
    d.run(20);
    assert_eq!(d.response(2), Some(CmdStatus::Busy));
    assert_eq!(d.response(3), Some(CmdStatus::Ok));
    assert_eq!(d.ground_events_named("seq.CANCELLED").len(), 1);
    d.run(11_000);
    assert_eq!(d.toy.comp.value, 1, "the cancelled step never ran");
}

#[test]
fn a_sequence_with_an_unknown_command_does_not_load_and_run_says_why() {
    let seq = Sequencer::from_text("R0 toy.SET 1\nR0 toy.EXPLODE\n", TestDeployment::INSTANCES);
    let e = seq.load_error().unwrap();
    assert_eq!((e.line, e.kind), (2, SeqErrorKind::UnknownCommand));
    let mut d = deployment(seq, None);
    d.start();
    d.send(SEQ_RUN, 1, &[]);
    d.run(20);
    assert_eq!(d.response(1), Some(CmdStatus::ExecutionError));
    let ev = d.ground_events_named("seq.NOT_LOADED");
    assert_eq!(
        &ev[0].args[..],
        &[Value::U32(2), Value::U8(SeqErrorKind::UnknownCommand as u8)]
    );
    assert_eq!(d.toy.comp.sets, 0);
}

#[test]
fn a_sequence_file_is_loaded_at_construction() {
    let path = temp_path("seq.txt");
    std::fs::write(&path, "R0 toy.SET 9\n").unwrap();
    let mut d = deployment(Sequencer::from_file(&path, TestDeployment::INSTANCES), None);
    d.start();
    d.send(SEQ_RUN, 1, &[]);
    d.run(20);
    assert_eq!(d.toy.comp.value, 9);
    let missing = Sequencer::from_file(temp_path("nope.txt"), TestDeployment::INSTANCES);
    assert_eq!(missing.load_error().unwrap().kind, SeqErrorKind::Io);
    let _ = std::fs::remove_file(path);
}

#[test]
fn unknown_opcodes_are_answered_invalid_opcode_with_an_event() {
    let mut d = started();
    d.send(0x0009_9000, 7, &[]); // no instance owns it
    d.send(0x1000 + 0x0123, 8, &[]); // the toy has no such command
    d.run(20);
    assert_eq!(d.response(7), Some(CmdStatus::InvalidOpcode));
    assert_eq!(d.response(8), Some(CmdStatus::InvalidOpcode));
    let ev = d.ground_events_named("cmd_disp.INVALID_OPCODE");
    assert_eq!(
        ev.len(),
        1,
        "only the opcode nobody owns is the dispatcher's to report"
    );
    assert_eq!(&ev[0].args[..], &[Value::U32(0x0009_9000)]);
    assert_eq!(d.ground_events_named("cmd_disp.OpCodeError").len(), 2);
}

#[test]
fn out_of_range_and_malformed_arguments_are_refused_without_effect() {
    let mut d = started();
    d.send(TOY_SET, 1, &postcard(&(500u32,))); // out of range for the toy
    d.send(TOY_GAIN_SET, 2, &postcard(&20.0f64)); // out of the parameter's range
    d.send(TOY_GAIN_SET, 3, &postcard(&f64::NAN)); // NaN is never in range
    d.send(TOY_GAIN_SET, 4, &[1, 2, 3]); // not an f64
    d.send(TOY_SET, 5, &[]); // missing argument
    d.send(TOY_SET, 6, &[5, 0]); // a byte too many
    d.send(TOY_GAIN_SET, 7, &postcard(&2.0f64)); // fine
    d.run(20);
    assert_eq!(d.response(1), Some(CmdStatus::ValidationError));
    assert_eq!(d.response(2), Some(CmdStatus::ValidationError));
    assert_eq!(d.response(3), Some(CmdStatus::ValidationError));
    assert_eq!(d.response(4), Some(CmdStatus::FormatError));
    assert_eq!(d.response(5), Some(CmdStatus::FormatError));
    assert_eq!(d.response(6), Some(CmdStatus::FormatError));
    assert_eq!(d.response(7), Some(CmdStatus::Ok));
    assert_eq!(d.toy.comp.value, 0);
    assert_eq!(d.toy.comp.gain, 2.0);
    d.run(100);
    assert_eq!(d.ground_tlm("cmd_disp.ERRORS"), Some(Value::U32(6)));
    // Each value out of its declared range is named: the command, the argument's
    // position, the value and the range (the dictionary names the argument).
    let invalid = d.ground_events_named("toy.COMMAND_ARG_INVALID");
    assert_eq!(invalid.len(), 3, "events: {:?}", d.ground_events());
    assert_eq!(
        &invalid[0].args[..],
        &[
            Value::U32(TOY_SET),
            Value::U8(0),
            Value::F64(500.0),
            Value::F64(0.0),
            Value::F64(100.0)
        ]
    );
    assert_eq!(invalid[1].args[0], Value::U32(TOY_GAIN_SET));
    assert_eq!(invalid[1].args[2], Value::F64(20.0));
    assert_eq!(
        (invalid[1].args[3], invalid[1].args[4]),
        (Value::F64(0.0), Value::F64(10.0))
    );
    assert!(
        invalid[2].args[2].as_f64().is_nan(),
        "NaN is reported as NaN"
    );
    let dict = kernel::dictionary::to_json("T", TestDeployment::INSTANCES);
    let set = dict["commands"]
        .as_array()
        .and_then(|c| c.iter().find(|c| c["name"] == "toy.SET"))
        .expect("toy.SET in the dictionary");
    assert_eq!(set["args"][0]["min"], 0.0);
    assert_eq!(set["args"][0]["max"], 100.0);
    assert_eq!(set["args"][0]["unit"], "counts");
}

#[test]
fn bad_uplink_packets_raise_events_and_good_ones_still_get_through() {
    let mut d = started();
    let good = frame(TOY_SET, 1, &postcard(&(4u32,)));
    let mut flipped = good.clone();
    flipped[3] ^= 0x10;
    d.uplink(&[]);
    d.uplink(&good[..good.len() - 1]);
    d.uplink(&flipped);
    d.uplink(&[0xff; 600]);
    d.uplink(&good);
    d.run(20);
    assert_eq!(d.toy.comp.value, 4);
    assert_eq!(d.response(1), Some(CmdStatus::Ok));
    assert_eq!(d.ground_events_named("deframer.BAD_PACKET").len(), 4);
    d.run(100);
    assert_eq!(d.ground_tlm("deframer.REFUSED"), Some(Value::U32(4)));
    assert_eq!(d.ground_tlm("deframer.COMMANDS"), Some(Value::U32(1)));
    assert_eq!(d.ground.comp.bad, 0, "every downlinked frame decodes");
}

#[test]
fn commands_left_unanswered_never_block_the_command_path() {
    let mut d = started();
    // 33 commands that never answer: one more than the dispatcher tracks in flight.
    for s in 0..33 {
        d.send(TOY_HOLD, 100 + s, &[]);
    }
    assert_eq!(d.toy.comp.held.len(), 33, "every one was dispatched");
    let forgotten = d.ground_events_named("cmd_disp.FORGOTTEN");
    assert_eq!(forgotten.len(), 1);
    assert_eq!(forgotten[0].severity, kernel::Severity::WarningHi);
    assert_eq!(
        &forgotten[0].args[..],
        &[Value::U32(TOY_HOLD), Value::U32(100)],
        "the oldest is the one forgotten"
    );
    // Commanding still works.
    d.send(TOY_SET, 7, &postcard(&(3u32,)));
    assert_eq!(d.response(7), Some(CmdStatus::Ok));
    assert_eq!(d.toy.comp.value, 3);
}

#[test]
fn command_queue_overflow_is_counted_and_reported() {
    let seq = Sequencer::from_text("R0 toy.SET 9\n", TestDeployment::INSTANCES);
    let mut d = deployment(seq, None);
    d.start();
    d.send(SEQ_RUN, 1, &[]);
    // In one slot: a burst of 16 commands up the link, and the sequencer sends its own.
    let f = frame(TOY_SET, 200, &postcard(&(1u32,)));
    for _ in 0..16 {
        let (c, mut ctx) = d.deframer.split(&mut d.bus);
        c.on_bytes(&mut ctx, 0, &f);
    }
    {
        let (c, mut ctx) = d.seq.split(&mut d.bus);
        kernel::Component::schedule(c, &mut ctx);
    }
    // One routing pass moves all 17 onto the 16-deep command queue: one is refused.
    d.propagate();
    assert_eq!(d.bus.drops.async_queue, 1);
    assert_eq!(d.toy.comp.sets, 16);
    d.run(100);
    let ev = d.ground_events_named("cmd_disp.QUEUE_FULL");
    assert_eq!(ev.len(), 1, "events: {:?}", d.ground_events());
    assert_eq!(&ev[0].args[..], &[Value::U32(1)]);
    assert_eq!(d.ground_tlm("cmd_disp.REFUSED"), Some(Value::U32(1)));
    assert_eq!(d.ground_tlm("health.QUEUE_DROPS"), Some(Value::U32(1)));
    assert_eq!(d.ground_events_named("health.DROPS").len(), 1);
    // The refused one was the last in: the deframer's 16th; the sequencer's went first
    // (instances route in declaration order) and its sequence completed.
    assert_eq!(d.ground_events_named("seq.COMPLETED").len(), 1);
}

#[test]
fn parameters_are_saved_and_loaded_again_at_start() {
    let path = temp_path("params-roundtrip.bin");
    let _ = std::fs::remove_file(&path);
    {
        let mut d = deployment(Sequencer::from_text("", &[]), Some(&path));
        d.start();
        d.run(10);
        assert_eq!(
            d.ground_events_named("prm_db.FILE_MISSING").len(),
            1,
            "a missing file is a warning"
        );
        assert_eq!(d.toy.comp.gain, 1.0, "the default");
        d.send(TOY_GAIN_SET, 1, &postcard(&7.5f64));
        d.send(PRM_SAVE, 2, &[]);
        // The response goes down with the framer's group (every 100 ticks).
        d.run(100);
        assert_eq!(d.response(2), Some(CmdStatus::Ok));
    }
    let mut d = deployment(Sequencer::from_text("", &[]), Some(&path));
    d.start();
    d.run(10);
    assert_eq!(d.toy.comp.gain, 7.5, "loaded from the file");
    let loaded = d.ground_events_named("prm_db.LOADED");
    assert_eq!(&loaded[0].args[..], &[Value::U32(1)]);
    let _ = std::fs::remove_file(path);
}

#[test]
fn a_corrupt_parameter_file_gives_defaults_and_a_warning_never_a_crash() {
    let path = temp_path("params-corrupt.bin");
    let good = kernel::svc::param_db::ParamDb::encode_file(&[(0x1000, Value::F64(7.5))]);
    let mut flipped = good.clone();
    flipped[6] ^= 0x04;
    let mut bad_magic = good.clone();
    bad_magic[0] = b'X';
    // A value the file holds but the component's range refuses: default again.
    let out_of_range = kernel::svc::param_db::ParamDb::encode_file(&[(0x1000, Value::F64(99.0))]);
    let wrong_type = kernel::svc::param_db::ParamDb::encode_file(&[(0x1000, Value::U8(3))]);
    for (what, bytes, corrupt) in [
        ("bit flip", flipped, true),
        ("truncated", good[..good.len() - 3].to_vec(), true),
        ("bad magic", bad_magic, true),
        ("empty", vec![], true),
        ("out of range", out_of_range, false),
        ("wrong type", wrong_type, false),
    ] {
        std::fs::write(&path, &bytes).unwrap();
        let mut d = deployment(Sequencer::from_text("", &[]), Some(&path));
        d.start();
        d.run(10);
        assert_eq!(d.toy.comp.gain, 1.0, "{what}: the default");
        assert_eq!(
            d.ground_events_named("prm_db.FILE_CORRUPT").len(),
            usize::from(corrupt),
            "{what}: {:?}",
            d.ground_events()
        );
    }
    let _ = std::fs::remove_file(path);
}

#[test]
fn event_throttles_suppress_count_and_clear_by_command() {
    let mut d = started();
    d.send(TOY_SPAM, 1, &postcard(&(5u8,)));
    d.run(10);
    assert_eq!(d.ground_events_named("toy.NOISE").len(), 3);
    assert_eq!(d.bus.drops.throttled, 2);
    d.send(TOY_SPAM, 2, &postcard(&(5u8,)));
    d.run(10);
    assert_eq!(
        d.ground_events_named("toy.NOISE").len(),
        3,
        "still throttled"
    );
    assert_eq!(d.bus.drops.throttled, 7);
    d.send(0x1000 + kernel::defs::THROTTLE_CLEAR, 3, &[]);
    d.send(TOY_SPAM, 4, &postcard(&(5u8,)));
    d.run(100);
    assert_eq!(d.response(3), Some(CmdStatus::Ok));
    assert_eq!(d.ground_events_named("toy.NOISE").len(), 6);
    assert_eq!(d.ground_tlm("health.THROTTLED"), Some(Value::U32(9)));
}

static FAKE_NS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// A timer on which every reading is 3 ms after the previous one.
fn slow_timer() -> u64 {
    FAKE_NS.fetch_add(3_000_000, std::sync::atomic::Ordering::Relaxed)
}

#[test]
fn an_overrunning_rate_group_raises_cycle_slips_and_counts_them() {
    let mut d = started();
    d.timer = slow_timer;
    d.run(1);
    // Tick 0 runs all three groups; each measures 3 ms; only the 1 ms group overran.
    assert_eq!(d.rg.comp.slips(), [1, 0, 0, 0]);
    assert_eq!(d.rg.comp.max_ns()[0], 3_000_000);
    d.run(99);
    assert_eq!(d.rg.comp.slips()[0], 100);
    // The events go down with the framer's group (at tick 100).
    d.run(1);
    let ev = d.ground_events_named("rg.CYCLE_SLIP");
    assert_eq!(ev.len(), 20, "throttled to 20");
    assert_eq!(
        &ev[0].args[..],
        &[Value::U8(0), Value::U64(3000), Value::U64(1000)]
    );
    // Tick 100 slipped too before the telemetry service packed.
    assert_eq!(d.ground_tlm("rg.SLIPS"), Some(Value::U32(101)));
    assert_eq!(
        d.ground_tlm_value("rg.MAX_TIME_US")
            .and_then(|v| v.to::<[u64; 4]>())
            .map(|m| m[0]),
        Some(3000)
    );
}

#[test]
fn health_pings_the_queued_component_and_warns_when_it_stops_answering() {
    let mut d = started();
    d.run(200);
    assert!(d.ground_events_named("health.PING_LATE").is_empty());
    // Take the toy out of its rate group's reach: its ping queue is no longer drained.
    for _ in 0..50 {
        let now = kernel::Time::from_micros(kernel::TimeBase::Sim, d.ticks * 1000);
        {
            let (_, g1, _) = d.groups();
            g1.bus.now = now;
            let (c, mut ctx) = g1.health.split(&mut *g1.bus);
            kernel::Component::schedule(c, &mut ctx);
        }
        d.propagate();
        d.ticks += 1;
    }
    // Events go down with the framer's group (every 100 ticks).
    d.run(100);
    assert!(!d.ground_events_named("health.PING_LATE").is_empty());
    d.run(100);
    assert_eq!(d.ground_events_named("health.PING_RECOVERED").len(), 1);
}

#[test]
fn the_same_commands_give_bit_identical_downlink() {
    let run = || {
        let mut d = deployment(
            Sequencer::from_text("R0 toy.SET 3\nR0.1 toy.FAIL\n", TestDeployment::INSTANCES),
            None,
        );
        d.start();
        d.send(SEQ_RUN, 1, &[]);
        d.send(TOY_SPAM, 2, &postcard(&(4u8,)));
        d.run(500);
        (
            d.ground.comp.frames,
            format!("{:?}", d.ground.comp.events),
            format!("{:?}", d.ground.comp.tlm),
        )
    };
    assert_eq!(run(), run());
}

/// Run to completion: everything a member sends (output ports, events, responses,
/// parameter updates, and the telemetry service's packets) is delivered before the next
/// member runs (within its group, or into the channel to another group), for every member
/// of every rate group, while commands, a sequence and telemetry flow.
#[test]
fn every_output_of_a_member_is_delivered_before_the_next_member_runs() {
    let text = "R0 toy.SET 1\nR0.01 toy.GAIN_PRM_SET 2.5\nR0.02 toy.SPAM\nR0.02 toy.FAIL\n";
    let mut d = deployment(Sequencer::from_text(text, TestDeployment::INSTANCES), None);
    d.start();
    d.send(SEQ_RUN, 1, &[]);
    let mut checked = std::collections::BTreeMap::<&'static str, u64>::new();
    for _ in 0..2000 {
        let now = Time::from_micros(TimeBase::Sim, d.ticks * TestDeployment::BASE_PERIOD_US);
        let tick = d.ticks;
        d.tick_traced(now, |undelivered, member| {
            assert_eq!(
                undelivered, 0,
                "after {member} at tick {tick}: messages left undelivered in its group"
            );
            *checked.entry(member).or_default() += 1;
        });
    }
    // Every member of every group was checked, the telemetry service among them after
    // ticks on which it packed.
    for g in TestDeployment::RATE_GROUPS {
        for m in g.members {
            assert!(checked.contains_key(m.instance), "{} never ran", m.instance);
        }
    }
    assert!(d.ground.comp.tlm_packets > 0, "telemetry went down");
    assert!(!d.ground.comp.responses.is_empty(), "responses went down");
}

/// A FIFO between rate groups refuses what its receiver's group has not taken, counts
/// it, and the health service reports it: the 1 kHz toy sends a value each cycle to the
/// 100 Hz sink through `fifo(16)`; 40 toy cycles without a sink cycle lose 24, and the
/// toy's next ones until the sink drains it.
#[test]
fn a_full_fifo_between_groups_counts_what_it_refuses_and_health_reports_it() {
    let mut d = started();
    // Through tick 100: the sink's cycle at tick 100 took every value sent so far.
    d.run(101);
    assert_eq!(d.total_dropped(), 0);
    let received = d.sink.comp.received;
    assert_eq!(received, 101);
    {
        let (mut g0, _, _) = d.groups();
        for k in 0..40 {
            g0.run_cycle(
                Time::from_micros(TimeBase::Sim, 100_000 + k * 1000),
                101 + k,
            );
        }
    }
    assert_eq!(
        d.sink.comp.received, received,
        "the sink's group did not run"
    );
    assert_eq!(d.total_dropped(), 24, "16 queued, 24 refused and counted");
    // The lockstep run resumes at tick 101: until the sink's cycle at tick 110 the FIFO
    // is still full, so the toy's next 10 are refused too; then the sink takes the 16 and
    // every value after. The health service reports the 34.
    d.run(200);
    assert_eq!(d.total_dropped(), 34);
    assert_eq!(d.sink.comp.received, received + 16 + 190);
    assert_eq!(d.ground_tlm("health.QUEUE_DROPS"), Some(Value::U32(34)));
    assert_eq!(d.ground_events_named("health.DROPS").len(), 1);
}
