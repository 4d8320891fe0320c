//! `cargo xtask perf`: the performance figures, printed as one JSON line.
//!
//! - `sync_port_over_direct`: criterion medians (`target/criterion/*/new/estimates.json`)
//!   of `port/sync port: send + routing after the member` over
//!   `port/direct function call (baseline)`, one `cargo bench -p kernel --bench kernel` run
//!   (under `chrt -f 50` where permitted: `bench_sched_fifo`);
//! - `packet_encode_decode_ns`: the medians of `packet/encode + decode: <kind>...`, by kind;
//! - `flight_tick_instructions`, `sim_step_instructions`: with valgrind installed,
//!   `valgrind --tool=callgrind target/release/flight --sim sim/scenarios/sweep_10.toml
//!   --seconds S` for S = 2 and S = 12: the difference over the 10,000 ticks between, less
//!   the simulator's step (the inclusive cost of the calls to the simulated hardware's
//!   `cycle`);
//!   `null` without valgrind;
//! - `realtime_achieved_hz`, `realtime_late_p99_us`, `realtime_slips`: a 10 s wall-clock
//!   run at 1 kHz (`flight --sim sim/scenarios/sinusoid_10.toml --realtime --seconds 10`).

use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), PathBuf::from)
}

fn cargo(root: &Path) -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(root);
    c
}

fn ok(cmd: &mut Command) -> Result<std::process::Output, String> {
    let out = cmd
        .output()
        .map_err(|e| format!("cannot run {cmd:?}: {e}"))?;
    if out.status.success() {
        Ok(out)
    } else {
        Err(format!(
            "{cmd:?} failed: {}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        ))
    }
}

/// The criterion median (ns) of the benchmark whose directory under `criterion/group` starts
/// with `prefix` (criterion writes `:` as `_` in directory names).
fn median_ns(target: &Path, group: &str, prefix: &str) -> Result<f64, String> {
    let dir = target.join("criterion").join(group);
    let entries = std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with(prefix) {
            let f = e.path().join("new/estimates.json");
            let text = std::fs::read_to_string(&f).map_err(|e| format!("{}: {e}", f.display()))?;
            let v: Value = serde_json::from_str(&text).map_err(|e| format!("{e}"))?;
            return v["median"]["point_estimate"]
                .as_f64()
                .ok_or_else(|| format!("{}: no median", f.display()));
        }
    }
    Err(format!(
        "no benchmark {group}/{prefix}* under {}",
        dir.display()
    ))
}

/// Total instructions and the inclusive instructions of the simulator's hardware cycle, from
/// one callgrind run of `seconds`.
fn callgrind(
    root: &Path,
    flight: &Path,
    target: &Path,
    seconds: u32,
) -> Result<(u64, u64), String> {
    let out_file = target.join(format!("perf-callgrind.{seconds}.out"));
    ok(Command::new("valgrind")
        .current_dir(root)
        .arg("--tool=callgrind")
        .arg(format!("--callgrind-out-file={}", out_file.display()))
        .arg(flight)
        .args(["--sim", "sim/scenarios/sweep_10.toml", "--seconds"])
        .arg(seconds.to_string()))?;
    let ann = ok(Command::new("callgrind_annotate")
        .args(["--inclusive=yes", "--threshold=100"])
        .arg(&out_file))?;
    let text = String::from_utf8_lossy(&ann.stdout);
    let number = |line: &str| -> Option<u64> {
        let n = line.split_whitespace().next()?;
        n.replace(',', "").parse().ok()
    };
    let total = text
        .lines()
        .find(|l| l.contains("PROGRAM TOTALS"))
        .and_then(number)
        .ok_or("callgrind: no total")?;
    // The call site's inclusive cost (`=> file:function (N x)`): the function's own lines
    // are split by the source file of what was inlined into it.
    let sim = text
        .lines()
        .filter(|l| l.contains("=>") && l.contains("for sim::sim::Sim>::cycle ("))
        .filter_map(number)
        .max()
        .ok_or("callgrind: no simulator cycle")?;
    Ok((total, sim))
}

/// The host's target triple (`rustc -vV`).
fn host_triple() -> Option<String> {
    let out = Command::new("rustc").arg("-vV").output().ok()?;
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: ").map(str::to_string))
}

fn have_valgrind() -> bool {
    Command::new("valgrind")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The last line of `stdout` that is JSON (a flight run's summary).
pub fn last_json(stdout: &[u8]) -> Option<Value> {
    String::from_utf8_lossy(stdout)
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
}

/// Builds the release flight binary; its path.
pub fn build_flight(root: &Path) -> Result<PathBuf, String> {
    eprintln!("building the flight binary");
    ok(cargo(root).args([
        "build",
        "--quiet",
        "--release",
        "-p",
        "testbed",
        "--bin",
        "flight",
    ]))?;
    Ok(target_dir(root).join("release/flight"))
}

/// Builds a release example of a crate; its path.
pub fn build_example(root: &Path, krate: &str, example: &str) -> Result<PathBuf, String> {
    ok(cargo(root).args([
        "build",
        "--quiet",
        "--release",
        "-p",
        krate,
        "--example",
        example,
    ]))?;
    Ok(target_dir(root).join("release/examples").join(example))
}

fn measure(root: &Path) -> Result<Value, String> {
    let target = target_dir(root);
    let flight = build_flight(root)?;

    eprintln!("perf: criterion (cargo bench -p kernel --bench kernel)");
    // The bench binary runs under SCHED_FIFO where the process may use it (`chrt -f 50`,
    // through cargo's target runner: the build itself stays at normal priority), to keep
    // the other load of a shared machine out of the figures, as the kernel README's are.
    let mut bench = cargo(root);
    let fifo = Command::new("chrt")
        .args(["-f", "50", "true"])
        .status()
        .is_ok_and(|s| s.success());
    if fifo {
        if let Some(host) = host_triple() {
            let var = format!(
                "CARGO_TARGET_{}_RUNNER",
                host.to_uppercase().replace('-', "_")
            );
            bench.env(var, "chrt -f 50");
        }
    }
    ok(bench.args([
        "bench",
        "--quiet",
        "-p",
        "kernel",
        "--bench",
        "kernel",
        "--",
        r"^(port/direct function call \(baseline\)|port/sync port: send \+ routing after the member|packet/)",
    ]))?;
    let direct = median_ns(&target, "port", "direct function call (baseline)")?;
    let sync = median_ns(
        &target,
        "port",
        "sync port_ send + routing after the member",
    )?;
    let mut packets = serde_json::Map::new();
    for (kind, prefix) in [
        ("command", "encode + decode_ command"),
        ("event", "encode + decode_ event"),
        ("telemetry", "encode + decode_ telemetry"),
    ] {
        packets.insert(kind.into(), json!(median_ns(&target, "packet", prefix)?));
    }

    let (tick, sim) = if have_valgrind() {
        eprintln!("perf: callgrind, 2 s and 12 s of sweep_10");
        let (t2, s2) = callgrind(root, &flight, &target, 2)?;
        let (t12, s12) = callgrind(root, &flight, &target, 12)?;
        let per_tick = |a: u64, b: u64| b.saturating_sub(a) as f64 / 10_000.0;
        let sim = per_tick(s2, s12);
        (json!((per_tick(t2, t12) - sim).round()), json!(sim.round()))
    } else {
        eprintln!("perf: no valgrind: no instruction counts");
        (Value::Null, Value::Null)
    };

    eprintln!("perf: 10 s at 1 kHz against the wall clock");
    let rt = ok(Command::new(&flight).current_dir(root).args([
        "--sim",
        "sim/scenarios/sinusoid_10.toml",
        "--realtime",
        "--seconds",
        "10",
    ]))?;
    let summary = last_json(&rt.stdout).ok_or("the real-time run printed no JSON summary")?;
    let r = &summary["realtime"];
    Ok(json!({
        "bench_sched_fifo": fifo,
        "sync_port_over_direct": sync / direct,
        "sync_port_ns": sync,
        "direct_call_ns": direct,
        "packet_encode_decode_ns": packets,
        "flight_tick_instructions": tick,
        "sim_step_instructions": sim,
        "realtime_achieved_hz": r["achieved_hz"],
        "realtime_late_p99_us": r["late_p99_us"],
        "realtime_slips": r["slips"],
    }))
}

/// Runs the measurements and prints the JSON line.
pub fn run(root: &Path) -> ExitCode {
    match measure(root) {
        Ok(v) => {
            println!("{v}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("xtask perf: {e}");
            ExitCode::FAILURE
        }
    }
}
