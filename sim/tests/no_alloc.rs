//! `Sim::step` and the reference driver allocate nothing after start-up (counting allocator),
//! and the sensor runs at its configured rate.

// Test helpers may fail loudly: a failure is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use sim::driver::ReferenceDriver;
use sim::{Scenario, Sim};

#[global_allocator]
static GLOBAL: testkit::Counting = testkit::Counting;

fn sweep() -> Scenario {
    let text = include_str!("../scenarios/sweep_10.toml");
    Scenario::from_toml_str(text).unwrap()
}

#[test]
fn stepping_with_the_driver_allocates_nothing_and_the_sensor_keeps_its_rate() {
    for (rate, sub) in [(1000.0, 2), (8000.0, 8)] {
        let mut sc = sweep();
        sc.sim.sensor_rate_hz = rate;
        sc.sim.substeps = sub;
        let mut sim = Sim::new(&sc).unwrap();
        let mut drv = ReferenceDriver::new(&sc, &sim);
        let seq0 = sim.ft_raw().seq;
        testkit::assert_counting_works();
        let ((), allocations) = testkit::count_allocations(|| {
            let mut alpha = sim.truth().alpha_deg;
            for _ in 0..6000 {
                let cmd = drv.update(sim.time_s(), sim.joint_state(), sim.ft_raw(), alpha);
                sim.step(&cmd).unwrap();
                alpha = sim.truth().alpha_deg;
            }
        });
        assert_eq!(allocations, 0, "allocations during 6000 steps at {rate} Hz");
        assert!(sim.truth().in_contact);
        let per_tick = (rate / 1000.0) as u64;
        assert_eq!(
            sim.ft_raw().seq - seq0,
            6000 * per_tick,
            "sensor samples at {rate} Hz"
        );
    }
}
