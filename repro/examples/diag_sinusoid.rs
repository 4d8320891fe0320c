//! Diagnostic of the uncompensated std of the sinusoid experiment: the measured force and
//! deflection amplitudes, the window's length and duration, the predicted std of the line
//! fit's slope error next to the measured one.
//!
//! `cargo run --release -p repro --example diag_sinusoid -- [SEEDS] [KEY=VALUE]...`
//! (`DIAG_SCENARIO=FILE` for another scenario than `repro/paper_sinusoid.toml`). Columns: the
//! force amplitude measured (F/T) and true (contact), the deflection (penetration) amplitude
//! and mean from the sim's truth (mm), the effective stiffness, the tip speed along x_c, the
//! fraction of samples above l_min, the window's length (mm) and duration (s), the force
//! period's length along the cut (mm), the predicted std (deg), the std of the slope error
//! of the true deflection alone over each window, the measured std of the uncompensated
//! estimate, the number of estimates and their time span. Per seed on stderr: saturated steps
//! per joint.

// A diagnostic tool: a failed run or an empty trace is a panic with its message.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::needless_range_loop
)]

use registration::{EstimationMethod, Estimator, Method, Params, Update};
use testbed::run::{FlightRun, Options};

#[derive(Clone, Copy)]
struct S {
    t: f64,
    u: f64,
    pen: f64,
    fz: f64,
    fn_true: f64,
    k_local: f64,
    accepted: bool,
}

fn fit_sin(ts: &[f64], ys: &[f64], w: f64) -> (f64, f64, f64) {
    // y = a + b sin wt + c cos wt by normal equations (3x3).
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for (t, y) in ts.iter().zip(ys) {
        let x = [1.0, (w * t).sin(), (w * t).cos()];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += x[i] * x[j];
            }
            r[i] += x[i] * y;
        }
    }
    let s = solve3(m, r);
    (s[0], s[1].hypot(s[2]), s[2].atan2(s[1]))
}

fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> [f64; 3] {
    for i in 0..3 {
        let p = a[i][i];
        for j in i + 1..3 {
            let f = a[j][i] / p;
            for k in 0..3 {
                a[j][k] -= f * a[i][k];
            }
            b[j] -= f * b[i];
        }
    }
    let mut x = [0.0; 3];
    for i in (0..3).rev() {
        let mut s = b[i];
        for k in i + 1..3 {
            s -= a[i][k] * x[k];
        }
        x[i] = s / a[i][i];
    }
    x
}

fn ols_slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
    }
    sxy / sxx
}

fn std(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt()
}

fn j1(x: f64) -> f64 {
    (x.sin() - x * x.cos()) / (x * x)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seeds: u64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(1);
    let sets: Vec<String> = args.iter().skip(1).cloned().collect();
    let path = std::env::var_os("DIAG_SCENARIO")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(repro::calibrated_scenario);
    let base = repro::load_with(&path, &sets).expect("scenario");
    println!(
        "seed  F_amp_meas F_amp_true  pen_amp  pen_mean  k_eff(F/pen) v_mm_s  acc%  L_mm  dur_s  lam_mm  pred_std  defl_only_std  none_std  n_est  est_span_s"
    );
    for seed in 0..seeds {
        let mut sc = base.clone();
        sc.run.seed = base.run.seed.wrapping_add(seed);
        let period = sc.force.period_s;
        let start = sc.operator.start_s;
        let opts = Options {
            correction: false,
            prelude: repro::experiments::PRELUDE.to_string(),
            ..Options::new("paper_sinusoid.toml")
        };
        let mut r = FlightRun::with_scenario(sc, opts).expect("run");
        let mut est = Estimator::new(Params {
            estimation: EstimationMethod::None,
            n_min: 300,
            method: Method::Incremental,
            ..Params::default()
        })
        .expect("est");
        let mut ss: Vec<S> = Vec::new();
        let mut errs = Vec::new();
        let mut est_t = Vec::new();
        let mut last_t = f64::NEG_INFINITY;
        let mut sat = [0u64; 7];
        let mut x0: Option<([f64; 3], [f64; 3])> = None;
        let mut window_idx: Vec<(usize, f64)> = Vec::new(); // (index in ss, t) of estimates
        while !r.done() {
            r.step();
            let truth = r.truth();
            for (c, x) in sat.iter_mut().zip(truth.torque_saturated) {
                *c += u64::from(x);
            }
            let reg = &r.topo.reg.comp;
            let Some(s) = reg.last_sample().copied() else {
                continue;
            };
            if s.t_s <= last_t {
                continue;
            }
            last_t = s.t_s;
            let ax = registration::math::quat_axes(s.q_cutter_to_base);
            let (p0, xc) = *x0.get_or_insert((s.p_base, ax[0]));
            let d = [
                s.p_base[0] - p0[0],
                s.p_base[1] - p0[1],
                s.p_base[2] - p0[2],
            ];
            let u = d[0] * xc[0] + d[1] * xc[1] + d[2] * xc[2];
            let up = est.push(s);
            let accepted = matches!(up, Update::NoEstimate(_) | Update::Estimate(_));
            ss.push(S {
                t: s.t_s,
                u,
                pen: truth.penetration_m,
                fz: s.fz_n,
                fn_true: truth.normal_force_n,
                k_local: truth.k_local_n_per_m,
                accepted,
            });
            if let Update::Estimate(e) = up {
                errs.push(e.alpha_e_deg() - truth.alpha_deg);
                est_t.push(e.t_s);
                window_idx.push((ss.len() - 1, e.t_s));
            }
        }
        // Cutting interval: after the start, in contact.
        let cut: Vec<&S> = ss
            .iter()
            .filter(|x| x.t > start + 0.5 && x.pen > 0.0 && x.accepted)
            .collect();
        let ts: Vec<f64> = cut.iter().map(|x| x.t).collect();
        let w = 2.0 * std::f64::consts::PI / period;
        let (_, fa, _) = fit_sin(&ts, &cut.iter().map(|x| x.fz).collect::<Vec<_>>(), w);
        let (_, fta, _) = fit_sin(&ts, &cut.iter().map(|x| x.fn_true).collect::<Vec<_>>(), w);
        let (pm, pa, _) = fit_sin(&ts, &cut.iter().map(|x| x.pen).collect::<Vec<_>>(), w);
        let kl = cut.iter().map(|x| x.k_local).sum::<f64>() / cut.len() as f64;
        eprintln!("seed {seed}: saturated steps per joint {sat:?}, mean k_local {kl:.0}");
        // Speed along the cut.
        let (ua, ub) = (cut.first().unwrap(), cut.last().unwrap());
        let v = (ub.u - ua.u) / (ub.t - ua.t);
        let in_cut = ss
            .iter()
            .filter(|x| x.t > start + 0.5 && x.t < ub.t)
            .count();
        let acc = cut.len() as f64 / in_cut.max(1) as f64;
        // Window length and duration: the 300 accepted samples ending at each estimate.
        let acc_idx: Vec<usize> = (0..ss.len()).filter(|&i| ss[i].accepted).collect();
        let mut ls = Vec::new();
        let mut durs = Vec::new();
        let mut defl = Vec::new();
        for &(i, _) in &window_idx {
            let pos = acc_idx.iter().position(|&j| j == i).unwrap();
            let win: Vec<&S> = acc_idx[pos + 1 - 300..=pos]
                .iter()
                .map(|&j| &ss[j])
                .collect();
            ls.push(win.last().unwrap().u - win[0].u);
            durs.push(win.last().unwrap().t - win[0].t);
            // Slope error from the true deflection alone (the tip sits pen below the surface).
            let us: Vec<f64> = win.iter().map(|x| x.u).collect();
            let zs: Vec<f64> = win.iter().map(|x| -x.pen).collect();
            defl.push(ols_slope(&us, &zs).atan().to_degrees());
        }
        let l = ls.iter().sum::<f64>() / ls.len() as f64;
        let dur = durs.iter().sum::<f64>() / durs.len() as f64;
        let lam = v * period;
        let x = std::f64::consts::PI * l / lam;
        let pred = (6.0 * pa / l * j1(x)).abs() / 2f64.sqrt();
        println!(
            "{seed:4}  {fa:9.2}  {fta:9.2}  {:7.3}  {:7.3}  {:10.0}  {:6.1}  {:4.0}  {:5.0}  {:5.2}  {:6.0}  {:8.3}  {:12.3}  {:8.3}  {:5}  {:5.2}",
            pa * 1e3,
            pm * 1e3,
            fta / pa,
            v * 1e3,
            acc * 100.0,
            l * 1e3,
            dur,
            lam * 1e3,
            pred.to_degrees(),
            std(&defl),
            std(&errs),
            errs.len(),
            est_t.last().unwrap_or(&0.0) - est_t.first().unwrap_or(&0.0),
        );
    }
}
