//! The controller allocates nothing per cycle: 10 s of simulated cutting on the sim (through a
//! flight-style instance slot, not the harness), with a counting global allocator switched on
//! around the controller's input ports and its schedule only.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use controller::{ControllerCmd, ControllerOut, HybridController, Mode};
use kernel::bus::Bus;
use kernel::component::{Slot, run_command};
use kernel::{CommandSet, Component, Time, TimeBase};
use nalgebra::Vector3;
use sim::driver::FlightView;
use sim::{JointCommand, Scenario, Sim};
use wam::{ArmState, MotionSetpoint, Wrench};

#[global_allocator]
static GLOBAL: testkit::Counting = testkit::Counting;

#[test]
fn ten_seconds_of_cutting_allocate_nothing() {
    // The counter sees an allocation when there is one.
    testkit::assert_counting_works();
    let mut allocations = 0;
    let sc = Scenario::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sim/scenarios/sweep_10.toml"),
    )
    .unwrap();
    let mut sim = Sim::new(&sc).unwrap();
    let model = *sim.nominal_model();
    let mut view = FlightView::new(model, *sim.scaling(), *sim.tool_mass());
    let mut slot: Slot<HybridController> = Slot::new(HybridController::new(model), 0x4000);
    let mut bus = Bus::new();
    let mut cmd = JointCommand {
        q: *sim.start_q(),
        qd: [0.0; 7],
    };
    let mut args = [0u8; 64];
    let start = ControllerCmd::StartCut {
        speed_m_s: 0.0,
        length_m: 0.0,
    };
    let n_args = start.encode_args(&mut args).unwrap();
    let mut cutting_ticks = 0u32;
    for k in 1..=13_000u64 {
        sim.step(&cmd).unwrap();
        let js = *sim.joint_state();
        let ft = *sim.ft_raw();
        let fr = model.fk_frames(&js.q);
        let arm = ArmState::from_frames(js.q, js.qd, cmd.q, &fr, true, true);
        let wrench = if k <= 300 {
            view.tare_sample(&js, &ft);
            Wrench::default()
        } else {
            let c = view.measure_with(&fr, &ft).wrench;
            Wrench {
                f: Vector3::new(c[0], -c[1], -c[2]),
                m: Vector3::zeros(),
                valid: true,
            }
        };
        let motion = MotionSetpoint {
            vx: if k > 2000 { 0.01 } else { 0.0 },
            vy: 0.0,
            yaw_rate: 0.0,
            active: true,
        };
        bus.now = Time::from_micros(TimeBase::Sim, k * 1000);
        let ((), n) = testkit::count_allocations(|| {
            let (c, mut ctx) = slot.split(&mut bus);
            c.on_arm_state(&mut ctx, 0, &arm);
            c.on_wrench(&mut ctx, 0, &wrench);
            c.on_motion(&mut ctx, 0, &motion);
            if k == 500 {
                run_command(c, &mut ctx, 0x4000 + start.local(), 1, &args[..n_args]);
            }
            c.schedule(&mut ctx);
        });
        allocations += n;
        // The topology's routing: the target goes to the (sim's) joint command; events and
        // responses are drained by the services.
        while let Some(ControllerOut::Target(_, t)) = slot.out.pop() {
            cmd = JointCommand { q: t.q, qd: t.qd };
        }
        while bus.events.pop().is_some() {}
        while bus.responses.pop().is_some() {}
        if slot.comp.mode() == Mode::Cutting {
            cutting_ticks += 1;
        }
    }
    assert!(cutting_ticks >= 10_000, "cut for {cutting_ticks} ms");
    assert_eq!(allocations, 0, "allocations on the run path");
}
