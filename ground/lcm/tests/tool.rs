//! The `lcm-tool` binary: listen / publish / log-dump and their stable JSON output.
//! The listen and publish tests use udpm and must run inside a private network namespace.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may

mod common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{require_netns, url};
use lcm::Lcm;
use lcm::eventlog::LogWriter;

fn tool() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lcm-tool"))
}

/// What `publish --size N` sends: the pattern i % 251.
fn tool_pattern(n: usize) -> Vec<u8> {
    (0..n).map(|i| (i % 251) as u8).collect()
}

#[test]
fn listen_prints_documented_json_and_stops_after_count() {
    require_netns();
    let u = url(7730);
    let child = tool()
        .args([
            "listen",
            "TEL.*",
            "--url",
            &u,
            "--count",
            "2",
            "--timeout-s",
            "20",
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lcm = Lcm::new(&u).unwrap();
    // The listener has no ready signal: publish until it has taken its two messages.
    let pid = child.id();
    let end = Instant::now() + Duration::from_secs(20);
    let alive = || {
        std::path::Path::new(&format!("/proc/{pid}/stat")).exists()
            && !std::fs::read_to_string(format!("/proc/{pid}/stat"))
                .unwrap_or_default()
                .contains(") Z")
    };
    while alive() && Instant::now() < end {
        lcm.publish("XTEL", b"ignored").unwrap();
        lcm.publish(
            "TEL.A",
            &[
                0xde, 0xad, 0xbe, 0xef, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13,
            ],
        )
        .unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    for l in lines {
        let prefix = r#"{"channel":"TEL.A","bytes":18,"hex_prefix":"deadbeef000102030405060708090a0b","recv_utime":"#;
        assert!(l.starts_with(prefix), "{l}");
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        let t = v["recv_utime"].as_i64().unwrap();
        assert!((lcm::utime_now() - t).abs() < 60_000_000);
    }
}

#[test]
fn listen_exits_after_timeout_without_traffic() {
    require_netns();
    let out = tool()
        .args(["listen", ".*", "--url", &url(7731), "--timeout-s", "0.3"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(out.stdout.is_empty());
}

#[test]
fn publish_size_and_file_with_repeat() {
    require_netns();
    let u = url(7732);
    let mut lcm = Lcm::new(&u).unwrap();
    lcm.subscribe("PUB\\..*").unwrap();
    let st = tool()
        .args([
            "publish", "PUB.SIZE", "--size", "300000", "--url", &u, "--repeat", "2",
        ])
        .status()
        .unwrap();
    assert!(st.success());
    let f = std::env::temp_dir().join(format!("lcm-tool-pub-{}", std::process::id()));
    std::fs::write(&f, b"file bytes").unwrap();
    assert!(
        tool()
            .args(["publish", "PUB.FILE", "--url", &u, "--file"])
            .arg(&f)
            .status()
            .unwrap()
            .success()
    );
    let mut got = Vec::new();
    let end = Instant::now() + Duration::from_secs(10);
    while got.len() < 3 && Instant::now() < end {
        if let Some(m) = lcm.recv_timeout(Some(Duration::from_millis(100))).unwrap() {
            got.push(m);
        }
    }
    assert_eq!(got.len(), 3);
    assert!(got[0].channel == "PUB.SIZE" && got[0].data == tool_pattern(300_000));
    assert!(got[1].channel == "PUB.SIZE" && got[1].data == tool_pattern(300_000));
    assert_eq!(
        (got[2].channel.as_str(), got[2].data.as_slice()),
        ("PUB.FILE", b"file bytes".as_slice())
    );
    // Usage errors are errors.
    assert!(
        !tool()
            .args(["publish", "X", "--url", &u])
            .status()
            .unwrap()
            .success()
    );
    assert!(
        !tool()
            .args(["publish", "", "--size", "1", "--url", &u])
            .status()
            .unwrap()
            .success()
    );
}

#[test]
fn log_dump_prints_events_and_reports_corruption_offset() {
    let dir = std::env::temp_dir().join(format!("lcm-tool-dump-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a.log");
    let mut w = LogWriter::new(Vec::new());
    w.write_event(1_000_000, "CH\"1", &[1, 2, 3]).unwrap();
    w.write_event(2_000_000, "B", &(0..40).collect::<Vec<u8>>())
        .unwrap();
    let mut bytes = w.into_inner().unwrap();
    std::fs::write(&file, &bytes).unwrap();
    let out = tool().arg("log-dump").arg(&file).output().unwrap();
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8(out.stdout).unwrap(),
        concat!(
            r#"{"event":0,"utime":1000000,"channel":"CH\"1","bytes":3,"hex_prefix":"010203"}"#,
            "\n",
            r#"{"event":1,"utime":2000000,"channel":"B","bytes":40,"hex_prefix":"000102030405060708090a0b0c0d0e0f"}"#,
            "\n"
        )
    );
    // Damage the second record's sync word: the first event is printed, then the error.
    let second = 28 + 4 + 3;
    bytes[second] = 0;
    std::fs::write(&file, &bytes).unwrap();
    let out = tool().arg("log-dump").arg(&file).output().unwrap();
    assert!(!out.status.success());
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert_eq!(stdout.lines().count(), 1);
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains(&format!("byte offset {second}")) && err.contains("after 1 events"),
        "{err}"
    );
}
