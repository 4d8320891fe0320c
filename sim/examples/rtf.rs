//! Real-time factor of the simulator alone: warm a scenario up with the reference driver until
//! it is cutting, then step the sim for N ticks holding the driver's last command, and print
//! the wall time per simulated millisecond. Run under `perf stat -e task-clock` to see CPU time
//! on a loaded machine:
//!   cargo run --release -p sim --example rtf -- sim/scenarios/sweep_10.toml 300000

use sim::driver::ReferenceDriver;
use sim::{Scenario, Sim};
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let (Some(path), ticks) = (args.get(1), args.get(2).and_then(|s| s.parse::<u64>().ok())) else {
        eprintln!("usage: rtf SCENARIO.toml [TICKS]");
        return ExitCode::from(2);
    };
    let ticks = ticks.unwrap_or(300_000);
    let sc = match Scenario::load(std::path::Path::new(path)) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let Ok(mut sim) = Sim::new(&sc) else {
        eprintln!("cannot build the simulator");
        return ExitCode::from(2);
    };
    let mut drv = ReferenceDriver::new(&sc, &sim);
    let mut alpha = sim.truth().alpha_deg;
    for _ in 0..5000 {
        let cmd = drv.update(sim.time_s(), sim.joint_state(), sim.ft_raw(), alpha);
        if sim.step(&cmd).is_err() {
            return ExitCode::from(1);
        }
        alpha = sim.truth().alpha_deg;
    }
    let cmd = *sim.command();
    let t0 = std::time::Instant::now();
    let mut acc = 0i64;
    for _ in 0..ticks {
        if sim.step(&cmd).is_err() {
            return ExitCode::from(1);
        }
        acc += i64::from(sim.ft_raw().counts[2]);
    }
    let wall = t0.elapsed().as_secs_f64();
    let per_ms = wall / ticks as f64;
    println!(
        "{{\"ticks\":{ticks},\"wall_seconds\":{wall},\"ns_per_sim_ms\":{},\"real_time_factor\":{},\"in_contact\":{},\"checksum\":{acc}}}",
        per_ms * 1e9,
        1e-3 / per_ms,
        sim.truth().in_contact
    );
    ExitCode::SUCCESS
}
