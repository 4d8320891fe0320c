//! The arm driver's specification, through the mocked-port harness: the hardware side is a
//! perfect servo (each cycle's feedback is the previous command) unless a test feeds its own.
//! A cycle is the driver's two halves, `schedule` (feedback in, states out) then `actuate`
//! (target in, command out), as the flight rate group runs them.

// Test code: a failed unwrap or panic is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use arm_driver::model::{HOME, WamModel};
use arm_driver::{
    ArmDriver, ArmDriverCmd, ArmDriverEvent, ArmDriverOut, ArmDriverParam, ArmDriverTlm, CYCLE_S,
    FaultReason, Mode, N_STATE_PORTS,
};
use kernel::CmdStatus;
use kernel::harness::{Harness, Record};
use wam::{ArmState, JointCmd, JointFeedback, JointTarget, Joints, N_JOINTS};

/// A pose well inside the limits.
const Q0: Joints = [0.3, 0.7, -0.2, 1.5, 0.1, 0.4, -0.6];

/// The harness, the hardware's sample counter and what the "servo" measures.
struct Rig {
    h: Harness<ArmDriver>,
    seq: u64,
    q: Joints,
}

impl Rig {
    fn new() -> Self {
        Self::with(ArmDriver::new(WamModel::nominal()))
    }

    fn with(d: ArmDriver) -> Self {
        let mut h = Harness::new(d);
        h.load_defaults();
        Self { h, seq: 0, q: Q0 }
    }

    /// An enabled driver that has seen one good feedback at `Q0`.
    fn enabled() -> Self {
        let mut r = Self::new();
        r.cycle();
        assert_eq!(r.h.command(ArmDriverCmd::Enable {}), Some(CmdStatus::Ok));
        r.h.clear_history();
        r
    }

    /// Sends feedback `q` with a fresh counter.
    fn feed(&mut self, q: Joints) {
        self.seq += 1;
        let fb = JointFeedback {
            q,
            qd: [0.0; N_JOINTS],
            seq: self.seq,
        };
        self.h.port(ArmDriver::on_feedback, 0, &fb);
    }

    /// Both halves of a cycle: `schedule` (the reading half), then `actuate` (the command
    /// half).
    fn step(&mut self) {
        self.h.schedule();
        self.h.phase(ArmDriver::actuate);
    }

    /// One cycle with a perfect servo: feedback = the measured position, then both halves;
    /// the measured position becomes the command just sent. Returns that command.
    fn cycle(&mut self) -> Option<JointCmd> {
        let q = self.q;
        let start = self.h.history().len();
        self.feed(q);
        self.step();
        self.h.advance_us(1000);
        let cmd = self.h.history()[start..]
            .iter()
            .rev()
            .find_map(|r| match r {
                Record::Sent(ArmDriverOut::Command(0, c)) => Some(*c),
                _ => None,
            });
        if let Some(c) = cmd {
            self.q = c.q;
        }
        cmd
    }

    fn target(&mut self, q: Joints, qd: Joints) {
        let t = JointTarget { q, qd };
        self.h.port(ArmDriver::on_target, 0, &t);
    }

    /// Runs `n` cycles re-sending the target `q` after each (as the controller does).
    fn track(&mut self, q: Joints, n: usize) -> Vec<JointCmd> {
        let mut out = Vec::new();
        for _ in 0..n {
            self.target(q, [0.0; N_JOINTS]);
            if let Some(c) = self.cycle() {
                out.push(c);
            }
        }
        out
    }
}

fn commands(h: &Harness<ArmDriver>) -> Vec<JointCmd> {
    h.sent()
        .into_iter()
        .filter_map(|o| match o {
            ArmDriverOut::Command(0, c) => Some(*c),
            _ => None,
        })
        .collect()
}

fn last_command(h: &Harness<ArmDriver>) -> Option<JointCmd> {
    commands(h).last().copied()
}

fn states(h: &Harness<ArmDriver>) -> Vec<(usize, ArmState)> {
    h.sent()
        .into_iter()
        .filter_map(|o| match o {
            ArmDriverOut::State(p, s) => Some((*p, *s)),
            _ => None,
        })
        .collect()
}

fn last_state(h: &Harness<ArmDriver>) -> ArmState {
    states(h).last().expect("a state was sent").1
}

fn max_abs_diff(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn status_of_last_response(h: &Harness<ArmDriver>) -> CmdStatus {
    h.responses().last().expect("a response").status
}

// ---------------------------------------------------------------------------------------
// Normal flow
// ---------------------------------------------------------------------------------------

#[test]
fn feedback_in_gives_the_state_once_on_its_one_port_with_the_nominal_fk() {
    let mut r = Rig::new();
    let m = WamModel::nominal();
    r.feed(Q0);
    r.step();
    let st = states(&r.h);
    assert_eq!(
        st.iter().map(|(p, _)| *p).collect::<Vec<_>>(),
        vec![0],
        "one state, fanned out by the topology"
    );
    let fr = m.fk_frames(&Q0);
    let tip = m.fk(&Q0);
    for (_, s) in &st {
        assert_eq!(s.q, Q0);
        assert!((s.tip_p - tip.p).norm() < 1e-12);
        assert!((s.tip_r - tip.r).norm() < 1e-12);
        assert!((s.sensor_r - fr.sensor.r).norm() < 1e-12);
        // At rest: no tip velocity.
        assert_eq!(s.tip_v, nalgebra::Vector3::zeros());
        assert!(s.valid);
        assert!(!s.enabled, "the driver starts disabled");
        assert_eq!(s.q_cmd, Q0);
    }
    // Disabled: it holds the measured position.
    assert_eq!(last_command(&r.h).expect("a command").q, Q0);
    // Telemetry: joints and tip.
    assert_eq!(r.h.tlm_last(ArmDriverTlm::Q), Q0);
    let pose = r.h.tlm_last(ArmDriverTlm::TipPose);
    let p = [pose.p.x, pose.p.y, pose.p.z];
    for (got, want) in p.iter().zip(tip.p.iter()) {
        assert!((got - want).abs() < 1e-12, "tip position {p:?}");
    }
    let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        pose.q.w, pose.q.x, pose.q.y, pose.q.z,
    ));
    assert!(
        (pose.q.w.powi(2) + pose.q.x.powi(2) + pose.q.y.powi(2) + pose.q.z.powi(2) - 1.0).abs()
            < 1e-12
    );
    assert!(pose.q.w >= 0.0);
    assert!(
        (q.to_rotation_matrix().into_inner() - tip.r).norm() < 1e-12,
        "the quaternion is the tip's orientation"
    );
    assert_eq!(r.h.tlm(ArmDriverTlm::Enabled), Some(false));
    assert_eq!(r.h.tlm(ArmDriverTlm::Faulted), Some(false));
    assert_eq!(r.h.tlm(ArmDriverTlm::Mode), Some(Mode::Disabled as u8));
}

#[test]
fn schedule_sends_only_the_states_and_actuate_only_the_command() {
    let mut r = Rig::enabled();
    r.feed(Q0);
    r.h.schedule();
    let out = r.h.take_sent();
    assert_eq!(out.len(), N_STATE_PORTS);
    assert!(out.iter().all(|o| matches!(o, ArmDriverOut::State(..))));
    r.h.phase(ArmDriver::actuate);
    let out = r.h.take_sent();
    assert_eq!(out.len(), 1);
    assert!(matches!(out[0], ArmDriverOut::Command(0, _)));
}

#[test]
fn a_target_given_between_the_halves_is_commanded_in_the_same_cycle() {
    // The controller runs between `schedule` and `actuate`: its target for the reading of
    // this cycle is the command of this cycle (no cycle of delay).
    let mut r = Rig::enabled();
    let mut q = Q0;
    q[1] += 0.0004; // within one cycle's step
    r.feed(Q0);
    r.h.schedule();
    r.h.clear_history();
    r.target(q, [0.0; N_JOINTS]);
    r.h.phase(ArmDriver::actuate);
    assert_eq!(last_command(&r.h).expect("a command").q, q);
    // And the state of the next cycle reports it as the command the hardware applies.
    r.feed(q);
    r.h.schedule();
    assert_eq!(last_state(&r.h).q_cmd, q);
}

#[test]
fn without_feedback_no_command_goes_out_and_the_state_is_invalid() {
    let mut r = Rig::new();
    for _ in 0..3 {
        r.step();
    }
    assert!(commands(&r.h).is_empty());
    let st = states(&r.h);
    assert_eq!(st.len(), 3, "one state per cycle");
    assert!(st.iter().all(|(_, s)| !s.valid));
    assert!(r.h.events().is_empty());
}

#[test]
fn enabled_driver_forwards_a_reachable_target_with_its_feed_forward() {
    let mut r = Rig::enabled();
    kernel::assert_no_event!(r.h, ArmDriverEvent::Fault { .. });
    let mut q = Q0;
    q[0] += 0.0005; // within one cycle's step at 1 rad/s
    let qd = [0.1, 0.0, 0.0, 0.0, 0.0, 0.0, -0.2];
    r.target(q, qd);
    let c = r.cycle().expect("a command");
    assert_eq!(c.q, q);
    assert_eq!(c.qd, qd);
    // The next reading half reports it as the command the hardware applied.
    r.feed(q);
    r.h.schedule();
    let s = last_state(&r.h);
    assert!(s.enabled && s.valid);
    assert_eq!(s.q_cmd, q);
}

#[test]
fn enable_emits_an_event_and_holds_where_commanded() {
    let mut r = Rig::new();
    r.cycle();
    let mut far = Q0;
    far[0] += 0.2;
    r.target(far, [0.0; N_JOINTS]);
    assert_eq!(r.h.command(ArmDriverCmd::Enable {}), Some(CmdStatus::Ok));
    kernel::assert_event!(r.h, ArmDriverEvent::Enabled { .. });
    // A target sent before ENABLE is dropped: the arm holds until a new one comes.
    let c = r.cycle().expect("a command");
    assert_eq!(c.q, Q0);
    assert_eq!(r.h.tlm(ArmDriverTlm::Enabled), Some(true));
    assert_eq!(r.h.tlm(ArmDriverTlm::Mode), Some(Mode::Enabled as u8));
}

#[test]
fn the_joint_speed_limit_bounds_each_step_of_the_command() {
    let mut r = Rig::enabled();
    let mut far = Q0;
    far[3] += 0.05; // 50 steps at 1 rad/s
    far[5] -= 0.02;
    let cmds = r.track(far, 60);
    let mut prev = Q0;
    for c in &cmds {
        let step = max_abs_diff(&c.q, &prev);
        assert!(step <= 1.0 * CYCLE_S + 1e-12, "step {step}");
        prev = c.q;
    }
    // While rate-limited, the feed-forward is the step's speed, not the target's.
    assert!((cmds[0].qd[3] - 1.0).abs() < 1e-9);
    assert!((cmds[0].qd[5] + 1.0).abs() < 1e-9);
    assert!((cmds[10].q[3] - (Q0[3] + 11.0 * CYCLE_S)).abs() < 1e-9);
    assert!(
        max_abs_diff(&cmds.last().unwrap().q, &far) < 1e-12,
        "arrives"
    );
}

// ---------------------------------------------------------------------------------------
// Soft joint limits
// ---------------------------------------------------------------------------------------

#[test]
fn a_target_beyond_a_soft_limit_is_clamped_with_one_joint_limit_event() {
    let mut r = Rig::enabled();
    let m = WamModel::nominal();
    let upper = m.limits[1].max - 0.05;
    let mut t = Q0;
    t[1] = 2.5; // beyond the hard limit too
    let cmds = r.track(t, 2000);
    let last = cmds.last().unwrap();
    assert!((last.q[1] - upper).abs() < 1e-12, "held at the soft limit");
    assert!(cmds.iter().all(|c| c.q[1] <= upper + 1e-12));
    assert_eq!(
        kernel::count_events!(r.h, ArmDriverEvent::JointLimit { .. }),
        1,
        "one event while it stays clamped"
    );
    assert_eq!(
        kernel::assert_event!(r.h, ArmDriverEvent::JointLimit { .. }),
        ArmDriverEvent::JointLimit { joint: 2, q: 2.5 }
    );
    assert_eq!(r.h.tlm(ArmDriverTlm::LimitHits), Some(1));
    // Back inside, then out again: a second event.
    r.track(Q0, 5);
    t[1] = -2.4;
    r.track(t, 5);
    assert_eq!(
        kernel::count_events!(r.h, ArmDriverEvent::JointLimit { .. }),
        2
    );
    assert_eq!(r.h.tlm(ArmDriverTlm::LimitHits), Some(2));
    assert!(
        kernel::count_events!(r.h, ArmDriverEvent::Fault { .. }) == 0,
        "a limit is not a fault"
    );
}

#[test]
fn every_command_stays_inside_the_soft_limits_even_starting_outside() {
    // The measured position starts inside the margin of joint 4's upper limit.
    let m = WamModel::nominal();
    let mut r = Rig::new();
    let mut q = Q0;
    q[3] = m.limits[3].max - 0.01;
    r.q = q;
    r.cycle();
    assert_eq!(r.h.command(ArmDriverCmd::Enable {}), Some(CmdStatus::Ok));
    let cmds = r.track(q, 100);
    let upper = m.limits[3].max - 0.05;
    assert!((cmds.last().unwrap().q[3] - upper).abs() < 1e-12);
    for w in cmds.windows(2) {
        assert!(
            max_abs_diff(&w[0].q, &w[1].q) <= CYCLE_S + 1e-12,
            "moved in at the speed limit"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Faults
// ---------------------------------------------------------------------------------------

#[test]
fn nan_feedback_faults_and_holds_the_last_good_position_until_enable() {
    let mut r = Rig::enabled();
    let mut t = Q0;
    t[0] += 0.0004;
    r.track(t, 3);
    let good = r.q;
    r.h.clear_history();
    // The hardware reports a NaN.
    let mut bad = good;
    bad[2] = f64::NAN;
    r.feed(bad);
    r.step();
    assert_eq!(
        kernel::assert_event!(r.h, ArmDriverEvent::Fault { .. }),
        ArmDriverEvent::Fault {
            reason: FaultReason::FeedbackNotFinite as u8
        }
    );
    assert_eq!(r.h.comp.fault(), Some(FaultReason::FeedbackNotFinite));
    let c = last_command(&r.h).expect("still commanding");
    assert_eq!(c.q, good, "holds the last good position");
    assert!(c.q.iter().all(|x| x.is_finite()));
    let s = last_state(&r.h);
    assert!(!s.valid && !s.enabled);
    assert_eq!(s.q, good, "the state keeps the last good joints");
    assert_eq!(r.h.tlm(ArmDriverTlm::Faulted), Some(true));
    assert_eq!(r.h.tlm(ArmDriverTlm::FaultCount), Some(1));
    // ENABLE is refused while the data are bad.
    assert_eq!(
        r.h.command(ArmDriverCmd::Enable {}),
        Some(CmdStatus::ExecutionError)
    );
    // Good data again: still faulted, targets ignored, it keeps cycling.
    let mut far = good;
    far[0] += 0.3;
    let cmds = r.track(far, 20);
    assert_eq!(cmds.len(), 20, "a command every cycle");
    assert!(
        cmds.iter().all(|c| c.q == good),
        "targets ignored while faulted"
    );
    assert_eq!(states(&r.h).len() % 3, 0);
    assert!(!last_state(&r.h).valid);
    assert_eq!(
        kernel::count_events!(r.h, ArmDriverEvent::Fault { .. }),
        1,
        "one event per fault"
    );
    // ENABLE clears the fault; tracking resumes from the hold.
    assert_eq!(r.h.command(ArmDriverCmd::Enable {}), Some(CmdStatus::Ok));
    kernel::assert_event!(r.h, ArmDriverEvent::Enabled { .. });
    let cmds = r.track(far, 5);
    assert!(cmds.last().unwrap().q[0] > good[0]);
    assert!(last_state(&r.h).valid);
    assert_eq!(r.h.tlm(ArmDriverTlm::Faulted), Some(false));
}

#[test]
fn infinite_velocity_feedback_is_a_fault_too() {
    let mut r = Rig::enabled();
    r.seq += 1;
    let fb = JointFeedback {
        q: Q0,
        qd: [0.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0],
        seq: r.seq,
    };
    r.h.port(ArmDriver::on_feedback, 0, &fb);
    r.step();
    kernel::assert_event!(r.h, ArmDriverEvent::Fault { .. });
    assert_eq!(r.h.comp.fault(), Some(FaultReason::FeedbackNotFinite));
}

#[test]
fn stale_feedback_trips_the_watchdog_after_stale_cycles() {
    let mut r = Rig::enabled();
    let mut t = Q0;
    t[6] += 0.0003;
    r.track(t, 2);
    let held = r.q;
    r.h.clear_history();
    // The hardware stops: the driver keeps seeing the same sample (default: 5 cycles).
    for _ in 0..4 {
        r.step();
    }
    kernel::assert_no_event!(r.h, ArmDriverEvent::Fault { .. });
    assert!(last_state(&r.h).valid, "4 repeats are tolerated");
    assert_eq!(r.h.tlm(ArmDriverTlm::StaleCount), Some(4));
    r.step();
    assert_eq!(
        kernel::assert_event!(r.h, ArmDriverEvent::Fault { .. }),
        ArmDriverEvent::Fault {
            reason: FaultReason::FeedbackStale as u8
        }
    );
    assert!(!last_state(&r.h).valid);
    assert_eq!(last_command(&r.h).unwrap().q, held);
    assert_eq!(
        r.h.command(ArmDriverCmd::Enable {}),
        Some(CmdStatus::ExecutionError),
        "refused while stale"
    );
    // Data flow again: ENABLE recovers.
    r.cycle();
    assert_eq!(r.h.command(ArmDriverCmd::Enable {}), Some(CmdStatus::Ok));
    r.cycle();
    assert!(last_state(&r.h).valid);
    assert_eq!(r.h.comp.fault(), None);
}

#[test]
fn the_watchdog_length_is_a_parameter() {
    let mut r = Rig::enabled();
    assert_eq!(r.h.set_param(ArmDriverParam::StaleCycles(2)), CmdStatus::Ok);
    r.step();
    kernel::assert_no_event!(r.h, ArmDriverEvent::Fault { .. });
    r.step();
    kernel::assert_event!(r.h, ArmDriverEvent::Fault { .. });
    assert_eq!(
        r.h.set_param(ArmDriverParam::StaleCycles(0)),
        CmdStatus::ValidationError
    );
}

#[test]
fn a_nan_target_faults_and_holds() {
    let mut r = Rig::enabled();
    let mut t = Q0;
    t[4] = f64::NAN;
    r.target(t, [0.0; N_JOINTS]);
    let c = r.cycle().expect("a command");
    assert_eq!(
        kernel::assert_event!(r.h, ArmDriverEvent::Fault { .. }),
        ArmDriverEvent::Fault {
            reason: FaultReason::TargetNotFinite as u8
        }
    );
    assert_eq!(c.q, Q0, "holds");
    assert!(c.qd.iter().all(|v| *v == 0.0));
    // Good targets are ignored until ENABLE.
    let mut far = Q0;
    far[0] += 0.01;
    let cmds = r.track(far, 5);
    assert!(cmds.iter().all(|c| c.q == Q0));
    assert!(!last_state(&r.h).valid);
    assert_eq!(r.h.command(ArmDriverCmd::Enable {}), Some(CmdStatus::Ok));
    let cmds = r.track(far, 5);
    assert!(cmds.last().unwrap().q[0] > Q0[0]);
}

#[test]
fn an_infinite_feed_forward_is_a_nan_target_fault() {
    let mut r = Rig::enabled();
    let mut qd = [0.0; N_JOINTS];
    qd[1] = f64::NEG_INFINITY;
    r.target(Q0, qd);
    r.cycle();
    assert_eq!(r.h.comp.fault(), Some(FaultReason::TargetNotFinite));
}

// ---------------------------------------------------------------------------------------
// Disable
// ---------------------------------------------------------------------------------------

#[test]
fn disabled_holds_the_position_measured_when_disabling_and_ignores_targets() {
    let mut r = Rig::enabled();
    let mut t = Q0;
    t[0] += 0.01;
    r.track(t, 5);
    // The servo lags: the measured position differs from the command.
    let mut measured = r.q;
    measured[0] -= 0.002;
    r.feed(measured);
    r.step();
    assert_eq!(r.h.command(ArmDriverCmd::Disable {}), Some(CmdStatus::Ok));
    kernel::assert_event!(r.h, ArmDriverEvent::Disabled { .. });
    r.q = measured;
    let cmds = r.track(t, 10);
    assert_eq!(
        cmds.last().unwrap().q,
        measured,
        "holds the measured position"
    );
    let s = last_state(&r.h);
    assert!(s.valid && !s.enabled);
    assert_eq!(r.h.tlm(ArmDriverTlm::Enabled), Some(false));
    // A NaN target while disabled is ignored (targets are not used).
    let mut bad = t;
    bad[0] = f64::NAN;
    r.target(bad, [0.0; N_JOINTS]);
    r.cycle();
    kernel::assert_no_event!(r.h, ArmDriverEvent::Fault { .. });
}

// ---------------------------------------------------------------------------------------
// Commands
// ---------------------------------------------------------------------------------------

#[test]
fn home_pends_then_answers_ok_at_the_home_pose() {
    let mut r = Rig::enabled();
    let home = r.h.comp.home_pose();
    // libbarrett's home has joint 4 at 3.14, beyond the soft limit: clamped.
    let m = WamModel::nominal();
    assert_eq!(home[3], m.limits[3].max - 0.05);
    assert_eq!(home[1], HOME[1]);
    assert_eq!(
        r.h.command(ArmDriverCmd::Home { speed_rad_s: 0.5 }),
        None,
        "pending"
    );
    kernel::assert_event!(r.h, ArmDriverEvent::HomeStarted { .. });
    assert_eq!(r.h.comp.mode(), Mode::Homing);
    let dist = max_abs_diff(&home, &Q0);
    let expect_cycles = (dist / (0.5 * CYCLE_S)).ceil() as usize;
    let mut prev = Q0;
    let mut n = 0;
    // Targets are ignored while homing.
    while r.h.responses().is_empty() {
        r.h.clear_history(); // keep only the last cycle's records
        r.target(Q0, [0.0; N_JOINTS]);
        let c = r.cycle().unwrap();
        assert!(max_abs_diff(&c.q, &prev) <= 0.5 * CYCLE_S + 1e-12);
        if r.h.responses().is_empty() {
            assert!(
                !last_state(&r.h).enabled,
                "not accepting targets while homing"
            );
        }
        prev = c.q;
        n += 1;
        assert!(n < 100_000);
    }
    assert_eq!(status_of_last_response(&r.h), CmdStatus::Ok);
    kernel::assert_event!(r.h, ArmDriverEvent::HomeDone { .. });
    assert_eq!(r.q, home);
    assert!(
        (n as i64 - expect_cycles as i64).abs() <= 1,
        "{n} vs {expect_cycles}"
    );
    assert_eq!(r.h.comp.mode(), Mode::Enabled);
    // It stays home until a new target comes.
    let c = r.cycle().unwrap();
    assert_eq!(c.q, home);
}

#[test]
fn home_interrupted_by_disable_answers_execution_error() {
    let mut r = Rig::enabled();
    assert_eq!(r.h.command(ArmDriverCmd::Home { speed_rad_s: 0.5 }), None);
    for _ in 0..10 {
        r.cycle();
    }
    let measured = last_state(&r.h).q;
    assert_eq!(r.h.command(ArmDriverCmd::Disable {}), Some(CmdStatus::Ok));
    let rs = r.h.responses();
    assert_eq!(rs.len(), 2);
    assert_eq!(rs[0].status, CmdStatus::ExecutionError, "the HOME");
    assert_eq!(rs[1].status, CmdStatus::Ok, "the DISABLE");
    assert_eq!(
        kernel::assert_event!(r.h, ArmDriverEvent::HomeAborted { .. }),
        ArmDriverEvent::HomeAborted { reason: 1 }
    );
    for _ in 0..3 {
        r.cycle();
    }
    assert_eq!(r.q, measured, "disabled: holds the measured position");
}

#[test]
fn home_interrupted_by_a_fault_answers_execution_error() {
    let mut r = Rig::enabled();
    assert_eq!(r.h.command(ArmDriverCmd::Home { speed_rad_s: 1.0 }), None);
    for _ in 0..10 {
        r.cycle();
    }
    let mut bad = r.q;
    bad[0] = f64::NAN;
    r.feed(bad);
    r.step();
    kernel::assert_event!(r.h, ArmDriverEvent::Fault { .. });
    assert_eq!(
        kernel::assert_event!(r.h, ArmDriverEvent::HomeAborted { .. }),
        ArmDriverEvent::HomeAborted { reason: 2 }
    );
    assert_eq!(status_of_last_response(&r.h), CmdStatus::ExecutionError);
    assert_ne!(r.h.comp.mode(), Mode::Homing);
}

#[test]
fn home_times_out_when_the_arm_does_not_get_there() {
    let mut r = Rig::enabled();
    assert_eq!(
        r.h.set_param(ArmDriverParam::HomeSettleS(0.1)),
        CmdStatus::Ok
    );
    r.h.clear_history();
    assert_eq!(r.h.command(ArmDriverCmd::Home { speed_rad_s: 1.0 }), None);
    // The arm is stuck at Q0 (the feedback never moves).
    let mut n = 0;
    while r.h.responses().is_empty() {
        r.h.clear_history();
        r.feed(Q0);
        r.step();
        n += 1;
        assert!(n < 20_000);
    }
    assert_eq!(status_of_last_response(&r.h), CmdStatus::ExecutionError);
    assert_eq!(
        kernel::assert_event!(r.h, ArmDriverEvent::HomeAborted { .. }),
        ArmDriverEvent::HomeAborted { reason: 3 }
    );
    let dist = max_abs_diff(&r.h.comp.home_pose(), &Q0);
    let expect = ((dist / 1.0 + 0.1) / CYCLE_S).ceil() as i64;
    assert!((n as i64 - expect).abs() <= 2, "{n} vs {expect}");
}

#[test]
fn home_checks_its_speed_and_the_drive_state() {
    let mut r = Rig::new();
    r.cycle();
    // Disabled: cannot home.
    assert_eq!(
        r.h.command(ArmDriverCmd::Home { speed_rad_s: 0.5 }),
        Some(CmdStatus::ExecutionError)
    );
    r.h.command(ArmDriverCmd::Enable {});
    for bad in [f64::NAN, 0.0, -0.1, 1.01, f64::INFINITY] {
        assert_eq!(
            r.h.command(ArmDriverCmd::Home { speed_rad_s: bad }),
            Some(CmdStatus::ValidationError),
            "{bad}"
        );
    }
    assert_eq!(r.h.command(ArmDriverCmd::Home { speed_rad_s: 0.2 }), None);
    assert_eq!(
        r.h.command(ArmDriverCmd::Home { speed_rad_s: 0.2 }),
        Some(CmdStatus::Busy)
    );
}

#[test]
fn the_limit_parameters_validate_and_apply() {
    let mut r = Rig::enabled();
    for p in [
        ArmDriverParam::MarginRad(f64::NAN),
        ArmDriverParam::MaxSpeedRadS(f64::NAN),
        ArmDriverParam::MarginRad(-0.01),
        ArmDriverParam::MarginRad(1.01),
        ArmDriverParam::MaxSpeedRadS(0.005),
        ArmDriverParam::MaxSpeedRadS(4.1),
    ] {
        assert_eq!(r.h.set_param(p), CmdStatus::ValidationError, "{p:?}");
    }
    assert_eq!(r.h.comp.limits(), (0.05, 1.0), "unchanged");
    assert_eq!(r.h.set_param(ArmDriverParam::MarginRad(0.2)), CmdStatus::Ok);
    assert_eq!(
        r.h.set_param(ArmDriverParam::MaxSpeedRadS(0.25)),
        CmdStatus::Ok
    );
    kernel::assert_event!(r.h, ArmDriverEvent::LimitsSet { .. });
    let m = WamModel::nominal();
    assert_eq!(
        r.h.comp.soft_limits(1),
        (m.limits[1].min + 0.2, m.limits[1].max - 0.2)
    );
    // The new speed limit bounds the step.
    let mut far = Q0;
    far[0] += 0.1;
    let cmds = r.track(far, 3);
    assert!((cmds[2].q[0] - (Q0[0] + 3.0 * 0.25 * CYCLE_S)).abs() < 1e-12);
    // The new margin clamps.
    let mut t = Q0;
    t[1] = 1.9;
    let cmds = r.track(t, 5000);
    assert!((cmds.last().unwrap().q[1] - (m.limits[1].max - 0.2)).abs() < 1e-12);
}

#[test]
fn parameters_are_range_checked_and_applied() {
    let mut r = Rig::enabled();
    assert_eq!(
        r.h.set_param(ArmDriverParam::MaxSpeedRadS(5.0)),
        CmdStatus::ValidationError
    );
    assert_eq!(
        r.h.set_param(ArmDriverParam::MaxSpeedRadS(2.0)),
        CmdStatus::Ok
    );
    assert_eq!(r.h.set_param(ArmDriverParam::MarginRad(0.1)), CmdStatus::Ok);
    assert_eq!(r.h.comp.limits(), (0.1, 2.0));
    let mut far = Q0;
    far[2] += 0.1;
    let cmds = r.track(far, 1);
    assert!((cmds[0].q[2] - (Q0[2] + 2.0 * CYCLE_S)).abs() < 1e-12);
}

#[test]
fn the_command_ranges_match_the_parameter_ranges() {
    use kernel::ParamSet;
    let d = arm_driver::ArmDriverParam::DEFS;
    assert_eq!((d[0].min.as_f64(), d[0].max.as_f64()), (0.0, 1.0));
    assert_eq!((d[1].min.as_f64(), d[1].max.as_f64()), (0.01, 4.0));
}

#[test]
fn auto_enable_enables_on_the_first_good_feedback() {
    let mut r = Rig::with(ArmDriver::new(WamModel::nominal()).with_auto_enable(true));
    r.step();
    kernel::assert_no_event!(r.h, ArmDriverEvent::Enabled { .. });
    let mut t = Q0;
    t[0] += 0.0005;
    r.cycle();
    kernel::assert_event!(r.h, ArmDriverEvent::Enabled { .. });
    r.target(t, [0.0; N_JOINTS]);
    assert_eq!(r.cycle().unwrap().q, t);
}

#[test]
fn the_driver_keeps_cycling_through_faults_with_one_state_and_one_command_each_cycle() {
    let mut r = Rig::enabled();
    for k in 0..50 {
        let mut q = r.q;
        if k % 7 == 3 {
            q[k % N_JOINTS] = f64::NAN;
        }
        r.h.clear_history();
        r.feed(q);
        r.step();
        assert_eq!(states(&r.h).len(), 1);
        assert_eq!(commands(&r.h).len(), 1);
        assert!(last_command(&r.h).unwrap().q.iter().all(|x| x.is_finite()));
    }
}

#[test]
fn home_completes_from_any_start_pose() {
    let m = WamModel::nominal();
    let mut s = 9u64;
    for _ in 0..20 {
        let mut q = [0.0; N_JOINTS];
        for (i, x) in q.iter_mut().enumerate() {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            let (lo, hi) = (m.limits[i].min + 0.05, m.limits[i].max - 0.05);
            *x = lo + (hi - lo) * u;
        }
        let mut r = Rig::new();
        r.q = q;
        r.cycle();
        r.h.command(ArmDriverCmd::Enable {});
        r.h.clear_history();
        assert_eq!(r.h.command(ArmDriverCmd::Home { speed_rad_s: 1.0 }), None);
        let home = r.h.comp.home_pose();
        let expect = (max_abs_diff(&home, &q) / CYCLE_S).ceil() as usize;
        let mut n = 0;
        while r.h.responses().is_empty() {
            r.h.clear_history();
            r.cycle();
            n += 1;
            assert!(
                n <= expect + 2,
                "homing from {q:?} did not end in {n} cycles"
            );
        }
        assert_eq!(status_of_last_response(&r.h), CmdStatus::Ok);
        assert_eq!(r.q, home);
    }
}

#[test]
fn a_moving_target_within_the_speed_limit_is_followed_exactly() {
    let mut r = Rig::enabled();
    let mut t = Q0;
    for k in 0..200 {
        // 0.5 rad/s on joint 1, -0.3 rad/s on joint 6.
        t[0] = Q0[0] + 0.5e-3 * f64::from(k + 1);
        t[5] = Q0[5] - 0.3e-3 * f64::from(k + 1);
        let mut qd = [0.0; N_JOINTS];
        qd[0] = 0.5;
        qd[5] = -0.3;
        r.target(t, qd);
        let c = r.cycle().unwrap();
        assert_eq!(c.q, t, "cycle {k}");
        assert_eq!(c.qd, qd);
    }
}

/// A tiny homing speed (inside the declared 0 ..= 4 rad/s) once overflowed the homing
/// cycle count (`+ 1` on a saturated count); it now saturates and homing goes on.
#[test]
fn a_tiny_home_speed_does_not_overflow() {
    let mut r = Rig::enabled();
    assert_eq!(
        r.h.command(ArmDriverCmd::Home {
            speed_rad_s: 1e-300
        }),
        None
    );
    for _ in 0..3 {
        r.target(Q0, [0.0; N_JOINTS]);
        let _ = r.cycle();
    }
}
