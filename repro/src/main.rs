//! `repro --out DIR [--seeds N] [--quick] [--only LIST] [--set KEY=VALUE]... [--scenario FILE]`:
//! runs the paper's experiments closed loop over N seeds (default 20) on all cores, with a
//! progress bar on stderr, and writes DIR/report.md, DIR/results.json and DIR/*.svg.
//!
//! `--only sinusoid,table2,correction,patch` runs a subset (calibration searches use
//! `--only sinusoid` with `--set blanket.stiffness_n_per_m=...`); `--quick` is two seeds and
//! short runs (the test).

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use repro::experiments::{
    self, ALPHA_LOWER_HELD, ALPHA_LOWER_TABLE1, Config, VEL_FIG10, VEL_TABLE1,
};
use serde_json::Value;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Sinusoid,
    Table2,
    CorrectionTable1,
    CorrectionFig10,
    CorrectionHeld,
    Patch,
}

struct Args {
    out: PathBuf,
    seeds: u64,
    quick: bool,
    only: Vec<String>,
    sets: Vec<String>,
    scenario: PathBuf,
}

fn usage() -> String {
    "usage: repro --out DIR [--seeds N] [--quick] [--only sinusoid,table2,correction,patch] \
     [--set KEY=VALUE]... [--scenario FILE]"
        .to_string()
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        out: PathBuf::new(),
        seeds: 20,
        quick: false,
        only: Vec::new(),
        sets: Vec::new(),
        scenario: repro::calibrated_scenario(),
    };
    let mut seeds_given = false;
    let mut it = std::env::args().skip(1);
    while let Some(x) = it.next() {
        let mut val = |name: &str| it.next().ok_or_else(|| format!("{name} needs a value"));
        match x.as_str() {
            "--out" => a.out = PathBuf::from(val("--out")?),
            "--seeds" => {
                a.seeds = val("--seeds")?
                    .parse()
                    .map_err(|e| format!("--seeds: {e}"))?;
                seeds_given = true;
            }
            "--quick" => a.quick = true,
            "--only" => a.only = val("--only")?.split(',').map(str::to_string).collect(),
            "--set" => a.sets.push(val("--set")?),
            "--scenario" => a.scenario = PathBuf::from(val("--scenario")?),
            "-h" | "--help" => return Err(usage()),
            other => return Err(format!("unknown argument {other}\n{}", usage())),
        }
    }
    if a.out.as_os_str().is_empty() {
        return Err(format!("--out is required\n{}", usage()));
    }
    if a.quick && !seeds_given {
        a.seeds = 2;
    }
    if a.seeds == 0 {
        return Err("--seeds must be at least 1".into());
    }
    Ok(a)
}

fn main() -> ExitCode {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

fn run(args: &Args) -> Result<(), String> {
    let wall = std::time::Instant::now();
    let base = repro::load_with(&args.scenario, &args.sets)?;
    let patch = sim::Scenario::load(&repro::scenario_dir().join("patch.toml"))
        .map_err(|e| format!("patch.toml: {e}"))?;
    let cfg = Config {
        base,
        quick: args.quick,
    };
    let want = |k: &str| args.only.is_empty() || args.only.iter().any(|o| o == k);
    let mut jobs: Vec<(Kind, u64)> = Vec::new();
    for s in 0..args.seeds {
        if want("correction") {
            jobs.push((Kind::CorrectionTable1, s));
        }
    }
    for s in 0..args.seeds {
        if want("table2") {
            jobs.push((Kind::Table2, s));
        }
        if want("correction") {
            jobs.push((Kind::CorrectionFig10, s));
            jobs.push((Kind::CorrectionHeld, s));
        }
        if want("sinusoid") {
            jobs.push((Kind::Sinusoid, s));
        }
        if want("patch") {
            jobs.push((Kind::Patch, s));
        }
    }
    // Table I's vel_max needs some 330 s or more to bring 14 deg within 0.5 deg; quick runs shorten it.
    let long_s = if args.quick { 60.0 } else { 700.0 };
    let fig10_s = if args.quick { 20.0 } else { 36.0 };
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Value, String>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(2)
        .clamp(1, 16);
    let total = jobs.len();
    std::thread::scope(|sc| {
        for _ in 0..threads {
            sc.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&(kind, seed)) = jobs.get(i) else {
                        break;
                    };
                    let r = match kind {
                        Kind::Sinusoid => experiments::sinusoid(&cfg, seed),
                        Kind::Table2 => experiments::table2(&cfg, seed),
                        Kind::CorrectionTable1 => experiments::correction(
                            &cfg,
                            seed,
                            VEL_TABLE1,
                            long_s,
                            false,
                            ALPHA_LOWER_TABLE1,
                        ),
                        Kind::CorrectionFig10 => experiments::correction(
                            &cfg,
                            seed,
                            VEL_FIG10,
                            fig10_s,
                            true,
                            ALPHA_LOWER_TABLE1,
                        ),
                        Kind::CorrectionHeld => experiments::correction(
                            &cfg,
                            seed,
                            VEL_FIG10,
                            fig10_s,
                            true,
                            ALPHA_LOWER_HELD,
                        ),
                        Kind::Patch => experiments::patch(&cfg, &patch, seed),
                    };
                    if let Ok(mut g) = results.lock()
                        && let Some(slot) = g.get_mut(i)
                    {
                        *slot = Some(r);
                    }
                    let d = done.fetch_add(1, Ordering::SeqCst) + 1;
                    progress(d, total, kind, seed, wall.elapsed().as_secs_f64());
                }
            });
        }
    });
    eprintln!();
    let results = results
        .into_inner()
        .map_err(|_| "a worker panicked".to_string())?;
    let mut by: [Vec<Value>; 6] = Default::default();
    for ((kind, seed), r) in jobs.iter().zip(results) {
        let v = r
            .ok_or_else(|| format!("{kind:?} seed {seed}: no result"))?
            .map_err(|e| format!("{kind:?} seed {seed}: {e}"))?;
        let slot = match kind {
            Kind::Sinusoid => 0,
            Kind::Table2 => 1,
            Kind::CorrectionTable1 => 2,
            Kind::CorrectionFig10 => 3,
            Kind::Patch => 4,
            Kind::CorrectionHeld => 5,
        };
        by[slot].push(v);
    }
    for v in by.iter_mut() {
        v.sort_by_key(|x| x["seed"].as_u64());
    }
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let meta = serde_json::json!({
        "seeds": args.seeds,
        "quick": args.quick,
        "threads": threads,
        "wall_seconds": wall.elapsed().as_secs_f64(),
        "scenario": args.scenario.file_name().map(|f| f.to_string_lossy().to_string()),
        "overrides": args.sets,
        "long_correction_cut_s": long_s,
        "fig10_correction_cut_s": fig10_s,
    });
    repro::report::write(&args.out, &cfg, &by, meta)?;
    let _ = writeln!(
        std::io::stderr(),
        "wrote {} in {:.1} s",
        args.out.join("report.md").display(),
        wall.elapsed().as_secs_f64()
    );
    Ok(())
}

fn progress(done: usize, total: usize, kind: Kind, seed: u64, t: f64) {
    const W: usize = 30;
    let filled = done * W / total.max(1);
    let bar: String = "#".repeat(filled) + &".".repeat(W - filled);
    eprint!("\r[{bar}] {done}/{total} {kind:?} seed {seed} ({t:.0} s)      ");
    let _ = std::io::stderr().flush();
}
