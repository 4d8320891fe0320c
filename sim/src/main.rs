//! `sim` command line: run a scenario with the reference driver (a test fixture), write the
//! CSV, print a JSON summary as the last line.

use clap::{Parser, Subcommand};
use sim::Scenario;
use sim::run::run_scenario;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "sim", about = "WAM + MLI blanket + JR3 simulator")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scenario with the reference driver.
    Run {
        /// Scenario TOML file.
        scenario: PathBuf,
        /// Write the CSV here (flight-side columns first, then truth).
        #[arg(long)]
        csv: Option<PathBuf>,
        /// CSV row rate (Hz); must divide 1000.
        #[arg(long, default_value_t = 100.0)]
        csv_rate_hz: f64,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Override the scenario's duration (s).
        #[arg(long)]
        duration_s: Option<f64>,
    },
    /// Parse and validate a scenario file.
    Check {
        /// Scenario TOML file.
        scenario: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Check { scenario } => match Scenario::load(&scenario) {
            Ok(sc) => {
                println!("{}: ok ({})", scenario.display(), sc.run.name);
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("{}: {e}", scenario.display());
                ExitCode::from(2)
            }
        },
        Cmd::Run {
            scenario,
            csv,
            csv_rate_hz,
            seed,
            duration_s,
        } => {
            let mut sc = match Scenario::load(&scenario) {
                Ok(sc) => sc,
                Err(e) => {
                    eprintln!("{}: {e}", scenario.display());
                    return ExitCode::from(2);
                }
            };
            if let Some(s) = seed {
                sc.run.seed = s;
            }
            if let Some(d) = duration_s {
                sc.run.duration_s = d;
                if let Err((f, m)) = sc.validate() {
                    eprintln!("--duration-s: field `{f}`: {m}");
                    return ExitCode::from(2);
                }
            }
            let mut file = match csv.as_ref().map(std::fs::File::create).transpose() {
                Ok(f) => f.map(BufWriter::new),
                Err(e) => {
                    eprintln!("cannot create CSV: {e}");
                    return ExitCode::from(2);
                }
            };
            let start = std::time::Instant::now();
            let res = run_scenario(&sc, file.as_mut().map(|w| w as &mut dyn Write), csv_rate_hz);
            let flushed = file.as_mut().map(|w| w.flush()).transpose();
            let wall = start.elapsed().as_secs_f64();
            let s = match (res, flushed) {
                (Ok(s), Ok(_)) => s,
                (Err(e), _) => {
                    eprintln!("run failed: {e}");
                    return ExitCode::from(1);
                }
                (_, Err(e)) => {
                    eprintln!("writing CSV: {e}");
                    return ExitCode::from(1);
                }
            };
            let contact = if s.active_ticks > 0 {
                s.contact_ticks as f64 / s.active_ticks as f64
            } else {
                0.0
            };
            let j = serde_json::json!({
                "scenario": s.name,
                "sim_seconds": s.sim_seconds,
                "wall_seconds": wall,
                "real_time_factor": if wall > 0.0 { s.sim_seconds / wall } else { 0.0 },
                "steps": s.steps,
                "seed": s.seed,
                "csv_rows": s.csv_rows,
                "contact_fraction": contact,
                "mean_fz_n": s.mean_fz_n,
                "std_fz_n": s.std_fz_n,
                "max_force_error_n": s.max_force_error_n,
                "max_penetration_m": s.max_penetration_m,
                "dig_in_ticks": s.dig_in_ticks,
                "limit_ticks": s.limit_ticks,
                "torque_sat_ticks": s.torque_sat_ticks,
                "ft_sat_ticks": s.ft_sat_ticks,
                "min_limit_margin_rad": s.min_limit_margin_rad,
                "alpha_start_deg": s.alpha_start_deg,
                "alpha_end_deg": s.alpha_end_deg,
                "path_m": s.path_m,
                "max_speed_mps": s.max_speed_mps,
                "driver_limit_clamps": s.driver.limit_clamps,
                "driver_solver_failures": s.driver.solver_failures,
            });
            println!("{j}");
            ExitCode::SUCCESS
        }
    }
}
