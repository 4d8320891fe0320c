//! `cargo xtask perf`: the performance figures, printed as one JSON line.
//!
//! - `sync_port_over_direct`: criterion medians (`target/criterion/*/new/estimates.json`)
//!   of `port/sync port: send + routing after the member` over
//!   `port/direct function call (baseline)`, one `cargo bench -p kernel --bench kernel` run
//!   (under `chrt -f 50` where permitted: `bench_sched_fifo`);
//! - `packet_encode_decode_ns`: the medians of `packet/encode + decode: <kind>...`, by kind;
//! - `flight_tick_instructions`, `sim_step_instructions`, `testbed_tick_instructions`: with
//!   valgrind installed, `valgrind --tool=callgrind target/release/flight --sim
//!   sim/scenarios/sweep_10.toml --seconds S` for S = 2 and S = 12, and each figure the
//!   difference between the two runs over the 10,000 ticks between (start-up and the first
//!   2 s cancel out), from `callgrind_annotate --inclusive=yes --tree=caller`:
//!   - `flight_tick_instructions`, the flight deployment's own tick: the inclusive cost of
//!     the deployment's `tick` (every rate group, the routing, the services, the downlink's
//!     framing and HMAC), plus what the flight code does with the ground's frames outside
//!     it (the inclusive cost of `SecureUplink::on_frame` and of the routing after it,
//!     called from the test bed), less the simulator's step (the inclusive cost of the
//!     simulated hardware's `cycle`, called from the arm I/O component inside the tick);
//!   - `sim_step_instructions`, that simulator step;
//!   - `testbed_tick_instructions`, the rest of the program per tick: the test bed's
//!     in-process ground (packets encoded and frames sealed as the ground does), its model
//!     of the operator, its recording of figures;
//!   - all three `null` without valgrind;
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

/// Per-function inclusive instruction counts of one callgrind run, from
/// `callgrind_annotate --inclusive=yes --tree=caller`: each function's total (its `*` line)
/// and, by caller, what each call site cost (the `<` lines above it).
struct Profile {
    total: u64,
    functions: Vec<Entry>,
}

/// One function entry of the caller tree: its name and, by caller, the inclusive cost of
/// that caller's calls.
struct Entry {
    name: String,
    callers: Vec<(String, u64)>,
}

impl Profile {
    fn parse(text: &str) -> Result<Self, String> {
        // A line is `N (p%)  MARK name`, MARK `*` for the function, `<` for a caller.
        fn split(line: &str) -> Option<(u64, char, &str)> {
            let line = line.trim_start();
            let (n, rest) = line.split_once(' ')?;
            let n = n.replace(',', "").parse().ok()?;
            let rest = rest.trim_start();
            let rest = rest.strip_prefix('(')?.split_once(')')?.1.trim_start();
            let mark = rest.chars().next()?;
            Some((n, mark, rest.get(1..)?.trim()))
        }
        let total = text
            .lines()
            .find(|l| l.contains("PROGRAM TOTALS"))
            .and_then(|l| l.split_whitespace().next())
            .and_then(|n| n.replace(',', "").parse().ok())
            .ok_or("callgrind: no total")?;
        let mut functions = Vec::new();
        let mut callers = Vec::new();
        for line in text.lines() {
            match split(line) {
                Some((n, '<', name)) => callers.push((name.to_string(), n)),
                Some((_, '*', name)) => functions.push(Entry {
                    name: name.to_string(),
                    callers: std::mem::take(&mut callers),
                }),
                _ => callers.clear(),
            }
        }
        Ok(Self { total, functions })
    }

    /// The inclusive cost of the function named `name` (its whole path), counting only the
    /// calls from callers `from` accepts. (A function whose code is partly inlined from
    /// other files has one entry per file; its callers are listed above one of them.)
    fn cost(&self, name: &str, from: impl Fn(&str) -> bool) -> u64 {
        self.functions
            .iter()
            .filter(|e| function_name(&e.name) == name)
            .flat_map(|e| &e.callers)
            .filter(|(caller, _)| from(caller))
            .map(|(_, n)| n)
            .sum()
    }
}

/// The function's path in an entry `file:path [object]` (`file:path` for a part inlined from
/// another file): the text after the first single `:` and before ` [`.
fn function_name(entry: &str) -> &str {
    let b = entry.as_bytes();
    let colon = (0..b.len()).find(|&i| {
        b.get(i) == Some(&b':')
            && b.get(i + 1) != Some(&b':')
            && (i == 0 || b.get(i - 1) != Some(&b':'))
    });
    let path = colon.and_then(|i| entry.get(i + 1..)).unwrap_or(entry);
    path.split_once(" [").map_or(path, |(p, _)| p).trim()
}

/// The flight deployment's `tick` (whatever the topology names its variants: `tick`,
/// `tick_traced`), the functions the test bed calls into the deployment's code from outside
/// it, and the simulator's step: their inclusive costs, and the program's total.
struct Counts {
    total: u64,
    tick: u64,
    outside_tick: u64,
    sim: u64,
}

fn counts(p: &Profile) -> Counts {
    // The deployment's own code: `Flight<H>` and its rate groups' views (`FlightGroupN<H>`).
    let in_deployment = |caller: &str| caller.contains("topology::flight::Flight");
    // The deployment's tick, called from the test bed: the largest of its variants (one
    // may call the other).
    let tick = ["tick", "tick_traced"]
        .iter()
        .map(|f| {
            p.cost(&format!("topology::flight::Flight<H>::{f}"), |c| {
                !in_deployment(c)
            })
        })
        .max()
        .unwrap_or(0);
    // The ground's frames handed to the flight's secure uplink, and the routing after them,
    // by the test bed (its in-process link), outside the tick.
    let outside = |c: &str| !in_deployment(c) && !c.contains("SecureUplink::on_frame");
    let outside_tick = p.cost("link::uplink::SecureUplink::on_frame", outside)
        + p.cost("topology::flight::Flight<H>::propagate", outside);
    let sim = p.cost(
        "sim::hardware::<impl wam::hw::ArmHardware for sim::sim::Sim>::cycle",
        |_| true,
    );
    Counts {
        total: p.total,
        tick,
        outside_tick,
        sim,
    }
}

/// The instruction counts of one callgrind run of `seconds`.
fn callgrind(root: &Path, flight: &Path, target: &Path, seconds: u32) -> Result<Counts, String> {
    let out_file = target.join(format!("perf-callgrind.{seconds}.out"));
    ok(Command::new("valgrind")
        .current_dir(root)
        .arg("--tool=callgrind")
        .arg(format!("--callgrind-out-file={}", out_file.display()))
        .arg(flight)
        .args(["--sim", "sim/scenarios/sweep_10.toml", "--seconds"])
        .arg(seconds.to_string()))?;
    let ann = ok(Command::new("callgrind_annotate")
        .args(["--inclusive=yes", "--tree=caller", "--threshold=100"])
        .arg(&out_file))?;
    let p = Profile::parse(&String::from_utf8_lossy(&ann.stdout))?;
    let c = counts(&p);
    if c.tick == 0 || c.sim == 0 {
        return Err("callgrind: no deployment tick or no simulator cycle in the profile".into());
    }
    Ok(c)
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

    let (tick, sim, testbed) = if have_valgrind() {
        eprintln!("perf: callgrind, 2 s and 12 s of sweep_10");
        let a = callgrind(root, &flight, &target, 2)?;
        let b = callgrind(root, &flight, &target, 12)?;
        let per_tick = |f: fn(&Counts) -> u64| f(&b).saturating_sub(f(&a)) as f64 / 10_000.0;
        let sim = per_tick(|c| c.sim);
        let flight = per_tick(|c| c.tick) + per_tick(|c| c.outside_tick) - sim;
        let testbed = per_tick(|c| c.total) - sim - flight;
        (
            json!(flight.round()),
            json!(sim.round()),
            json!(testbed.round()),
        )
    } else {
        eprintln!("perf: no valgrind: no instruction counts");
        (Value::Null, Value::Null, Value::Null)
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
        "testbed_tick_instructions": testbed,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tick_the_uplink_outside_it_and_the_simulator_are_read_from_the_caller_tree() {
        let text = "\
--------------------------------------------------------------------------------
1,000,000 (100.0%)  PROGRAM TOTALS

  900,000 (90.0%)  < /r/run.rs:testbed::run::FlightRun::step (10x) [/b/flight]
  900,000 (90.0%)  *  /r/flight.rs:topology::flight::Flight<H>::tick_traced [/b/flight]

    5,000 ( 0.5%)  *  /r/ptr/mod.rs:topology::flight::Flight<H>::tick_traced

   60,000 ( 6.0%)  < /r/run.rs:testbed::run::uplink_packet (3x) [/b/flight]
   60,000 ( 6.0%)  *  /r/uplink.rs:link::uplink::SecureUplink::on_frame [/b/flight]

  100,000 (10.0%)  < /r/flight.rs:topology::flight::Flight<H>::tick_traced (70x) [/b/flight]
    4,000 ( 0.4%)  < /r/run.rs:testbed::run::uplink_packet (3x) [/b/flight]
  104,000 (10.4%)  *  /r/flight.rs:topology::flight::Flight<H>::propagate [/b/flight]

  300,000 (30.0%)  < hardware.rs:<arm_io::ArmIo<H> as kernel::Component>::schedule (10x)
  300,000 (30.0%)  *  /r/sim/hardware.rs:sim::hardware::<impl wam::hw::ArmHardware for sim::sim::Sim>::cycle

  300,000 (30.0%)  *  sim/hardware.rs:sim::hardware::<impl wam::hw::ArmHardware for sim::sim::Sim>::cycle [/b/flight]
";
        let c = counts(&Profile::parse(text).unwrap());
        assert_eq!(c.total, 1_000_000);
        assert_eq!(c.tick, 900_000);
        assert_eq!(
            c.outside_tick, 64_000,
            "the uplink and the routing after it"
        );
        assert_eq!(c.sim, 300_000);
    }
}
