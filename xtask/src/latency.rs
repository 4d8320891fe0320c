//! `cargo xtask latency [--seconds S]`: the 1 kHz group's lateness under load, with and
//! without real-time priority, printed as one JSON line.
//!
//! While a load process keeps every core busy (one busy loop per core, `sh -c 'while :;
//! do :; done'`), runs `flight --sim sim/scenarios/sinusoid_10.toml --realtime --seconds S`
//! (default 60) three times: each rate group on its own thread at normal scheduling; the
//! same with `--rt-priority 80` (SCHED_FIFO; the run says whether the OS granted it);
//! and all groups on one thread at normal scheduling (`--one-thread`, the comparison).
//! Reports for each the 1 kHz group's achieved rate, lateness p50 / p99 / max (us) and
//! slips (skipped deadlines), from the run's JSON summary; and, as the floor under them,
//! the wall-clock driver alone at SCHED_FIFO 80 doing no work (`cargo run --release -p
//! kernel --example driver_jitter`): what the machine itself does to a 1 kHz thread.

use serde_json::{Value, json};
use std::path::Path;
use std::process::{Child, Command, ExitCode, Stdio};

/// Busy loops, one per core, until dropped.
struct Load(Vec<Child>);

impl Load {
    fn start() -> Result<Self, String> {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let mut v = Vec::new();
        for _ in 0..cores {
            v.push(
                Command::new("sh")
                    .args(["-c", "while :; do :; done"])
                    .stdout(Stdio::null())
                    .spawn()
                    .map_err(|e| format!("cannot start the load: {e}"))?,
            );
        }
        Ok(Self(v))
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn flight_run(root: &Path, flight: &Path, seconds: u64, extra: &[&str]) -> Result<Value, String> {
    let out = Command::new(flight)
        .current_dir(root)
        .args([
            "--sim",
            "sim/scenarios/sinusoid_10.toml",
            "--realtime",
            "--seconds",
        ])
        .arg(seconds.to_string())
        .args(extra)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", flight.display()))?;
    let s = crate::perf::last_json(&out.stdout).ok_or("the run printed no JSON summary")?;
    let r = &s["realtime"];
    let fast = r["groups"].get(0).cloned().unwrap_or(Value::Null);
    Ok(json!({
        "threads": r["threads"],
        "fifo_priority": fast["fifo_priority"],
        "priority_refused": fast["priority_refused"],
        "achieved_hz": r["achieved_hz"],
        "late_p50_us": r["late_p50_us"],
        "late_p99_us": r["late_p99_us"],
        "late_max_us": r["late_max_us"],
        "slips": r["slips"],
        "max_cycle_us": fast.get("max_cycle_us").cloned().unwrap_or_else(|| r["max_cycle_us"][0].clone()),
        "cut_fraction": s["cut_fraction"],
    }))
}

/// Runs the three measurements under load and prints the JSON line.
pub fn run(root: &Path, args: &[String]) -> ExitCode {
    let seconds = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(60u64);
    let result = (|| -> Result<Value, String> {
        let flight = crate::perf::build_flight(root)?;
        let jitter = crate::perf::build_example(root, "kernel", "driver_jitter")?;
        let load = Load::start()?;
        let cores = load.0.len();
        eprintln!("latency: {cores} busy loops; 3 runs of {seconds} s");
        let normal = flight_run(root, &flight, seconds, &[])?;
        let fifo = flight_run(root, &flight, seconds, &["--rt-priority", "80"])?;
        let one = flight_run(root, &flight, seconds, &["--one-thread"])?;
        let out = Command::new(&jitter)
            .arg(seconds.to_string())
            .output()
            .map_err(|e| format!("cannot run {}: {e}", jitter.display()))?;
        let floor: Value = serde_json::from_slice(&out.stdout)
            .map_err(|e| format!("driver_jitter printed no JSON: {e}"))?;
        drop(load);
        Ok(json!({
            "seconds": seconds,
            "load_busy_loops": cores,
            "per_group_threads_normal": normal,
            "per_group_threads_sched_fifo_80": fifo,
            "one_thread_normal": one,
            "driver_alone_sched_fifo_80": floor,
        }))
    })();
    match result {
        Ok(v) => {
            println!("{v}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("xtask latency: {e}");
            ExitCode::FAILURE
        }
    }
}
