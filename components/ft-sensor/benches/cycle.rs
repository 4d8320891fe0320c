//! One 1 kHz cycle of the F/T sensor: fresh counts and an arm state in, then `schedule`
//! (checks, scaling, tool weight, bias, move to the tip, second-order filter, two wrenches,
//! 12 telemetry channels). `cargo bench -p ft-sensor`.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use ft_sensor::model::{Jr3Scaling, ToolMass};
use ft_sensor::{FtSensor, FtSensorParam};
use kernel::component::{Component, Slot, apply_param};
use kernel::{Bus, ParamSet, Value};
use std::time::Duration;
use wam::{ArmState, FtCounts};

fn cycle(c: &mut Criterion) {
    let tool = ToolMass {
        mass_kg: 0.145,
        com_m: 0.03,
    };
    let mut slot: Slot<FtSensor> =
        Slot::new(FtSensor::new(Jr3Scaling::jr3_default(), tool, 0.09), 0x1000);
    let mut bus = Bus::new();
    {
        let (comp, mut ctx) = slot.split(&mut bus);
        // The second-order filter (the costlier one).
        let i = FtSensorParam::DEFS
            .iter()
            .position(|d| d.name == "FilterOrder")
            .unwrap();
        apply_param(comp, &mut ctx, i, Value::U8(2)).unwrap();
    }
    let arm = ArmState {
        valid: true,
        ..ArmState::default()
    };
    let mut seq = 0u64;
    c.bench_function("F/T sensor: one cycle (counts, arm state, schedule)", |b| {
        b.iter(|| {
            seq += 1;
            let k = (seq % 100) as f64;
            let counts = FtCounts {
                counts: [10.0 + k, -20.0, 400.0 + k, 3.0, -7.0, 1.0],
                saturated: [false; 6],
                seq,
            };
            {
                let (comp, mut ctx) = slot.split(&mut bus);
                comp.on_arm_state(&mut ctx, 0, black_box(&arm));
                comp.on_counts(&mut ctx, 0, black_box(&counts));
                comp.schedule(&mut ctx);
            }
            while let Some(o) = slot.out.pop() {
                black_box(o);
            }
            while bus.events.pop().is_some() {}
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
    targets = cycle
}
criterion_main!(benches);
