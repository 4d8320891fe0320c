//! The paper's experiments, each derived from the one calibrated configuration
//! (`repro/paper_sinusoid.toml`) and run closed loop: the sinusoid (Figs. 8, 9 and
//! the three statistics), N_min (Fig. 7), Table II's sweep, the correction (Fig. 10) and the
//! patch (both axes with the kinematic calibration error on).

use crate::run::{Point, Probe, Trace, run};
use crate::stats::{max_abs, mean, rms, std};
use registration::EstimationMethod;
use serde_json::{Value, json};
use sim::Scenario;
use sim::scenario::{ArmSpec, SegmentSpec};
use testbed::run::Options;

/// The start-up commands every run adds: the peak force of the calibrated profile (46 N) is
/// above the controller's default FORCE_LIMIT (20 N); the dig-in detector's force-ringing
/// threshold (DIG_IN_RING) is tuned for a constant set-point, and a 21.5 N sinusoid is tracked
/// with errors of a few newtons; its friction-model margin (DIG_IN_MARGIN, 10 N over
/// mu f_n + F_c) is tuned near 20 N on an aligned cutter, and at the calibrated 24.5 N on a
/// plate tilted by 14 deg the normal force's component along x_c (about 6 N) adds to the
/// friction when the cut runs uphill: the back-and-forth legs of the correction read a
/// dig-in on the first uphill leg and retracted (the sim's truth: no step through the
/// blanket), so the margin is 16 N.
pub const PRELUDE: &str = "R0 ctrl.FORCE_LIMIT_PRM_SET 60\nR0 ctrl.DIG_IN_RING_PRM_SET 6\nR0 ctrl.DIG_IN_MARGIN_PRM_SET 16\n";

/// The Table II angles (deg).
pub const TABLE2_DEG: [f64; 10] = [2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0];

/// A cut counts as complete when the tip covered this fraction of the commanded path (the
/// tip lags the commanded speed a little, so a whole cut reads about 0.94 to 0.98).
pub const COMPLETE: f64 = 0.9;

/// The N_min values of Fig. 7.
pub const NMINS: [usize; 3] = [100, 300, 500];

/// Table I's vel_max (deg/s) and the value that fits Fig. 10 (one cut).
pub const VEL_TABLE1: f64 = 0.05;
/// The correction speed that completes the correction within one cut, as Fig. 10 shows
/// (deg/s); also the controller's MAX_CORRECTION_RATE (0.0175 rad/s).
pub const VEL_FIG10: f64 = 1.0;

/// Settings of a whole run of the experiments.
#[derive(Debug, Clone)]
pub struct Config {
    /// The calibrated base scenario.
    pub base: Scenario,
    /// Short runs (the test's `--quick`).
    pub quick: bool,
}

/// The options of a run.
fn options(correction: bool, vel: Option<f64>) -> Options {
    Options {
        correction,
        vel_max_deg_s: vel,
        prelude: PRELUDE.to_string(),
        ..Options::new("paper_sinusoid.toml")
    }
}

/// The base scenario with the seed `seed`.
fn seeded(base: &Scenario, seed: u64) -> Scenario {
    let mut sc = base.clone();
    sc.run.seed = base.run.seed.wrapping_add(seed);
    sc
}

/// Back-and-forth legs of `leg_s` at `v` (m/s) for `total_s`.
fn back_and_forth(v: f64, total_s: f64, leg_s: f64) -> Vec<SegmentSpec> {
    let mut out = Vec::new();
    let mut t = 0.0;
    let mut fwd = true;
    while t < total_s {
        let d = leg_s.min(total_s - t);
        out.push(SegmentSpec {
            duration_s: d,
            vx_mps: if fwd { v } else { -v },
            vy_mps: 0.0,
            yaw_rate_deg_s: 0.0,
        });
        t += d;
        fwd = !fwd;
    }
    out
}

/// The operator's speed in Table II and the correction (m/s). With the merged controller
/// (slope feed-forward, re-acquire) every Table II cut is whole at the sinusoid's 4.8 cm/s
/// too, but there the 300-sample window spans half the length it does at 3 cm/s (where every
/// second sample falls below l_min): 4 seeds at 4.8 cm/s gave Table II step errors of rms
/// 0.061 deg (0.043 at 3 cm/s), and Fig. 10's one cut of 36 s, 1.7 m long at 4.8 cm/s, left
/// the arm's workspace before the correction settled.
pub const CORRECTION_SPEED: f64 = 0.03;

/// A constant force at the base's mean.
fn constant_force(sc: &mut Scenario) {
    sc.force.profile = "constant".into();
    sc.force.amplitude_n = 0.0;
}

fn alphas_err(p: &[Point]) -> Vec<f64> {
    p.iter().map(|x| x.alpha_deg - x.true_alpha_deg).collect()
}

fn common(tr: &Trace) -> Value {
    json!({
        "cut_fraction": tr.cut_fraction(),
        "cut_m": tr.cut_m,
        "commanded_m": tr.commanded_m,
        "torque_saturated_steps": tr.saturated_steps,
        "dig_in_steps": tr.dig_in_steps,
        "max_compression_fraction": tr.max_compression,
        "events": tr.summary["events"].clone(),
        "warnings": tr.warnings,
        "faults": tr.summary["faults"].clone(),
    })
}

/// The sinusoid experiment for one seed: the three methods' std of alpha_e - alpha, the
/// paper's fitted stiffness, and N_min's trade-off (the paper's method at 100, 300, 500).
pub fn sinusoid(cfg: &Config, seed: u64) -> Result<Value, String> {
    let sc = seeded(&cfg.base, seed);
    let start = sc.operator.start_s;
    let mut probes = vec![
        Probe {
            method: EstimationMethod::None,
            n_min: 300,
        },
        Probe {
            method: EstimationMethod::Paper,
            n_min: 300,
        },
        Probe {
            method: EstimationMethod::Best,
            n_min: 300,
        },
    ];
    for n in NMINS {
        probes.push(Probe {
            method: EstimationMethod::Paper,
            n_min: n,
        });
    }
    let tr = run(sc, options(false, None), &probes, seed == 0)?;
    let e = |i: usize| alphas_err(&tr.probes[i]);
    let ks: Vec<f64> = tr.probes[1]
        .iter()
        .map(|p| p.k_n_per_m)
        .filter(|k| *k > 0.0)
        .collect();
    let kb: Vec<f64> = tr.probes[2]
        .iter()
        .map(|p| p.k_n_per_m)
        .filter(|k| *k > 0.0)
        .collect();
    let zero = tr.probes[1].iter().filter(|p| p.k_n_per_m == 0.0).count();
    let nmin: Vec<Value> = NMINS
        .iter()
        .enumerate()
        .map(|(j, n)| {
            let p = &tr.probes[3 + j];
            json!({
                "n_min": n,
                "std_deg": std(&alphas_err(p)),
                "mean_error_deg": mean(&alphas_err(p)),
                "first_estimate_s": p.first().map(|x| x.t_s - start),
                "estimates": p.len(),
            })
        })
        .collect();
    let mut v = json!({
        "seed": seed,
        "uncompensated_std_deg": std(&e(0)),
        "paper_std_deg": std(&e(1)),
        "best_std_deg": std(&e(2)),
        "uncompensated_mean_error_deg": mean(&e(0)),
        "paper_mean_error_deg": mean(&e(1)),
        "best_mean_error_deg": mean(&e(2)),
        "stiffness_mean_n_per_m": mean(&ks),
        "stiffness_std_n_per_m": std(&ks),
        "stiffness_zero_fraction": zero as f64 / tr.probes[1].len().max(1) as f64,
        "best_stiffness_mean_n_per_m": mean(&kb),
        "true_stiffness_n_per_m": cfg.base.blanket.stiffness_n_per_m,
        "estimates": tr.probes[1].len(),
        "nmin": nmin,
        "run": common(&tr),
    });
    if seed == 0 {
        v["trace"] = trace_json(&tr);
    }
    Ok(v)
}

/// The traces the figures need (seed 0 only).
fn trace_json(tr: &Trace) -> Value {
    let pts = |p: &[Point]| -> Vec<[f64; 3]> {
        p.iter()
            .map(|x| [x.t_s, x.alpha_deg, x.k_n_per_m])
            .collect()
    };
    // The trajectory in the frame of the first sample: progress along x_c and height along
    // z_c, raw and shifted by eq. 1 with the paper's mean k.
    let mut traj = Vec::new();
    if let Some(&(p0, _, z0, x0)) = tr.samples.first() {
        for &(p, f, _, _) in &tr.samples {
            let d = [p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]];
            let u = d[0] * x0[0] + d[1] * x0[1] + d[2] * x0[2];
            let h = d[0] * z0[0] + d[1] * z0[1] + d[2] * z0[2];
            traj.push([u, h, f]);
        }
    }
    json!({
        "none": pts(&tr.probes[0]),
        "paper": pts(&tr.probes[1]),
        "best": pts(&tr.probes[2]),
        "nmin": [pts(&tr.probes[3]), pts(&tr.probes[4]), pts(&tr.probes[5])],
        "trajectory": traj,
    })
}

/// Table II for one seed: the same plate (seed) at every angle, constant force, one cut of
/// 39 cm at [`CORRECTION_SPEED`].
pub fn table2(cfg: &Config, seed: u64) -> Result<Value, String> {
    let mut rows = Vec::new();
    for a in TABLE2_DEG {
        let mut sc = seeded(&cfg.base, seed);
        sc.plate.misalignment_y_deg = a;
        constant_force(&mut sc);
        sc.operator.segment = vec![
            SegmentSpec {
                duration_s: 13.0,
                vx_mps: CORRECTION_SPEED,
                vy_mps: 0.0,
                yaw_rate_deg_s: 0.0,
            },
            SegmentSpec {
                duration_s: 1.0,
                vx_mps: 0.0,
                vy_mps: 0.0,
                yaw_rate_deg_s: 0.0,
            },
        ];
        sc.run.duration_s = sc.operator.start_s + 14.0;
        sc.run.name = format!("table2_{a:02}");
        let probes = [Probe {
            method: EstimationMethod::Paper,
            n_min: 300,
        }];
        let tr = run(sc, options(false, None), &probes, false)?;
        let best: Vec<f64> = tr.flight.iter().map(|p| p.alpha_deg).collect();
        let paper: Vec<f64> = tr.probes[0].iter().map(|p| p.alpha_deg).collect();
        let truth: Vec<f64> = tr.flight.iter().map(|p| p.true_alpha_deg).collect();
        rows.push(json!({
            "nominal_deg": a,
            "mean_deg": mean(&best),
            "paper_mean_deg": mean(&paper),
            "true_mean_deg": mean(&truth),
            "std_deg": std(&best),
            "estimates": best.len(),
            "run": common(&tr),
        }));
    }
    // Steps between consecutive angles and offsets from the nominal.
    let mut prev: Option<f64> = None;
    let mut prev_true: Option<f64> = None;
    let mut steps = Vec::new();
    let mut vs_truth = Vec::new();
    for r in rows.iter_mut() {
        let m = r["mean_deg"].as_f64().unwrap_or(f64::NAN);
        let mt = r["true_mean_deg"].as_f64().unwrap_or(f64::NAN);
        let nominal = r["nominal_deg"].as_f64().unwrap_or(f64::NAN);
        let complete = r["run"]["cut_fraction"].as_f64().unwrap_or(0.0) >= COMPLETE;
        let step = prev.map(|p| m - p);
        if let Some(s) = step
            && s.is_finite()
        {
            steps.push(s - 2.0);
        }
        let true_step = prev_true.map(|p| mt - p);
        if let (Some(s), Some(t)) = (step, true_step)
            && (s - t).is_finite()
        {
            vs_truth.push(s - t);
        }
        r["step_deg"] = json!(step.filter(|s| s.is_finite()));
        r["true_step_deg"] = json!(true_step.filter(|s| s.is_finite()));
        r["offset_deg"] = json!(Some(m - nominal).filter(|s| s.is_finite()));
        r["complete"] = json!(complete);
        // A step counts only between two complete cuts.
        prev = complete.then_some(m);
        prev_true = complete.then_some(mt);
    }
    let offsets: Vec<f64> = rows
        .iter()
        .filter_map(|r| r["offset_deg"].as_f64())
        .collect();
    let full = rows.iter().all(|r| r["complete"].as_bool() == Some(true));
    Ok(json!({
        "seed": seed,
        "rows": rows,
        "step_rms_error_deg": rms(&steps),
        "step_max_error_deg": max_abs(&steps),
        "step_vs_truth_rms_error_deg": rms(&vs_truth),
        "step_vs_truth_max_error_deg": max_abs(&vs_truth),
        "offset_mean_deg": mean(&offsets),
        "offset_std_deg": std(&offsets),
        "every_cut_complete": full,
    }))
}

/// Table I's alpha_e_lower (deg): below it, Algorithm 2 does not correct.
pub const ALPHA_LOWER_TABLE1: f64 = 0.5;

/// A dead band that holds the true alpha within 0.5 deg (deg): Algorithm 2 stops anywhere
/// below alpha_e_lower, so the true alpha ends within alpha_e_lower plus the estimate's
/// error (about 0.08 deg 1-sigma in this run, so 0.5 deg of dead band leaves the true alpha
/// just above 0.5 in some seeds); 0.25 deg leaves three sigmas of margin.
pub const ALPHA_LOWER_HELD: f64 = 0.25;

/// The correction from 14 deg at `vel` deg/s over a cut of `cut_s` at [`CORRECTION_SPEED`]:
/// with Algorithm 2's dead band `alpha_lower_deg`:
/// one way (`one_way`, 3 cm/s x `cut_s` from a start 0.30 m further back), or back and forth over legs
/// of 8 s (24 cm) for the long runs Table I's vel_max needs.
pub fn correction(
    cfg: &Config,
    seed: u64,
    vel: f64,
    cut_s: f64,
    one_way: bool,
    alpha_lower_deg: f64,
) -> Result<Value, String> {
    let mut sc = seeded(&cfg.base, seed);
    sc.plate.misalignment_y_deg = 14.0;
    constant_force(&mut sc);
    if one_way {
        sc.plate.origin_m[1] -= 0.30;
        sc.operator.segment = back_and_forth(CORRECTION_SPEED, cut_s, cut_s);
    } else {
        sc.operator.segment = back_and_forth(CORRECTION_SPEED, cut_s, 8.0);
    }
    sc.run.duration_s = sc.operator.start_s + cut_s + 0.5;
    sc.run.name = format!("correction_{vel}");
    let start = sc.operator.start_s;
    let mut opts = options(true, Some(vel));
    opts.prelude.push_str(&format!(
        "R0 reg.ALPHA_LOWER_DEG_PRM_SET {alpha_lower_deg}\n"
    ));
    let tr = run(sc, opts, &[], seed == 0)?;
    let end = tr.true_alpha.last().map_or(0.0, |x| x.0);
    let last10: Vec<f64> = tr
        .true_alpha
        .iter()
        .filter(|(t, _)| *t >= end - 10.0)
        .map(|(_, a)| *a)
        .collect();
    // The first time after which |alpha| stays within 0.5 deg to the end.
    let mut within = None;
    for &(t, a) in tr.true_alpha.iter().rev() {
        if a.abs() > 0.5 {
            break;
        }
        within = Some(t - start);
    }
    let err = alphas_err(&tr.flight);
    let mut v = json!({
        "seed": seed,
        "start_deg": tr.true_alpha.first().map(|x| x.1),
        "vel_max_deg_s": vel,
        "alpha_lower_deg": alpha_lower_deg,
        "cut_s": cut_s,
        "one_way": one_way,
        "max_abs_last_10s_deg": max_abs(&last10),
        "time_to_within_0_5_deg_s": within,
        "final_true_alpha_deg": tr.true_alpha.last().map(|x| x.1),
        "estimate_error_mean_deg": mean(&err),
        "estimate_error_std_deg": std(&err),
        "first_estimate_s": tr.flight.first().map(|p| p.t_s - start),
        "run": common(&tr),
    });
    if seed == 0 {
        let step = (tr.true_alpha.len() / 800).max(1);
        v["trace"] = json!({
            "true_alpha": tr.true_alpha.iter().step_by(step).map(|x| [x.0, x.1]).collect::<Vec<_>>(),
            "alpha_e": tr.flight.iter().step_by(step).map(|p| [p.t_s, p.alpha_deg]).collect::<Vec<_>>(),
        });
    }
    Ok(v)
}

/// The patch (three sides) with the kinematic calibration error on: the plate-frame
/// estimate's alpha and beta at the end against the truth, and the last window's.
pub fn patch(cfg: &Config, patch: &Scenario, seed: u64) -> Result<Value, String> {
    let mut sc = patch.clone();
    sc.run.seed = patch.run.seed.wrapping_add(seed);
    sc.blanket = cfg.base.blanket.clone();
    sc.sensor = cfg.base.sensor.clone();
    let d = ArmSpec::default();
    sc.arm.calibration_error_m = d.calibration_error_m;
    sc.arm.calibration_error_deg = d.calibration_error_deg;
    sc.force.mean_n = cfg.base.force.mean_n;
    constant_force(&mut sc);
    let tr = run(sc, options(true, None), &[], false)?;
    let s = &tr.summary;
    let f = |k: &str| s[k].as_f64();
    let diff = |e: &str, t: &str| match (f(e), f(t)) {
        (Some(a), Some(t)) => Some(a - t),
        _ => None,
    };
    // The plate-frame estimate (every contact point since the start, in the base frame,
    // reported about the cutter's current axes) determines both angles; the last window's
    // estimate on the last side sees one straight cut and so alpha only.
    let ae = diff("final_plate_alpha_deg", "final_true_misalignment_deg");
    let be = diff("final_plate_beta_deg", "final_true_beta_deg");
    Ok(json!({
        "seed": seed,
        "alpha_error_deg": ae,
        "beta_error_deg": be,
        "plate_alpha_sigma_deg": f("final_plate_alpha_sigma_deg"),
        "plate_beta_sigma_deg": f("final_plate_beta_sigma_deg"),
        "window_alpha_error_deg": diff("final_alpha_e_deg", "final_true_misalignment_deg"),
        "window_beta_error_deg": diff("final_beta_e_deg", "final_true_beta_deg"),
        "normal_observable": s["normal_observable"].clone(),
        "final_true_alpha_deg": f("final_true_misalignment_deg"),
        "final_true_beta_deg": f("final_true_beta_deg"),
        "run": common(&tr),
    }))
}
