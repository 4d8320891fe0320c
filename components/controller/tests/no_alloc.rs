//! The controller allocates nothing per cycle: 10 s of simulated cutting on the sim (through a
//! flight-style instance slot, not the harness), with a counting global allocator switched on
//! around the controller's input ports and its schedule only.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use controller::model::WamModel;
use controller::{
    ControllerCmd, ControllerEvent, ControllerOut, ControllerTlm, HybridController, Mode,
};
use kernel::bus::Bus;
use kernel::component::{Slot, run_command};
use kernel::{ChannelSet, CommandSet, Component, EventSet, Time, TimeBase};
use nalgebra::Vector3;
use sim::driver::FlightView;
use sim::{JointCommand, Scenario, Sim};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use wam::{ArmState, MotionSetpoint, Wrench};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const NT: usize = 16;
const NE: usize = 19;

#[test]
fn ten_seconds_of_cutting_allocate_nothing() {
    assert_eq!(ControllerTlm::DEFS.len(), NT);
    assert_eq!(ControllerEvent::DEFS.len(), NE);
    // The counter sees an allocation when there is one.
    COUNTING.store(true, Ordering::SeqCst);
    let v = std::hint::black_box(vec![1u8; 10]);
    COUNTING.store(false, Ordering::SeqCst);
    drop(v);
    assert_eq!(ALLOCS.swap(0, Ordering::SeqCst), 1);
    let sc = Scenario::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sim/scenarios/sweep_10.toml"),
    )
    .unwrap();
    let mut sim = Sim::new(&sc).unwrap();
    let model = *sim.nominal_model();
    let mut view = FlightView::new(model, *sim.scaling(), *sim.tool_mass());
    let mut slot: Slot<HybridController, NT, NE> = Slot::new(HybridController::new(model), 0x4000);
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
        let arm = ArmState {
            q: js.q,
            qd: js.qd,
            tip_r: fr.tip.r,
            tip_p: fr.tip.p,
            sensor_r: fr.sensor.r,
            jacobian: WamModel::jacobian_from(&fr),
            q_cmd: cmd.q,
            valid: true,
            enabled: true,
        };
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
        let dig = sim.truth().dig_in;
        bus.now = Time::from_micros(TimeBase::Sim, k * 1000);
        COUNTING.store(true, Ordering::SeqCst);
        {
            let (c, mut ctx) = slot.split(&mut bus);
            c.on_arm_state(&mut ctx, 0, &arm);
            c.on_wrench(&mut ctx, 0, &wrench);
            c.on_motion(&mut ctx, 0, &motion);
            c.on_dig_in(&mut ctx, 0, &dig);
            if k == 500 {
                run_command(c, &mut ctx, 0x4000 + start.local(), 1, &args[..n_args]);
            }
            c.schedule(&mut ctx);
        }
        COUNTING.store(false, Ordering::SeqCst);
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
    assert_eq!(
        ALLOCS.load(Ordering::SeqCst),
        0,
        "allocations on the run path"
    );
}
