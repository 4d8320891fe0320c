//! The `ground` binary on bad input: an unknown command name (the nearest suggested), a
//! bad argument (named, with its range), a corrupt log, a dictionary file that is not one,
//! a dictionary that does not match the flight software's: each a clear message and a
//! non-zero exit, never a panic. And the demo's last line is its JSON summary.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;
use std::process::{Command, Output};

fn ground(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ground"))
        .args(args)
        .env("LCM_DEFAULT_URL", "memq://")
        .output()
        .unwrap()
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fsw-ground-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn check(o: &Output, code: i32, needles: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in: {err}");
    }
}

#[test]
fn an_unknown_command_suggests_the_nearest_and_sends_nothing() {
    let o = ground(&["cmd", "ctrl.SET_FORC", "5"]);
    check(&o, 2, &["ctrl.SET_FORC", "did you mean ctrl.SET_FORCE"]);
    let o = ground(&["cmd", "arm.ENABEL"]);
    check(&o, 2, &["did you mean arm.ENABLE"]);
    assert!(o.stdout.is_empty());
}

#[test]
fn a_bad_argument_is_named_with_its_range() {
    let o = ground(&["cmd", "ctrl.SET_FORCE", "500"]);
    check(&o, 2, &["force_n = 500", "f64 in 0 ..= 150 N"]);
    let o = ground(&["cmd", "ctrl.SET_FORCE", "five"]);
    check(&o, 2, &["force_n = five"]);
    let o = ground(&["cmd", "ctrl.SET_FORCE"]);
    check(&o, 2, &["takes 1 argument", "force_n"]);
    let d = dir("seq");
    let f = d.join("bad.seq");
    std::fs::write(&f, "R0 cmd_disp.NOOP\nR1 ctrl.SET_FORCE 500\n").unwrap();
    let o = ground(&["seq", f.to_str().unwrap()]);
    check(&o, 2, &["line 2", "force_n"]);
    let f = d.join("bad.teleop");
    std::fs::write(&f, "move 0.01 0 1\nfly 1\n").unwrap();
    let o = ground(&["teleop", "--script", f.to_str().unwrap()]);
    check(&o, 2, &["line 2", "fly"]);
}

#[test]
fn a_corrupt_log_is_a_message_and_a_non_zero_exit() {
    let d = dir("log");
    let key = d.join("k.key");
    assert!(ground(&["keygen", key.to_str().unwrap()]).status.success());
    let log = d.join("corrupt.lcmlog");
    std::fs::write(&log, [0xEDu8; 100]).unwrap();
    let o = ground(&[
        "--key",
        key.to_str().unwrap(),
        "log",
        "export-csv",
        log.to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
    ]);
    check(
        &o,
        1,
        &["corrupt.lcmlog", "not a valid LCM event log", "sync"],
    );
    let o = ground(&["log", "play", log.to_str().unwrap(), "--speed", "100"]);
    check(&o, 1, &["not a valid LCM event log"]);
    // A good one plays: every event, at the recorded pace times the speed.
    let mut w = lcm::eventlog::LogWriter::new(Vec::new());
    for k in 0..3i64 {
        w.write_event(1_000_000 + k * 500_000, "FSW_DOWNLINK", &[k as u8; 60])
            .unwrap();
    }
    let good = d.join("good.lcmlog");
    std::fs::write(&good, w.into_inner().unwrap()).unwrap();
    let t0 = std::time::Instant::now();
    let o = ground(&["log", "play", good.to_str().unwrap(), "--speed", "2"]);
    check(&o, 0, &[]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["events"], 3);
    assert!(t0.elapsed().as_secs_f64() >= 0.5, "1 s of log at speed 2");
}

#[test]
fn a_dictionary_file_that_is_not_one_is_refused() {
    let d = dir("dict");
    let f = d.join("dict.json");
    std::fs::write(&f, "{not json").unwrap();
    let o = ground(&["--dictionary", f.to_str().unwrap(), "cmd", "cmd_disp.NOOP"]);
    check(&o, 1, &["dict.json", "not a dictionary"]);
    std::fs::write(&f, "{\"deployment\": \"x\"}").unwrap();
    let o = ground(&["--dictionary", f.to_str().unwrap(), "dictionary"]);
    check(&o, 1, &["not a flight dictionary"]);
}

#[test]
fn a_dictionary_that_does_not_match_the_flight_refuses_to_command() {
    let d = dir("mismatch");
    let f = d.join("old.json");
    let mut j = testbed::SimFlight::dictionary();
    j["commands"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({"name": "ctrl.OLD", "opcode": 0x4ffe, "args": []}));
    std::fs::write(&f, serde_json::to_string_pretty(&j).unwrap()).unwrap();
    let o = ground(&[
        "--dictionary",
        f.to_str().unwrap(),
        "demo",
        "--seconds",
        "8",
        "--quiet",
        "--out",
        d.to_str().unwrap(),
    ]);
    check(&o, 9, &["does not match", "old.json"]);
    // The flight's own dictionary, written by `flight dictionary`, matches.
    std::fs::write(
        &f,
        serde_json::to_string_pretty(&testbed::SimFlight::dictionary()).unwrap(),
    )
    .unwrap();
    let o = ground(&["--dictionary", f.to_str().unwrap(), "dictionary"]);
    assert!(o.status.success());
    let out: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        out["hash"],
        format!("{:08x}", testbed::SimFlight::dictionary_hash())
    );
}

#[test]
fn the_demo_ends_with_its_json_summary() {
    let d = dir("demo");
    let o = ground(&[
        "demo",
        "--seconds",
        "14",
        "--delay",
        "1",
        "--quiet",
        "--out",
        d.to_str().unwrap(),
    ]);
    check(&o, 0, &[]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("ground demo: the correction experiment"),
        "{text}"
    );
    let j: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert!((j["delay_s"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert!(
        (j["sim_seconds"].as_f64().unwrap() - 14.0).abs() < 0.01,
        "{j}"
    );
    assert_eq!(j["commands_ok"], j["commands_sent"], "{j}");
    assert!(
        (j["round_trip_s_median"].as_f64().unwrap() - 2.0).abs() < 0.02,
        "{j}"
    );
    assert!(d.join("demo.lcmlog").exists() && d.join("summary.json").exists());
    // The figures listed are real files (SVG and PNG, made from the demo's log).
    let figs = j["figures"].as_array().unwrap();
    assert!(figs.len() >= 2, "{j}");
    for f in figs {
        let p = std::path::Path::new(f.as_str().unwrap());
        assert!(p.exists(), "{}", p.display());
    }
    assert!(d.join("figures/misalignment.svg").exists());
}

#[test]
fn the_realtime_demo_without_a_terminal_falls_back_to_the_progress_bar() {
    let d = dir("demo-rt");
    let t0 = std::time::Instant::now();
    let o = ground(&[
        "demo",
        "--realtime",
        "--seconds",
        "4",
        "--delay",
        "0.5",
        "--out",
        d.to_str().unwrap(),
    ]);
    check(&o, 0, &[]);
    // Held to the wall clock, and the progress bar on stderr (no terminal UI).
    assert!(t0.elapsed().as_secs_f64() > 3.5);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("s simulated"), "{err}");
    assert!(!err.contains("\u{1b}[?1049h"), "no alternate screen: {err}");
    let text = String::from_utf8_lossy(&o.stdout);
    let j: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert!(
        (j["sim_seconds"].as_f64().unwrap() - 4.0).abs() < 0.01,
        "{j}"
    );
}
