//! The simulated hardware behind `wam::ArmHardware`, through the flight hardware component
//! (`arm_io::ArmIo`) in the harness: it steps on its rate-group input, reports feedback and
//! counts on its ports, refuses bad commands without integrating them, and injects faults
//! from the test bed's Rust API (never through a flight command).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use arm_io::{ArmIo, ArmIoEvent, ArmIoOut};
use kernel::harness::Harness;
use sim::Scenario;
use testbed::{FaultKind, SimHardware};
use wam::JointCmd;

fn scenario() -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../sim/scenarios/sweep_10.toml"
    );
    Scenario::load(std::path::Path::new(path)).unwrap()
}

fn harness() -> Harness<ArmIo<SimHardware>> {
    Harness::new(ArmIo::new(SimHardware::new(&scenario()).unwrap()))
}

fn step(h: &mut Harness<ArmIo<SimHardware>>) -> Vec<ArmIoOut> {
    h.advance_us(1000);
    h.schedule();
    h.take_sent()
}

fn sim(h: &Harness<ArmIo<SimHardware>>) -> &sim::Sim {
    h.comp.hardware().sim()
}

#[test]
fn each_cycle_sends_feedback_and_counts_on_port_zero_and_nothing_else() {
    let mut h = harness();
    let out = step(&mut h);
    assert_eq!(out.len(), 2);
    assert!(matches!(out[0], ArmIoOut::Feedback(0, fb) if fb.seq > 0));
    assert!(matches!(out[1], ArmIoOut::Ft(0, ft) if ft.counts.iter().all(|c| c.is_finite())));
    // The truth is the test bed's, not a channel of the component.
    let channels = <arm_io::ArmIoTlm as kernel::ChannelSet>::DEFS;
    assert_eq!(channels.len(), 1);
    assert!(channels.iter().all(|c| !c.name.contains("True")));
    assert!(h.comp.hardware().truth().alpha_deg.is_finite());
}

#[test]
fn the_arm_follows_joint_commands() {
    let mut h = harness();
    let mut q = *sim(&h).start_q();
    q[0] += 0.01;
    h.port(ArmIo::on_joint_cmd, 0, &JointCmd { q, qd: [0.0; 7] });
    for _ in 0..500 {
        step(&mut h);
    }
    let js = sim(&h).joint_state();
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
    let before = sim(&h).joint_state().q;
    let mut q = before;
    q[2] = f64::NAN;
    h.port(ArmIo::on_joint_cmd, 0, &JointCmd { q, qd: [0.0; 7] });
    for _ in 0..10 {
        step(&mut h);
    }
    kernel::assert_event!(h, ArmIoEvent::CommandRefused { .. });
    let after = sim(&h).joint_state().q;
    assert!(after.iter().all(|x| x.is_finite()));
    assert!((after[2] - before[2]).abs() < 1e-3);
}

fn fb_seq(o: &ArmIoOut) -> u64 {
    match o {
        ArmIoOut::Feedback(_, fb) => fb.seq,
        _ => panic!("not a feedback"),
    }
}

#[test]
fn injected_faults_show_on_the_ports_and_end() {
    let mut h = harness();
    step(&mut h);
    h.comp
        .hardware_mut()
        .inject(FaultKind::SensorNan, 0.01)
        .unwrap();
    let out = step(&mut h);
    assert!(matches!(out[1], ArmIoOut::Ft(0, ft) if ft.counts[2].is_nan()));
    for _ in 0..20 {
        step(&mut h);
    }
    let out = step(&mut h);
    assert!(matches!(out[1], ArmIoOut::Ft(0, ft) if ft.counts[2].is_finite()));
    // A stale sensor repeats its last reading.
    h.comp
        .hardware_mut()
        .inject(FaultKind::SensorStale, 1.0)
        .unwrap();
    let a = step(&mut h);
    let b = step(&mut h);
    assert_eq!(a[1], b[1]);
    // Stale encoders repeat the last reading.
    h.comp
        .hardware_mut()
        .inject(FaultKind::EncoderStale, 1.0)
        .unwrap();
    let a = step(&mut h);
    let b = step(&mut h);
    assert_eq!(fb_seq(&a[0]), fb_seq(&b[0]));
    // NaN encoders.
    h.comp
        .hardware_mut()
        .inject(FaultKind::EncoderNan, 1.0)
        .unwrap();
    let c = step(&mut h);
    assert!(matches!(c[0], ArmIoOut::Feedback(0, fb) if fb.q[3].is_nan()));
    assert!(
        h.comp
            .hardware_mut()
            .inject(FaultKind::SensorNan, -1.0)
            .is_err()
    );
    assert!(
        h.comp
            .hardware_mut()
            .inject(FaultKind::SensorNan, f64::NAN)
            .is_err()
    );
    h.comp.hardware_mut().clear_faults();
    assert_eq!(h.comp.hardware().active_fault(), None);
    let d = step(&mut h);
    assert!(fb_seq(&d[0]) > fb_seq(&b[0]));
    assert!(matches!(d[0], ArmIoOut::Feedback(0, fb) if fb.q.iter().all(|x| x.is_finite())));
    assert_eq!(FaultKind::from_code(2), Some(FaultKind::SensorStale));
    assert_eq!(FaultKind::from_code(9), None);
}

#[test]
fn the_testbed_dictionary_lists_the_truth_channels_and_fault_kinds() {
    let d = testbed::hardware::dictionary();
    let names: Vec<&str> = d["truth_channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert!(names.contains(&"TRUE_ALPHA_DEG") && names.contains(&"DUG_IN"));
    let kinds = d["fault_kinds"].as_array().unwrap();
    assert_eq!(kinds.len(), 4);
    assert_eq!(kinds[0]["name"], "SENSOR_NAN");
}
