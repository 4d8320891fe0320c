//! Closed-loop smoke tests against the plain simulator library: the controller (in the
//! harness) drives `sim::Sim` through a small in-test adapter that turns the sim's encoders and
//! raw F/T counts into an `ArmState` and a `Wrench` (tare, tool weight, sensor-to-tip transform,
//! a first-order low-pass), much as the arm driver and the F/T sensor components do.
//! The normal force must settle near the set-point on the blanket and track a sinusoidal profile.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use controller::defs::{ControllerEvent, ControllerParam, ControllerTlm};
use controller::model::WamModel;
use controller::{ControllerCmd, ControllerOut, HybridController, Mode};
use kernel::CmdStatus;
use kernel::harness::Harness;
use nalgebra::Vector3;
use sim::driver::FlightView;
use sim::{JointCommand, Scenario, Sim};
use wam::{ArmState, Correction, MotionSetpoint, Wrench};

const TARE_S: f64 = 0.3;
const START_S: f64 = 0.5;

fn scenario(misalignment_deg: f64, profile: &str) -> Scenario {
    scenario_with(misalignment_deg, profile, 0.004)
}

fn scenario_with(misalignment_deg: f64, profile: &str, thickness_m: f64) -> Scenario {
    let text = format!(
        r#"
[run]
name = "ctrl_smoke"
seed = 77
duration_s = 20.0

[plate]
origin_m = [0.55, -0.14, -0.05]
cut_heading_deg = 90.0
misalignment_y_deg = {misalignment_deg}
offset_m = 0.0005

[blanket]
thickness_m = {thickness_m}
stiffness_n_per_m = 12400.0
variation = 0.2
correlation_length_m = 0.03
damping_n_s_per_m = 25.0

[[blanket.seam]]
along = "y"
position_m = 0.05
width_m = 0.015
stiffness_factor = 1.5

{profile}

[operator]
[[operator.segment]]
duration_s = 1.0
"#
    );
    Scenario::from_toml_str(&text).unwrap()
}

/// The sensor side of the loop, as the arm driver and F/T components would give it.
struct Adapter {
    model: WamModel,
    view: FlightView,
    tip_m: f64,
    filt: [f64; 6],
    alpha: f64,
    primed: bool,
}

impl Adapter {
    fn new(sim: &Sim, tip_m: f64, cutoff_hz: f64) -> Self {
        let model = *sim.nominal_model();
        Self {
            model,
            view: FlightView::new(model, *sim.scaling(), *sim.tool_mass()),
            tip_m,
            filt: [0.0; 6],
            alpha: 1.0 - (-2.0 * std::f64::consts::PI * cutoff_hz * 1e-3).exp(),
            primed: false,
        }
    }

    fn sample(&mut self, sim: &Sim) -> (ArmState, Wrench) {
        let js = sim.joint_state();
        let ft = sim.ft_raw();
        let fr = self.model.fk_frames(&js.q);
        let arm = ArmState::from_frames(js.q, js.qd, sim.command().q, &fr, true, true);
        if js.t_s < TARE_S {
            self.view.tare_sample(js, ft);
            return (arm, Wrench::default());
        }
        let c = self.view.measure_with(&fr, ft).wrench;
        // Sensor frame -> cutter frame at the tip (a rotation of pi about x_s, tip on z_s).
        let f_s = Vector3::new(c[0], c[1], c[2]);
        let m_s = Vector3::new(c[3], c[4], c[5]) - Vector3::new(0.0, 0.0, self.tip_m).cross(&f_s);
        let w = [f_s.x, -f_s.y, -f_s.z, m_s.x, -m_s.y, -m_s.z];
        if !self.primed {
            self.filt = w;
            self.primed = true;
        }
        for (f, x) in self.filt.iter_mut().zip(w) {
            *f += self.alpha * (x - *f);
        }
        let f = &self.filt;
        let wrench = Wrench {
            f: Vector3::new(f[0], f[1], f[2]),
            m: Vector3::new(f[3], f[4], f[5]),
            valid: true,
        };
        (arm, wrench)
    }
}

/// What one closed-loop run measured.
#[derive(Debug)]
struct Run {
    rms_true: f64,
    rms_measured: f64,
    max_abs_err: f64,
    final_mode: Mode,
    cut_m: f64,
    bad_events: Vec<String>,
    max_ik_err: f64,
    final_alpha_deg: f64,
    max_abs_alpha_last_5s_deg: f64,
    /// FNV-1a over the bits of every joint target sent.
    target_hash: u64,
}

/// Runs `seconds` of closed loop; START_CUT at 0.5 s; the force error is measured from
/// `settle_s` on, against the controller's own desired force.
fn run(
    sc: &Scenario,
    seconds: f64,
    settle_s: f64,
    speed: f64,
    profile: Option<(f64, f64, f64)>,
    motion: impl Fn(f64) -> MotionSetpoint,
) -> Run {
    run_with(
        sc,
        seconds,
        settle_s,
        speed,
        profile,
        motion,
        &[],
        &|_, _| None,
    )
}

/// A change from the defaults for one run: a controller parameter, or the test adapter's
/// low-pass.
#[derive(Clone, Copy, Debug)]
enum Setting {
    Param(ControllerParam),
    AdapterCutoffHz(f64),
}

/// A correction source for [`run_with`]: (time, truth) -> the correction to feed, if any.
type CorrFn<'a> = &'a dyn Fn(f64, &sim::Truth) -> Option<Correction>;

/// [`run`] with some parameters changed from their defaults and a correction source.
#[allow(clippy::too_many_arguments)]
fn run_with(
    sc: &Scenario,
    seconds: f64,
    settle_s: f64,
    speed: f64,
    profile: Option<(f64, f64, f64)>,
    motion: impl Fn(f64) -> MotionSetpoint,
    params: &[Setting],
    corr: CorrFn<'_>,
) -> Run {
    let mut sim = Sim::new(sc).unwrap();
    let cutoff = params
        .iter()
        .find_map(|p| match p {
            Setting::AdapterCutoffHz(hz) => Some(*hz),
            Setting::Param(_) => None,
        })
        .unwrap_or(100.0);
    let mut ad = Adapter::new(&sim, sc.sensor.tip_m, cutoff);
    let mut h = Harness::new(HybridController::new(*sim.nominal_model()));
    h.load_defaults();
    for p in params {
        if let Setting::Param(p) = p {
            assert_eq!(h.set_param(*p), CmdStatus::Ok, "{p:?}");
        }
    }
    let mut cmd = JointCommand {
        q: *sim.start_q(),
        qd: [0.0; 7],
    };
    let (mut se_t, mut se_m, mut n, mut max_abs) = (0.0, 0.0, 0u64, 0.0f64);
    let mut bad = Vec::new();
    let mut max_ik = 0.0f64;
    let mut max_alpha_late = 0.0f64;
    let mut tr_last_alpha = 0.0;
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    let ticks = (seconds * 1000.0).round() as u64;
    for k in 1..=ticks {
        sim.step(&cmd).unwrap();
        let t = sim.time_s();
        let (arm, wrench) = ad.sample(&sim);
        let tr = sim.truth();
        let m = motion(t);
        h.set_time_s(t);
        h.port(HybridController::on_arm_state, 0, &arm);
        h.port(HybridController::on_wrench, 0, &wrench);
        h.port(HybridController::on_motion, 0, &m);
        if let Some(cr) = corr(t, &tr) {
            h.port(HybridController::on_correction, 0, &cr);
        }
        if k == (START_S * 1000.0) as u64 {
            if let Some((mean, amp, period)) = profile {
                assert_eq!(
                    h.command(ControllerCmd::SetForceProfile {
                        mean_n: mean,
                        amplitude_n: amp,
                        period_s: period
                    }),
                    Some(CmdStatus::Ok)
                );
            }
            assert_eq!(
                h.command(ControllerCmd::StartCut {
                    speed_m_s: speed,
                    length_m: 0.0
                }),
                Some(CmdStatus::Ok)
            );
        }
        h.schedule();
        for e in h.emitted() {
            use ControllerEvent as E;
            if matches!(
                e,
                E::ForceLimit { .. }
                    | E::ContactLost { .. }
                    | E::DigIn { .. }
                    | E::ArmStateInvalid { .. }
                    | E::WrenchInvalid { .. }
                    | E::SolverFailure { .. }
                    | E::TargetClamped { .. }
                    | E::PoseLimited { .. }
                    | E::ApproachFailed { .. }
            ) {
                let name = h.event_name(&e);
                if !bad.contains(&name) {
                    bad.push(name);
                }
            }
        }
        let sent = h.take_sent();
        let Some(ControllerOut::Target(_, tgt)) = sent.last() else {
            panic!("no target at t = {t}");
        };
        cmd = JointCommand {
            q: tgt.q,
            qd: tgt.qd,
        };
        for x in tgt.q.iter().chain(tgt.qd.iter()) {
            hash = (hash ^ x.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
        tr_last_alpha = tr.alpha_deg;
        if t >= seconds - 5.0 {
            max_alpha_late = max_alpha_late.max(tr.alpha_deg.abs());
        }
        if t >= settle_s {
            let fd = h.tlm_last(ControllerTlm::DesiredForce);
            let e_t = tr.normal_force_n - fd;
            let e_m = wrench.f.z - fd;
            se_t += e_t * e_t;
            se_m += e_m * e_m;
            max_abs = max_abs.max(e_t.abs());
            n += 1;
            max_ik = max_ik.max(h.tlm_last(ControllerTlm::IkError));
        }
        h.clear_history();
    }
    Run {
        rms_true: (se_t / n as f64).sqrt(),
        rms_measured: (se_m / n as f64).sqrt(),
        max_abs_err: max_abs,
        final_mode: h.comp.mode(),
        cut_m: h.comp.cut_distance(),
        bad_events: bad,
        max_ik_err: max_ik,
        final_alpha_deg: tr_last_alpha,
        max_abs_alpha_last_5s_deg: max_alpha_late,
        target_hash: hash,
    }
}

fn no_motion(_t: f64) -> MotionSetpoint {
    MotionSetpoint::default()
}

#[test]
fn constant_force_settles_at_the_set_point_on_the_blanket() {
    let sc = scenario(0.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    let r = run(&sc, 12.0, 3.0, 0.01, None, no_motion);
    println!("constant 5 N, flat, 10 mm/s: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(r.cut_m > 0.1, "{}", r.cut_m);
    assert!(
        r.rms_measured < 0.1 && r.rms_true < 0.15 && r.max_abs_err < 0.3,
        "{r:?}"
    );
}

#[test]
fn constant_force_holds_on_a_plate_misaligned_by_10_deg() {
    // Cutting at 10 mm/s over a plate tilted 10 deg: the surface runs away under the tip at
    // 1.8 mm/s along z_c, a ramp disturbance the integral term takes out.
    let sc = scenario(10.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    let r = run(&sc, 12.0, 3.0, 0.01, None, no_motion);
    println!("constant 5 N, 10 deg, 10 mm/s: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    // The controller regulates the force along z_c; the plate's true normal is 10 deg away, and
    // the friction along the cut (mu f_n + F_c = 3.5 N) leans into it: f_z = N cos a + F_t sin a,
    // about 0.6 N off the true normal force. That part is physics, not tracking error.
    assert!(
        r.rms_measured < 0.1 && r.rms_true < 0.7 && r.max_abs_err < 1.0,
        "{r:?}"
    );
}

#[test]
fn the_normal_force_tracks_a_sinusoidal_profile() {
    let sc = scenario(0.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    let r = run(&sc, 14.0, 3.0, 0.01, Some((5.0, 2.0, 4.0)), no_motion);
    println!("5 +- 2 N, 4 s period, flat, 10 mm/s: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(
        r.rms_measured < 0.15 && r.rms_true < 0.2 && r.max_abs_err < 0.5,
        "{r:?}"
    );
}

#[test]
fn the_operator_uneven_motion_is_followed_with_the_force_held() {
    let sc = scenario(6.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    // Operator: 10 mm/s, a stop, 25 mm/s with some lateral wander.
    let motion = |t: f64| {
        let (vx, vy) = if t < 4.0 {
            (0.01, 0.0)
        } else if t < 5.0 {
            (0.0, 0.0)
        } else {
            (0.025, 0.002 * (t * 2.0).sin())
        };
        MotionSetpoint {
            vx,
            vy,
            yaw_rate: 0.0,
            active: t > 1.0,
        }
    };
    let r = run(&sc, 9.0, 2.0, 0.0, None, motion);
    println!("constant 5 N, 6 deg, operator motion: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(r.cut_m > 0.1, "{}", r.cut_m);
    assert!(
        r.rms_measured < 0.15 && r.rms_true < 0.6 && r.max_abs_err < 1.5,
        "{r:?}"
    );
    assert!(r.max_ik_err < 1e-3, "{r:?}");
}

/// The scenario's operator profile, without its random jitter and wander: each segment's
/// velocity, reached under the operator's acceleration limit.
fn operator_of(sc: &Scenario) -> impl Fn(f64) -> MotionSetpoint + use<> {
    let o = sc.operator.clone();
    // Precompute at 1 ms (the test's tick) so that the closure is a lookup.
    let n = (sc.run.duration_s * 1000.0) as usize + 2;
    let mut v = [0.0f64; 2];
    let mut table = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * 1e-3;
        let mut target = [0.0; 2];
        if t >= o.start_s {
            let mut end = o.start_s;
            for s in &o.segment {
                end += s.duration_s;
                if t < end {
                    target = [s.vx_mps, s.vy_mps];
                    break;
                }
            }
        }
        let dv = [target[0] - v[0], target[1] - v[1]];
        let norm = dv[0].hypot(dv[1]);
        let lim = o.max_accel_mps2 * 1e-3;
        if norm > lim {
            v[0] += dv[0] * lim / norm;
            v[1] += dv[1] * lim / norm;
        } else {
            v = target;
        }
        table.push(v);
    }
    move |t: f64| {
        let k = ((t * 1000.0).round() as usize).min(table.len() - 1);
        MotionSetpoint {
            vx: table[k][0],
            vy: table[k][1],
            yaw_rate: 0.0,
            active: true,
        }
    }
}

fn sweep_10() -> Scenario {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sim/scenarios/sweep_10.toml");
    Scenario::load(&path).unwrap()
}

#[test]
fn the_sweep_10_cut_at_up_to_42_mm_s_holds_the_force() {
    // The paper's first experiment: 10 deg misalignment, uneven operator speed up to 4.2 cm/s
    // (the surface then runs away at 7.4 mm/s along z_c), two stops, seams.
    let sc = sweep_10();
    let r = run(&sc, sc.run.duration_s, 3.0, 0.0, None, operator_of(&sc));
    println!("sweep_10, constant 5 N: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(r.rms_measured < 0.2 && r.max_abs_err < 1.5, "{r:?}");
}

#[test]
fn the_sweep_10_cut_tracks_the_sinusoidal_force_of_the_second_experiment() {
    let sc = sweep_10();
    let r = run(
        &sc,
        sc.run.duration_s,
        3.0,
        0.0,
        Some((5.0, 2.0, 4.0)),
        operator_of(&sc),
    );
    println!("sweep_10, 5 +- 2 N: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(r.rms_measured < 0.2 && r.max_abs_err < 1.5, "{r:?}");
}

/// Not a check: prints the force error of the sweep_10 cut for a few gain choices
/// (`cargo test -p controller --test closed_loop gain_survey -- --ignored --nocapture`).
#[test]
#[ignore]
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

// The sim models a dig-in as penetration past the blanket onto a stiff plate, with
// friction still `mu F_n + F_c` and the tip moving as commanded: neither the friction nor
// the stall check sees it, the apparent stiffness (force against commanded depth) does.
#[test]
fn pressing_through_a_thin_blanket_is_a_dig_in_and_the_cutter_retracts() {
    // A 0.8 mm blanket carries at most ~10 N before the plate; asking for 12 N goes through.
    let sc = scenario_with(0.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0", 0.0008);
    let r = run(&sc, 6.0, 1.0, 0.01, Some((12.0, 0.0, 4.0)), no_motion);
    println!("thin blanket, 12 N: {r:?}");
    assert!(
        r.bad_events.iter().any(|n| n == "DIG_IN"),
        "the stiffness check: {r:?}"
    );
    assert_eq!(r.final_mode, Mode::Hold, "retracted, then held: {r:?}");
}

#[test]
fn a_correction_about_y_c_turns_the_cutter_onto_the_plate() {
    // An oracle correction from the sim's true misalignment, with Algorithm 2's shape (upper
    // 3 deg, lower 0.1 deg) and 1 deg/s: checks the sign convention and the rotation about
    // the tip end to end while the force is held.
    let sc = scenario(10.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    let oracle = |t: f64, tr: &sim::Truth| {
        let a = tr.alpha_deg;
        let vmax = 1.0f64;
        let v = if t < 3.0 || a.abs() < 0.1 {
            0.0
        } else if a.abs() > 3.0 {
            vmax * a.signum()
        } else {
            vmax * a / (3.0 - 0.1)
        };
        Some(Correction {
            omega: Vector3::new(0.0, v.to_radians(), 0.0),
            alpha_e: a.to_radians(),
            valid: t >= 3.0,
        })
    };
    let r = run_with(&sc, 25.0, 3.0, 0.01, None, no_motion, &[], &oracle);
    println!("10 deg with an oracle correction: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(
        r.max_abs_alpha_last_5s_deg < 0.5 && r.final_alpha_deg.abs() < 0.3,
        "{r:?}"
    );
    assert!(r.rms_measured < 0.15, "{r:?}");
}

#[test]
fn two_runs_give_bit_identical_targets() {
    let sc = sweep_10();
    let a = run(&sc, 6.0, 3.0, 0.0, Some((5.0, 2.0, 4.0)), operator_of(&sc));
    let b = run(&sc, 6.0, 3.0, 0.0, Some((5.0, 2.0, 4.0)), operator_of(&sc));
    assert_eq!(a.target_hash, b.target_hash);
    assert_eq!(a.rms_measured.to_bits(), b.rms_measured.to_bits());
    let c = run(&sc, 6.0, 3.0, 0.0, None, operator_of(&sc));
    assert_ne!(a.target_hash, c.target_hash, "the hash sees a difference");
}

/// Not a check: the force error of the sweep_10 cut against the F/T low-pass cutoff
/// (`cargo test -p controller --test closed_loop cutoff_survey -- --ignored --nocapture`).
#[test]
#[ignore]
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

#[test]
fn turning_a_corner_keeps_the_contact_and_the_force() {
    let sc = scenario(0.0, "[force]\nprofile = \"constant\"\nmean_n = 5.0");
    // 10 mm/s along x_c, a 90 deg turn in place at 30 deg/s, 10 mm/s along the new x_c.
    let motion = |t: f64| {
        let (vx, yaw) = if t < 5.0 {
            (0.01, 0.0)
        } else if t < 8.0 {
            (0.0, 30f64.to_radians())
        } else {
            (0.01, 0.0)
        };
        MotionSetpoint {
            vx,
            vy: 0.0,
            yaw_rate: yaw,
            active: t > 2.0,
        }
    };
    let r = run(&sc, 11.0, 3.0, 0.0, None, motion);
    println!("corner: {r:?}");
    assert!(r.bad_events.is_empty(), "{:?}", r.bad_events);
    assert_eq!(r.final_mode, Mode::Cutting);
    assert!(r.rms_measured < 0.2, "{r:?}");
    assert!(r.cut_m > 0.05, "{r:?}");
}
