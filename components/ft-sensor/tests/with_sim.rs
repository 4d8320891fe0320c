//! The arm driver and the F/T sensor closed on the real simulator (no controller: the test
//! presses the cutter into the blanket by resolved rates of the nominal model). Checks the
//! conventions end to end: the sim's counts, sample counters and frames, the driver's
//! commands accepted by the sim, the tare in free air, and the normal force read at the tip
//! against the sim's true contact force.

// Test code: a failed unwrap or panic is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use arm_driver::{ArmDriver, ArmDriverEvent, ArmDriverOut};
use ft_sensor::{FtSensor, FtSensorCmd, FtSensorEvent, FtSensorOut, FtSensorParam};
use kernel::CmdStatus;
use kernel::harness::Harness;
use nalgebra::{Vector3, Vector6};
use sim::ik::rate_solve;
use sim::{JointCommand, Scenario, Sim};
use wam::{ArmState, FtCounts, JointFeedback, JointTarget, N_JOINTS, WamModel, Wrench};

struct Loop {
    sim: Sim,
    arm: Harness<ArmDriver>,
    ft: Harness<FtSensor>,
    state: ArmState,
    wrench: Wrench,
    /// Event names seen so far (the harnesses' histories are cleared every cycle).
    arm_events: Vec<ArmDriverEvent>,
    ft_events: Vec<FtSensorEvent>,
    /// The kernel's COMMAND_ARG_INVALID events of either instance.
    arg_invalid: usize,
    ft_responses: Vec<CmdStatus>,
}

impl Loop {
    fn new() -> Self {
        let sc =
            Scenario::from_toml_str(include_str!("../../../sim/scenarios/sweep_10.toml")).unwrap();
        let sim = Sim::new(&sc).unwrap();
        let model = *sim.nominal_model();
        let mut arm = Harness::new(ArmDriver::new(model).with_auto_enable(true));
        arm.load_defaults();
        let mut ft = Harness::new(FtSensor::new(
            *sim.scaling(),
            *sim.tool_mass(),
            model.tool.tip_m,
        ));
        ft.load_defaults();
        assert_eq!(ft.set_param(FtSensorParam::TareCycles(200)), CmdStatus::Ok);
        ft.clear_history();
        Self {
            sim,
            arm,
            ft,
            state: ArmState::default(),
            wrench: Wrench::default(),
            arm_events: Vec::new(),
            ft_events: Vec::new(),
            arg_invalid: 0,
            ft_responses: Vec::new(),
        }
    }

    /// One 1 ms cycle in the deployment's order: sim feedback, arm driver, F/T sensor, the
    /// "controller" (`target`), then the sim steps with the driver's command.
    fn cycle(&mut self, target: impl FnOnce(&ArmState, &Wrench) -> Option<JointTarget>) {
        let js = *self.sim.joint_state();
        let fb = JointFeedback {
            q: js.q,
            qd: js.qd,
            seq: js.seq,
        };
        self.arm.port(ArmDriver::on_feedback, 0, &fb);
        self.arm.schedule();
        for o in self.arm.take_sent() {
            if let ArmDriverOut::State(0, s) = o {
                self.state = s;
            }
        }
        let raw = *self.sim.ft_raw();
        let counts = FtCounts {
            counts: raw.counts.map(f64::from),
            saturated: raw.saturated,
            seq: raw.seq,
        };
        let s = self.state;
        self.ft.port(FtSensor::on_arm_state, 0, &s);
        self.ft.port(FtSensor::on_counts, 0, &counts);
        self.ft.schedule();
        for o in self.ft.take_sent() {
            let FtSensorOut::Wrench(p, w) = o;
            if p == 0 {
                self.wrench = w;
            }
        }
        if let Some(t) = target(&self.state, &self.wrench) {
            self.arm.port(ArmDriver::on_target, 0, &t);
        }
        // The arm driver's command half, after the "controller", in the same cycle.
        self.arm.phase(ArmDriver::actuate);
        let mut cmd = None;
        for o in self.arm.take_sent() {
            if let ArmDriverOut::Command(0, c) = o {
                cmd = Some(c);
            }
        }
        self.arm_events.extend(self.arm.emitted());
        self.ft_events.extend(self.ft.emitted());
        self.arg_invalid += self.arm.arg_invalid().len() + self.ft.arg_invalid().len();
        self.ft_responses
            .extend(self.ft.responses().iter().map(|r| r.status));
        self.arm.clear_history();
        self.ft.clear_history();
        let cmd = cmd.expect("the driver commands every cycle");
        self.sim
            .step(&JointCommand {
                q: cmd.q,
                qd: cmd.qd,
            })
            .expect("the sim accepts the driver's command");
    }
}

/// A target moving the tip along `-z_c` (into the surface) at `speed` m/s, orientation held.
fn press(s: &ArmState, speed: f64) -> JointTarget {
    let v = s.tip_r * Vector3::new(0.0, 0.0, -speed);
    let twist = Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0);
    let qd = rate_solve(
        &WamModel::nominal().jacobian(&s.q),
        &twist,
        &[0.0; N_JOINTS],
        0.01,
    )
    .unwrap();
    let mut q = s.q_cmd;
    for (qi, v) in q.iter_mut().zip(qd.iter()) {
        *qi += v * 1e-3;
    }
    JointTarget { q, qd }
}

#[test]
fn tare_in_free_air_then_pressing_reads_the_true_normal_force_at_the_tip() {
    let mut l = Loop::new();
    for _ in 0..20 {
        l.cycle(|_, _| None);
    }
    assert!(l.state.valid && l.state.enabled && l.wrench.valid);
    // Tare in free air.
    assert_eq!(l.ft.command(FtSensorCmd::Tare {}), None);
    let mut n = 0;
    while l.ft_responses.is_empty() {
        l.cycle(|_, _| None);
        n += 1;
        assert!(n <= 200);
    }
    assert_eq!(n, 200, "TARE_CYCLES cycles");
    assert_eq!(l.ft_responses, vec![CmdStatus::Ok]);
    for _ in 0..50 {
        l.cycle(|_, _| None);
    }
    assert!(
        l.wrench.f.norm() < 0.15,
        "free air after tare: {:?}",
        l.wrench.f
    );
    assert!(!l.sim.truth().in_contact);
    // Press at 5 mm/s until the sensor reads 5 N, then hold.
    let mut held = None;
    for _ in 0..4000 {
        l.cycle(|s, w| {
            if held.is_none() && w.f.z >= 5.0 {
                held = Some(JointTarget {
                    q: s.q_cmd,
                    qd: [0.0; N_JOINTS],
                });
            }
            Some(held.unwrap_or_else(|| press(s, 0.005)))
        });
    }
    assert!(held.is_some(), "contact made");
    let truth = l.sim.truth();
    assert!(truth.in_contact && !truth.dig_in);
    let f = truth.contact_force;
    let fz_true = Vector3::new(f[0], f[1], f[2]).dot(&truth.tip.r.column(2));
    let w = l.wrench;
    assert!(w.valid);
    assert!(w.f.z > 4.0, "pressing reads positive: {}", w.f.z);
    assert!(
        (w.f.z - fz_true).abs() < 0.25,
        "F/T {} N vs true {fz_true} N along z_c",
        w.f.z
    );
    // Nothing went wrong on the way.
    assert!(
        matches!(l.arm_events[..], [ArmDriverEvent::Enabled {}]),
        "arm driver events: {:?}",
        l.arm_events
    );
    assert!(
        matches!(l.ft_events[..], [FtSensorEvent::Tared { .. }]),
        "F/T sensor events: {:?}",
        l.ft_events
    );
    assert_eq!(l.arg_invalid, 0, "no command refused by the kernel");
}
