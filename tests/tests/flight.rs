//! The flight software closed loop on the simulator: the paper's experiments rerun through
//! the whole deployment (registration with and without correction, the full normal on the
//! three-sided patch), the normal force's tracking, every fault with its event and safe
//! behaviour, and bit-identical telemetry from two runs.
//!
//! Force bound: while cutting, the RMS of the measured normal-force error stays below
//! 0.5 N (10 % of the 5 N set-point). The loop's own noise is about 0.03 N on a flat,
//! uniform blanket (the controller's tests); what remains comes from the scenario's
//! disturbances: the stiffness field (about 22 % spread, 1.35-1.5x stiffer seams), the
//! operator's uneven speed (stops, bursts to 4.2 cm/s) on a tilted plate (a ramp of
//! v tan(alpha) the force loop must follow), friction and the sinusoidal profile's rate.
//! The runs measure 0.10-0.33 N.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::Value;
use testbed::FaultKind;
use testbed::run::{FlightRun, Options, scenario_dir};

const FORCE_RMS_BOUND_N: f64 = 0.5;

fn options(name: &str) -> Options {
    Options::new(scenario_dir().join(format!("{name}.toml")))
}

/// A scenario file's text with one `key = value` line replaced (for variants of the
/// shipped scenarios).
fn variant(name: &str, key: &str, value: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(scenario_dir().join(format!("{name}.toml"))).unwrap();
    let mut found = false;
    let out: Vec<String> = text
        .lines()
        .map(|l| {
            if l.trim_start().starts_with(&format!("{key} =")) {
                found = true;
                format!("{key} = {value}")
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(found, "{name} has no {key}");
    let dir = std::env::temp_dir().join(format!("flight-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}-{key}-{value}.toml"));
    std::fs::write(&path, out.join("\n")).unwrap();
    path
}

fn f(s: &serde_json::Value, k: &str) -> f64 {
    s[k].as_f64()
        .unwrap_or_else(|| panic!("{k} missing in {s}"))
}

fn tlm(r: &FlightRun, name: &str) -> f64 {
    r.tlm(name)
        .unwrap_or_else(|| panic!("{name} never written"))
        .as_f64()
}

fn assert_no_faults(s: &serde_json::Value) {
    assert_eq!(s["faults"], serde_json::json!([]), "faults in {s}");
    assert_eq!(s["events"]["WARNING_HI"], 0, "{s}");
    assert_eq!(s["events"]["FATAL"], 0, "{s}");
    assert_eq!(s["dropped"], 0, "{s}");
}

#[test]
fn at_10_deg_with_correction_the_misalignment_ends_and_stays_below_half_a_degree() {
    let mut o = Options::new(variant("correction_14", "misalignment_y_deg", "10.0"));
    o.correction = true;
    let mut r = FlightRun::new(o).unwrap();
    r.run();
    let s = r.summary();
    assert!(f(&s, "final_true_misalignment_deg").abs() < 0.5, "{s}");
    assert!(f(&s, "max_abs_true_misalignment_last_10s_deg") < 0.5, "{s}");
    assert!(f(&s, "force_rms_error_n") < FORCE_RMS_BOUND_N, "{s}");
    assert_no_faults(&s);
}

#[test]
fn at_10_deg_without_correction_the_estimate_settles_at_10_deg() {
    let mut o = options("sweep_10");
    o.correction = false;
    let mut r = FlightRun::new(o).unwrap();
    r.run_until(15.0);
    // From the window's first few seconds on, every estimate follows the sim's true
    // misalignment, which sits 0.2-0.4 deg below the nominal 10 deg: the soft wrist
    // servos tilt the tool under the cutting load.
    let (mut worst_truth, mut worst_nominal): (f64, f64) = (0.0, 0.0);
    let mut last10 = Vec::new();
    while !r.done() {
        let t = r.time_s();
        r.run_until(t + 0.1);
        let est = tlm(&r, "reg.ALPHA_E_DEG");
        let truth = r.truth().alpha_deg;
        worst_truth = worst_truth.max((est - truth).abs());
        worst_nominal = worst_nominal.max((est - 10.0).abs());
        if r.time_s() > 20.0 {
            last10.push(est);
        }
    }
    let s = r.summary();
    let settled = last10.iter().sum::<f64>() / last10.len() as f64;
    assert!(
        (settled - 10.0).abs() < 0.2,
        "settled at {settled} deg: {s}"
    );
    assert!(
        worst_truth < 0.1,
        "an estimate was {worst_truth} deg off the truth: {s}"
    );
    assert!(
        worst_nominal < 0.3,
        "an estimate was {worst_nominal} deg off 10 deg: {s}"
    );
    // And the correction stayed off: the plate is still about 10 deg away.
    assert!(
        (f(&s, "final_true_misalignment_deg") - 10.0).abs() < 0.3,
        "{s}"
    );
    assert!(f(&s, "force_rms_error_n") < FORCE_RMS_BOUND_N, "{s}");
    assert_no_faults(&s);
}

#[test]
fn on_the_three_sided_patch_the_full_normal_is_found() {
    let mut o = options("patch");
    o.correction = false;
    let mut r = FlightRun::new(o).unwrap();
    // Judged on fresh estimates away from the corners (while the cutter turns, the window
    // mixes the two sides and the estimator holds its last answer).
    let (mut checks, mut worst_alpha, mut worst_beta) = (0, 0.0f64, 0.0f64);
    let mut last_turn = 0.0;
    while !r.done() {
        let t = r.time_s();
        r.run_until(t + 0.1);
        let now = r.time_s();
        if r.tlm("teleop.YAW_RATE").is_some_and(|v| v.as_f64() != 0.0) {
            last_turn = now;
        }
        let est = r.topo.reg.comp.last_estimate().copied();
        let Some(e) = est.filter(|e| now - e.t_s < 0.5 && now - last_turn > 2.0) else {
            continue;
        };
        let Some(beta) = e.beta_rad else { continue };
        let truth = r.truth();
        worst_alpha = worst_alpha.max((e.alpha_e_deg() - truth.alpha_deg).abs());
        worst_beta = worst_beta.max((beta.to_degrees() - truth.beta_deg).abs());
        checks += 1;
    }
    let s = r.summary();
    assert!(
        checks >= 20,
        "the full normal was seen fresh only {checks} times: {s}"
    );
    assert!(worst_alpha < 0.2, "alpha off by {worst_alpha} deg: {s}");
    assert!(worst_beta < 0.2, "beta off by {worst_beta} deg: {s}");
    assert!(f(&s, "force_rms_error_n") < FORCE_RMS_BOUND_N, "{s}");
    assert_no_faults(&s);
}

#[test]
fn the_sinusoidal_force_profile_is_tracked_within_the_bound() {
    let mut r = FlightRun::new(options("sinusoid_10")).unwrap();
    r.run();
    let s = r.summary();
    assert!(f(&s, "force_rms_error_n") < FORCE_RMS_BOUND_N, "{s}");
    assert!(f(&s, "cut_distance_m") > 0.1, "{s}");
    assert_no_faults(&s);
}

/// A run of sweep_10 brought into steady cutting.
fn cutting() -> FlightRun {
    let mut o = options("sweep_10");
    o.correction = false;
    let mut r = FlightRun::new(o).unwrap();
    r.run_until(8.0);
    assert_eq!(
        r.tlm("ctrl.MODE"),
        Some(Value::U8(controller::Mode::Cutting as u8))
    );
    r
}

fn fault_names(r: &FlightRun) -> Vec<String> {
    r.faults().into_iter().map(|(n, _)| n).collect()
}

fn event_count(r: &FlightRun, name: &str) -> usize {
    r.topo
        .evlog
        .comp
        .recent()
        .filter(|e| testbed::SimFlight::event_name(e.id) == name)
        .count()
}

#[test]
fn a_nan_from_the_sensor_is_a_fault_and_the_controller_holds() {
    let mut r = cutting();
    let ticks = r.topo.ticks;
    r.inject_fault(FaultKind::SensorNan, 0.3).unwrap();
    r.run_until(8.1);
    assert_eq!(r.tlm("ft.FAULTED"), Some(Value::Bool(true)));
    r.run_until(9.0);
    let faults = fault_names(&r);
    assert!(faults.iter().any(|n| n.starts_with("ft.")), "{faults:?}");
    assert!(event_count(&r, "ctrl.WRENCH_INVALID") >= 1);
    assert_eq!(
        r.tlm("ctrl.MODE"),
        Some(Value::U8(controller::Mode::Hold as u8))
    );
    // Nothing else broke: the sensor recovered, the arm never faulted, the loop kept running.
    assert_eq!(r.tlm("ft.FAULTED"), Some(Value::Bool(false)));
    assert_eq!(r.tlm("arm.FAULTED"), Some(Value::Bool(false)));
    assert!(!faults.iter().any(|n| n.starts_with("arm.")), "{faults:?}");
    assert_eq!(r.topo.ticks, ticks + 1000);
    assert_eq!(r.topo.total_dropped(), 0);
}

#[test]
fn a_stale_sensor_is_a_fault_and_the_controller_holds() {
    let mut r = cutting();
    r.inject_fault(FaultKind::SensorStale, 0.5).unwrap();
    r.run_until(8.3);
    assert_eq!(r.tlm("ft.FAULTED"), Some(Value::Bool(true)));
    r.run_until(9.5);
    assert!(event_count(&r, "ft.STALE") >= 1, "{:?}", fault_names(&r));
    assert_eq!(
        r.tlm("ctrl.MODE"),
        Some(Value::U8(controller::Mode::Hold as u8))
    );
    assert_eq!(r.tlm("ft.FAULTED"), Some(Value::Bool(false)));
    assert_eq!(r.tlm("arm.FAULTED"), Some(Value::Bool(false)));
}

#[test]
fn force_over_the_limit_stops_and_retracts() {
    let mut r = cutting();
    // The operator asks for more force than the (lowered) limit allows: the force rises
    // through the limit.
    r.uplink("ctrl.SET_FORCE 7").unwrap();
    r.uplink("ctrl.FORCE_LIMIT_PRM_SET 6").unwrap();
    r.run_until(12.0);
    assert!(
        event_count(&r, "ctrl.FORCE_LIMIT") >= 1,
        "{:?}",
        fault_names(&r)
    );
    let mode = r.tlm("ctrl.MODE").unwrap();
    assert!(
        mode == Value::U8(controller::Mode::Retract as u8)
            || mode == Value::U8(controller::Mode::Hold as u8),
        "{mode:?}"
    );
    // Off the surface: no contact force left.
    r.run_until(14.0);
    assert!(r.truth().normal_force_n < 0.5);
    assert_eq!(r.tlm("arm.FAULTED"), Some(Value::Bool(false)));
}

#[test]
fn a_joint_limit_clamps_the_target_with_an_event() {
    let mut r = cutting();
    // Widen the soft-limit margin past the joint closest to its limit.
    let q = r.hardware().sim().joint_state().q;
    let model = *r.hardware().sim().nominal_model();
    let (dist, _) = q
        .iter()
        .zip(model.limits.iter())
        .map(|(q, l)| (q - l.min).min(l.max - q))
        .enumerate()
        .map(|(i, d)| (d, i))
        .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a });
    assert!(dist < 0.95, "no joint within 0.95 rad of a limit ({dist})");
    r.uplink(&format!("arm.MARGIN_RAD_PRM_SET {}", dist + 0.03))
        .unwrap();
    r.run_until(9.0);
    assert!(event_count(&r, "arm.JOINT_LIMIT") >= 1);
    assert!(tlm(&r, "arm.LIMIT_HITS") >= 1.0);
    // The arm stays enabled and healthy; the loop goes on.
    assert_eq!(r.tlm("arm.FAULTED"), Some(Value::Bool(false)));
    assert_eq!(r.topo.total_dropped(), 0);
}

#[test]
fn when_the_motion_stream_stops_the_robot_holds_with_an_event() {
    let mut r = cutting();
    r.stop_motion_stream();
    r.run_until(10.0);
    assert!(fault_names(&r).contains(&"teleop.STREAM_TIMEOUT".to_string()));
    let d0 = tlm(&r, "ctrl.CUT_DISTANCE");
    r.run_until(12.0);
    let d1 = tlm(&r, "ctrl.CUT_DISTANCE");
    assert!((d1 - d0).abs() < 1e-4, "still moving: {d0} -> {d1}");
    // Still pressing, safely: force control holds the set-point.
    assert!((tlm(&r, "ctrl.NORMAL_FORCE") - 5.0).abs() < 1.0);
    assert_eq!(r.tlm("arm.FAULTED"), Some(Value::Bool(false)));
}

#[test]
fn two_runs_give_bit_identical_telemetry() {
    let dir = std::env::temp_dir().join(format!("flight-det-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let go = |name: &str| {
        let path = dir.join(name);
        let mut o = options("sinusoid_10");
        o.seconds = Some(12.0);
        o.telemetry_csv = Some(path.clone());
        let mut r = FlightRun::new(o).unwrap();
        r.run();
        r.flush().unwrap();
        drop(r);
        std::fs::read(path).unwrap()
    };
    let a = go("a.csv");
    let b = go("b.csv");
    assert!(a.len() > 100_000, "csv too small: {} bytes", a.len());
    assert!(a == b, "the two runs' telemetry differ");
    let header =
        String::from_utf8_lossy(&a[..a.iter().position(|&c| c == b'\n').unwrap()]).to_string();
    assert!(header.starts_with("t_s,"));
    assert!(
        header.contains("reg.ALPHA_E_DEG")
            && header.contains("ctrl.FORCE_ERROR")
            && header.contains("testbed.TRUE_ALPHA_DEG")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_flight_dictionary_has_no_simulator_entry_and_the_test_bed_has_its_own() {
    let d = testbed::SimFlight::dictionary().to_string();
    for word in [
        "INJECT_FAULT",
        "CLEAR_FAULTS",
        "TRUE_",
        "DUG_IN",
        "IN_CONTACT",
        "Sim",
    ] {
        assert!(!d.contains(word), "{word} in the flight dictionary");
    }
    // The hardware is there, as flight code: its ports' component, no commands.
    assert!(d.contains("ArmIo"), "{d}");
    let t = testbed::hardware::dictionary().to_string();
    assert!(
        t.contains("TRUE_ALPHA_DEG") && t.contains("SENSOR_NAN"),
        "{t}"
    );
}

#[test]
fn operator_motion_comes_up_the_link_as_data_products_without_responses() {
    let mut r = FlightRun::new(options("sweep_10")).unwrap();
    r.run_until(8.0);
    // Segments of 20 ms for the first seconds of motion: hundreds of data products, each
    // through the deframer, none answered by a command response.
    let data = tlm(&r, "deframer.DATA_PRODUCTS");
    assert!(data > 100.0, "{data} data products");
    assert_eq!(tlm(&r, "deframer.COMMANDS"), 0.0);
    assert!(r.tlm("teleop.VX").is_some_and(|v| v.as_f64() != 0.0));
    assert_eq!(r.topo.total_dropped(), 0);
}
