//! Interop with the reference LCM implementation (PyPI `lcm`: liblcm, its Python bindings,
//! lcm-gen, lcm-logger, lcm-logplayer), installed in .venv by scripts/setup-interop.sh.
//! These tests fail (they do not skip) when it is missing. The udpm ones must run inside a
//! private network namespace: `scripts/netns.sh cargo test -p lcm --offline`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // tests may

mod common;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use common::{Proc, pattern, python, ref_tool, require_netns, script, url, venv_bin};
use lcm::eventlog::{LogReader, LogWriter};
use lcm::schema::Schema;
use lcm::types::{PacketT, TelemetryT, sample_telemetry};
use lcm::{Lcm, LcmType};

const WAIT: Duration = Duration::from_secs(20);
const BIG: usize = 300_000;

fn json(line: &str) -> serde_json::Value {
    serde_json::from_str(line).unwrap_or_else(|e| panic!("bad JSON line {line:?}: {e}"))
}

#[test]
fn reference_publisher_to_ours_small_and_fragmented() {
    require_netns();
    let u = url(7710);
    let mut lcm = Lcm::new(&u).unwrap();
    lcm.subscribe("REF\\..*").unwrap();
    let s = script("ref_pub.py");
    let specs = [
        "REF.SMALL:100".to_string(),
        "OTHER:50".to_string(),
        format!("REF.BIG:{BIG}"),
    ];
    let mut args = vec![s.to_str().unwrap(), u.as_str()];
    args.extend(specs.iter().map(String::as_str));
    let mut p = python(&args).spawn().unwrap();
    let mut got = BTreeMap::new();
    let end = Instant::now() + WAIT;
    while got.len() < 2 && Instant::now() < end {
        if let Some(m) = lcm.recv_timeout(Some(Duration::from_millis(200))).unwrap() {
            got.insert(m.channel.clone(), m.data);
        }
    }
    assert!(p.wait().unwrap().success());
    assert_eq!(
        got.get("REF.SMALL"),
        Some(&pattern(100)),
        "small message from the reference"
    );
    assert!(
        got.get("REF.BIG") == Some(&pattern(BIG)),
        "fragmented {BIG}-byte message from the reference"
    );
    assert!(!got.contains_key("OTHER"));
    assert_eq!(lcm.stats().dropped(), 0, "{:?}", lcm.stats());
}

#[test]
fn ours_to_reference_subscriber_small_and_fragmented() {
    require_netns();
    let u = url(7711);
    let s = script("ref_sub.py");
    let sub = Proc::spawn(python(&[s.to_str().unwrap(), &u, "OURS\\..*", "2", "20"]));
    assert_eq!(sub.line(WAIT, "reference subscriber READY"), "READY");
    let mut lcm = Lcm::new(&u).unwrap();
    lcm.publish("OURS.SMALL", &pattern(100)).unwrap();
    lcm.publish("NOT.OURS", &pattern(10)).unwrap();
    lcm.publish("OURS.BIG", &pattern(BIG)).unwrap();
    let a = json(&sub.line(WAIT, "small message at the reference"));
    let b = json(&sub.line(WAIT, "fragmented message at the reference"));
    assert_eq!(
        a,
        serde_json::json!({"channel": "OURS.SMALL", "len": 100, "pattern_ok": true})
    );
    assert_eq!(
        b,
        serde_json::json!({"channel": "OURS.BIG", "len": BIG, "pattern_ok": true})
    );
}

#[test]
fn log_written_by_lcm_logger_is_read_by_ours() {
    require_netns();
    let u = url(7712);
    let dir = tempdir("logger");
    let file = dir.join("ref.log");
    let logger = Proc::spawn({
        let mut c = std::process::Command::new(ref_tool("lcm-logger"));
        c.args(["-l", &u, "-f", "--flush-interval=20"]).arg(&file);
        c
    });
    let mut lcm = Lcm::new(&u).unwrap();
    // Wait until the logger records: ping until the file holds an event.
    let end = Instant::now() + WAIT;
    while std::fs::metadata(&file).map_or(0, |m| m.len()) == 0 {
        assert!(Instant::now() < end, "lcm-logger did not start logging");
        lcm.publish("PING", b"ping").unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    let sizes = [10usize, 0, BIG, 1000];
    for (i, n) in sizes.iter().enumerate() {
        lcm.publish(&format!("LOG.{i}"), &pattern(*n)).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    lcm.publish("LOG.END", b"end").unwrap();
    let end = Instant::now() + WAIT;
    loop {
        let evs = read_all(&file);
        if evs.iter().any(|e| e.channel == "LOG.END") {
            break;
        }
        assert!(Instant::now() < end, "lcm-logger did not log LOG.END");
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(logger);
    let evs = read_all(&file);
    for (i, e) in evs.iter().enumerate() {
        assert_eq!(e.eventnum, i as i64, "lcm-logger numbers events from 0");
    }
    assert!(evs.windows(2).all(|w| w[0].utime <= w[1].utime));
    let logged: Vec<_> = evs
        .iter()
        .filter(|e| e.channel.starts_with("LOG."))
        .collect();
    assert_eq!(logged.len(), sizes.len() + 1);
    for (i, n) in sizes.iter().enumerate() {
        assert_eq!(logged[i].channel, format!("LOG.{i}"));
        assert!(logged[i].data == pattern(*n), "event {i} data");
    }
    let now = lcm::utime_now();
    assert!(
        logged.iter().all(|e| (now - e.utime).abs() < 120_000_000),
        "timestamps are receive times"
    );
}

fn read_all(file: &std::path::Path) -> Vec<lcm::eventlog::Event> {
    let bytes = std::fs::read(file).unwrap();
    let mut out = Vec::new();
    // The logger may be mid-write: stop at a truncated tail, fail on any other damage.
    for e in LogReader::new(bytes.as_slice()) {
        match e {
            Ok(e) => out.push(e),
            Err(e) if matches!(e.kind, lcm::eventlog::LogErrorKind::Truncated) => break,
            Err(e) => panic!("reference log unreadable: {e}"),
        }
    }
    out
}

fn tempdir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("lcm-interop-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn log_we_write_is_played_by_lcm_logplayer() {
    require_netns();
    let u = url(7713);
    let dir = tempdir("player");
    let file = dir.join("ours.log");
    let sizes = [100usize, BIG, 7, 2000];
    {
        let f = std::io::BufWriter::new(std::fs::File::create(&file).unwrap());
        let mut w = LogWriter::new(f);
        let t0 = 1_700_000_000_000_000i64;
        for (i, n) in sizes.iter().enumerate() {
            // 30 ms apart, and a channel the subscriber does not want in between.
            w.write_event(t0 + i as i64 * 30_000, &format!("PLAY.{i}"), &pattern(*n))
                .unwrap();
            w.write_event(t0 + i as i64 * 30_000 + 10_000, "SKIP", &pattern(3))
                .unwrap();
        }
        w.into_inner().unwrap();
    }
    let s = script("ref_sub.py");
    let n = sizes.len().to_string();
    let sub = Proc::spawn(python(&[s.to_str().unwrap(), &u, "PLAY\\..*", &n, "20"]));
    assert_eq!(sub.line(WAIT, "reference subscriber READY"), "READY");
    let mut player = std::process::Command::new(ref_tool("lcm-logplayer"))
        .args(["-l", &u])
        .arg(&file)
        .spawn()
        .unwrap();
    for (i, n) in sizes.iter().enumerate() {
        let l = json(&sub.line(WAIT, "a played message at the reference"));
        assert_eq!(
            l,
            serde_json::json!({"channel": format!("PLAY.{i}"), "len": n, "pattern_ok": true})
        );
    }
    assert!(player.wait().unwrap().success());
}

#[test]
fn fingerprint_matches_reference_lcm_gen() {
    let dir = tempdir("lcmgen");
    let ground = common::repo().join("ground/lcm/lcmtypes/ground.lcm");
    let cov = common::repo().join("ground/lcm/tests/data/coverage.lcm");
    let st = std::process::Command::new(venv_bin("lcm-gen"))
        .args(["--python", "--ppath"])
        .arg(&dir)
        .arg(&ground)
        .arg(&cov)
        .status()
        .unwrap();
    assert!(st.success(), "lcm-gen failed");
    let s = script("ref_types.py");
    let out = python(&[s.to_str().unwrap(), dir.to_str().unwrap(), "fingerprints"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference: BTreeMap<String, String> = serde_json::from_slice(&out.stdout).unwrap();

    let mut schema = Schema::parse(&std::fs::read_to_string(&ground).unwrap()).unwrap();
    schema.add(&std::fs::read_to_string(&cov).unwrap()).unwrap();
    let ours: BTreeMap<String, String> = schema
        .structs()
        .map(|st| {
            (
                st.full_name(),
                format!("{:016x}", schema.fingerprint(&st.full_name()).unwrap()),
            )
        })
        .collect();
    assert_eq!(ours.len(), 6);
    assert_eq!(ours, reference, "fingerprints: ours vs lcm-gen");
    // The Rust types carry the same values.
    assert_eq!(
        format!("{:016x}", TelemetryT::fingerprint()),
        reference["ground.telemetry_t"]
    );
    assert_eq!(
        format!("{:016x}", PacketT::fingerprint()),
        reference["ground.packet_t"]
    );
}

#[test]
fn typed_messages_round_trip_with_lcm_gen_python_classes() {
    let dir = tempdir("typed");
    let ground = common::repo().join("ground/lcm/lcmtypes/ground.lcm");
    let st = std::process::Command::new(venv_bin("lcm-gen"))
        .args(["--python", "--ppath"])
        .arg(&dir)
        .arg(&ground)
        .status()
        .unwrap();
    assert!(st.success());
    let s = script("ref_types.py");
    let t = sample_telemetry(9);
    let hex: String = t
        .encode()
        .unwrap()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let out = python(&[
        s.to_str().unwrap(),
        dir.to_str().unwrap(),
        "decode_telemetry",
        &hex,
    ])
    .output()
    .unwrap();
    assert!(
        out.status.success(),
        "reference decode failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let v3 = |p: lcm::types::Vec3T| vec![p.x, p.y, p.z];
    assert_eq!(
        v,
        serde_json::json!({
            "utime": t.utime, "seq": t.seq, "mode": t.mode, "in_contact": t.in_contact,
            "joint_pos": t.joint_pos, "joint_vel": t.joint_vel,
            "wrench": t.wrench.iter().map(|x| f64::from(*x)).collect::<Vec<_>>(),
            "tool_pos": v3(t.tool_pos), "plate_normal": v3(t.plate_normal),
            "n_points": t.points.len(), "points": t.points.iter().map(|p| v3(*p)).collect::<Vec<_>>(),
            "status": t.status, "MODE_HYBRID": TelemetryT::MODE_HYBRID,
        })
    );
    let out = python(&[s.to_str().unwrap(), dir.to_str().unwrap(), "encode_packet"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let hex = String::from_utf8(out.stdout).unwrap();
    let bytes: Vec<u8> = (0..hex.trim().len() / 2)
        .map(|i| u8::from_str_radix(&hex.trim()[2 * i..2 * i + 2], 16).unwrap())
        .collect();
    let p = PacketT::decode(&bytes).unwrap();
    assert_eq!(
        p,
        PacketT {
            utime: 1_234_567_890_123,
            seq: -7,
            data: (0..200).collect()
        }
    );
    assert_eq!(
        p.encode().unwrap(),
        bytes,
        "our encoding equals the reference's byte for byte"
    );
}

/// The types generated from `tests/data/coverage.lcm` by build.rs (the same generator as
/// the ground types), to check the generator on every feature against lcm-gen's classes.
#[allow(
    dead_code,
    missing_docs,
    clippy::identity_op,
    clippy::erasing_op,
    clippy::approx_constant
)]
mod cov {
    use lcm::LcmType;
    use lcm::codec::{DecodeError, Decoder, EncodeError, Encoder};
    include!(concat!(env!("OUT_DIR"), "/coverage_types.rs"));
}

#[test]
fn generated_coverage_types_match_lcm_gen_byte_for_byte() {
    let dir = tempdir("cov");
    let cov_lcm = common::repo().join("ground/lcm/tests/data/coverage.lcm");
    let st = std::process::Command::new(venv_bin("lcm-gen"))
        .args(["--python", "--ppath"])
        .arg(&dir)
        .arg(&cov_lcm)
        .status()
        .unwrap();
    assert!(st.success());
    let s = script("ref_types.py");
    let out = python(&[s.to_str().unwrap(), dir.to_str().unwrap(), "fingerprints"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let reference: BTreeMap<String, String> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        reference["cov.everything_t"],
        format!("{:016x}", cov::EverythingT::FINGERPRINT)
    );
    assert_eq!(
        reference["cov.inner_t"],
        format!("{:016x}", cov::InnerT::FINGERPRINT)
    );
    assert_eq!(
        reference["cov.self_ref_t"],
        format!("{:016x}", cov::SelfRefT::FINGERPRINT)
    );
    let out = python(&[
        s.to_str().unwrap(),
        dir.to_str().unwrap(),
        "encode_everything",
    ])
    .output()
    .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let hex = String::from_utf8(out.stdout).unwrap();
    let hex = hex.trim();
    let bytes: Vec<u8> = (0..hex.len() / 2)
        .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap())
        .collect();
    let e = cov::EverythingT::decode(&bytes).unwrap();
    assert_eq!(
        (e.i8, e.i16, e.n, e.i64, e.b),
        (-5, -300, 2, -(1 << 40), 200)
    );
    assert_eq!(e.s, "h\u{e9}llo");
    assert_eq!(e.grid2, [vec![1.0, 2.0, 3.0], vec![4.0, 5.0, 6.0]]);
    assert_eq!(e.grid[1], [4.5, 5.5, 6.5, 7.5]);
    assert_eq!(e.qualified[1][0].s, "q10");
    assert_eq!(e.many[1].a, 3);
    assert_eq!(
        e.encode().unwrap(),
        bytes,
        "our encoding equals the reference's byte for byte"
    );
}
