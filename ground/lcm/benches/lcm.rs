//! `cargo bench -p lcm`: encode/decode of a telemetry-sized message, and udpm loopback
//! round-trip latency (median, p99) and throughput (messages/s, MB/s), ours beside the
//! reference implementation (liblcm and lcm-gen's C code, built here from .venv by
//! benches/ref/ref_peer.c) in the same run.
//!
//! The udpm parts run only inside a private network namespace:
//! `scripts/netns.sh cargo bench -p lcm --offline` (build first outside with
//! `cargo bench -p lcm --no-run`). Outside one they are skipped with a message.
//! Lines starting with `FIGURE` are the figures to report.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)] // bench

use std::hint::black_box;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use criterion::Criterion;
use lcm::codec::Encoder;
use lcm::types::{TelemetryT, sample_telemetry};
use lcm::{Lcm, LcmType};

const URL_RTT_OURS: &str = "udpm://239.255.76.67:7801?ttl=0&recv_buf_size=2097152";
const URL_RTT_MIX: &str = "udpm://239.255.76.67:7802?ttl=0&recv_buf_size=2097152";
const URL_RTT_REF: &str = "udpm://239.255.76.67:7803?ttl=0&recv_buf_size=2097152";
const URL_TP: &str = "udpm://239.255.76.67:7804?ttl=0&recv_buf_size=2097152";
const RTT_N: usize = 5000;
const FLOOD_N: usize = 50_000;
const FLOOD_SIZE: usize = 1000;

fn in_netns() -> bool {
    std::fs::read_to_string("/proc/self/net/dev").is_ok_and(|d| {
        d.lines()
            .skip(2)
            .filter_map(|l| l.split(':').next())
            .all(|i| i.trim() == "lo")
    })
}

fn repo() -> PathBuf {
    std::fs::canonicalize(env!("CARGO_MANIFEST_DIR"))
        .unwrap()
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// Builds benches/ref/ref_peer.c against the reference liblcm in .venv.
fn build_ref_peer() -> Result<PathBuf, String> {
    let lib = repo().join(".venv/lib");
    let sp = std::fs::read_dir(&lib)
        .map_err(|e| format!("{}: {e} (run scripts/setup-interop.sh)", lib.display()))?
        .flatten()
        .map(|d| d.path().join("site-packages"))
        .find(|p| p.join("include/lcm/lcm.h").exists())
        .ok_or("reference liblcm headers not found in .venv (run scripts/setup-interop.sh)")?;
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("lcm-ref-peer");
    std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
    let gen_ok = Command::new(sp.join("bin/lcm-gen"))
        .args(["-c", "--c-cpath"])
        .arg(&out)
        .arg("--c-hpath")
        .arg(&out)
        .arg(repo().join("ground/lcm/lcmtypes/ground.lcm"))
        .status()
        .map_err(|e| format!("lcm-gen: {e}"))?
        .success();
    if !gen_ok {
        return Err("lcm-gen -c failed".into());
    }
    let exe = out.join("ref_peer");
    let st = Command::new("cc")
        .args(["-O2", "-o"])
        .arg(&exe)
        .arg(repo().join("ground/lcm/benches/ref/ref_peer.c"))
        .arg(out.join("ground_telemetry_t.c"))
        .arg(out.join("ground_vec3_t.c"))
        .arg(format!("-I{}", out.display()))
        .arg(format!("-I{}", sp.join("include").display()))
        .arg(format!("-L{}", sp.join("lib").display()))
        .arg("-llcm")
        .arg(format!("-Wl,-rpath,{}", sp.join("lib").display()))
        .status()
        .map_err(|e| format!("cc: {e}"))?;
    if !st.success() {
        return Err("compiling ref_peer.c failed".into());
    }
    Ok(exe)
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s.trim()).unwrap_or_else(|e| panic!("bad JSON {s:?}: {e}"))
}

/// Spawns a ref_peer mode that prints READY first; returns it once ready.
fn spawn_ready(peer: &Path, args: &[&str]) -> (Child, BufReader<std::process::ChildStdout>) {
    let mut c = Command::new(peer)
        .args(args)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(c.stdout.take().unwrap());
    let mut l = String::new();
    out.read_line(&mut l).unwrap();
    assert_eq!(l.trim(), "READY", "ref_peer {args:?}");
    (c, out)
}

fn codec_benches(c: &mut Criterion) {
    let t = sample_telemetry(9);
    let bytes = t.encode().unwrap();
    let mut g = c.benchmark_group("codec");
    g.throughput(criterion::Throughput::Bytes(bytes.len() as u64));
    let mut e = Encoder::with_buffer(Vec::with_capacity(1024));
    g.bench_function("encode_telemetry_t", |b| {
        b.iter(|| {
            e.buf.clear();
            black_box(&t).encode_into(&mut e).unwrap();
            black_box(e.buf.len())
        })
    });
    g.bench_function("decode_telemetry_t", |b| {
        b.iter(|| TelemetryT::decode(black_box(&bytes)).unwrap())
    });
    g.finish();
}

/// Our echo peer on its own thread and instance: PING -> PONG until STOP.
fn our_echo(url: &'static str) -> std::thread::JoinHandle<()> {
    let mut lcm = Lcm::new(url).unwrap();
    lcm.subscribe("PING|STOP").unwrap();
    let mut p = lcm.publisher().unwrap();
    std::thread::spawn(move || {
        let mut stop = false;
        while !stop {
            lcm.recv_with(Some(Duration::from_millis(100)), |m| {
                if m.channel == "STOP" {
                    stop = true;
                } else {
                    p.publish("PONG", m.data).unwrap();
                }
            })
            .unwrap();
        }
    })
}

fn one_round_trip(lcm: &mut Lcm, buf: &mut [u8], seq: u32) -> Option<Duration> {
    buf[..4].copy_from_slice(&seq.to_ne_bytes());
    let t0 = Instant::now();
    lcm.publish("PING", buf).unwrap();
    loop {
        let left = Duration::from_secs(1).checked_sub(t0.elapsed())?;
        let mut hit = false;
        lcm.recv_with(Some(left), |m| {
            hit = m.data.len() >= 4 && m.data[..4] == seq.to_ne_bytes()
        })
        .unwrap();
        if hit {
            return Some(t0.elapsed());
        }
    }
}

/// Our client against an echo peer: (round trips, median us, p99 us).
fn our_rtt(url: &str, n: usize, size: usize) -> (u64, f64, f64) {
    let mut lcm = Lcm::new(url).unwrap();
    lcm.subscribe("PONG").unwrap();
    let mut buf = vec![0u8; size.max(4)];
    let mut h = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 10_000_000, 3).unwrap();
    for i in 0..(n + 100) as u32 {
        if let Some(d) = one_round_trip(&mut lcm, &mut buf, i) {
            if i >= 100 {
                h.record(d.as_nanos() as u64).unwrap();
            }
        }
    }
    (
        h.len(),
        h.value_at_quantile(0.5) as f64 / 1e3,
        h.value_at_quantile(0.99) as f64 / 1e3,
    )
}

fn stop(url: &str) {
    let mut l = Lcm::new(url).unwrap();
    for _ in 0..3 {
        l.publish("STOP", b"").unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn figure(what: &str, v: serde_json::Value) {
    println!("FIGURE {what}: {v}");
}

fn rtt_benches(c: &mut Criterion, peer: Option<&Path>, size: usize) {
    // Ours <-> ours, first through criterion (mean and spread), then the histogram.
    let echo = our_echo(URL_RTT_OURS);
    let mut lcm = Lcm::new(URL_RTT_OURS).unwrap();
    lcm.subscribe("PONG").unwrap();
    let mut buf = vec![0u8; size];
    let mut seq = 1_000_000u32;
    c.bench_function("udpm_round_trip/ours_ours", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                seq += 1;
                total += one_round_trip(&mut lcm, &mut buf, seq).unwrap_or(Duration::from_secs(1));
            }
            total
        })
    });
    drop(lcm);
    let (n, med, p99) = our_rtt(URL_RTT_OURS, RTT_N, size);
    figure(
        "rtt ours client <-> ours echo",
        serde_json::json!({"payload": size, "round_trips": n, "median_us": med, "p99_us": p99}),
    );
    stop(URL_RTT_OURS);
    echo.join().unwrap();

    let Some(peer) = peer else { return };
    // Ours client <-> reference echo.
    let (mut child, _o) = spawn_ready(peer, &["echo", URL_RTT_MIX]);
    let (n, med, p99) = our_rtt(URL_RTT_MIX, RTT_N, size);
    figure(
        "rtt ours client <-> reference echo",
        serde_json::json!({"payload": size, "round_trips": n, "median_us": med, "p99_us": p99}),
    );
    stop(URL_RTT_MIX);
    child.wait().unwrap();
    // Reference client <-> reference echo.
    let (mut child, _o) = spawn_ready(peer, &["echo", URL_RTT_REF]);
    let out = Command::new(peer)
        .args(["rtt", URL_RTT_REF, &RTT_N.to_string(), &size.to_string()])
        .output()
        .unwrap();
    let mut v = json(&String::from_utf8_lossy(&out.stdout));
    v["payload"] = size.into();
    figure("rtt reference client <-> reference echo", v);
    stop(URL_RTT_REF);
    child.wait().unwrap();
}

/// Our sink on a thread: counts FLOOD until FLOOD_END; (received, bytes, seconds).
fn our_sink(url: &'static str) -> std::thread::JoinHandle<(u64, u64, f64)> {
    let mut lcm = Lcm::new(url).unwrap();
    lcm.subscribe("FLOOD|FLOOD_END").unwrap();
    std::thread::spawn(move || {
        let (mut n, mut bytes) = (0u64, 0u64);
        let (mut first, mut last) = (None, Instant::now());
        let mut ended = false;
        let t0 = Instant::now();
        while !ended && t0.elapsed() < Duration::from_secs(60) {
            lcm.recv_with(Some(Duration::from_millis(100)), |m| {
                if m.channel == "FLOOD_END" {
                    ended = true;
                } else {
                    first.get_or_insert_with(Instant::now);
                    last = Instant::now();
                    n += 1;
                    bytes += m.data.len() as u64;
                }
            })
            .unwrap();
        }
        let secs = first.map_or(0.0, |f| (last - f).as_secs_f64());
        (n, bytes, secs)
    })
}

fn our_flood(url: &str, n: usize, size: usize) {
    let mut lcm = Lcm::new(url).unwrap();
    let buf = vec![0u8; size];
    for _ in 0..n {
        lcm.publish("FLOOD", &buf).unwrap();
    }
    for _ in 0..5 {
        lcm.publish("FLOOD_END", b"").unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn tp_figure(what: &str, sent: usize, received: u64, bytes: u64, secs: f64) {
    let secs = secs.max(1e-9);
    figure(
        what,
        serde_json::json!({
            "sent": sent, "received": received, "size": FLOOD_SIZE,
            "msgs_per_s": (received as f64 / secs).round(),
            "mb_per_s": (bytes as f64 / secs / 1e6 * 10.0).round() / 10.0,
            "loss_pct": ((1.0 - received as f64 / sent as f64) * 1000.0).round() / 10.0,
        }),
    );
}

fn throughput_benches(peer: Option<&Path>) {
    let sink = our_sink(URL_TP);
    our_flood(URL_TP, FLOOD_N, FLOOD_SIZE);
    let (n, b, s) = sink.join().unwrap();
    tp_figure("throughput ours -> ours", FLOOD_N, n, b, s);

    let Some(peer) = peer else { return };
    let ref_sink = |flood: &dyn Fn()| {
        let (mut child, mut out) = spawn_ready(peer, &["sink", URL_TP]);
        flood();
        let mut l = String::new();
        out.read_line(&mut l).unwrap();
        child.wait().unwrap();
        let v = json(&l);
        (
            v["received"].as_u64().unwrap(),
            v["bytes"].as_u64().unwrap(),
            v["seconds"].as_f64().unwrap(),
        )
    };
    let ref_flood = || {
        let st = Command::new(peer)
            .args([
                "flood",
                URL_TP,
                &FLOOD_N.to_string(),
                &FLOOD_SIZE.to_string(),
            ])
            .status()
            .unwrap();
        assert!(st.success());
    };
    let (n, b, s) = ref_sink(&ref_flood);
    tp_figure("throughput reference -> reference", FLOOD_N, n, b, s);
    let (n, b, s) = ref_sink(&|| our_flood(URL_TP, FLOOD_N, FLOOD_SIZE));
    tp_figure("throughput ours -> reference", FLOOD_N, n, b, s);
    let sink = our_sink(URL_TP);
    ref_flood();
    let (n, b, s) = sink.join().unwrap();
    tp_figure("throughput reference -> ours", FLOOD_N, n, b, s);
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    codec_benches(&mut c);
    let size = sample_telemetry(9).encode().unwrap().len();
    let peer = match build_ref_peer() {
        Ok(p) => {
            let out = Command::new(&p)
                .args(["codec", "1000000"])
                .output()
                .unwrap();
            figure(
                "codec reference (lcm-gen C) telemetry_t",
                json(&String::from_utf8_lossy(&out.stdout)),
            );
            Some(p)
        }
        Err(e) => {
            println!("reference peer unavailable, comparing nothing: {e}");
            None
        }
    };
    // Our codec with the same loop shape as the reference's, for a like-for-like figure.
    let t = sample_telemetry(9);
    let mut e = Encoder::with_buffer(Vec::with_capacity(1024));
    let n = 1_000_000u32;
    let t0 = Instant::now();
    for _ in 0..n {
        e.buf.clear();
        black_box(&t).encode_into(&mut e).unwrap();
    }
    let enc = t0.elapsed().as_nanos() as f64 / f64::from(n);
    let t0 = Instant::now();
    for _ in 0..n {
        black_box(TelemetryT::decode(black_box(&e.buf)).unwrap());
    }
    let dec = t0.elapsed().as_nanos() as f64 / f64::from(n);
    figure(
        "codec ours telemetry_t",
        serde_json::json!({"encoded_bytes": e.buf.len(), "encode_ns": (enc * 10.0).round() / 10.0, "decode_ns": (dec * 10.0).round() / 10.0}),
    );

    if in_netns() {
        rtt_benches(&mut c, peer.as_deref(), size);
        throughput_benches(peer.as_deref());
    } else {
        println!(
            "udpm benches skipped: run inside a private network namespace, scripts/netns.sh cargo bench -p lcm --offline"
        );
    }
    c.final_summary();
}
