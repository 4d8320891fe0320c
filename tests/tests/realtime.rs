//! The flight deployment against the wall clock, each rate group on its own thread (what
//! `flight --realtime` runs): every group holds its rate, the task gets done as in
//! simulated time (contact made, cutting, the estimate made, telemetry down), and the run
//! summary reports each group. The one-thread mode (`--one-thread`) reports one driver.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use testbed::run::{Options, run, scenario_dir};

fn options(seconds: f64) -> Options {
    let mut o = Options::new(scenario_dir().join("sinusoid_10.toml"));
    o.seconds = Some(seconds);
    o.realtime = true;
    o
}

#[test]
fn each_group_holds_its_rate_on_its_own_thread_and_the_task_gets_done() {
    let s = run(options(6.0)).unwrap();
    let rt = &s["realtime"];
    assert_eq!(rt["threads"], "per_group", "{rt}");
    let groups = rt["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 3);
    for (g, hz) in groups.iter().zip([1000.0, 100.0, 10.0]) {
        assert_eq!(g["hz"].as_f64().unwrap(), hz);
        let achieved = g["achieved_hz"].as_f64().unwrap();
        // A loaded machine may cost the unprivileged 1 kHz thread a few slots; the rate
        // itself holds.
        assert!(
            (achieved - hz).abs() < 0.05 * hz,
            "{hz} Hz group ran at {achieved} Hz: {g}"
        );
    }
    // The work of each group was done on its thread: the controller cut (1 kHz), the
    // registration fitted the plate (100 Hz: within a degree of the truth, 4 s into the
    // cut), telemetry was packed (10 Hz) and went down (100 Hz).
    assert!(s["cut_distance_m"].as_f64().unwrap() > 0.05, "{s}");
    let plate = s["final_plate_alpha_deg"].as_f64().unwrap();
    let truth = s["final_true_misalignment_deg"].as_f64().unwrap();
    assert!(
        (plate - truth).abs() < 1.0,
        "plate {plate} deg, truth {truth} deg"
    );
    assert!(s["frames_down"].as_u64().unwrap() > 100, "{s}");
    assert_eq!(s["dropped"], 0, "{s}");
    assert!(s["realtime"]["groups"][0]["max_cycle_us"].as_u64().unwrap() > 0);
}

#[test]
fn the_one_thread_mode_reports_one_driver() {
    let mut o = options(1.0);
    o.rt.one_thread = true;
    let s = run(o).unwrap();
    let rt = &s["realtime"];
    assert_eq!(rt["threads"], "one", "{rt}");
    assert!(rt.get("groups").is_none());
    assert!(
        (rt["achieved_hz"].as_f64().unwrap() - 1000.0).abs() < 50.0,
        "{rt}"
    );
    assert_eq!(rt["max_cycle_us"].as_array().unwrap().len(), 3);
}
