//! One 1 kHz cycle of the arm driver: a fresh feedback and a target in, then `schedule`
//! (checks, soft limits, speed limit, the command, FK and Jacobian of the nominal model,
//! three states, 16 telemetry channels). `cargo bench -p arm-driver`.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use arm_driver::model::WamModel;
use arm_driver::{ArmDriver, ArmDriverCmd};
use criterion::{Criterion, black_box, criterion_group, criterion_main};
use kernel::Bus;
use kernel::component::{CmdReply, CmdToken, Component, Slot};
use std::time::Duration;
use wam::{JointFeedback, JointTarget, N_JOINTS};

fn cycle(c: &mut Criterion) {
    let mut slot: Slot<ArmDriver> = Slot::new(ArmDriver::new(WamModel::nominal()), 0x1000);
    let mut bus = Bus::new();
    let q0 = [0.3, 0.7, -0.2, 1.5, 0.1, 0.4, -0.6];
    let mut seq = 0u64;
    {
        let fb = JointFeedback {
            q: q0,
            qd: [0.0; N_JOINTS],
            seq,
        };
        let (comp, mut ctx) = slot.split(&mut bus);
        comp.on_feedback(&mut ctx, 0, &fb);
        comp.schedule(&mut ctx);
        let tok = CmdToken {
            opcode: 0x1000,
            seq: 1,
        };
        assert_eq!(
            comp.command(&mut ctx, ArmDriverCmd::Enable {}, tok),
            CmdReply::Done(kernel::CmdStatus::Ok)
        );
    }
    while slot.out.pop().is_some() {}
    while bus.events.pop().is_some() {}
    c.bench_function(
        "arm driver: one cycle (feedback, schedule, target, actuate)",
        |b| {
            let mut x = 0.0f64;
            b.iter(|| {
                seq += 1;
                x = (x + 1e-4) % 0.1;
                let mut q = q0;
                q[0] += x;
                let fb = JointFeedback {
                    q,
                    qd: [0.0; N_JOINTS],
                    seq,
                };
                let t = JointTarget {
                    q,
                    qd: [0.0; N_JOINTS],
                };
                {
                    let (comp, mut ctx) = slot.split(&mut bus);
                    comp.on_feedback(&mut ctx, 0, black_box(&fb));
                    comp.schedule(&mut ctx);
                    comp.on_target(&mut ctx, 0, black_box(&t));
                    comp.actuate(&mut ctx);
                }
                while let Some(o) = slot.out.pop() {
                    black_box(o);
                }
                while bus.events.pop().is_some() {}
            });
        },
    );
}

fn fk_alone(c: &mut Criterion) {
    let m = WamModel::nominal();
    let q = [0.3, 0.7, -0.2, 1.5, 0.1, 0.4, -0.6];
    c.bench_function("nominal FK frames + Jacobian alone", |b| {
        b.iter(|| {
            let fr = m.fk_frames(black_box(&q));
            black_box(WamModel::jacobian_from(&fr))
        });
    });
}

fn config() -> Criterion {
    Criterion::default()
        .measurement_time(Duration::from_secs(3))
        .sample_size(50)
}

criterion_group! {
    name = benches;
    config = config();
    targets = cycle, fk_alone
}
criterion_main!(benches);
