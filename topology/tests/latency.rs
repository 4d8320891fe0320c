//! Actuation latency through the whole flight deployment, on a fake hardware that records
//! what it is given (a perfect servo: each cycle the arm is where it was commanded). A step
//! in the controller's target at tick k is in the hardware's command at tick k (the arm
//! driver's `actuate` runs after the controller in the same cycle) and is applied by the
//! hardware at its next cycle, k + 1. With the old schedule (the driver storing the target
//! and sending it at its next `schedule`) the step showed a tick later.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::packet::CommandPacket;
use topology::flight::{Flight, FlightConfig};
use wam::kinematics::WamModel;
use wam::{Jr3Scaling, ToolMass};

/// A pose well inside the limits.
const Q0: [f64; 7] = [0.3, 0.7, -0.2, 1.5, 0.1, 0.4, -0.6];

/// The recording fake hardware (a perfect servo).
type Recorder = testkit::RecordingArm;

type Fl = Flight<Recorder>;

fn command(topo: &mut Fl, line: &str) {
    let seq = kernel::svc::sequencer::parse(&format!("R0 {line}\n"), Fl::INSTANCES).unwrap();
    let c: CommandPacket = seq.first().unwrap().cmd.clone();
    assert!(topo.command(0, c));
}

fn tick(topo: &mut Fl, clock: &mut kernel::SimClock) {
    use kernel::Clock;
    topo.tick(clock.now());
    clock.step(Fl::BASE_PERIOD_US);
}

#[test]
fn a_step_in_the_target_at_tick_k_is_the_hardware_command_of_tick_k() {
    let hw = Recorder::at(Q0);
    let config = FlightConfig::new(
        hw,
        WamModel::nominal(),
        Jr3Scaling::default(),
        ToolMass {
            mass_kg: 0.0,
            com_m: 0.0,
        },
    );
    let mut topo = Box::new(Fl::build(config).unwrap());
    topo.start();
    let mut clock = kernel::SimClock::new();
    for _ in 0..5 {
        tick(&mut topo, &mut clock);
    }
    command(&mut topo, "arm.ENABLE");
    for _ in 0..20 {
        tick(&mut topo, &mut clock);
    }
    // Holding: the command is steady.
    let hold = *topo.hw.comp.command();
    tick(&mut topo, &mut clock);
    assert_eq!(*topo.hw.comp.command(), hold);
    assert_eq!(topo.hw.comp.hardware().applied.last(), Some(&hold));

    // The controller's target steps (a jog starts) at the next tick, k.
    command(&mut topo, "ctrl.JOG 0.01 0 0");
    tick(&mut topo, &mut clock);
    // The arm driver's command of this very tick has the step (it is on the feedback
    // connection to the hardware, delivered at the start of the next cycle) ...
    let at_k = *topo.arm.comp.q_cmd();
    assert_ne!(at_k, hold.q, "the step is not in the command of tick k");
    // ... which the hardware has not applied yet (it ran first in tick k) ...
    assert_eq!(topo.hw.comp.hardware().applied.last(), Some(&hold));
    // ... and applies at its next cycle, k + 1: one cycle from reading to actuation.
    tick(&mut topo, &mut clock);
    assert_eq!(
        topo.hw.comp.hardware().applied.last().map(|c| c.q),
        Some(at_k)
    );
    assert_eq!(topo.hw.comp.command().q, at_k);
    assert_eq!(topo.total_dropped(), 0);
}

#[test]
fn the_flight_dictionary_lists_the_hardware_without_simulator_entries() {
    let d = Fl::dictionary().to_string();
    assert!(d.contains("ArmIo"), "{d}");
    for word in ["INJECT_FAULT", "TRUE_ALPHA", "DIG_IN_REPORT", "Sim"] {
        assert!(!d.contains(word), "{word} in {d}");
    }
}
