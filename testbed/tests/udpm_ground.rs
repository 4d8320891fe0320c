//! The ground tool across processes over udpm, with `ground relay` between (1.0 s each
//! way): the flight software (`flight --link`), the relay, and `ground cmd`, `ground seq`,
//! `ground teleop` and `ground log` as separate processes. Commands exit with their
//! response status (OK, VALIDATION_ERROR, EXECUTION_ERROR) and arrive when announced; the
//! recorded log exports the commands with their responses and the telemetry; a sequence
//! stops at its failing step, named; teleop segments execute on board after the delay. Runs only
//! inside a private network namespace (`scripts/netns.sh cargo test -p testbed --offline`).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::{Command, Stdio};

mod common;

use common::*;

#[test]
fn the_ground_tool_commands_sequences_and_teleoperates_through_the_relay() {
    require_netns();
    let ground = ground_bin();
    let (dir, key) = fresh_key(&ground, "fsw-udpm-ground");
    let g_url = "udpm://239.255.76.67:7743?ttl=0&recv_buf_size=2097152";
    let f_url = "udpm://239.255.76.67:7744?ttl=0&recv_buf_size=2097152";
    let (_flight, _relay) = flight_and_relay(&ground, &key, 60, (g_url, f_url), (1.0, 1.0));
    // The link's traffic on the ground's bus, recorded while the first commands go.
    let log = dir.join("link.lcmlog");
    let mut recorder = Command::new(&ground)
        .args(["--link", g_url, "log", "record"])
        .arg(&log)
        .args(["--seconds", "9"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let run = |args: &[&str]| {
        let o = Command::new(&ground)
            .args(["--link", g_url, "--key"])
            .arg(&key)
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(!err.contains("panicked"), "{err}");
        let out = String::from_utf8_lossy(&o.stdout).to_string();
        let j: serde_json::Value = serde_json::from_str(out.lines().last().unwrap_or("null"))
            .unwrap_or(serde_json::Value::Null);
        (o.status.code(), j, err)
    };
    // OK: the round trip is the two delays; it was announced with its arrival time.
    let (code, j, err) = run(&["cmd", "cmd_disp.NOOP", "--timeout", "8"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(j["status"], "OK");
    assert!(
        (j["round_trip_s"].as_f64().unwrap() - 2.0).abs() < 0.03,
        "{j}"
    );
    // Measured from the downlink's time tags: the relay's delay plus how far the flight's
    // clock (Unix time at its start plus its own time) lags the ground's.
    let d = j["one_way_delay_s"].as_f64().unwrap();
    assert!((0.98..1.3).contains(&d), "{j}");
    assert!(err.contains("reaches the robot in"), "{err}");
    // The flight's refusals, each with its exit code.
    let (code, j, _) = run(&["cmd", "reg.VEL_MAX_DEG_S_PRM_SET", "1000", "--timeout", "8"]);
    assert_eq!(
        (code, j["status"].as_str()),
        (Some(4), Some("VALIDATION_ERROR"))
    );
    let (code, j, _) = run(&["cmd", "seq.CANCEL", "--timeout", "8"]);
    assert_eq!(
        (code, j["status"].as_str()),
        (Some(6), Some("EXECUTION_ERROR"))
    );
    // The recording: a standard LCM log whose CSV export has the commands with their
    // responses and the telemetry by channel.
    assert!(recorder.wait().unwrap().success());
    let csv = dir.join("csv");
    let (code, j, err) = run(&[
        "log",
        "export-csv",
        log.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(j["rows"].as_u64().unwrap() > 10, "{j}");
    assert_eq!(j["rejected"], 0, "{j}");
    let cmds = std::fs::read_to_string(csv.join("commands.csv")).unwrap();
    assert!(
        cmds.contains("cmd_disp.NOOP,") && cmds.contains(",OK,"),
        "{cmds}"
    );
    assert!(cmds.contains("VALIDATION_ERROR"), "{cmds}");
    let tlm = std::fs::read_to_string(csv.join("telemetry.csv")).unwrap();
    assert!(tlm.starts_with("t_s,") && tlm.contains("downlink.DICTIONARY_HASH"));
    // A sequence that stops at its failing step, named.
    let seq = dir.join("bad.seq");
    std::fs::write(
        &seq,
        "R0 cmd_disp.NOOP\nR0 reg.VEL_MAX_DEG_S_PRM_SET 1000\nR0 cmd_disp.NOOP\n",
    )
    .unwrap();
    let (code, j, err) = run(&["seq", seq.to_str().unwrap()]);
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(j["failing_step"]["line"], 2, "{j}");
    assert_eq!(j["failing_step"]["command"], "reg.VEL_MAX_DEG_S_PRM_SET");
    assert!(err.contains("VALIDATION_ERROR"), "{err}");
    // Teleop: the stream starts on board at the first segment's time, after the delay.
    let script = dir.join("moves.txt");
    std::fs::write(&script, "move 0.005 0 1\nmove 0 0.005 1\n").unwrap();
    let (code, j, err) = run(&["teleop", "--script", script.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let sent = j["first_sent_s"].as_f64().unwrap();
    let exec = j["first_executes_s"].as_f64().unwrap();
    let started = j["stream_started_s"]
        .as_f64()
        .expect("the stream did not start on board");
    assert!(started >= sent + 1.0 - 0.03, "{j}");
    assert!((started - exec).abs() < 0.01, "{j}");
    assert_eq!(j["segments"], 2);
}
