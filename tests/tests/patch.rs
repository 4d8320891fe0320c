//! The whole patch (issue 15), closed loop: the plate-frame estimate carried across corners
//! and the correction about both axes keep the cutter square to the plate on every patch
//! scenario: side 3 whole and side 2 over its last 3 s within 0.5 deg without kinematic
//! calibration error (0.8 deg with the default one), no fault, the whole path cut; and the
//! window's correction alone (PLATE_FRAME off) does not on short sides.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use testbed::run::{FlightRun, Options, scenario_dir};

const NO_CAL: [&str; 5] = [
    "patch",
    "patch_p10_p10",
    "patch_m10_p6",
    "patch_p4_m10",
    "patch_m8_m8",
];

fn run(name: &str, plate_frame: bool) -> serde_json::Value {
    let mut r = FlightRun::new(Options::new(scenario_dir().join(format!("{name}.toml")))).unwrap();
    if !plate_frame {
        r.uplink("reg.PLATE_FRAME_PRM_SET false").unwrap();
    }
    r.run();
    r.summary()
}

fn f(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("{k} missing in {v}"))
}

/// Runs `name` and checks the goals with `bound` (deg); returns (side 2 last 3 s, side 3).
fn check(name: &str, bound: f64) -> (f64, f64) {
    let s = run(name, true);
    let sides = s["sides"].as_array().unwrap();
    assert_eq!(sides.len(), 3, "{name}: {s}");
    let (s2, s3) = (&sides[1], &sides[2]);
    let last3 = f(s2, "max_abs_true_misalignment_last_3s_deg");
    let whole = f(s3, "max_abs_true_misalignment_deg");
    println!("{name}: side 2 last 3 s {last3:.3} deg, side 3 {whole:.3} deg; {s}");
    assert!(last3 < bound, "{name}: side 2 {last3} deg: {s}");
    assert!(whole < bound, "{name}: side 3 {whole} deg: {s}");
    assert!(f(&s, "cut_fraction") >= 0.98, "{name}: {s}");
    for side in sides {
        assert!(f(side, "cut_m") > 0.07, "{name}: {s}");
    }
    assert_eq!(s["faults"], serde_json::json!([]), "{name}: {s}");
    assert_eq!(s["events"]["WARNING_HI"], 0, "{name}: {s}");
    assert_eq!(s["contact_losses"], 0, "{name}: {s}");
    (last3, whole)
}

#[test]
fn without_calibration_error_sides_2_and_3_are_square_within_half_a_degree() {
    for name in NO_CAL {
        check(name, 0.5);
    }
}

#[test]
fn with_the_default_calibration_error_sides_2_and_3_are_square_within_0_8_deg() {
    for name in NO_CAL {
        let cal = format!("{name}_cal");
        let (a2, a3) = check(&cal, 0.8);
        println!("{cal}: side 2 last 3 s {a2:.3} deg, side 3 {a3:.3} deg");
    }
}

#[test]
fn the_window_s_correction_alone_misses_on_short_sides() {
    // Without the plate-frame estimate (PLATE_FRAME off) the correction about x_c waits for
    // a window that sees the full normal, and what side 1 taught is forgotten once the
    // window has moved on: on the 8 cm sides of patch_m10_p6 the cutter ends side 3 about
    // 2.5 deg off (0.37 deg with it on, the test above).
    let s = run("patch_m10_p6", false);
    let sides = s["sides"].as_array().unwrap();
    let whole = f(&sides[2], "max_abs_true_misalignment_deg");
    println!("patch_m10_p6, PLATE_FRAME off: side 3 {whole:.3} deg");
    assert!(whole > 1.0, "{s}");
}
