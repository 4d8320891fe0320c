//! Benchmarks of the flight deployment: one full 1 kHz tick closed loop on the sim (the
//! sim step, arm driver, F/T sensor, controller with its IK, teleop playback, and in its
//! share of ticks the 100 Hz registration and the 10 Hz telemetry packing and framing),
//! and the sim's step alone on the same scenario, so the flight software's own cost is the
//! difference.

#![allow(missing_docs)] // criterion_group! generates an undocumented function

use criterion::{Criterion, criterion_group, criterion_main};
use std::time::{Duration, Instant};
use testbed::run::{FlightRun, Options, scenario_dir};

fn fresh() -> FlightRun {
    let mut r = FlightRun::new(Options::new(scenario_dir().join("correction_14.toml")))
        .unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(1)
        });
    r.run_until(5.0);
    r
}

fn flight(c: &mut Criterion) {
    let mut g = c.benchmark_group("flight");
    g.sample_size(30).measurement_time(Duration::from_secs(4));
    g.bench_function("tick_closed_loop_with_sim", |b| {
        b.iter_custom(|iters| {
            let mut r = fresh();
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                if r.time_s() > 80.0 {
                    r = fresh();
                }
                let t0 = Instant::now();
                r.step();
                total += t0.elapsed();
            }
            total
        })
    });
    g.bench_function("sim_step_alone", |b| {
        let sc =
            sim::Scenario::load(&scenario_dir().join("correction_14.toml")).unwrap_or_else(|e| {
                eprintln!("{e}");
                std::process::exit(1)
            });
        b.iter_custom(|iters| {
            let mut s = sim::Sim::new(&sc).unwrap_or_else(|_| std::process::exit(1));
            let cmd = sim::JointCommand {
                q: *s.start_q(),
                qd: [0.0; 7],
            };
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let t0 = Instant::now();
                let _ = s.step(&cmd);
                total += t0.elapsed();
            }
            total
        })
    });
    g.bench_function("timer_overhead", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let t0 = Instant::now();
                total += t0.elapsed();
            }
            total
        })
    });
    g.finish();
}

criterion_group!(benches, flight);
criterion_main!(benches);
