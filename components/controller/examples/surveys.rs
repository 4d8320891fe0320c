//! Surveys of the controller's tuning on the simulator (not checks: they print tables to
//! choose gains and filters from).
//!
//! ```text
//! cargo run --release -p controller --example surveys -- gains    # force-law gains
//! cargo run --release -p controller --example surveys -- cutoff   # F/T low-pass cutoff
//! ```
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../tests/rig/mod.rs"]
mod rig;

use controller::defs::ControllerParam;
use rig::*;

/// prints the force error of the sweep_10 cut for a few gain choices
fn gain_survey() {
    let sc = sweep_10();
    for kp in [0.002, 0.003, 0.004, 0.006] {
        for (ki, lim) in [
            (0.0, 0.0),
            (0.01, 0.008),
            (0.02, 0.008),
            (0.04, 0.008),
            (0.08, 0.008),
        ] {
            for ff in [0.0, 12400.0] {
                let p = [
                    Setting::Param(ControllerParam::ForceKp(kp)),
                    Setting::Param(ControllerParam::ForceKi(ki)),
                    Setting::Param(ControllerParam::IntegralLimit(lim)),
                    Setting::Param(ControllerParam::FfStiffness(ff)),
                ];
                let c = run_with(
                    &sc,
                    sc.run.duration_s,
                    3.0,
                    0.0,
                    None,
                    operator_of(&sc),
                    &p,
                    &|_, _| None,
                );
                let s = run_with(
                    &sc,
                    sc.run.duration_s,
                    3.0,
                    0.0,
                    Some((5.0, 2.0, 4.0)),
                    operator_of(&sc),
                    &p,
                    &|_, _| None,
                );
                println!(
                    "kp {kp} ki {ki} lim {lim} ff {ff}: constant rms {:.3} max {:.2} | sinusoid rms {:.3} max {:.2} | events {:?} {:?}",
                    c.rms_measured,
                    c.max_abs_err,
                    s.rms_measured,
                    s.max_abs_err,
                    c.bad_events,
                    s.bad_events
                );
            }
        }
    }
}

/// the force error of the sweep_10 cut against the F/T low-pass cutoff
fn cutoff_survey() {
    let sc = sweep_10();
    for hz in [500.0, 125.0, 100.0, 31.25, 15.0, 7.8] {
        let p = [Setting::AdapterCutoffHz(hz)];
        let c = run_with(
            &sc,
            sc.run.duration_s,
            3.0,
            0.0,
            None,
            operator_of(&sc),
            &p,
            &|_, _| None,
        );
        println!(
            "cutoff {hz} Hz: constant rms {:.3} max {:.2} events {:?}",
            c.rms_measured, c.max_abs_err, c.bad_events
        );
    }
}

fn main() {
    match std::env::args().nth(1).as_deref() {
        Some("gains") => gain_survey(),
        Some("cutoff") => cutoff_survey(),
        _ => {
            eprintln!("usage: surveys (gains | cutoff)");
            std::process::exit(2);
        }
    }
}
