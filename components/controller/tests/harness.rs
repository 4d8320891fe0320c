//! The hybrid controller's specification, through the mocked-port harness: a valid arm state at
//! a known pose (the mocked arm does not move), a mocked wrench, operator motion, correction
//! and dig-in seen in the measurements; the joint targets are checked through FK of the target joints.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use controller::defs::{ControllerEvent, ControllerParam, ControllerTlm};
use controller::model::WamModel;
use controller::{ControllerCmd, ControllerOut, ControllerParams, HybridController, Mode};
use kernel::CmdStatus;
use kernel::harness::Harness;
use nalgebra::{Matrix3, Vector3};
use wam::{ArmState, Correction, JointTarget, Joints, MotionSetpoint, Wrench};

const Q0: Joints = [0.0, 0.6, 0.0, 1.9, 0.0, 0.65, 0.0];

fn arm_at(q: &Joints) -> ArmState {
    ArmState::at_rest(&WamModel::nominal(), q)
}

fn wrench(fx: f64, fz: f64) -> Wrench {
    Wrench {
        f: Vector3::new(fx, 0.0, fz),
        m: Vector3::zeros(),
        valid: true,
    }
}

/// The controller with its mocked inputs.
struct Rig {
    h: Harness<HybridController>,
    arm: ArmState,
    wrench: Wrench,
    motion: MotionSetpoint,
    corr: Correction,
}

impl Rig {
    fn new() -> Self {
        let mut h = Harness::new(HybridController::new(WamModel::nominal()));
        h.load_defaults();
        Self {
            h,
            arm: arm_at(&Q0),
            wrench: wrench(0.0, 0.0),
            motion: MotionSetpoint::default(),
            corr: Correction::default(),
        }
    }

    /// One 1 ms cycle: the inputs arrive, then the rate group schedules the controller.
    fn tick(&mut self) {
        self.h.advance_us(1000);
        let (a, w, m, c) = (self.arm, self.wrench, self.motion, self.corr);
        self.h.port(HybridController::on_arm_state, 0, &a);
        self.h.port(HybridController::on_wrench, 0, &w);
        self.h.port(HybridController::on_motion, 0, &m);
        self.h.port(HybridController::on_correction, 0, &c);
        self.h.schedule();
    }

    fn run(&mut self, n: usize) {
        for _ in 0..n {
            self.tick();
        }
    }

    fn mode(&self) -> Mode {
        self.h.comp.mode()
    }

    fn last_target(&self) -> JointTarget {
        match self.h.sent().last() {
            Some(ControllerOut::Target(0, t)) => *t,
            other => panic!("no target on port 0: {other:?}"),
        }
    }

    /// Tip displacement of FK(last target) from the start pose, in the start cutter frame.
    fn tip_moved(&self) -> Vector3<f64> {
        let m = WamModel::nominal();
        let p = m.fk(&self.last_target().q).p;
        self.arm.tip_r.transpose() * (p - self.arm.tip_p)
    }

    /// Rotation of FK(last target) from the start orientation, as a cutter-frame rotation vector.
    fn tip_rotated(&self) -> Vector3<f64> {
        let m = WamModel::nominal();
        let r = m.fk(&self.last_target().q).r;
        let rel: Matrix3<f64> = self.arm.tip_r.transpose() * r;
        nalgebra::Rotation3::from_matrix_unchecked(rel).scaled_axis()
    }

    /// START_CUT with the wrench at the desired force: approach ends at once, CUTTING.
    fn cutting(&mut self, speed: f64) {
        self.wrench = wrench(0.0, 5.0);
        self.run(2);
        assert_eq!(
            self.h.command(ControllerCmd::StartCut {
                speed_m_s: speed,
                length_m: 0.0
            }),
            Some(CmdStatus::Ok)
        );
        self.tick();
        assert_eq!(self.mode(), Mode::Cutting);
    }

    /// The (from, to, cause) of every MODE_CHANGED event so far.
    fn mode_changes(&self) -> Vec<(u8, u8, u8)> {
        self.h
            .emitted()
            .iter()
            .filter_map(|e| match *e {
                ControllerEvent::ModeChanged { from, to, cause } => Some((from, to, cause)),
                _ => None,
            })
            .collect()
    }
}

#[test]
fn no_target_before_a_valid_arm_state_then_idle_holds_the_measured_joints() {
    let mut r = Rig::new();
    r.arm.valid = false;
    r.arm_bad_then_good();
}

impl Rig {
    fn arm_bad_then_good(&mut self) {
        self.run(5);
        assert!(
            self.h.sent().is_empty(),
            "no target without a valid arm state"
        );
        self.arm.valid = true;
        self.tick();
        assert_eq!(self.mode(), Mode::Idle);
        assert_eq!(self.last_target().q, Q0);
        assert_eq!(self.last_target().qd, [0.0; 7]);
        self.run(10);
        assert_eq!(self.h.sent().len(), 11, "one target every cycle");
    }
}

#[test]
fn force_below_desired_moves_the_tip_along_minus_z_c() {
    let mut r = Rig::new();
    r.cutting(0.0);
    r.wrench = wrench(0.0, 3.0);
    r.run(200);
    let d = r.tip_moved();
    assert!(d.z < -0.5e-3, "pressed along -z_c: {d:?}");
    assert!(
        d.x.abs() < 1e-5 && d.y.abs() < 1e-5,
        "only along z_c: {d:?}"
    );
    assert!(r.h.tlm_last(ControllerTlm::Twist).v.z < 0.0);
    assert_eq!(r.h.tlm_last(ControllerTlm::ForceError), 2.0);
}

#[test]
fn force_above_desired_moves_the_tip_along_plus_z_c() {
    let mut r = Rig::new();
    r.cutting(0.0);
    r.wrench = wrench(0.0, 7.0);
    r.run(200);
    let d = r.tip_moved();
    assert!(d.z > 0.5e-3, "lifted along +z_c: {d:?}");
    assert!(
        d.x.abs() < 1e-5 && d.y.abs() < 1e-5,
        "only along z_c: {d:?}"
    );
}

#[test]
fn the_integral_term_saturates_and_does_not_wind_up_at_the_speed_limit() {
    let mut r = Rig::new();
    r.cutting(0.0);
    r.wrench = wrench(0.0, 4.5);
    r.run(2000);
    // 0.5 N of error for 2 s would integrate 1 N s (40 mm/s at ki = 0.04); the clamp holds the
    // integral's share of v_z at 8 mm/s, plus 1.5 mm/s from kp = 0.003.
    assert!(
        (r.h.tlm_last(ControllerTlm::IntegralTerm) + 0.008).abs() < 1e-12,
        "{}",
        r.h.tlm_last(ControllerTlm::IntegralTerm)
    );
    assert!(
        (r.h.tlm_last(ControllerTlm::Twist).v.z + 0.0095).abs() < 1e-9,
        "{}",
        r.h.tlm_last(ControllerTlm::Twist).v.z
    );
    // 1 N of error: kp e + the integral would pass the 10 mm/s limit; the integral stops
    // growing where the output saturates (7 mm/s), below its clamp.
    let mut r = Rig::new();
    r.cutting(0.0);
    r.wrench = wrench(0.0, 4.0);
    r.run(2000);
    let it = r.h.tlm_last(ControllerTlm::IntegralTerm);
    assert!(it > -0.0071 && it < -0.0069, "{it}");
    assert!(
        (r.h.tlm_last(ControllerTlm::Twist).v.z + 0.01).abs() < 1e-4,
        "at the limit, within one step"
    );
    // A large error saturates v_z by the P term alone: the integral does not grow at all.
    let mut r = Rig::new();
    r.cutting(0.0);
    assert_eq!(
        r.h.command(ControllerCmd::SetForce { force_n: 15.0 }),
        Some(CmdStatus::Ok)
    );
    r.wrench = wrench(0.0, 2.0);
    r.run(500);
    assert_eq!(
        r.h.tlm_last(ControllerTlm::Twist).v.z,
        -0.01,
        "at the normal speed limit"
    );
    assert_eq!(r.h.comp.force_integral(), 0.0);
}

#[test]
fn operator_vx_moves_the_tip_along_x_c() {
    let mut r = Rig::new();
    r.cutting(0.0);
    r.motion = MotionSetpoint {
        vx: 0.01,
        vy: 0.0,
        yaw_rate: 0.0,
        active: true,
    };
    r.run(500);
    let d = r.tip_moved();
    // 0.5 s at 10 mm/s, less the pose-feedback lag of the target joints (~1/30 s).
    assert!((d.x - 0.005).abs() < 0.5e-3, "{d:?}");
    assert!(d.y.abs() < 1e-5 && d.z.abs() < 1e-5, "{d:?}");
    assert!((r.h.comp.cut_distance() - 0.005).abs() < 2e-5);
    // An inactive stream does not move the tip.
    r.motion.active = false;
    r.run(10);
    assert_eq!(r.h.tlm_last(ControllerTlm::Twist).v.x, 0.0);
}

#[test]
fn start_cut_speed_overrides_the_operator_and_the_cut_stops_at_its_length() {
    let mut r = Rig::new();
    r.wrench = wrench(0.0, 5.0);
    r.run(2);
    assert_eq!(
        r.h.command(ControllerCmd::StartCut {
            speed_m_s: 0.02,
            length_m: 0.01
        }),
        Some(CmdStatus::Ok)
    );
    r.run(2);
    assert_eq!(r.h.tlm_last(ControllerTlm::Twist).v.x, 0.02);
    r.run(600);
    assert_eq!(r.mode(), Mode::Hold);
    let d = kernel::assert_event!(r.h, ControllerEvent::CutComplete { distance_m } => distance_m);
    assert!((d - 0.01).abs() < 1e-9);
    assert_eq!(r.mode_changes().last(), Some(&(3, 1, 2)));
}

#[test]
fn the_fixture_lets_the_operator_move_inside_the_band_and_pulls_back_outside() {
    let mut r = Rig::new();
    r.cutting(0.0);
    // Inside the 2 mm band the operator's vy passes unchanged.
    r.motion = MotionSetpoint {
        vx: 0.0,
        vy: 0.004,
        yaw_rate: 0.0,
        active: true,
    };
    r.run(100);
    assert_eq!(r.h.tlm_last(ControllerTlm::Twist).v.y, 0.004);
    assert!((r.h.tlm_last(ControllerTlm::LateralError) - 0.0004).abs() < 1e-5);
    // Pushing on for 2 s: held at the band's edge.
    r.run(2000);
    let lat = r.h.tlm_last(ControllerTlm::LateralError);
    assert!(lat > 0.0019 && lat < 0.0021, "held at the band: {lat}");
    // The band shrinks to 0.5 mm: the spring pulls the tip back, against no operator motion.
    r.motion.vy = 0.0;
    assert_eq!(
        r.h.set_param(ControllerParam::FixtureHalfWidth(0.0005)),
        CmdStatus::Ok
    );
    kernel::assert_event!(r.h, ControllerEvent::FixtureSet { .. });
    r.tick();
    assert!(
        r.h.tlm_last(ControllerTlm::Twist).v.y < -0.005,
        "pulled back: {}",
        r.h.tlm_last(ControllerTlm::Twist).v.y
    );
    r.run(2000);
    let lat = r.h.tlm_last(ControllerTlm::LateralError);
    assert!((lat - 0.0005).abs() < 1e-5, "back at the new band: {lat}");
    assert!(r.tip_moved().y < 0.0006);
}

#[test]
fn a_correction_rate_rotates_the_commanded_orientation_about_y_c_at_that_rate() {
    let mut r = Rig::new();
    r.cutting(0.0);
    r.corr = Correction {
        omega: Vector3::new(0.0, 0.01, 0.0),
        alpha_e: 0.1,
        valid: true,
        ..Correction::default()
    };
    r.run(1000);
    let rot = r.tip_rotated();
    // 1 s at 0.01 rad/s; the target joints lag the commanded pose by about 1/30 s.
    assert!((rot.y - 0.01).abs() < 0.0005, "{rot:?}");
    assert!(rot.x.abs() < 1e-6 && rot.z.abs() < 1e-6, "{rot:?}");
    assert_eq!(r.h.tlm_last(ControllerTlm::CorrWy), 0.01);
    // The tip stays where it was: the rotation is about the cutter tip.
    assert!(r.tip_moved().norm() < 1e-5, "{:?}", r.tip_moved());
    // About x_c too, when the correction gives it.
    r.corr.omega = Vector3::new(0.005, 0.0, 0.0);
    r.run(1000);
    let rot = r.tip_rotated();
    assert!((rot.x - 0.005).abs() < 0.0005, "{rot:?}");
    // Disabled: no more rotation.
    assert_eq!(
        r.h.command(ControllerCmd::SetCorrection { enabled: false }),
        Some(CmdStatus::Ok)
    );
    r.run(100);
    let before = r.tip_rotated();
    r.run(1000);
    assert!((r.tip_rotated() - before).norm() < 1e-5);
    assert_eq!(r.h.tlm_last(ControllerTlm::CorrWx), 0.0);
}

#[test]
fn the_operator_yaw_rate_turns_the_cutter_about_z_c() {
    let mut r = Rig::new();
    r.cutting(0.0);
    r.motion = MotionSetpoint {
        vx: 0.0,
        vy: 0.0,
        yaw_rate: 0.1,
        active: true,
    };
    r.run(500);
    let rot = r.tip_rotated();
    assert!((rot.z - 0.05).abs() < 0.005, "{rot:?}");
}

#[test]
fn force_over_the_limit_stops_and_retracts_then_holds() {
    let mut r = Rig::new();
    r.cutting(0.01);
    r.wrench = wrench(0.0, 25.0);
    r.tick();
    assert_eq!(r.mode(), Mode::Retract);
    let f = kernel::assert_event!(r.h, ControllerEvent::ForceLimit { force_n, .. } => force_n);
    assert_eq!(f, 25.0);
    assert_eq!(r.mode_changes().last(), Some(&(3, 4, 4)));
    assert_eq!(
        r.h.tlm_last(ControllerTlm::Twist).v.x,
        0.0,
        "motion stopped"
    );
    assert!(
        r.h.tlm_last(ControllerTlm::Twist).v.z > 0.0,
        "moving off along +z_c"
    );
    // 10 mm at 10 mm/s, then HOLD.
    r.wrench = wrench(0.0, 0.0);
    r.run(1005);
    assert_eq!(r.mode(), Mode::Hold);
    kernel::assert_event!(r.h, ControllerEvent::RetractDone { .. });
    assert_eq!(r.mode_changes().last(), Some(&(4, 1, 3)));
    let d = r.tip_moved();
    assert!((d.z - 0.01).abs() < 5e-4, "{d:?}");
}

#[test]
fn contact_lost_while_cutting_is_counted_and_re_acquired_by_approaching_again() {
    let mut r = Rig::new();
    r.cutting(0.02);
    r.run(100);
    let cut = r.h.comp.cut_distance();
    assert!(cut > 1e-3, "{cut}");
    r.wrench = wrench(0.0, 0.1);
    r.run(150);
    assert_eq!(r.mode(), Mode::Cutting, "a short loss is tolerated");
    r.run(60);
    assert_eq!(r.mode(), Mode::Approach);
    kernel::assert_event!(r.h, ControllerEvent::ContactLost { .. });
    assert_eq!(r.mode_changes().last(), Some(&(3, 2, 5)));
    assert_eq!(r.h.comp.contact_losses(), 1);
    assert_eq!(r.h.tlm_last(ControllerTlm::ContactLosses), 1);
    // Approaching again at the re-acquire speed, no motion along x_c meanwhile.
    r.run(5);
    let tw = r.h.tlm_last(ControllerTlm::Twist);
    assert_eq!(tw.v.z, -ControllerParams::DEFAULTS.reacquire_speed);
    assert_eq!(tw.v.x, 0.0);
    let during = r.h.comp.cut_distance();
    // Contact again: the same cut goes on (its distance kept).
    r.wrench = wrench(0.0, 1.5);
    r.tick();
    assert_eq!(r.mode(), Mode::Cutting);
    assert_eq!(r.mode_changes().last(), Some(&(2, 3, 1)));
    r.wrench = wrench(0.0, 5.0);
    r.run(100);
    assert!(r.h.comp.cut_distance() > during + 1e-3, "{during}");
    assert!(during >= cut);
    // A loss during the re-acquiring approach that finds nothing ends in HOLD.
    r.wrench = wrench(0.0, 0.1);
    r.run(300);
    assert_eq!(r.mode(), Mode::Approach);
    r.run(4500);
    assert_eq!(r.mode(), Mode::Hold);
    kernel::assert_event!(r.h, ControllerEvent::ApproachFailed { .. });
    assert_eq!(r.h.comp.contact_losses(), 2);
}

#[test]
fn the_surface_slope_is_fed_forward_and_the_speed_limit_follows_the_cut_speed() {
    let p = ControllerParams::DEFAULTS;
    // At 4.2 cm/s the force loop may move 1 cm/s + 4.2 tan(25 deg) cm/s along z_c.
    let lim = controller::controller::normal_speed_limit(&p, 0.042);
    assert!((lim - (0.01 + 0.042 * 25f64.to_radians().tan())).abs() < 1e-12);
    assert_eq!(controller::controller::normal_speed_limit(&p, 0.0), 0.01);
    // Registration's plate normal: the plate is x_c turned 18 deg about y_c (falling away
    // along +x_c); at the desired force the force loop is quiet, so v_z is the feed-forward.
    let mut r = Rig::new();
    r.cutting(0.03);
    let a = 18f64.to_radians();
    let n_c = Vector3::new(a.sin(), 0.0, a.cos());
    r.corr = Correction {
        normal_base: r.arm.tip_r * n_c,
        normal_valid: true,
        ..Correction::default()
    };
    r.run(10);
    let tw = r.h.tlm_last(ControllerTlm::Twist);
    assert!((tw.v.z + 0.03 * a.tan()).abs() < 2e-4, "{tw:?}");
    assert_eq!(r.h.tlm_last(ControllerTlm::SlopeSource), 2);
    assert!((r.h.tlm_last(ControllerTlm::SurfaceSlope) - a.tan()).abs() < 1e-6);
    // A lower steepest slope (a parameter) clamps the 18 deg plate's to it.
    assert_eq!(
        r.h.set_param(ControllerParam::MaxSurfaceSlopeDeg(10.0)),
        CmdStatus::Ok
    );
    r.run(10);
    let clamped = r.h.tlm_last(ControllerTlm::SurfaceSlope);
    assert!(
        (clamped - 10f64.to_radians().tan()).abs() < 1e-12,
        "{clamped}"
    );
    // Off by parameter: no feed-forward.
    assert_eq!(
        r.h.set_param(ControllerParam::SlopeFeedForward(false)),
        CmdStatus::Ok
    );
    r.run(10);
    assert!(r.h.tlm_last(ControllerTlm::Twist).v.z.abs() < 2e-4);
}

#[test]
fn without_registration_the_slope_comes_from_the_contact_path() {
    let mut r = Rig::new();
    r.cutting(0.02);
    // The force below the desired one: the loop presses (v_z < 0) while moving along x_c,
    // a path that descends; after half a SLOPE_LENGTH of travel its slope is fed forward.
    r.wrench = wrench(0.0, 4.0);
    r.run(100);
    assert_eq!(r.h.tlm_last(ControllerTlm::SlopeSource), 0);
    r.run(300);
    assert_eq!(r.h.tlm_last(ControllerTlm::SlopeSource), 1);
    assert!(r.h.tlm_last(ControllerTlm::SurfaceSlope) > 0.0);
}

#[test]
fn a_dig_in_seen_in_the_tangential_force_retracts() {
    let mut r = Rig::new();
    r.cutting(0.0);
    // mu f_n + F_c = 3.5 N; 12 N is within the 10 N margin, 20 N is not.
    r.wrench = wrench(12.0, 5.0);
    r.run(200);
    assert_eq!(r.mode(), Mode::Cutting);
    r.wrench = wrench(20.0, 5.0);
    r.run(45);
    assert_eq!(r.mode(), Mode::Cutting, "must persist 50 ms");
    r.run(10);
    assert_eq!(r.mode(), Mode::Retract);
    assert_eq!(
        kernel::assert_event!(r.h, ControllerEvent::DigIn { source, .. } => source),
        1
    );
    // Cutting -> retract, cause dig-in.
    assert_eq!(r.mode_changes().last(), Some(&(3, 4, 6)));
}

#[test]
fn a_stalled_tip_with_rising_normal_force_is_a_dig_in() {
    let mut r = Rig::new();
    r.cutting(0.01);
    // The mocked arm never moves (qd = 0): stalled. At the desired force that is no dig-in.
    r.run(1000);
    assert_eq!(r.mode(), Mode::Cutting);
    r.wrench = wrench(0.0, 9.0);
    r.run(290);
    assert_eq!(r.mode(), Mode::Cutting);
    r.run(20);
    assert_eq!(r.mode(), Mode::Retract);
    assert_eq!(
        kernel::assert_event!(r.h, ControllerEvent::DigIn { source, .. } => source),
        2
    );
    // A tip that moves as commanded is no stall, whatever the force.
    let mut r = Rig::new();
    r.cutting(0.01);
    let j = WamModel::nominal().jacobian(&r.arm.q);
    let jv = j.fixed_rows::<3>(0).into_owned();
    let pinv = jv.pseudo_inverse(1e-12).unwrap();
    let qd = pinv * (r.arm.tip_r.column(0) * 0.01);
    r.arm.qd.copy_from_slice(qd.as_slice());
    r.arm.tip_v = jv * qd;
    r.wrench = wrench(0.0, 9.0);
    r.run(1000);
    assert_eq!(r.mode(), Mode::Cutting);
}

#[test]
fn an_invalid_or_nan_arm_state_faults_freezes_the_target_and_needs_a_stop() {
    let mut r = Rig::new();
    r.cutting(0.01);
    r.run(50);
    r.arm.q[2] = f64::NAN;
    r.tick();
    let frozen = r.last_target();
    assert_eq!(r.mode(), Mode::Fault);
    kernel::assert_event!(r.h, ControllerEvent::ArmStateInvalid { .. });
    assert_eq!(r.mode_changes().last(), Some(&(3, 5, 7)));
    r.run(10);
    assert_eq!(r.last_target().q, frozen.q, "target frozen");
    assert_eq!(r.last_target().qd, [0.0; 7]);
    assert_eq!(
        kernel::count_events!(r.h, ControllerEvent::ArmStateInvalid { .. }),
        1,
        "one event per episode"
    );
    assert_eq!(
        r.h.command(ControllerCmd::Stop {}),
        Some(CmdStatus::ExecutionError)
    );
    assert_eq!(
        r.h.command(ControllerCmd::StartCut {
            speed_m_s: 0.0,
            length_m: 0.0
        }),
        Some(CmdStatus::ExecutionError)
    );
    // valid = false is the same.
    r.arm = arm_at(&Q0);
    r.arm.valid = false;
    r.run(3);
    assert_eq!(r.mode(), Mode::Fault);
    // Healthy again: still FAULT until STOP, then IDLE.
    r.arm.valid = true;
    r.run(3);
    assert_eq!(r.mode(), Mode::Fault);
    assert_eq!(r.h.command(ControllerCmd::Stop {}), Some(CmdStatus::Ok));
    assert_eq!(r.mode(), Mode::Idle);
    r.tick();
    assert_eq!(r.last_target().q, Q0);
}

#[test]
fn an_invalid_or_nan_wrench_while_cutting_holds() {
    let mut r = Rig::new();
    r.cutting(0.0);
    r.wrench.f.z = f64::NAN;
    r.tick();
    assert_eq!(r.mode(), Mode::Hold);
    kernel::assert_event!(r.h, ControllerEvent::WrenchInvalid { .. });
    assert_eq!(r.mode_changes().last(), Some(&(3, 1, 8)));
    assert!(r.last_target().q.iter().all(|v| v.is_finite()));
    // No cut can start on a bad wrench.
    assert_eq!(
        r.h.command(ControllerCmd::StartCut {
            speed_m_s: 0.0,
            length_m: 0.0
        }),
        Some(CmdStatus::ExecutionError)
    );
    let mut r = Rig::new();
    r.cutting(0.0);
    r.wrench.valid = false;
    r.tick();
    assert_eq!(r.mode(), Mode::Hold);
}

#[test]
fn nan_motion_or_correction_is_ignored_with_an_event() {
    let mut r = Rig::new();
    r.cutting(0.0);
    r.motion = MotionSetpoint {
        vx: f64::NAN,
        vy: 0.0,
        yaw_rate: 0.0,
        active: true,
    };
    r.corr = Correction {
        omega: Vector3::new(0.0, f64::NAN, 0.0),
        alpha_e: 0.0,
        valid: true,
        ..Correction::default()
    };
    r.run(100);
    assert_eq!(r.mode(), Mode::Cutting);
    let ports: Vec<u8> =
        r.h.emitted()
            .iter()
            .filter_map(|e| match *e {
                ControllerEvent::InputInvalid { port } => Some(port),
                _ => None,
            })
            .collect();
    assert!(ports.contains(&0) && ports.contains(&1));
    assert!(ports.len() <= 10, "throttled");
    assert_eq!(r.h.tlm_last(ControllerTlm::Twist).v.x, 0.0);
    assert_eq!(r.h.tlm_last(ControllerTlm::Twist).w.y, 0.0);
    assert!(r.last_target().q.iter().all(|v| v.is_finite()));
}

#[test]
fn commands_are_validated() {
    use ControllerCmd as C;
    let mut r = Rig::new();
    r.wrench = wrench(0.0, 0.0);
    r.run(2);
    let v = Some(CmdStatus::ValidationError);
    let nan = f64::NAN;
    for c in [
        C::StartCut {
            speed_m_s: nan,
            length_m: 0.0,
        },
        C::StartCut {
            speed_m_s: 0.0,
            length_m: nan,
        },
        C::StartCut {
            speed_m_s: -0.01,
            length_m: 0.0,
        },
        C::StartCut {
            speed_m_s: 1.0,
            length_m: 0.0,
        },
        C::StartCut {
            speed_m_s: 0.0,
            length_m: -1.0,
        },
        C::SetForce { force_n: nan },
        C::SetForce { force_n: 0.0 },
        C::SetForce { force_n: 25.0 },
        C::SetForceProfile {
            mean_n: nan,
            amplitude_n: 1.0,
            period_s: 4.0,
        },
        C::SetForceProfile {
            mean_n: 5.0,
            amplitude_n: nan,
            period_s: 4.0,
        },
        C::SetForceProfile {
            mean_n: 5.0,
            amplitude_n: 1.0,
            period_s: nan,
        },
        C::SetForceProfile {
            mean_n: 5.0,
            amplitude_n: 6.0,
            period_s: 4.0,
        },
        C::SetForceProfile {
            mean_n: 5.0,
            amplitude_n: 1.0,
            period_s: 0.0,
        },
        C::SetForceProfile {
            mean_n: 15.0,
            amplitude_n: 6.0,
            period_s: 4.0,
        },
        C::Jog {
            dx_m: nan,
            dy_m: 0.0,
            dz_m: 0.0,
        },
        C::Jog {
            dx_m: 0.0,
            dy_m: 0.05,
            dz_m: 0.0,
        },
        C::Retract { distance_m: nan },
        C::Retract { distance_m: 0.0 },
        C::Retract { distance_m: 0.5 },
    ] {
        assert_eq!(r.h.command(c.clone()), v, "{c:?}");
    }
    assert_eq!(r.mode(), Mode::Idle, "nothing happened");
    assert_eq!(r.h.comp.desired_force(0.0), 5.0);
    // Valid ones.
    assert_eq!(
        r.h.command(C::SetForceProfile {
            mean_n: 5.0,
            amplitude_n: 2.0,
            period_s: 4.0
        }),
        Some(CmdStatus::Ok)
    );
    kernel::assert_event!(r.h, ControllerEvent::ForceSet { .. });
    assert_eq!(r.h.command(C::Stop {}), Some(CmdStatus::Ok));
    assert_eq!(
        r.h.command(C::StartCut {
            speed_m_s: 0.0,
            length_m: 0.0
        }),
        Some(CmdStatus::Ok)
    );
    assert_eq!(
        r.h.command(C::StartCut {
            speed_m_s: 0.0,
            length_m: 0.0
        }),
        Some(CmdStatus::Busy)
    );
    assert_eq!(
        r.h.command(C::Jog {
            dx_m: 0.001,
            dy_m: 0.0,
            dz_m: 0.0
        }),
        Some(CmdStatus::Busy)
    );
    // Bad parameter values are refused by the kernel's range check.
    assert_eq!(
        r.h.set_param(ControllerParam::ForceKp(f64::NAN)),
        CmdStatus::ValidationError
    );
    assert_eq!(
        r.h.set_param(ControllerParam::ForceLimit(0.0)),
        CmdStatus::ValidationError
    );
    assert_eq!(
        r.h.set_param(ControllerParam::ForceKp(0.003)),
        CmdStatus::Ok
    );
}

#[test]
fn a_sinusoidal_profile_drives_the_desired_force() {
    let mut r = Rig::new();
    r.cutting(0.0);
    assert_eq!(
        r.h.command(ControllerCmd::SetForceProfile {
            mean_n: 5.0,
            amplitude_n: 2.0,
            period_s: 4.0
        }),
        Some(CmdStatus::Ok)
    );
    r.run(1000);
    assert!(
        (r.h.tlm_last(ControllerTlm::DesiredForce) - 7.0).abs() < 1e-6,
        "a quarter period later"
    );
    r.run(2000);
    assert!((r.h.tlm_last(ControllerTlm::DesiredForce) - 3.0).abs() < 1e-6);
}

#[test]
fn jog_moves_the_tip_in_the_cutter_frame_and_answers_when_done() {
    let mut r = Rig::new();
    r.run(2);
    assert_eq!(
        r.h.command(ControllerCmd::Jog {
            dx_m: 0.003,
            dy_m: -0.004,
            dz_m: 0.0
        }),
        None,
        "pending"
    );
    assert_eq!(r.mode(), Mode::Hold);
    assert_eq!(r.mode_changes(), vec![(0, 1, 0)]);
    r.run(900);
    assert!(r.h.responses().is_empty(), "5 mm at 5 mm/s takes 1 s");
    r.run(150);
    assert!(
        r.h.responses().last().unwrap().status == CmdStatus::Ok && r.h.responses().len() == 1,
        "{:?}",
        r.h.responses()
    );
    kernel::assert_event!(r.h, ControllerEvent::JogDone { .. });
    r.run(200);
    let d = r.tip_moved();
    assert!(
        (d - Vector3::new(0.003, -0.004, 0.0)).norm() < 2e-5,
        "{d:?}"
    );
    // A jog cut short by STOP fails.
    assert_eq!(
        r.h.command(ControllerCmd::Jog {
            dx_m: 0.01,
            dy_m: 0.0,
            dz_m: 0.0
        }),
        None
    );
    r.run(10);
    assert_eq!(r.h.command(ControllerCmd::Stop {}), Some(CmdStatus::Ok));
    let st: Vec<CmdStatus> = r.h.responses().iter().map(|x| x.status).collect();
    assert_eq!(
        st[st.len() - 2..],
        [CmdStatus::ExecutionError, CmdStatus::Ok]
    );
}

#[test]
fn approach_moves_down_until_contact_or_gives_up() {
    let mut r = Rig::new();
    r.run(2);
    assert_eq!(
        r.h.command(ControllerCmd::StartCut {
            speed_m_s: 0.0,
            length_m: 0.0
        }),
        Some(CmdStatus::Ok)
    );
    r.run(250);
    assert_eq!(r.mode(), Mode::Approach);
    assert_eq!(r.h.tlm_last(ControllerTlm::Twist).v.z, -0.005);
    assert!(r.tip_moved().z < -4e-4);
    r.wrench = wrench(0.0, 1.5);
    r.tick();
    assert_eq!(r.mode(), Mode::Cutting);
    kernel::assert_event!(r.h, ControllerEvent::ContactMade { .. });
    // No contact within the approach distance: HOLD.
    let mut r = Rig::new();
    assert_eq!(
        r.h.set_param(ControllerParam::ApproachMaxDistance(0.001)),
        CmdStatus::Ok
    );
    r.run(2);
    assert_eq!(
        r.h.command(ControllerCmd::StartCut {
            speed_m_s: 0.0,
            length_m: 0.0
        }),
        Some(CmdStatus::Ok)
    );
    // 1 mm at the 5 mm/s approach speed: 200 cycles.
    r.run(199);
    assert_eq!(r.mode(), Mode::Approach);
    r.run(3);
    assert_eq!(r.mode(), Mode::Hold);
    kernel::assert_event!(r.h, ControllerEvent::ApproachFailed { .. });
}

#[test]
fn a_disabled_drive_returns_to_idle() {
    let mut r = Rig::new();
    r.cutting(0.0);
    r.arm.enabled = false;
    r.tick();
    assert_eq!(r.mode(), Mode::Idle);
    kernel::assert_event!(r.h, ControllerEvent::DriveDisabled { .. });
    assert_eq!(r.last_target().q, Q0, "IDLE targets the measured joints");
    assert_eq!(
        r.h.command(ControllerCmd::StartCut {
            speed_m_s: 0.0,
            length_m: 0.0
        }),
        Some(CmdStatus::ExecutionError)
    );
}

#[test]
fn every_mode_change_has_its_event() {
    let mut r = Rig::new();
    r.cutting(0.0); // IDLE -> APPROACH -> CUTTING
    assert_eq!(r.h.command(ControllerCmd::Stop {}), Some(CmdStatus::Ok)); // -> HOLD
    assert_eq!(
        r.h.command(ControllerCmd::Retract { distance_m: 0.001 }),
        Some(CmdStatus::Ok)
    ); // -> RETRACT
    r.wrench = wrench(0.0, 0.0);
    r.run(200); // -> HOLD
    r.arm.valid = false;
    r.tick(); // -> FAULT
    r.arm.valid = true;
    r.tick(); // still FAULT: a fault needs a STOP
    assert_eq!(r.h.command(ControllerCmd::Stop {}), Some(CmdStatus::Ok)); // -> IDLE
    let changes = r.mode_changes();
    let modes: Vec<(u8, u8)> = changes.iter().map(|c| (c.0, c.1)).collect();
    assert_eq!(
        modes,
        vec![(0, 2), (2, 3), (3, 1), (1, 4), (4, 1), (1, 5), (5, 0)]
    );
    // The mode channel saw exactly these modes, in this order.
    let tlm: Vec<u8> = r.h.tlm_history(ControllerTlm::Mode);
    let mut dedup = tlm.clone();
    dedup.dedup();
    let mut want = vec![0u8];
    want.extend(changes.iter().map(|c| c.1));
    assert_eq!(dedup, want);
}

#[test]
fn the_null_space_pushes_a_joint_away_from_its_limit_without_moving_the_tip() {
    let mut q = Q0;
    q[0] = 2.6 - 0.1; // inside the avoidance zone of joint 1's upper limit
    let mut r = Rig::new();
    r.arm = arm_at(&q);
    r.run(2);
    assert_eq!(r.h.command(ControllerCmd::Stop {}), Some(CmdStatus::Ok));
    assert_eq!(
        r.h.command(ControllerCmd::Jog {
            dx_m: 0.0,
            dy_m: 0.0,
            dz_m: 0.0
        }),
        None
    );
    r.run(1000);
    let t = r.last_target();
    assert!(
        t.q[0] < q[0] - 0.01,
        "joint 1 moved off its limit: {}",
        t.q[0]
    );
    let m = WamModel::nominal();
    let tip = m.fk(&t.q);
    assert!((tip.p - r.arm.tip_p).norm() < 1e-5, "tip held");
    assert!((tip.r - r.arm.tip_r).norm() < 1e-4, "orientation held");
    assert!(r.h.tlm_last(ControllerTlm::IkError) < 1e-5);
}

#[test]
fn readme_lists_the_current_ports_commands_events_telemetry_and_parameters() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    kernel::docs::check_readme::<HybridController>(&path).unwrap();
}

#[test]
fn the_commanded_pose_does_not_run_away_when_the_joints_cannot_follow() {
    let mut r = Rig::new();
    assert_eq!(
        r.h.set_param(ControllerParam::MaxJointSpeed(0.01)),
        CmdStatus::Ok
    );
    r.cutting(0.05);
    r.run(2000);
    // 50 mm/s asked, the joints limited to 0.01 rad/s: the commanded tip stays within 5 mm
    // of FK of the targets instead of running 10 cm ahead.
    kernel::assert_event!(r.h, ControllerEvent::PoseLimited { .. });
    let m = WamModel::nominal();
    let fk = m.fk(&r.last_target().q).p;
    let cmd = r.h.comp.commanded_pose().p;
    assert!((cmd - fk).norm() <= 0.005 + 5e-5, "{}", (cmd - fk).norm());
    assert!(r.h.tlm_last(ControllerTlm::IkError) <= 0.005 + 1e-9);
    assert!(
        r.tip_moved().x > 0.005,
        "still moving, at what the joints allow"
    );
    assert_eq!(r.mode(), Mode::Cutting);
}

#[test]
fn holding_is_guarded_too_and_idle_is_not_a_task() {
    let mut r = Rig::new();
    // IDLE: no task, a dig-in-like tangential force or a high force changes nothing (the
    // arm is not driven).
    r.wrench = wrench(40.0, 30.0);
    r.run(10);
    assert_eq!(r.mode(), Mode::Idle);
    kernel::assert_no_event!(r.h, ControllerEvent::DigIn { .. });
    kernel::assert_no_event!(r.h, ControllerEvent::ForceLimit { .. });
    // HOLD: a force over the limit retracts.
    r.wrench = wrench(0.0, 0.0);
    assert_eq!(
        r.h.command(ControllerCmd::Jog {
            dx_m: 0.0,
            dy_m: 0.0,
            dz_m: 0.0
        }),
        None
    );
    r.run(5);
    assert_eq!(r.mode(), Mode::Hold);
    r.wrench = wrench(0.0, 30.0);
    r.tick();
    assert_eq!(r.mode(), Mode::Retract);
    kernel::assert_event!(r.h, ControllerEvent::ForceLimit { .. });
    // A tangential force far over the friction model in HOLD is no dig-in (the tool does
    // not cut): nothing but the measurements could say so, and they say it only in a cut.
    let mut r = Rig::new();
    r.run(2);
    assert_eq!(
        r.h.command(ControllerCmd::Jog {
            dx_m: 0.0,
            dy_m: 0.0,
            dz_m: 0.0
        }),
        None
    );
    r.run(2);
    r.wrench = wrench(40.0, 2.0);
    r.run(200);
    assert_eq!(r.mode(), Mode::Hold);
    kernel::assert_no_event!(r.h, ControllerEvent::DigIn { .. });
}

#[test]
fn retract_command_moves_off_along_plus_z_c_by_its_distance() {
    let mut r = Rig::new();
    r.run(2);
    assert_eq!(
        r.h.command(ControllerCmd::Retract { distance_m: 0.004 }),
        Some(CmdStatus::Ok)
    );
    assert_eq!(r.mode(), Mode::Retract);
    r.run(399);
    assert_eq!(r.mode(), Mode::Retract);
    r.run(2);
    assert_eq!(r.mode(), Mode::Hold);
    r.run(300);
    let d = r.tip_moved();
    assert!((d - Vector3::new(0.0, 0.0, 0.004)).norm() < 2e-5, "{d:?}");
    assert_eq!(
        kernel::assert_event!(r.h, ControllerEvent::RetractDone { .. }),
        ControllerEvent::RetractDone { distance_m: 0.004 }
    );
}

#[test]
fn correction_switch_is_reported_in_events_and_telemetry() {
    let mut r = Rig::new();
    r.run(2);
    assert_eq!(r.h.tlm(ControllerTlm::CorrectionEnabled), Some(true));
    assert_eq!(
        r.h.command(ControllerCmd::SetCorrection { enabled: false }),
        Some(CmdStatus::Ok)
    );
    r.tick();
    assert_eq!(r.h.tlm(ControllerTlm::CorrectionEnabled), Some(false));
    assert_eq!(
        kernel::assert_event!(r.h, ControllerEvent::CorrectionSet { .. }),
        ControllerEvent::CorrectionSet { enabled: false }
    );
}

#[test]
fn the_redundant_degree_of_freedom_returns_to_the_comfortable_posture() {
    let m = WamModel::nominal();
    let mut r = Rig::new();
    r.run(2); // comfort = Q0, the first valid posture
    // Move along the self-motion manifold (same tip pose, another elbow angle).
    let mut q1 = Q0;
    for _ in 0..30 {
        let j = m.jacobian(&q1);
        let pinv = j.pseudo_inverse(1e-12).unwrap();
        let proj = nalgebra::SMatrix::<f64, 7, 7>::identity() - pinv * j;
        let n = proj * nalgebra::SVector::<f64, 7>::from_element(1.0);
        let n = n / n.norm();
        for i in 0..7 {
            q1[i] += 0.01 * n[i];
        }
    }
    let away: f64 = (0..7).map(|i| (q1[i] - Q0[i]).powi(2)).sum::<f64>().sqrt();
    assert!(away > 0.25, "{away}");
    r.arm = arm_at(&q1);
    r.run(2); // IDLE follows the measured joints
    assert_eq!(r.last_target().q, q1);
    assert_eq!(
        r.h.command(ControllerCmd::Jog {
            dx_m: 0.0,
            dy_m: 0.0,
            dz_m: 0.0
        }),
        None
    );
    r.run(6000);
    let t = r.last_target().q;
    let back: f64 = (0..7).map(|i| (t[i] - Q0[i]).powi(2)).sum::<f64>().sqrt();
    assert!(back < 0.1 * away, "returned from {away} to {back} rad");
    let tip = m.fk(&t);
    assert!(
        (tip.p - r.arm.tip_p).norm() < 1e-4,
        "tip held: {:?}",
        tip.p - r.arm.tip_p
    );
}
