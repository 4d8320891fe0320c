//! The ground link across processes over udpm: the flight software (`flight --link`), the
//! relay (`ground relay`, 1.0 s up, 1.5 s down) and the ground (`ground cmd`, `ground
//! monitor --plain`) as separate processes on two LCM buses. A command's round trip
//! through the relay equals the two delays within 20 ms; a bad command exits non-zero; the
//! monitor decodes the downlink by name. Runs only inside a private network namespace
//! (`scripts/netns.sh cargo test -p testbed --offline`).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

mod common;

use common::*;

#[test]
fn flight_relay_and_ground_as_processes_round_trip_in_the_two_delays() {
    require_netns();
    let ground = ground_bin();
    let (_dir, key) = fresh_key(&ground, "fsw-udpm-link");
    let g_url = "udpm://239.255.76.67:7741?ttl=0&recv_buf_size=2097152";
    let f_url = "udpm://239.255.76.67:7742?ttl=0&recv_buf_size=2097152";
    let (_flight, _relay) = flight_and_relay(&ground, &key, 30, (g_url, f_url), (1.0, 1.5));
    let cmd = |args: &[&str]| {
        let o = Command::new(&ground)
            .args(["--link", g_url, "--key"])
            .arg(&key)
            .arg("cmd")
            .args(args)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).to_string(),
        )
    };
    // Two successive processes with the same key: both accepted.
    for _ in 0..2 {
        let (code, out) = cmd(&["cmd_disp.NOOP", "--timeout", "8"]);
        assert_eq!(code, Some(0), "ground cmd failed: {out}");
        let j: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(j["status"], "OK");
        let rtt = j["round_trip_s"].as_f64().unwrap();
        assert!(
            (rtt - 2.5).abs() < 0.020,
            "round trip {rtt} s, not 2.5 s within 20 ms"
        );
    }
    // A command the flight refuses (out of range) exits non-zero with its status.
    let (code, out) = cmd(&["reg.VEL_MAX_DEG_S_PRM_SET", "1000", "--timeout", "8"]);
    assert_ne!(code, Some(0), "{out}");
    assert!(out.contains("VALIDATION_ERROR"), "{out}");
    // Heartbeats keep the link up (another sender with the same key, beside the monitor).
    let _beat = Kill(
        Command::new(&ground)
            .args(["--link", g_url, "--key"])
            .arg(&key)
            .args(["heartbeat", "--period", "0.25", "--seconds", "5"])
            .spawn()
            .unwrap(),
    );
    // The monitor decodes the downlink by name.
    let o = Command::new(&ground)
        .args(["--link", g_url, "--key"])
        .arg(&key)
        .args(["monitor", "--plain", "--seconds", "4"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(
        lines
            .iter()
            .any(|l| l["type"] == "telemetry" && l["name"] == "arm.Q"),
        "{text}"
    );
    // Three commands, then heartbeats every 0.25 s (1 s up, seen 1.5 s later): more
    // accepted than the commands alone.
    // The latest value of a channel in the monitor's output.
    let tlm = |name: &str| {
        lines
            .iter()
            .rev()
            .filter(|l| l["type"] == "telemetry" && l["name"] == name)
            .find_map(|l| l["value"].as_f64())
            .unwrap_or(f64::NAN)
    };
    assert!(tlm("uplink.ACCEPTED") >= 5.0, "{text}");
    assert!(tlm("uplink.LAST_FRAME_AGE") < 1.0, "{text}");
    // The flight kept the highest accepted number beside the key.
    let persisted = ground::keyfile::read_counter(&ground::keyfile::beside(&key, "flight-rx"));
    assert!(persisted > 0);
}
