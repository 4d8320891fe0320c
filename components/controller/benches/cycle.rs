//! One controller cycle (input ports + schedule: force law, fixture, pose integration, FK,
//! Jacobian, damped least squares with the null space, telemetry) in CUTTING, through a
//! flight-style instance slot.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use controller::model::WamModel;
use controller::{ControllerCmd, HybridController, Mode};
use criterion::{Criterion, black_box, criterion_group, criterion_main};
use kernel::bus::Bus;
use kernel::component::{Slot, run_command};
use kernel::{CommandSet, Component, Time, TimeBase};
use nalgebra::Vector3;
use wam::{ArmState, Correction, MotionSetpoint, Wrench};

fn cycle(c: &mut Criterion) {
    let model = WamModel::nominal();
    let q = [0.0, 0.6, 0.0, 1.9, 0.0, 0.65, 0.0];
    let arm = ArmState::at_rest(&model, &q);
    let wrench = Wrench {
        f: Vector3::new(2.0, 0.1, 5.0), // at the desired force
        m: Vector3::zeros(),
        valid: true,
    };
    // No net motion (the mocked arm does not follow), but every term of the law is computed.
    let motion = MotionSetpoint {
        vx: 0.0,
        vy: 0.0,
        yaw_rate: 0.0,
        active: true,
    };
    let corr = Correction {
        omega: Vector3::new(0.0, 0.0, 0.0),
        alpha_e: 0.1,
        valid: true,
        ..Correction::default()
    };
    let mut slot: Slot<HybridController> = Slot::new(HybridController::new(model), 0x4000);
    let mut bus = Bus::new();
    let start = ControllerCmd::StartCut {
        speed_m_s: 0.0,
        length_m: 0.0,
    };
    let mut args = [0u8; 32];
    let n = start.encode_args(&mut args).unwrap();
    let mut k = 0u64;
    let mut tick = |slot: &mut Slot<HybridController>, bus: &mut Bus| {
        k += 1;
        bus.now = Time::from_micros(TimeBase::Sim, k * 1000);
        let (c, mut ctx) = slot.split(bus);
        c.on_arm_state(&mut ctx, 0, black_box(&arm));
        c.on_wrench(&mut ctx, 0, black_box(&wrench));
        c.on_motion(&mut ctx, 0, &motion);
        c.on_correction(&mut ctx, 0, &corr);
        c.schedule(&mut ctx);
        while slot.out.pop().is_some() {}
        while bus.events.pop().is_some() {}
        while bus.responses.pop().is_some() {}
    };
    tick(&mut slot, &mut bus);
    {
        let (c, mut ctx) = slot.split(&mut bus);
        run_command(c, &mut ctx, 0x4000 + start.local(), 1, &args[..n]);
    }
    tick(&mut slot, &mut bus);
    assert_eq!(slot.comp.mode(), Mode::Cutting);
    c.bench_function("controller cycle (cutting, IK)", |b| {
        b.iter(|| tick(&mut slot, &mut bus))
    });
    assert_eq!(slot.comp.mode(), Mode::Cutting);
    // The floor: the kinematics and the solve alone.
    c.bench_function("fk_frames + jacobian + rate_solve", |b| {
        let tw = nalgebra::Vector6::new(0.01, 0.0, 0.0, 0.0, 0.0, 0.0);
        b.iter(|| {
            let fr = model.fk_frames(black_box(&q));
            let j = WamModel::jacobian_from(&fr);
            controller::model::rate_solve(&j, &tw, &[0.0; 7], 0.01)
        })
    });
}

criterion_group!(benches, cycle);
criterion_main!(benches);
