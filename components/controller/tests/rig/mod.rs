//! The closed-loop rig the controller's tests and surveys share: the controller (in the
//! harness) drives `sim::Sim` through a small adapter that turns the sim's encoders and raw
//! F/T counts into an `ArmState` and a `Wrench` (tare, tool weight, sensor-to-tip
//! transform, a first-order low-pass), much as the arm driver and the F/T sensor do.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use controller::defs::{ControllerEvent, ControllerParam, ControllerTlm};
use controller::model::WamModel;
use controller::{ControllerCmd, ControllerOut, HybridController, Mode};
use kernel::CmdStatus;
use kernel::harness::Harness;
use nalgebra::Vector3;
use sim::driver::FlightView;
use sim::{JointCommand, Scenario, Sim};
use wam::{ArmState, Correction, MotionSetpoint, Wrench};

pub const TARE_S: f64 = 0.3;
pub const START_S: f64 = 0.5;

pub fn scenario(misalignment_deg: f64, profile: &str) -> Scenario {
    scenario_with(misalignment_deg, profile, 0.004)
}

pub fn scenario_with(misalignment_deg: f64, profile: &str, thickness_m: f64) -> Scenario {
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
pub struct Adapter {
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
pub struct Run {
    pub rms_true: f64,
    pub rms_measured: f64,
    pub max_abs_err: f64,
    pub final_mode: Mode,
    pub cut_m: f64,
    pub bad_events: Vec<String>,
    pub max_ik_err: f64,
    pub final_alpha_deg: f64,
    pub max_abs_alpha_last_5s_deg: f64,
    /// FNV-1a over the bits of every joint target sent.
    pub target_hash: u64,
}

/// Runs `seconds` of closed loop; START_CUT at 0.5 s; the force error is measured from
/// `settle_s` on, against the controller's own desired force.
pub fn run(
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
pub enum Setting {
    Param(ControllerParam),
    AdapterCutoffHz(f64),
}

/// A correction source for [`run_with`]: (time, truth) -> the correction to feed, if any.
pub type CorrFn<'a> = &'a dyn Fn(f64, &sim::Truth) -> Option<Correction>;

/// [`run`] with some parameters changed from their defaults and a correction source.
#[allow(clippy::too_many_arguments)]
pub fn run_with(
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

pub fn no_motion(_t: f64) -> MotionSetpoint {
    MotionSetpoint::default()
}

/// The scenario's operator profile, without its random jitter and wander: each segment's
/// velocity, reached under the operator's acceleration limit.
pub fn operator_of(sc: &Scenario) -> impl Fn(f64) -> MotionSetpoint + use<> {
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

pub fn sweep_10() -> Scenario {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sim/scenarios/sweep_10.toml");
    Scenario::load(&path).unwrap()
}
