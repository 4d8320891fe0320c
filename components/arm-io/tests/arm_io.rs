//! The hardware component through the harness, over a fake hardware that records what it
//! is given: each cycle applies the latest command once, then reports feedback and counts;
//! a refused command is counted with an event; nothing else goes out.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use arm_io::{ArmIo, ArmIoEvent, ArmIoOut, ArmIoTlm};
use kernel::harness::Harness;
use wam::JointCmd;

/// A perfect servo that records what it is given (`testkit::RecordingArm`).
type Fake = testkit::RecordingArm;

fn harness() -> Harness<ArmIo<Fake>> {
    Harness::new(ArmIo::new(Fake::at([0.1; 7])))
}

#[test]
fn before_any_command_it_holds_where_the_hardware_was() {
    let mut h = harness();
    h.schedule();
    assert_eq!(
        h.comp.hardware().applied,
        [JointCmd {
            q: [0.1; 7],
            qd: [0.0; 7]
        }]
    );
}

#[test]
fn each_cycle_applies_the_latest_command_then_sends_feedback_and_counts() {
    let mut h = harness();
    let c = JointCmd {
        q: [0.2; 7],
        qd: [0.5; 7],
    };
    h.port(ArmIo::on_joint_cmd, 0, &c);
    // Stored only: nothing applied, nothing sent yet.
    assert!(h.comp.hardware().applied.is_empty());
    assert!(h.sent().is_empty());
    h.schedule();
    assert_eq!(h.comp.hardware().applied, [c]);
    let out = h.take_sent();
    assert_eq!(out.len(), 2);
    assert!(matches!(out[0], ArmIoOut::Feedback(0, fb) if fb.q == [0.2; 7] && fb.seq == 1));
    assert!(matches!(out[1], ArmIoOut::Ft(0, ft) if ft.seq == 1 && ft.counts == [1.0; 6]));
    kernel::assert_no_event!(h, ArmIoEvent::CommandRefused { .. });
}

#[test]
fn a_refused_command_is_counted_with_an_event() {
    let mut h = harness();
    let mut q = [0.2; 7];
    q[3] = f64::NAN;
    h.port(ArmIo::on_joint_cmd, 0, &JointCmd { q, qd: [0.0; 7] });
    h.schedule();
    kernel::assert_event!(h, ArmIoEvent::CommandRefused { .. });
    assert_eq!(h.comp.refused(), 1);
    assert_eq!(h.tlm(ArmIoTlm::Refused), Some(1));
    // The feedback still goes out (the hardware held its position).
    assert!(
        h.sent()
            .iter()
            .any(|o| matches!(o, ArmIoOut::Feedback(0, fb) if fb.q == [0.1; 7]))
    );
}

#[test]
fn readme_lists_the_current_events_and_telemetry() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    kernel::docs::check_readme::<ArmIo<Fake>>(&path).unwrap();
}
