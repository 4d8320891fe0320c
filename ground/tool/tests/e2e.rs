//! The ground tool end to end in one process: the flight software on the simulated robot
//! (test bed), its link over memq behind a delay line each way in simulated time
//! (`ground::demo::SimWire`), and the tool's own operations (`cmd`, `seq`, `teleop`, the
//! log, the demo) as the binary runs them. Commands get each response status with its
//! exit code and arrive when the tool said they would; a sequence stops at its failing
//! step, named; teleop segments execute on board after the delay, and a stop takes effect
//! when announced; a dictionary that does not match the flight's is detected; a corrupt
//! log is refused with a message; the shortened demo corrects the misalignment.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ground::cmd::{Timing, command};
use ground::delay::DelayConfig;
use ground::demo::{DemoOptions, SimWire};
use ground::dict::Dictionary;
use ground::seq::Outcome;
use ground::session::{SendError, SeqSource, Session, Wire};
use kernel::CmdStatus;
use std::path::PathBuf;
use testbed::run::{Options, scenario_dir};

const DELAY: f64 = 1.5;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fsw-ground-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The flight software behind a `DELAY` link and a session on it (built-in dictionary).
fn setup(name: &str) -> (SimWire, Session) {
    let d = dir(name);
    let key = d.join("link.key");
    ground::keyfile::keygen(&key).unwrap();
    let mut o = Options::new(scenario_dir().join("correction_14.toml"));
    o.seconds = Some(600.0);
    o.startup_on_board = false;
    let wire = SimWire::new(
        o,
        &key,
        DelayConfig::delay(DELAY),
        DelayConfig::delay(DELAY),
    )
    .unwrap();
    let first = wire.run.link_utc_us();
    let s = Session::new(
        ground::keyfile::load(&key).unwrap(),
        Dictionary::builtin(),
        SeqSource::Counter(first),
    );
    (wire, s)
}

/// The flight's dictionary with two lies: `ctrl.SET_FORCE` takes a `u8` (the flight
/// reads an `f64`: FORMAT_ERROR) and a command `ctrl.SELF_DESTRUCT` the flight does not
/// have (INVALID_OPCODE).
pub fn wrong_dictionary() -> serde_json::Value {
    let mut j = testbed::SimFlight::dictionary();
    let cmds = j["commands"].as_array_mut().unwrap();
    let c = cmds
        .iter_mut()
        .find(|c| c["name"] == "ctrl.SET_FORCE")
        .unwrap();
    c["args"] = serde_json::json!([{"name": "force_n", "type": "u8"}]);
    cmds.push(serde_json::json!({"name": "ctrl.SELF_DESTRUCT", "opcode": 0x4ffe, "args": []}));
    j
}

fn quiet() -> impl FnMut(&str) {
    |_: &str| {}
}

#[test]
fn commands_get_each_status_with_its_exit_code_and_arrive_when_announced() {
    let (mut w, mut s) = setup("status");
    assert!(s.await_link(&mut w, 10.0));
    assert_eq!(s.await_hash(&mut w, 3.0), Some(true), "built-in dictionary");
    assert!(s.take_warnings().is_empty());
    // The measured one-way delay is the line's.
    assert!(
        (s.one_way_delay_s() - DELAY).abs() < 0.002,
        "{}",
        s.one_way_delay_s()
    );

    let r = command(
        &mut s,
        &mut w,
        "cmd_disp.NOOP",
        &[],
        None,
        30.0,
        &mut quiet(),
    )
    .unwrap();
    assert_eq!(
        (r.status, r.exit_code(), r.timing),
        (Some(CmdStatus::Ok), 0, Timing::Now)
    );
    let rtt = r.round_trip_s.unwrap();
    assert!((rtt - 2.0 * DELAY).abs() < 0.02, "round trip {rtt}");
    // It was dispatched on board when the tool said it would reach the robot.
    let expected = r.expected_on_board_s.unwrap();
    let dispatched = s
        .events_named("cmd_disp.OpCodeDispatched")
        .last()
        .map(|e| e.time_s)
        .unwrap();
    assert!(
        (dispatched - expected).abs() < 0.015,
        "dispatched at {dispatched} s, announced {expected} s"
    );

    let cases: [(&str, Vec<&str>, CmdStatus, i32); 2] = [
        // A parameter outside its range: the flight's check.
        (
            "reg.VEL_MAX_DEG_S_PRM_SET",
            vec!["1000"],
            CmdStatus::ValidationError,
            4,
        ),
        // Cancel with no sequence running.
        ("seq.CANCEL", vec![], CmdStatus::ExecutionError, 6),
    ];
    for (name, args, status, code) in cases {
        let args: Vec<String> = args.into_iter().map(String::from).collect();
        let r = command(&mut s, &mut w, name, &args, None, 30.0, &mut quiet()).unwrap();
        assert_eq!((r.status, r.exit_code()), (Some(status), code), "{name}");
    }
    // With a dictionary that lies: the flight answers FORMAT_ERROR and INVALID_OPCODE.
    let builtin = std::mem::replace(
        &mut s.dict,
        Dictionary::from_json(&wrong_dictionary(), "wrong").unwrap(),
    );
    let r = command(
        &mut s,
        &mut w,
        "ctrl.SET_FORCE",
        &["5".into()],
        None,
        30.0,
        &mut quiet(),
    )
    .unwrap();
    assert_eq!((r.status, r.exit_code()), (Some(CmdStatus::FormatError), 5));
    let r = command(
        &mut s,
        &mut w,
        "ctrl.SELF_DESTRUCT",
        &[],
        None,
        30.0,
        &mut quiet(),
    )
    .unwrap();
    assert_eq!(
        (r.status, r.exit_code()),
        (Some(CmdStatus::InvalidOpcode), 3)
    );
    s.dict = builtin;

    // Refused before sending: nothing goes up.
    let up = s.stats.frames_up;
    let e = command(
        &mut s,
        &mut w,
        "ctrl.SET_FORC",
        &["5".into()],
        None,
        30.0,
        &mut quiet(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("did you mean ctrl.SET_FORCE"), "{e}");
    let e = command(
        &mut s,
        &mut w,
        "ctrl.SET_FORCE",
        &["500".into()],
        None,
        30.0,
        &mut quiet(),
    )
    .unwrap_err();
    assert!(matches!(e, SendError::Invalid(_)));
    assert!(
        e.to_string().contains("force_n") && e.to_string().contains("0 ..= 150 N"),
        "{e}"
    );
    assert_eq!(s.stats.frames_up, up);
    assert_eq!(s.stats.rejected_total(), 0);
}

#[test]
fn a_timed_command_runs_at_its_on_board_time() {
    let (mut w, mut s) = setup("timed");
    assert!(s.await_link(&mut w, 10.0));
    let now = s.on_board_us(w.now_us()).unwrap() as f64 * 1e-6;
    let at = (now + 6.0).round();
    let r = command(
        &mut s,
        &mut w,
        "cmd_disp.NOOP",
        &[],
        Some(at),
        30.0,
        &mut quiet(),
    )
    .unwrap();
    assert_eq!(r.status, Some(CmdStatus::Ok));
    assert_eq!(r.timing, Timing::OnBoard);
    let ran = r.executed_on_board_s.unwrap();
    assert!(
        ran >= at && ran - at < 0.015,
        "ran at {ran} s, timed for {at} s"
    );
}

#[test]
fn a_sequence_runs_to_completion_or_stops_at_its_failing_step_named() {
    let (mut w, mut s) = setup("seq");
    assert!(s.await_link(&mut w, 10.0));
    let good = "# two no-ops\nR0 cmd_disp.NOOP\nR0.5 cmd_disp.NOOP\n";
    let steps = ground::seq::check(good, &s.dict).unwrap();
    assert_eq!(
        ground::seq::run(&mut s, &mut w, &steps, &mut quiet()),
        Outcome::Completed
    );

    let bad = "# the second step is out of the flight's range\n\
               R0 cmd_disp.NOOP\n\
               R0.1 reg.VEL_MAX_DEG_S_PRM_SET 1000\n\
               R0 ctrl.SET_FORCE 7\n";
    let steps = ground::seq::check(bad, &s.dict).unwrap();
    let first = s.events.len();
    let out = ground::seq::run(&mut s, &mut w, &steps, &mut quiet());
    assert_eq!(
        out,
        Outcome::Failed {
            index: 1,
            line: 3,
            name: "reg.VEL_MAX_DEG_S_PRM_SET".into(),
            status: CmdStatus::ValidationError
        }
    );
    assert_eq!(out.exit_code(), 1);
    assert!(out.to_string().contains("line 3"), "{out}");
    // The third step never went.
    let sent: Vec<usize> = s.events[first..]
        .iter()
        .filter(|e| e.name == "seq.COMMAND_SENT")
        .map(|e| e.args[0].as_f64() as usize)
        .collect();
    assert_eq!(sent, vec![0, 1]);
    // A file that does not check names its line.
    let e = ground::seq::check("R0 cmd_disp.NOOP\nX1 cmd_disp.NOOP\n", &s.dict).unwrap_err();
    assert!(e.contains("line 2"), "{e}");
    let e = ground::seq::check("R0 ctrl.SET_FORCE 500\n", &s.dict).unwrap_err();
    assert!(e.contains("line 1") && e.contains("0 ..= 150 N"), "{e}");
}

#[test]
fn teleop_segments_execute_on_board_after_the_delay_and_the_model_predicts_them() {
    let (mut w, mut s) = setup("teleop");
    let script = ground::teleop::parse_script("move 0.01 0 1\nmove 0 0.01 1\n").unwrap();
    let mut m = ground::teleop::TeleopModel::new();
    let r =
        ground::teleop::run_script(&mut s, &mut w, &script, &mut m, 10.0, &mut quiet()).unwrap();
    assert_eq!(r.segments.len(), 2);
    for seg in &r.segments {
        // Each reached the robot one delay after it went, before its time.
        assert!((seg.arrives_s - seg.sent_s - DELAY).abs() < 0.002);
        assert!(seg.seg.t_start_us as f64 * 1e-6 >= seg.sent_s + DELAY);
    }
    // The player started the stream at the first segment's time, on board.
    let started = r
        .stream_started_s
        .expect("the stream never started on board");
    let t0 = r.segments[0].seg.t_start_us as f64 * 1e-6;
    assert!(
        (started - t0).abs() < 0.002,
        "started {started} s, segment at {t0} s"
    );
    assert!(started >= r.segments[0].sent_s + DELAY);
    let ended = s
        .events_named("teleop.STREAM_ENDED")
        .next()
        .map(|e| e.time_s);
    let t1 = r.segments[1].seg.end_us() as f64 * 1e-6;
    assert!(
        ended.is_some_and(|e| (e - t1).abs() < 0.01),
        "{ended:?} vs {t1}"
    );
    // The model: nothing in flight once telemetry confirmed the end.
    assert!(m.segments_in_flight().is_empty());
    assert!(m.predicted_pose(t1 as u64 * 1_000_000).is_some());
}

#[test]
fn a_stop_takes_effect_on_board_when_announced() {
    let (mut w, mut s) = setup("stop");
    let script = ground::teleop::parse_script("move 0.02 0 4\nstop\n").unwrap();
    let mut m = ground::teleop::TeleopModel::new();
    let r =
        ground::teleop::run_script(&mut s, &mut w, &script, &mut m, 10.0, &mut quiet()).unwrap();
    let eff = r.stop_effective_s.unwrap();
    assert_eq!(m.stop_effective_at(), Some((eff * 1e6).round() as u64));
    let cleared = s
        .events_named("teleop.CLEARED")
        .next()
        .map(|e| e.time_s)
        .unwrap();
    assert!(
        (cleared - eff).abs() < 0.015,
        "cleared {cleared} s, announced {eff} s"
    );
    // The stop came before the segment's time: it never played.
    assert!(s.events_named("teleop.STREAM_STARTED").next().is_none());
}

#[test]
fn a_dictionary_that_differs_from_the_flights_is_detected() {
    let (mut w, mut s) = setup("mismatch");
    s.dict = Dictionary::from_json(&wrong_dictionary(), "wrong.json").unwrap();
    assert!(s.await_link(&mut w, 10.0));
    assert_eq!(s.await_hash(&mut w, 3.0), Some(false));
    let e = s.check_dictionary().unwrap_err();
    assert!(e.contains("does not match wrong.json"), "{e}");
    let warn = s.take_warnings();
    assert_eq!(warn.len(), 1, "{warn:?}");
    assert!(
        s.events
            .iter()
            .any(|e| e.name == "ground.DICTIONARY_MISMATCH" && e.severity == "WARNING_HI")
    );
}

#[test]
fn a_corrupt_log_is_refused_with_a_message() {
    let d = dir("corrupt");
    let key = link::LinkKey::new([3; 32]);
    let garbage = d.join("garbage.lcmlog");
    std::fs::write(&garbage, b"this is not an LCM log at all").unwrap();
    let e = ground::log::export_csv(&garbage, &d, &key, &Dictionary::builtin()).unwrap_err();
    assert!(
        e.contains("not a valid LCM event log") && e.contains("sync"),
        "{e}"
    );
    // A good log cut short inside its second record.
    let mut w = lcm::eventlog::LogWriter::new(Vec::new());
    w.write_event(1, "FSW_DOWNLINK", &[1; 40]).unwrap();
    w.write_event(2, "FSW_DOWNLINK", &[2; 40]).unwrap();
    let bytes = w.into_inner().unwrap();
    let cut = d.join("cut.lcmlog");
    std::fs::write(&cut, &bytes[..bytes.len() - 10]).unwrap();
    let e = ground::log::export_csv(&cut, &d, &key, &Dictionary::builtin()).unwrap_err();
    assert!(
        e.contains("truncated") && e.contains("after 1 events"),
        "{e}"
    );
    let e = ground::log::export_csv(&d.join("none.lcmlog"), &d, &key, &Dictionary::builtin())
        .unwrap_err();
    assert!(e.contains("none.lcmlog"), "{e}");
}

#[test]
fn the_shortened_demo_corrects_the_misalignment_commanded_from_the_ground() {
    let out = dir("demo");
    let mut o = DemoOptions::new();
    o.seconds = Some(60.0);
    o.delay_s = 2.5;
    o.out = out.clone();
    o.verbose = false;
    let s = ground::demo::run(&o).unwrap();
    let j = s.json();
    // Every command the ground sent (its own and the start-up sequence's) answered OK.
    assert!(s.commands_sent >= 9, "{j}");
    assert_eq!(s.commands_ok, s.commands_sent, "{j}");
    assert!((s.round_trip_s_median.unwrap() - 5.0).abs() < 0.02, "{j}");
    assert_eq!(s.sequence, "sequence completed");
    assert_eq!(s.frames_rejected, 0);
    assert!(s.telemetry_frames > 1000 && s.events > 10, "{j}");
    assert!(s.segments_sent > 100, "{j}");
    // Registration estimated, and the correction brought the true misalignment down
    // from 14 deg (the test bed's truth) and kept it down over the last 10 s; the
    // downlinked estimate follows the truth (it lags while the plate turns).
    assert!(j["estimates"].as_u64().unwrap() > 100, "{j}");
    let est = s.final_alpha_e_deg.unwrap();
    let truth = j["final_true_misalignment_deg"].as_f64().unwrap();
    assert!(s.max_abs_true_misalignment_last_10s_deg < 10.0, "{j}");
    assert!(truth.abs() < 5.0, "{j}");
    assert!((est - truth).abs() < 3.5, "{j}");
    // The path was cut.
    assert!(j["cut_distance_m"].as_f64().unwrap() > 0.2, "{j}");
    // The log and its CSV: the estimate's column holds what came down.
    let csv = std::fs::read_to_string(out.join("telemetry.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "reg.ALPHA_E_DEG").unwrap();
    assert!(header.contains(&"arm.TIP_POSE.p.x"));
    let last = csv.lines().last().unwrap().split(',').nth(col).unwrap();
    assert!(
        (last.parse::<f64>().unwrap() - est).abs() < 1e-9,
        "{last} vs {est}"
    );
    let events = std::fs::read_to_string(out.join("events.csv")).unwrap();
    assert!(events.contains("seq.COMPLETED"));
    // The figures, made from the log by plot: SVG and PNG of each, in OUT/figures.
    let figs: Vec<PathBuf> = j["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| PathBuf::from(p.as_str().unwrap()))
        .collect();
    assert_eq!(figs, s.figures);
    for stem in [
        "misalignment",
        "force",
        "correction",
        "stiffness",
        "trajectory",
    ] {
        for ext in ["svg", "png"] {
            let p = out.join("figures").join(format!("{stem}.{ext}"));
            assert!(figs.contains(&p), "{} not in {figs:?}", p.display());
            assert!(
                std::fs::metadata(&p).unwrap().len() > 1000,
                "{}",
                p.display()
            );
        }
    }
    // The misalignment figure has the estimate and the test bed's truth, the truth
    // recorded beside the link (its own channel of the log, not through the flight).
    let svg = std::fs::read_to_string(out.join("figures/misalignment.svg")).unwrap();
    assert!(svg.contains("alpha_e (estimate"), "no estimate legend");
    assert!(svg.contains("alpha (truth, test bed)"), "no truth legend");
    assert!(
        svg.matches("<polyline").count() >= 3,
        "estimates and truth lines"
    );
    let g = ground::plot::state_from_log(
        &s.log,
        Some(&ground::keyfile::load(&out.join("demo-link.key")).unwrap()),
        "FSW_DOWNLINK",
    )
    .unwrap();
    let truth = g.series("testbed.TRUE_ALPHA_DEG").unwrap().to_vec();
    let est = g.series("reg.ALPHA_E_DEG").unwrap().to_vec();
    assert!(
        truth.len() > 2000 && !est.is_empty(),
        "{} {}",
        truth.len(),
        est.len()
    );
    // It starts at the scenario's 14 deg and ends at the run's final truth.
    assert!((truth[0].1.abs() - 14.0).abs() < 0.5, "{:?}", truth[0]);
    let final_truth = j["final_true_misalignment_deg"].as_f64().unwrap();
    assert!(
        (truth.last().unwrap().1 - final_truth).abs() < 0.2,
        "{:?} vs {final_truth}",
        truth.last()
    );
    // The flight never saw it: no flight channel of that name.
    assert!(
        Dictionary::builtin()
            .channel_id("testbed.TRUE_ALPHA_DEG")
            .is_none()
    );
    for k in [
        "sim_seconds",
        "wall_seconds",
        "delay_s",
        "commands_sent",
        "commands_ok",
        "round_trip_s_median",
        "telemetry_frames",
        "events",
        "frames_rejected",
        "final_alpha_e_deg",
        "max_abs_true_misalignment_last_10s_deg",
        "figures",
    ] {
        assert!(j.get(k).is_some(), "{k} missing: {j}");
    }
}

#[test]
fn the_demo_wire_mirrors_the_downlink_for_a_monitor_elsewhere() {
    let (mut w, mut s) = setup("mirror");
    let mut bus = lcm::Lcm::new("memq://").unwrap();
    bus.subscribe("FSW_DOWNLINK").unwrap();
    w.mirror = Some(bus.publisher().unwrap());
    assert!(s.await_link(&mut w, 10.0));
    for _ in 0..100 {
        s.pump(&mut w, std::time::Duration::from_millis(10));
    }
    // Every frame the ground took went to the mirror too, and opens there with the key.
    let mut rx = ground::client::DownlinkReceiver::new(s.key().clone(), 1e9);
    let mut n = 0;
    while let Ok(Some(m)) = bus.recv_timeout(Some(std::time::Duration::ZERO)) {
        assert!(rx.open(&m.data, w.now_us()).is_ok());
        n += 1;
    }
    assert!(n > 10);
    assert_eq!(n, s.stats.frames_down);
}

#[test]
fn the_monitor_over_a_session_shows_what_came_down_and_carries_out_jog_and_stop() {
    use ground::monitor::{JogAxis, MonitorLink, OperatorAction, SessionLink};
    use ground::state::{CommandStage, GroundState, SegmentState};
    let (mut w, s) = setup("monitor");
    let mut link = SessionLink::new(s, &mut w);
    let mut g = GroundState::new();
    let poll_for = |link: &mut SessionLink<&mut SimWire>, g: &mut GroundState, secs: f64| {
        let end = link.wire.run.time_s() + secs;
        while link.wire.run.time_s() < end {
            link.poll(g, std::time::Duration::from_millis(50));
        }
    };
    poll_for(&mut link, &mut g, 3.0);
    // What the session authenticated is in the state: values, events, link delay.
    assert!(g.link.frames_received > 10, "{:?}", g.link);
    assert_eq!(g.link.frames_received, link.session.stats.frames_down);
    assert!(
        (g.link.min_delay_s.unwrap() - DELAY).abs() < 0.01,
        "{:?}",
        g.link
    );
    assert!(g.channels.len() > 10 && g.channel("ctrl.NORMAL_FORCE").is_some());
    assert!(g.channel("arm.TIP_POSE").is_some() && g.teleop.confirmed.is_some());
    assert!(g.link.frames_sent > 0, "heartbeats go up");
    assert!(
        g.events
            .iter()
            .any(|e| e.name == "ground.DICTIONARY_MATCHES")
    );
    // A jog: a teleop segment in flight, executing one delay plus the lead from now.
    let ob_now = link.wire.run.time_s();
    let m = link.act(
        OperatorAction::Jog {
            axis: JogAxis::X,
            step_m: 0.005,
        },
        &mut g,
    );
    assert!(m.starts_with("jog +x 5.0 mm"), "{m}");
    assert_eq!(g.teleop.segments.len(), 1);
    let seg = g.teleop.segments[0].clone();
    assert_eq!(seg.state, SegmentState::Sent);
    assert!(
        (seg.executes_obt_s - (ob_now + DELAY + 0.5)).abs() < 0.1,
        "{} vs {ob_now}",
        seg.executes_obt_s
    );
    assert!((seg.duration_s - 0.5).abs() < 1e-9);
    // The model moves at once by the jog's end; the segment goes on board, then plays.
    poll_for(&mut link, &mut g, DELAY + 0.1);
    assert_eq!(g.teleop.segments[0].state, SegmentState::OnBoard);
    poll_for(&mut link, &mut g, 1.2);
    // The jog has played by the model; telemetry still confirms a pose from before it
    // (a delay old): the predicted pose is the confirmed one moved by the jog's 5 mm.
    assert_eq!(g.teleop.segments[0].state, SegmentState::Executed);
    assert!(g.teleop.confirmed_obt_s.unwrap() < seg.executes_obt_s);
    let (p, c) = (g.teleop.predicted.unwrap(), g.teleop.confirmed.unwrap());
    let gap: f64 = (0..3)
        .map(|k| (p.position_m[k] - c.position_m[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!((gap - 0.005).abs() < 5e-4, "{gap}");
    // The player on board started the stream (its event came down after the delay).
    poll_for(&mut link, &mut g, DELAY + 0.5);
    assert!(
        g.events.iter().any(|e| e.name == "teleop.STREAM_STARTED"),
        "{:?}",
        g.events.iter().map(|e| &e.name).collect::<Vec<_>>()
    );
    // Stop: teleop.CLEAR and ctrl.STOP in the history, announced with their effect time,
    // answered after the round trip.
    let shown = g.teleop.stop_effect_obt_s.unwrap();
    let now = link.wire.run.time_s();
    assert!((shown - (now + DELAY)).abs() < 0.05, "{shown} vs {now}");
    let m = link.act(OperatorAction::Stop, &mut g);
    assert!(m.contains("takes effect on board at"), "{m}");
    // It takes effect when shown: the player clears on board then.
    let first = g.events.len();
    let names: Vec<&str> = g.commands.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["teleop.CLEAR", "ctrl.STOP"]);
    let sent = g.commands[1].sent_s.unwrap();
    assert!((g.commands[1].expected_on_board_s.unwrap() - sent - DELAY).abs() < 0.01);
    poll_for(&mut link, &mut g, 2.0 * DELAY + 0.3);
    let cleared = g
        .events
        .iter()
        .skip(first)
        .find(|e| e.name == "teleop.CLEARED")
        .expect("the stop's effect came down");
    assert!(
        (cleared.obt_s - shown).abs() < 0.1,
        "{} vs {shown}",
        cleared.obt_s
    );
    for c in &g.commands {
        assert_eq!(
            c.stage(g.now_s),
            CommandStage::Responded(CmdStatus::Ok),
            "{c:?}"
        );
        assert!(
            (c.round_trip_s().unwrap() - 2.0 * DELAY).abs() < 0.05,
            "{c:?}"
        );
    }
}

#[test]
fn the_monitor_over_a_session_reports_a_dictionary_mismatch_as_a_ground_event() {
    use ground::monitor::{MonitorLink, SessionLink};
    let (mut w, mut s) = setup("monitor-mismatch");
    s.dict = Dictionary::from_json(&wrong_dictionary(), "wrong.json").unwrap();
    let mut link = SessionLink::new(s, &mut w);
    let mut g = ground::state::GroundState::new();
    while link.wire.run.time_s() < 4.0 {
        link.poll(&mut g, std::time::Duration::from_millis(50));
    }
    let e = g
        .events
        .iter()
        .find(|e| e.name == "ground.DICTIONARY_MISMATCH")
        .expect("mismatch event");
    assert_eq!(e.severity, kernel::Severity::WarningHi);
    assert!(e.text.contains("wrong.json"), "{}", e.text);
}
