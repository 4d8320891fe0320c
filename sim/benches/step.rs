//! Benchmarks: one simulated millisecond (`Sim::step`) alone, and with the reference driver.

// A benchmark is not the run path: a broken set-up may abort it.
#![allow(clippy::expect_used, clippy::panic, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use sim::driver::ReferenceDriver;
use sim::{Scenario, Sim};
use std::hint::black_box;

fn scenario() -> Scenario {
    let text = include_str!("../scenarios/sweep_10.toml");
    Scenario::from_toml_str(text).expect("shipped scenario parses")
}

/// Run the driver until the tool is in contact and cutting, so the bench measures the loaded
/// case (contact, friction, sensor), not free air.
fn warmed(sc: &Scenario) -> (Sim, ReferenceDriver) {
    let mut sim = Sim::new(sc).expect("scenario builds");
    let mut drv = ReferenceDriver::new(sc, &sim);
    for _ in 0..5000 {
        let cmd = drv.update(
            sim.time_s(),
            sim.joint_state(),
            sim.ft_raw(),
            sim.truth().alpha_deg,
        );
        sim.step(&cmd).expect("driver commands are valid");
    }
    assert!(sim.truth().in_contact, "warm-up should end in contact");
    (sim, drv)
}

fn bench_step(c: &mut Criterion) {
    let sc = scenario();
    let (mut sim, _) = warmed(&sc);
    // The sim alone: hold the last command (the arm stays pressed on the blanket).
    let cmd = *sim.command();
    c.bench_function("sim_step_1ms", |b| {
        b.iter(|| {
            sim.step(black_box(&cmd)).expect("valid command");
            black_box(sim.ft_raw());
        })
    });
    let (mut sim, mut drv) = warmed(&sc);
    c.bench_function("sim_step_1ms_with_reference_driver", |b| {
        b.iter(|| {
            let cmd = drv.update(
                sim.time_s(),
                sim.joint_state(),
                sim.ft_raw(),
                sim.truth().alpha_deg,
            );
            sim.step(black_box(&cmd)).expect("valid command");
        })
    });
    let mut sc8 = sc.clone();
    sc8.sim.substeps = 8;
    sc8.sim.sensor_rate_hz = 8000.0;
    let (mut sim8, _) = warmed(&sc8);
    let cmd8 = *sim8.command();
    c.bench_function("sim_step_1ms_8khz_sensor", |b| {
        b.iter(|| {
            sim8.step(black_box(&cmd8)).expect("valid command");
        })
    });
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
