//! After start-up the flight deployment allocates nothing: 10 s of simulated cutting (the
//! sim, arm driver, F/T sensor, controller with its IK, registration, teleop playback of
//! the operator's segments, telemetry packing, events and framing) under a counting global
//! allocator.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[global_allocator]
static GLOBAL: testkit::Counting = testkit::Counting;

#[test]
fn ten_seconds_of_cutting_allocate_nothing() {
    let mut o = testbed::run::Options::new(testbed::run::scenario_dir().join("sinusoid_10.toml"));
    o.seconds = Some(20.0);
    let mut r = testbed::run::FlightRun::new(o).unwrap();
    // Start-up and the approach; cutting from about 2.4 s.
    r.run_until(4.0);
    assert_eq!(
        r.tlm("ctrl.MODE"),
        Some(kernel::Value::U8(controller::Mode::Cutting as u8))
    );
    // The counter counts: an allocation now is seen.
    testkit::assert_counting_works();
    let ((), during) = testkit::count_allocations(|| r.run_until(14.0));
    assert_eq!(during, 0, "{during} allocations in 10 s of cutting");
    // It really was cutting, estimating and downlinking all along.
    assert_eq!(
        r.tlm("ctrl.MODE"),
        Some(kernel::Value::U8(controller::Mode::Cutting as u8))
    );
    assert!(r.topo.reg.comp.estimator().counters().estimates > 100);
    assert!(r.topo.downlink.comp.frames > 100);
}
