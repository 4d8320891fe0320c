//! The simulator component, through the mocked-port harness: it steps on its rate-group
//! input, reports feedback, counts and dig-in on its ports, refuses bad commands without
//! integrating them, and injects faults on command.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::CmdStatus;
use kernel::harness::Harness;
use sim::Scenario;
use sim_hw::{SimCmd, SimComponent, SimOut};
use wam::JointCmd;

fn scenario() -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../sim/scenarios/sweep_10.toml"
    );
    Scenario::load(std::path::Path::new(path)).unwrap()
}

fn harness() -> Harness<SimComponent> {
    Harness::new(SimComponent::new(&scenario()).unwrap())
}

fn step(h: &mut Harness<SimComponent>) -> Vec<SimOut> {
    h.advance_us(1000);
    h.schedule();
    h.take_sent()
}

#[test]
fn each_cycle_sends_feedback_counts_and_dig_in_on_port_zero() {
    let mut h = harness();
    let out = step(&mut h);
    assert_eq!(out.len(), 3);
    assert!(
        matches!(out[0], SimOut::Feedback(0, fb) if fb.q == *h.comp.sim().start_q() || fb.seq > 0)
    );
    assert!(matches!(out[1], SimOut::Ft(0, ft) if ft.counts.iter().all(|c| c.is_finite())));
    assert!(matches!(out[2], SimOut::DigIn(0, false)));
    assert!(h.tlm("TrueAlphaDeg").is_some());
}

#[test]
fn the_arm_follows_joint_commands() {
    let mut h = harness();
    let mut q = *h.comp.sim().start_q();
    q[0] += 0.01;
    h.invoke(|c, ctx| c.on_joint_cmd(ctx, 0, &JointCmd { q, qd: [0.0; 7] }));
    for _ in 0..500 {
        step(&mut h);
    }
    let js = h.comp.sim().joint_state();
    assert!(
        (js.q[0] - q[0]).abs() < 1e-3,
        "joint 1 at {} for {}",
        js.q[0],
        q[0]
    );
}

#[test]
fn a_nan_command_is_refused_with_an_event_and_not_integrated() {
    let mut h = harness();
    let before = h.comp.sim().joint_state().q;
    let mut q = before;
    q[2] = f64::NAN;
    h.invoke(|c, ctx| c.on_joint_cmd(ctx, 0, &JointCmd { q, qd: [0.0; 7] }));
    for _ in 0..10 {
        step(&mut h);
    }
    h.assert_event("CommandRefused");
    let after = h.comp.sim().joint_state().q;
    assert!(after.iter().all(|x| x.is_finite()));
    assert!((after[2] - before[2]).abs() < 1e-3);
}

#[test]
fn injected_faults_show_on_the_ports_and_end() {
    let mut h = harness();
    step(&mut h);
    assert_eq!(
        h.command(SimCmd::InjectFault {
            kind: 1,
            duration_s: 0.01
        }),
        Some(CmdStatus::Ok)
    );
    let out = step(&mut h);
    assert!(matches!(out[1], SimOut::Ft(0, ft) if ft.counts[2].is_nan()));
    for _ in 0..20 {
        step(&mut h);
    }
    let out = step(&mut h);
    assert!(matches!(out[1], SimOut::Ft(0, ft) if ft.counts[2].is_finite()));
    // Stale encoders repeat the last reading.
    h.command(SimCmd::InjectFault {
        kind: 3,
        duration_s: 1.0,
    });
    let a = step(&mut h);
    let b = step(&mut h);
    let seq = |o: &SimOut| {
        if let SimOut::Feedback(_, fb) = o {
            fb.seq
        } else {
            unreachable!()
        }
    };
    assert_eq!(seq(&a[0]), seq(&b[0]));
    assert_eq!(
        h.command(SimCmd::InjectFault {
            kind: 9,
            duration_s: 1.0
        }),
        Some(CmdStatus::ValidationError)
    );
    assert_eq!(h.command(SimCmd::ClearFaults {}), Some(CmdStatus::Ok));
    let c = step(&mut h);
    assert!(seq(&c[0]) > seq(&b[0]));
}

#[test]
fn readme_lists_the_current_commands_events_telemetry_and_parameters() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    kernel::docs::check_readme::<SimComponent>(&path).unwrap();
}
