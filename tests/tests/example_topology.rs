//! The example deployment, end to end: wired, run for N ticks, commanded through its
//! uplink (good, malformed, unknown-opcode and out-of-range commands), its dictionary
//! generated; and two runs give identical downlinks.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::packet::{Body, CommandPacket, Packet};
use kernel::time::{Clock, SimClock};
use kernel::{CmdStatus, Value};
use topology::example::Example;

fn uplink(topo: &mut Example, cmd: CommandPacket) {
    let pkt = Packet::new(0, topo.bus.now, Body::Command(cmd));
    let mut buf = [0u8; 512];
    let n = pkt.encode(&mut buf).unwrap();
    uplink_bytes(topo, &buf[..n]);
}

fn uplink_bytes(topo: &mut Example, bytes: &[u8]) {
    let (c, mut ctx) = topo.deframer.split(&mut topo.bus);
    c.on_bytes(&mut ctx, 0, bytes);
    topo.propagate();
}

fn run(topo: &mut Example, clock: &mut SimClock, ticks: u64) {
    for _ in 0..ticks {
        topo.tick(clock.now());
        clock.step(Example::BASE_PERIOD_US);
    }
}

fn downlinked(topo: &Example) -> Vec<Packet> {
    topo.ground
        .comp
        .frames
        .iter()
        .map(|f| Packet::decode(f).unwrap())
        .collect()
}

fn responses(topo: &Example) -> Vec<(u32, u32, CmdStatus)> {
    downlinked(topo)
        .into_iter()
        .filter_map(|p| match p.body {
            Body::Response(r) => Some((r.opcode, r.seq, r.status)),
            _ => None,
        })
        .collect()
}

fn tlm(topo: &Example, name: &str) -> Value {
    let s = topo
        .telemetry()
        .find(|s| {
            kernel::dictionary::channel_name(Example::INSTANCES, s.id).as_deref() == Some(name)
        })
        .unwrap_or_else(|| panic!("no channel {name}"));
    assert!(s.valid, "{name} never written");
    s.value
        .as_scalar()
        .unwrap_or_else(|| panic!("{name} is not a scalar"))
}

#[test]
fn runs_n_ticks_and_data_flows_through_every_port_kind() {
    let mut topo = Example::build(None);
    topo.start();
    let mut clock = SimClock::new();
    run(&mut topo, &mut clock, 1000);
    assert_eq!(topo.ticks, 1000);
    // Counter (sync, 1 kHz) -> doubler (async queue, drained each tick) -> accumulator
    // (100 Hz, across groups through a FIFO: its last cycle, at tick 990, took the doubled
    // counts of ticks 0..=990, the counter's 1..=991; the last 9 wait for its next cycle).
    assert_eq!(tlm(&topo, "counter.COUNT"), Value::U32(1000));
    let expected_sum: u64 = (1..=991u64).map(|c| 2 * c).sum();
    assert_eq!(tlm(&topo, "acc.SUM"), Value::U64(expected_sum));
    // The health pings the queued doubler every 100 ms and it answers.
    assert_eq!(tlm(&topo, "health.LATE_PINGS"), Value::U32(0));
    assert_eq!(topo.total_dropped(), 0);
    // Telemetry packets and the threshold event reached the ground.
    let pkts = downlinked(&topo);
    assert!(pkts.iter().any(|p| matches!(p.body, Body::Telemetry(_))));
    assert!(
        pkts.iter()
            .any(|p| matches!(&p.body, Body::Event(e) if e.id == 0x3000))
    );
}

#[test]
fn commands_get_the_right_responses_and_bad_input_loses_nothing_else() {
    let mut topo = Example::build(None);
    topo.start();
    let mut clock = SimClock::new();
    run(&mut topo, &mut clock, 10);

    // A good command.
    uplink(&mut topo, CommandPacket::new(0x1000, 1, &[]).unwrap());
    // An opcode no instance owns.
    uplink(&mut topo, CommandPacket::new(0x0900_0000, 2, &[]).unwrap());
    // An opcode of a known instance that it does not define.
    uplink(&mut topo, CommandPacket::new(0x1007, 3, &[]).unwrap());
    // Arguments that do not decode (Reset takes none).
    uplink(
        &mut topo,
        CommandPacket::new(0x1000, 4, &[1, 2, 3]).unwrap(),
    );
    // PRM_SET of Step (u32, range 1..=100) out of range, then in range.
    let mut buf = [0u8; 8];
    let n = postcard::to_slice(&500u32, &mut buf).unwrap().len();
    uplink(
        &mut topo,
        CommandPacket::new(0x1000 + 0x0E00, 5, &buf[..n]).unwrap(),
    );
    let n = postcard::to_slice(&3u32, &mut buf).unwrap().len();
    uplink(
        &mut topo,
        CommandPacket::new(0x1000 + 0x0E00, 6, &buf[..n]).unwrap(),
    );
    // Garbage and a corrupted packet on the uplink.
    uplink_bytes(&mut topo, &[0xde, 0xad, 0xbe, 0xef, 0x00]);
    let pkt = Packet::new(
        0,
        topo.bus.now,
        Body::Command(CommandPacket::new(0x1000, 7, &[]).unwrap()),
    );
    let mut raw = [0u8; 512];
    let len = pkt.encode(&mut raw).unwrap();
    raw[3] ^= 0x10;
    uplink_bytes(&mut topo, &raw[..len]);

    run(&mut topo, &mut clock, 200);
    let r = responses(&topo);
    assert!(r.contains(&(0x1000, 1, CmdStatus::Ok)), "{r:?}");
    assert!(
        r.contains(&(0x0900_0000, 2, CmdStatus::InvalidOpcode)),
        "{r:?}"
    );
    assert!(r.contains(&(0x1007, 3, CmdStatus::InvalidOpcode)), "{r:?}");
    assert!(r.contains(&(0x1000, 4, CmdStatus::FormatError)), "{r:?}");
    assert!(
        r.contains(&(0x1000 + 0x0E00, 5, CmdStatus::ValidationError)),
        "{r:?}"
    );
    assert!(r.contains(&(0x1000 + 0x0E00, 6, CmdStatus::Ok)), "{r:?}");
    assert!(
        !r.iter().any(|x| x.1 == 7),
        "a corrupted command must not run"
    );
    assert_eq!(tlm(&topo, "deframer.REFUSED"), Value::U32(2));
    assert_eq!(tlm(&topo, "cmd_disp.ERRORS"), Value::U32(4));
    // The accepted step is in effect and staged in the parameter database.
    assert_eq!(topo.prm_db.comp.entries(), &[(0x1000, Value::U32(3))]);
    // The deployment kept running through all of it.
    assert_eq!(topo.ticks, 210);
    assert_eq!(topo.total_dropped(), 0);
}

#[test]
fn parameters_persist_across_restarts_and_a_corrupt_file_gives_defaults() {
    let dir = std::env::temp_dir().join(format!("example-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("params.bin");
    let _ = std::fs::remove_file(&path);

    let mut topo = Example::build(Some(&path));
    topo.start();
    let mut buf = [0u8; 8];
    let n = postcard::to_slice(&7u32, &mut buf).unwrap().len();
    uplink(
        &mut topo,
        CommandPacket::new(0x1000 + 0x0E00, 1, &buf[..n]).unwrap(),
    );
    uplink(&mut topo, CommandPacket::new(0x0103_0000, 2, &[]).unwrap()); // prm_db.SAVE_FILE
    assert!(responses(&topo).contains(&(0x0103_0000, 2, CmdStatus::Ok)));

    // Restart: the counter steps by 7.
    let mut topo = Example::build(Some(&path));
    topo.start();
    let mut clock = SimClock::new();
    run(&mut topo, &mut clock, 2);
    assert_eq!(tlm(&topo, "counter.COUNT"), Value::U32(14));

    // Corrupt the file: defaults, a warning, no crash.
    let mut bytes = std::fs::read(&path).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&path, &bytes).unwrap();
    let mut topo = Example::build(Some(&path));
    topo.start();
    run(&mut topo, &mut clock, 2);
    assert_eq!(tlm(&topo, "counter.COUNT"), Value::U32(2));
    assert_eq!(
        topo.evlog.comp.counts()[1],
        1,
        "one WARNING_HI (file corrupt)"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dictionary_lists_everything_with_unique_ids() {
    let d = Example::dictionary();
    let cmds = d["commands"].as_array().unwrap();
    let names: Vec<&str> = cmds.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert!(names.contains(&"counter.RESET"));
    assert!(names.contains(&"counter.STEP_PRM_SET"));
    assert!(names.contains(&"cmd_disp.NOOP"));
    let reset = cmds.iter().find(|c| c["name"] == "counter.RESET").unwrap();
    assert_eq!(reset["opcode"], 0x1000);
    let mut ops: Vec<u64> = cmds.iter().map(|c| c["opcode"].as_u64().unwrap()).collect();
    let n = ops.len();
    ops.sort_unstable();
    ops.dedup();
    assert_eq!(ops.len(), n, "duplicate opcodes in the dictionary");
    let ev = d["events"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["name"] == "acc.THRESHOLD_PASSED")
        .unwrap();
    assert_eq!(ev["severity"], "WARNING_LO");
    assert_eq!(ev["format"], "sum {} passed {}");
    assert_eq!(ev["args"][0]["type"], "u64");
    let ch = d["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "rg.MAX_TIME_US")
        .unwrap();
    assert_eq!(ch["unit"], "us");
    assert_eq!(
        ch["type"],
        serde_json::json!({"kind": "array", "elem": "u64", "len": 4})
    );
    let p = d["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "counter.STEP")
        .unwrap();
    assert_eq!(
        (p["default"].as_f64(), p["min"].as_f64(), p["max"].as_f64()),
        (Some(1.0), Some(1.0), Some(100.0))
    );
}

#[test]
fn two_runs_downlink_identical_bytes() {
    let go = || {
        let mut topo = Example::build(None);
        topo.start();
        let mut clock = SimClock::new();
        run(&mut topo, &mut clock, 500);
        uplink(&mut topo, CommandPacket::new(0x1000, 1, &[]).unwrap());
        run(&mut topo, &mut clock, 500);
        topo.ground
            .comp
            .frames
            .iter()
            .map(|f| f.to_vec())
            .collect::<Vec<_>>()
    };
    let (a, b) = (go(), go());
    assert!(!a.is_empty());
    assert_eq!(a, b);
}

#[test]
fn a_stored_value_its_component_refuses_gives_the_default_and_a_warning() {
    let dir = std::env::temp_dir().join(format!("example-params-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("params.bin");
    // A well-formed file whose Step (range 1..=100) is 500, and whose Threshold has the
    // wrong type.
    let bytes = kernel::svc::param_db::ParamDb::encode_file(&[
        (0x1000, Value::U32(500)),
        (0x3000, Value::F64(1.0)),
    ]);
    std::fs::write(&path, bytes).unwrap();
    let mut topo = Example::build(Some(&path));
    topo.start();
    let mut clock = SimClock::new();
    run(&mut topo, &mut clock, 2);
    assert_eq!(
        tlm(&topo, "counter.COUNT"),
        Value::U32(2),
        "the default step (1) is in effect"
    );
    let rejected: Vec<_> = topo
        .evlog
        .comp
        .recent()
        .filter(|e| e.id == 0x0103_0006)
        .map(|e| e.args[0])
        .collect();
    assert_eq!(rejected, vec![Value::U32(0x1000), Value::U32(0x3000)]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_command_the_full_dispatcher_queue_refuses_is_answered_busy() {
    let mut topo = Example::build(None);
    topo.start();
    // 20 commands arrive before the dispatcher can run any: its queue holds 16.
    for seq in 1..=20 {
        let cmd = CommandPacket::new(0x1000, seq, &[]).unwrap();
        let (c, mut ctx) = topo.cmd_disp.split(&mut topo.bus);
        c.on_command(&mut ctx, 0, &cmd);
    }
    topo.propagate();
    let mut clock = SimClock::new();
    run(&mut topo, &mut clock, 200);
    let r = responses(&topo);
    let busy: Vec<u32> = r
        .iter()
        .filter(|x| x.2 == CmdStatus::Busy)
        .map(|x| x.1)
        .collect();
    let ok = r.iter().filter(|x| x.2 == CmdStatus::Ok).count();
    assert_eq!(busy, vec![17, 18, 19, 20]);
    assert_eq!(ok, 16);
    assert_eq!(tlm(&topo, "cmd_disp.REFUSED"), Value::U32(4));
}
