//! Closed-loop smoke tests against the plain simulator library, through the rig in
//! `rig/` (shared with the `surveys` example): the controller in the harness drives
//! `sim::Sim` through a small adapter, much as the arm driver and the F/T sensor do.
//! The normal force must settle near the set-point on the blanket and track a sinusoidal profile.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod rig;

use controller::Mode;
use nalgebra::Vector3;
use rig::*;
use wam::{Correction, MotionSetpoint};
#[test]
fn constant_force_settles_at_the_set_point_on_the_blanket() {
    let sc = scenario(0.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    let r = run(&sc, 12.0, 3.0, 0.01, None, no_motion);
    println!("constant 5 N, flat, 10 mm/s: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(r.cut_m > 0.1, "{}", r.cut_m);
    assert!(
        r.rms_measured < 0.1 && r.rms_true < 0.15 && r.max_abs_err < 0.3,
        "{r:?}"
    );
}

#[test]
fn constant_force_holds_on_a_plate_misaligned_by_10_deg() {
    // Cutting at 10 mm/s over a plate tilted 10 deg: the surface runs away under the tip at
    // 1.8 mm/s along z_c, a ramp disturbance the integral term takes out.
    let sc = scenario(10.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    let r = run(&sc, 12.0, 3.0, 0.01, None, no_motion);
    println!("constant 5 N, 10 deg, 10 mm/s: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    // The controller regulates the force along z_c; the plate's true normal is 10 deg away, and
    // the friction along the cut (mu f_n + F_c = 3.5 N) leans into it: f_z = N cos a + F_t sin a,
    // about 0.6 N off the true normal force. That part is physics, not tracking error.
    assert!(
        r.rms_measured < 0.1 && r.rms_true < 0.7 && r.max_abs_err < 1.0,
        "{r:?}"
    );
}

#[test]
fn the_normal_force_tracks_a_sinusoidal_profile() {
    let sc = scenario(0.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    let r = run(&sc, 14.0, 3.0, 0.01, Some((5.0, 2.0, 4.0)), no_motion);
    println!("5 +- 2 N, 4 s period, flat, 10 mm/s: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(
        r.rms_measured < 0.15 && r.rms_true < 0.2 && r.max_abs_err < 0.5,
        "{r:?}"
    );
}

#[test]
fn the_operator_uneven_motion_is_followed_with_the_force_held() {
    let sc = scenario(6.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    // Operator: 10 mm/s, a stop, 25 mm/s with some lateral wander.
    let motion = |t: f64| {
        let (vx, vy) = if t < 4.0 {
            (0.01, 0.0)
        } else if t < 5.0 {
            (0.0, 0.0)
        } else {
            (0.025, 0.002 * (t * 2.0).sin())
        };
        MotionSetpoint {
            vx,
            vy,
            yaw_rate: 0.0,
            active: t > 1.0,
        }
    };
    let r = run(&sc, 9.0, 2.0, 0.0, None, motion);
    println!("constant 5 N, 6 deg, operator motion: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(r.cut_m > 0.1, "{}", r.cut_m);
    assert!(
        r.rms_measured < 0.15 && r.rms_true < 0.6 && r.max_abs_err < 1.5,
        "{r:?}"
    );
    assert!(r.max_ik_err < 1e-3, "{r:?}");
}

#[test]
fn the_sweep_10_cut_at_up_to_42_mm_s_holds_the_force() {
    // The paper's first experiment: 10 deg misalignment, uneven operator speed up to 4.2 cm/s
    // (the surface then runs away at 7.4 mm/s along z_c), two stops, seams.
    let sc = sweep_10();
    let r = run(&sc, sc.run.duration_s, 3.0, 0.0, None, operator_of(&sc));
    println!("sweep_10, constant 5 N: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(r.rms_measured < 0.2 && r.max_abs_err < 1.5, "{r:?}");
}

#[test]
fn the_sweep_10_cut_tracks_the_sinusoidal_force_of_the_second_experiment() {
    let sc = sweep_10();
    let r = run(
        &sc,
        sc.run.duration_s,
        3.0,
        0.0,
        Some((5.0, 2.0, 4.0)),
        operator_of(&sc),
    );
    println!("sweep_10, 5 +- 2 N: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(r.rms_measured < 0.2 && r.max_abs_err < 1.5, "{r:?}");
}

// The sim models a dig-in as penetration past the blanket onto a stiff plate, with
// friction still `mu F_n + F_c` and the tip moving as commanded: neither the friction nor
// the stall check sees it, the apparent stiffness (force against commanded depth) does.
#[test]
fn pressing_through_a_thin_blanket_is_a_dig_in_and_the_cutter_retracts() {
    // A 0.8 mm blanket carries at most ~10 N before the plate; asking for 12 N goes through.
    let sc = scenario_with(0.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0", 0.0008);
    let r = run(&sc, 6.0, 1.0, 0.01, Some((12.0, 0.0, 4.0)), no_motion);
    println!("thin blanket, 12 N: {r:?}");
    assert!(
        r.bad_events.iter().any(|n| n == "DIG_IN"),
        "the stiffness check: {r:?}"
    );
    assert_eq!(r.final_mode, Mode::Hold, "retracted, then held: {r:?}");
}

#[test]
fn a_correction_about_y_c_turns_the_cutter_onto_the_plate() {
    // An oracle correction from the sim's true misalignment, with Algorithm 2's shape (upper
    // 3 deg, lower 0.1 deg) and 1 deg/s: checks the sign convention and the rotation about
    // the tip end to end while the force is held.
    let sc = scenario(10.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    let oracle = |t: f64, tr: &sim::Truth| {
        let a = tr.alpha_deg;
        let vmax = 1.0f64;
        let v = if t < 3.0 || a.abs() < 0.1 {
            0.0
        } else if a.abs() > 3.0 {
            vmax * a.signum()
        } else {
            vmax * a / (3.0 - 0.1)
        };
        Some(Correction {
            omega: Vector3::new(0.0, v.to_radians(), 0.0),
            alpha_e: a.to_radians(),
            valid: t >= 3.0,
            ..Correction::default()
        })
    };
    let r = run_with(&sc, 25.0, 3.0, 0.01, None, no_motion, &[], &oracle);
    println!("10 deg with an oracle correction: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(
        r.max_abs_alpha_last_5s_deg < 0.5 && r.final_alpha_deg.abs() < 0.3,
        "{r:?}"
    );
    assert!(r.rms_measured < 0.15, "{r:?}");
}

#[test]
fn two_runs_give_bit_identical_targets() {
    let sc = sweep_10();
    let a = run(&sc, 6.0, 3.0, 0.0, Some((5.0, 2.0, 4.0)), operator_of(&sc));
    let b = run(&sc, 6.0, 3.0, 0.0, Some((5.0, 2.0, 4.0)), operator_of(&sc));
    assert_eq!(a.target_hash, b.target_hash);
    assert_eq!(a.rms_measured.to_bits(), b.rms_measured.to_bits());
    let c = run(&sc, 6.0, 3.0, 0.0, None, operator_of(&sc));
    assert_ne!(a.target_hash, c.target_hash, "the hash sees a difference");
}

#[test]
fn turning_a_corner_keeps_the_contact_and_the_force() {
    let sc = scenario(0.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    // 10 mm/s along x_c, a 90 deg turn in place at 30 deg/s, 10 mm/s along the new x_c.
    let motion = |t: f64| {
        let (vx, yaw) = if t < 5.0 {
            (0.01, 0.0)
        } else if t < 8.0 {
            (0.0, 30f64.to_radians())
        } else {
            (0.01, 0.0)
        };
        MotionSetpoint {
            vx,
            vy: 0.0,
            yaw_rate: yaw,
            active: t > 2.0,
        }
    };
    let r = run(&sc, 11.0, 3.0, 0.0, None, motion);
    println!("corner: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(r.rms_measured < 0.2, "{r:?}");
    assert!(r.cut_m > 0.05, "{r:?}");
}
