//! The ground link's soak: the flight software at 1 kHz in real time over udpm with its
//! downlink at full rate (the embedded operator cutting, telemetry at every packing),
//! the relay at 2.5 s each way and the ground's monitor, as separate processes, for
//! `SOAK_SECONDS` (default 600). It checks that no process's memory grows (resident set
//! at 30 s against 10 s before the end), that every event the flight emitted reached the
//! ground, and that the ground refused no frame (the relay loses none). Ignored by
//! default for its length:
//!
//! ```text
//! scripts/netns.sh cargo test --release -p testbed --offline --test soak -- --ignored --nocapture
//! ```

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::*;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A process's resident set (kB).
fn rss_kb(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap()
}

#[test]
#[ignore = "runs for SOAK_SECONDS (default 10 minutes): see the module docs"]
fn ten_minutes_at_1_khz_over_udpm_neither_grow_nor_lose() {
    require_netns();
    let seconds: u64 = std::env::var("SOAK_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600)
        .max(60);
    let ground = ground_bin();
    let (dir, key) = fresh_key(&ground, "fsw-soak");
    let g_url = "udpm://239.255.76.67:7751?ttl=0&recv_buf_size=2097152";
    let f_url = "udpm://239.255.76.67:7752?ttl=0&recv_buf_size=2097152";
    let scenario = testbed::run::scenario_dir().join("correction_14.toml");
    let flight = Command::new(env!("CARGO_BIN_EXE_flight"))
        .arg("--sim")
        .arg(&scenario)
        .args(["--seconds", &seconds.to_string(), "--link", f_url, "--key"])
        .arg(&key)
        .arg("--embedded-operator")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let relay = Kill(
        Command::new(&ground)
            .args(["relay", "--ground", g_url, "--flight", f_url])
            .args(["--up-delay", "2.5", "--down-delay", "2.5"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let monitor_out = std::fs::File::create(dir.join("monitor.jsonl")).unwrap();
    let monitor = Kill(
        Command::new(&ground)
            .args(["--link", g_url, "--key"])
            .arg(&key)
            .args([
                "monitor",
                "--plain",
                "--seconds",
                &(seconds + 8).to_string(),
            ])
            .stdout(monitor_out)
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let pids = [flight.id(), relay.0.id(), monitor.0.id()];
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_secs(30));
    let early: Vec<u64> = pids.iter().map(|&p| rss_kb(p)).collect();
    std::thread::sleep(Duration::from_secs(seconds - 40));
    let late: Vec<u64> = pids.iter().map(|&p| rss_kb(p)).collect();
    let out = flight.wait_with_output().unwrap();
    // Let the last frames cross the 2.5 s downlink delay.
    std::thread::sleep(Duration::from_secs(6));
    drop(monitor);
    drop(relay);
    let summary: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).lines().last().unwrap()).unwrap();
    let text = std::fs::read_to_string(dir.join("monitor.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let events_seen = lines.iter().filter(|j| j["type"] == "event").count() as u64;
    let events_sent: u64 = summary["events"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    let refused: u64 = lines
        .iter()
        .filter(|j| j["type"] == "link")
        .filter_map(|j| j["rejected"].as_object())
        .flat_map(|r| r.values().filter_map(serde_json::Value::as_u64))
        .max()
        .unwrap_or(0);
    println!(
        "soak {seconds} s (wall {:.0} s): frames down {}, bytes down {}, events {events_sent} sent / {events_seen} seen, refused {refused}; RSS kB flight {} -> {}, relay {} -> {}, monitor {} -> {}; realtime {}",
        t0.elapsed().as_secs_f64(),
        summary["frames_down"],
        summary["bytes_down"],
        early[0],
        late[0],
        early[1],
        late[1],
        early[2],
        late[2],
        summary["realtime"],
    );
    assert_eq!(events_seen, events_sent, "every event reached the ground");
    assert_eq!(refused, 0, "the ground refused no frame");
    for (i, name) in ["flight", "relay", "monitor"].iter().enumerate() {
        assert!(
            late[i] <= early[i] + 1024,
            "{name}'s resident set grew from {} to {} kB",
            early[i],
            late[i]
        );
    }
}
