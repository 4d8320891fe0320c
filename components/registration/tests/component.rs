//! The registration component through the mocked-port harness: pose and force in at
//! 100 Hz, the correction out, Table I as validated parameters, events and telemetry.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::CmdStatus;
use kernel::harness::Harness;
use nalgebra::{Matrix3, Vector3};
use registration::component::{RegCmd, RegEvent, RegOut, RegParam, RegTlm, RegistrationComponent};
use wam::{ArmState, Wrench};

/// Cuts straight along a plate that is x_c turned by `alpha_deg` about y_c (cutter frame =
/// base frame), at 0.5 mm per 10 ms cycle, pressing with `fz`.
fn cut(h: &mut Harness<RegistrationComponent>, from: usize, n: usize, alpha_deg: f64, fz: f64) {
    let a = alpha_deg.to_radians();
    for i in from..from + n {
        let s = i as f64 * 5e-4;
        let arm = ArmState {
            tip_r: Matrix3::identity(),
            tip_p: Vector3::new(s * a.cos(), 0.0, -s * a.sin()),
            valid: true,
            enabled: true,
            ..ArmState::default()
        };
        let w = Wrench {
            f: Vector3::new(0.0, 0.0, fz),
            m: Vector3::zeros(),
            valid: true,
        };
        h.set_time_s(i as f64 * 0.01);
        h.port(RegistrationComponent::on_arm_state, 0, &arm);
        h.port(RegistrationComponent::on_wrench, 0, &w);
        h.schedule();
    }
}

fn harness() -> Harness<RegistrationComponent> {
    let mut h = Harness::new(RegistrationComponent::new().unwrap());
    h.load_defaults();
    h.clear_history();
    h
}

fn last_correction(h: &Harness<RegistrationComponent>) -> wam::Correction {
    match h.sent().last() {
        Some(RegOut::Correction(0, c)) => *c,
        other => panic!("no correction sent: {other:?}"),
    }
}

#[test]
fn estimates_the_misalignment_and_commands_the_correction() {
    let mut h = harness();
    // The paper's correction, from the window alone.
    assert_eq!(h.set_param(RegParam::PlateFrame(false)), CmdStatus::Ok);
    cut(&mut h, 0, 299, 5.0, 5.0);
    assert!(
        !last_correction(&h).valid,
        "no estimate before N_min samples"
    );
    kernel::assert_no_event!(h, RegEvent::EstimationStarted { .. });
    cut(&mut h, 299, 10, 5.0, 5.0);
    kernel::assert_event!(h, RegEvent::EstimationStarted { .. });
    assert!((h.tlm_last(RegTlm::AlphaEDeg) - 5.0).abs() < 1e-6);
    // The plate normal, one channel: a unit vector tilted by alpha_e about y_c.
    let n = h.tlm_last(RegTlm::Normal);
    assert!(
        (n.x * n.x + n.y * n.y + n.z * n.z - 1.0).abs() < 1e-9,
        "{n:?}"
    );
    assert!((n.x.abs() - 5f64.to_radians().sin()).abs() < 1e-6, "{n:?}");
    assert!(n.y.abs() < 1e-9, "{n:?}");
    let c = last_correction(&h);
    assert!(c.valid && (c.alpha_e.to_degrees() - 5.0).abs() < 1e-6);
    // 5 deg is above alpha_upper (3 deg): full speed, positive about y_c (reduces alpha_e).
    assert!((c.omega.y - 0.05f64.to_radians()).abs() < 1e-12);
    assert_eq!(c.omega.x, 0.0, "a straight cut says nothing about x_c");
    kernel::assert_event!(h, RegEvent::CorrectionStarted { .. });
    assert_eq!(h.tlm(RegTlm::Observability), Some(1));
    assert!((h.tlm_last(RegTlm::WindowFill) - 1.0).abs() < 1e-12);
}

/// Cuts `n` samples from `p0` along the base-frame direction `d` (unit, in the plate
/// `z = gx x + gy y`) with the cutter turned by `yaw` about the base z.
fn cut_along(
    h: &mut Harness<RegistrationComponent>,
    t0: usize,
    n: usize,
    p0: Vector3<f64>,
    d: Vector3<f64>,
    yaw: f64,
    g: (f64, f64),
) -> Vector3<f64> {
    let r = *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), yaw).matrix();
    let mut p = p0;
    for i in t0..t0 + n {
        p += d * 5e-4;
        p.z = g.0 * p.x + g.1 * p.y;
        let arm = ArmState {
            tip_r: r,
            tip_p: p,
            valid: true,
            enabled: true,
            ..ArmState::default()
        };
        let w = Wrench {
            f: Vector3::new(0.0, 0.0, 5.0),
            m: Vector3::zeros(),
            valid: true,
        };
        h.set_time_s(i as f64 * 0.01);
        h.port(RegistrationComponent::on_arm_state, 0, &arm);
        h.port(RegistrationComponent::on_wrench, 0, &w);
        h.schedule();
    }
    p
}

#[test]
fn the_plate_frame_estimate_outlives_a_side_and_predicts_both_axes_after_a_corner() {
    let mut h = harness();
    // A plate sloping 0.05 along base x and -0.03 along base y.
    let g = (0.05, -0.03);
    let p = cut_along(&mut h, 0, 250, Vector3::zeros(), Vector3::x(), 0.0, g);
    // Side 1 along x: the rotation about y_c is known (before the window's N_min), the one
    // about x_c is not.
    assert_eq!(h.tlm(RegTlm::PlateObservability), Some(1));
    kernel::assert_event!(h, RegEvent::PlateObservable { axes: 1, .. });
    let c = last_correction(&h);
    assert!(c.valid && c.normal_valid);
    assert!((c.alpha_e - (-g.0).atan()).abs() < 1e-4, "{c:?}");
    assert_eq!(c.omega.x, 0.0, "a straight side says nothing about x_c");
    // The corner: the cutter turns 90 deg about z in place (no sample is taken).
    let yaw = std::f64::consts::FRAC_PI_2;
    cut_along(&mut h, 250, 1, p, Vector3::zeros(), yaw, g);
    // At once: the new x_c is the old y_c, the new y_c the old -x_c; the rotation about the
    // new x_c is the first side's slope, already known, and corrected.
    assert_eq!(h.tlm(RegTlm::PlateObservability), Some(2));
    let beta = h.tlm_last(RegTlm::PlateBetaDeg);
    assert!(
        (beta.abs() - g.0.atan().to_degrees()).abs() < 1e-3,
        "{beta}"
    );
    let c = last_correction(&h);
    assert!(c.omega.x != 0.0, "{c:?}");
    // Side 2 along y: both known, the normal of the plate.
    cut_along(&mut h, 251, 200, p, Vector3::y(), yaw, g);
    assert_eq!(h.tlm(RegTlm::PlateObservability), Some(3));
    let n = h.tlm_last(RegTlm::PlateNormal);
    let k = (1.0 + g.0 * g.0 + g.1 * g.1).sqrt();
    assert!(
        (n.x + g.0 / k).abs() < 1e-6 && (n.y + g.1 / k).abs() < 1e-6,
        "{n:?}"
    );
    assert!(h.tlm_last(RegTlm::PlateAlphaSigmaDeg) < 0.25);
    assert!(h.tlm_last(RegTlm::PlateBetaSigmaDeg) < 0.25);
}

#[test]
fn a_small_misalignment_needs_no_correction() {
    let mut h = harness();
    cut(&mut h, 0, 320, 0.2, 5.0);
    let c = last_correction(&h);
    assert!(c.valid && c.omega.y == 0.0);
    kernel::assert_no_event!(h, RegEvent::CorrectionStarted { .. });
}

#[test]
fn table_one_is_settable_and_validated() {
    let mut h = harness();
    assert_eq!(h.set_param(RegParam::NMin(50)), CmdStatus::Ok);
    assert_eq!(
        h.set_param(RegParam::NMin(5000)),
        CmdStatus::ValidationError
    );
    assert_eq!(
        h.set_param(RegParam::LMin(-1.0)),
        CmdStatus::ValidationError
    );
    assert_eq!(
        h.set_param(RegParam::LMin(f64::NAN)),
        CmdStatus::ValidationError
    );
    // lower above upper is inconsistent: the estimator refuses it.
    assert_eq!(
        h.set_param(RegParam::AlphaLowerDeg(10.0)),
        CmdStatus::ValidationError
    );
    assert_eq!(h.set_param(RegParam::Compensation(false)), CmdStatus::Ok);
    assert!(!h.comp.estimator().params().compensation);
    // With N_min = 50 the estimate comes sooner.
    cut(&mut h, 0, 60, 4.0, 5.0);
    kernel::assert_event!(h, RegEvent::EstimationStarted { .. });
}

#[test]
fn bad_samples_are_rejected_counted_and_reported() {
    let mut h = harness();
    cut(&mut h, 0, 10, 5.0, 5.0);
    cut(&mut h, 10, 3, 5.0, f64::NAN);
    kernel::assert_event!(h, RegEvent::SamplesRejected { .. });
    assert_eq!(h.tlm(RegTlm::Rejected), Some(3));
    // An invalid arm state is not sampled at all.
    let before = h.comp.estimator().counters().pushed;
    let arm = ArmState {
        valid: false,
        ..ArmState::default()
    };
    h.port(RegistrationComponent::on_arm_state, 0, &arm);
    h.schedule();
    assert_eq!(h.comp.estimator().counters().pushed, before);
    // And estimation goes on afterwards.
    cut(&mut h, 13, 320, 5.0, 5.0);
    assert!((h.tlm_last(RegTlm::AlphaEDeg) - 5.0).abs() < 1e-6);
}

#[test]
fn reset_empties_the_window() {
    let mut h = harness();
    cut(&mut h, 0, 320, 5.0, 5.0);
    assert_eq!(h.command(RegCmd::Reset {}), Some(CmdStatus::Ok));
    kernel::assert_event!(h, RegEvent::WasReset { .. });
    h.clear_history();
    cut(&mut h, 320, 5, 5.0, 5.0);
    assert!(!last_correction(&h).valid);
}

#[test]
fn readme_lists_the_current_commands_events_telemetry_and_parameters() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    kernel::docs::check_readme::<RegistrationComponent>(&path).unwrap();
}
