//! Aggregation over seeds into `results.json`, the Markdown report beside the paper's numbers
//! and the SVG figures (Figs. 7, 8, 9, 10).

use std::fmt::Write as _;
use std::path::Path;

use crate::experiments::{Config, NMINS, TABLE2_DEG};
use crate::stats::{max_abs, mean, rms, std};
use crate::svg::{Panel, Series, render};
use serde_json::{Value, json};

/// The paper's numbers (data/paper-results.json of the design notes).
pub mod paper {
    /// Table II: nominal angle and mean alpha_e (deg).
    pub const TABLE2: [(f64, f64); 10] = [
        (2.0, 1.67),
        (4.0, 3.98),
        (6.0, 5.88),
        (8.0, 7.87),
        (10.0, 9.86),
        (12.0, 11.93),
        (14.0, 13.79),
        (16.0, 15.92),
        (18.0, 17.80),
        (20.0, 19.67),
    ];
    /// Std of alpha_e without compensation (deg).
    pub const UNCOMPENSATED_STD: f64 = 1.94;
    /// Std of alpha_e with compensation (deg).
    pub const COMPENSATED_STD: f64 = 0.74;
    /// Fitted stiffness mean (N/m).
    pub const K_MEAN: f64 = 12357.8;
    /// Fitted stiffness std (N/m).
    pub const K_STD: f64 = 2739.9;
    /// Time of initial data collection (s).
    pub const FIRST_ESTIMATE_S: f64 = 4.0;
}

fn col(v: &[Value], f: impl Fn(&Value) -> Option<f64>) -> Vec<f64> {
    v.iter().filter_map(f).filter(|x| x.is_finite()).collect()
}

fn num(v: &Value, k: &str) -> Option<f64> {
    v.get(k).and_then(Value::as_f64)
}

/// Mean over seeds with the seed std beside it.
fn over(v: &[Value], k: &str, out: &mut serde_json::Map<String, Value>) {
    let c = col(v, |x| num(x, k));
    out.insert(k.to_string(), json!(finite(mean(&c))));
    out.insert(format!("{k}_seed_std"), json!(finite(std(&c))));
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn strip_trace(v: &Value) -> Value {
    let mut v = v.clone();
    if let Some(o) = v.as_object_mut() {
        o.remove("trace");
    }
    v
}

/// Builds results.json from the per-seed results: [sinusoid, table2, correction at Table I's
/// vel_max, correction at Fig. 10's, patch, correction at Fig. 10's with the dead band that
/// holds 0.5 deg].
pub fn aggregate(by: &[Vec<Value>; 6], meta: Value) -> Value {
    let [sin, t2, c1, c10, pat, ch] = by;
    let mut s = serde_json::Map::new();
    for k in [
        "uncompensated_std_deg",
        "paper_std_deg",
        "best_std_deg",
        "stiffness_mean_n_per_m",
        "stiffness_std_n_per_m",
        "stiffness_zero_fraction",
        "best_stiffness_mean_n_per_m",
        "uncompensated_mean_error_deg",
        "paper_mean_error_deg",
        "best_mean_error_deg",
    ] {
        over(sin, k, &mut s);
    }
    if let Some(first) = sin.first() {
        s.insert(
            "true_stiffness_n_per_m".into(),
            first["true_stiffness_n_per_m"].clone(),
        );
    }
    let sat: Vec<f64> = col(sin, |x| x["run"]["torque_saturated_steps"].as_f64());
    let dig: Vec<f64> = col(sin, |x| x["run"]["dig_in_steps"].as_f64());
    let comp: Vec<f64> = col(sin, |x| x["run"]["max_compression_fraction"].as_f64());
    let cutf: Vec<f64> = col(sin, |x| x["run"]["cut_fraction"].as_f64());
    s.insert(
        "torque_saturated_steps_max".into(),
        json!(sat.iter().fold(0.0f64, |m, x| m.max(*x))),
    );
    s.insert(
        "dig_in_steps_max".into(),
        json!(dig.iter().fold(0.0f64, |m, x| m.max(*x))),
    );
    s.insert(
        "max_compression_fraction".into(),
        json!(comp.iter().fold(0.0f64, |m, x| m.max(*x))),
    );
    s.insert(
        "cut_fraction_min".into(),
        json!(cutf.iter().fold(1.0f64, |m, x| m.min(*x))),
    );
    s.insert("seeds".into(), json!(sin.len()));
    s.insert(
        "per_seed".into(),
        Value::Array(sin.iter().map(strip_trace).collect()),
    );

    let nmin: Vec<Value> = NMINS
        .iter()
        .enumerate()
        .map(|(j, n)| {
            let rows: Vec<Value> = sin.iter().map(|x| x["nmin"][j].clone()).collect();
            let mut m = serde_json::Map::new();
            m.insert("n_min".into(), json!(n));
            over(&rows, "std_deg", &mut m);
            over(&rows, "first_estimate_s", &mut m);
            over(&rows, "mean_error_deg", &mut m);
            Value::Object(m)
        })
        .collect();

    let table2 = t2.first().map_or(Value::Null, |first| {
        let mut t = first.clone();
        let steps = col(t2, |x| num(x, "step_rms_error_deg"));
        let maxs = col(t2, |x| num(x, "step_max_error_deg"));
        let vt = col(t2, |x| num(x, "step_vs_truth_rms_error_deg"));
        let vtm = col(t2, |x| num(x, "step_vs_truth_max_error_deg"));
        t["over_seeds"] = json!({
            "seeds": t2.len(),
            "step_rms_error_deg_mean": finite(mean(&steps)),
            "step_rms_error_deg_max": finite(steps.iter().fold(f64::NAN, |m, x| m.max(*x))),
            "step_max_error_deg_max": finite(maxs.iter().fold(f64::NAN, |m, x| m.max(*x))),
            "step_vs_truth_rms_error_deg_mean": finite(mean(&vt)),
            "step_vs_truth_max_error_deg_max": finite(vtm.iter().fold(f64::NAN, |m, x| m.max(*x))),
            "every_cut_complete": t2.iter().all(|x| x["every_cut_complete"].as_bool() == Some(true)),
            "per_seed": t2.iter().map(|x| json!({
                "seed": x["seed"],
                "step_rms_error_deg": x["step_rms_error_deg"],
                "step_max_error_deg": x["step_max_error_deg"],
                "offset_mean_deg": x["offset_mean_deg"],
                "every_cut_complete": x["every_cut_complete"],
            })).collect::<Vec<_>>(),
        });
        t
    });

    let corr = |v: &[Value], which: &str, why: &str| -> Value {
        let mut m = serde_json::Map::new();
        m.insert("which".into(), json!(which));
        m.insert("why".into(), json!(why));
        for k in [
            "start_deg",
            "vel_max_deg_s",
            "alpha_lower_deg",
            "cut_s",
            "max_abs_last_10s_deg",
            "time_to_within_0_5_deg_s",
            "estimate_error_mean_deg",
            "estimate_error_std_deg",
            "first_estimate_s",
        ] {
            over(v, k, &mut m);
        }
        let worst = col(v, |x| num(x, "max_abs_last_10s_deg"));
        m.insert(
            "max_abs_last_10s_deg_worst_seed".into(),
            json!(finite(worst.iter().fold(f64::NAN, |a, x| a.max(*x)))),
        );
        let reached = v
            .iter()
            .filter(|x| x["time_to_within_0_5_deg_s"].is_number())
            .count();
        m.insert("seeds_within_0_5".into(), json!(reached));
        m.insert("seeds".into(), json!(v.len()));
        Value::Object(m)
    };
    let correction = json!([
        corr(
            c1,
            "table1",
            "Table I's vel_max as printed, over a cut long enough (back-and-forth legs)"
        ),
        corr(
            c10,
            "fig10",
            "Fig. 10 shows the whole correction within one cut: 1 deg/s (the controller's MAX_CORRECTION_RATE) finishes it in about 15 s of a 36 s cut"
        ),
        corr(
            ch,
            "fig10_held",
            "Fig. 10's vel_max with alpha_e_lower 0.25 deg instead of Table I's 0.5: Algorithm 2 stops anywhere below alpha_e_lower, so the true alpha ends within alpha_e_lower plus the estimate's error; 0.5 leaves it just above 0.5 deg in some seeds"
        ),
    ]);

    let ae = col(pat, |x| num(x, "alpha_error_deg"));
    let be = col(pat, |x| num(x, "beta_error_deg"));
    let wae = col(pat, |x| num(x, "window_alpha_error_deg"));
    let patch = json!({
        "estimate": "plate frame (registration's PLATE_FRAME fit, every contact point since the start)",
        "window_alpha_error_deg": finite(max_abs(&wae)),
        "window_alpha_error_rms_deg": finite(rms(&wae)),
        "alpha_error_deg": finite(max_abs(&ae)),
        "beta_error_deg": finite(max_abs(&be)),
        "alpha_error_rms_deg": finite(rms(&ae)),
        "beta_error_rms_deg": finite(rms(&be)),
        "seeds": pat.len(),
        "seeds_with_beta": be.len(),
        "calibration_error": true,
        "per_seed": pat,
    });

    json!({
        "meta": meta,
        "sinusoid": Value::Object(s),
        "table2": table2,
        "correction": correction,
        "nmin": nmin,
        "patch": patch,
    })
}

/// The least-squares line y = a + b x through the points (a = b = 0 with fewer than two).
fn line_fit(p: impl Iterator<Item = (f64, f64)> + Clone) -> (f64, f64) {
    let n = p.clone().count() as f64;
    if n < 2.0 {
        return (0.0, 0.0);
    }
    let (sx, sy) = p.clone().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let (sxy, sxx) = p.fold((0.0, 0.0), |(a, b), (x, y)| {
        (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
    });
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (my - b * mx, b)
}

fn f(v: &Value, d: usize) -> String {
    match v.as_f64() {
        Some(x) if x.is_finite() => format!("{x:.d$}"),
        _ => "—".into(),
    }
}

fn pts(v: &Value, i: usize) -> Vec<(f64, f64)> {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|p| Some((p.get(0)?.as_f64()?, p.get(i)?.as_f64()?)))
                .collect()
        })
        .unwrap_or_default()
}

/// Writes results.json, report.md and the figures into `dir`.
pub fn write(dir: &Path, cfg: &Config, by: &[Vec<Value>; 6], meta: Value) -> Result<(), String> {
    let res = aggregate(by, meta);
    let w = |name: &str, text: &str| {
        std::fs::write(dir.join(name), text).map_err(|e| format!("{name}: {e}"))
    };
    w(
        "results.json",
        &serde_json::to_string_pretty(&res).map_err(|e| e.to_string())?,
    )?;
    let nominal = cfg.base.plate.misalignment_y_deg;
    // Figures from seed 0, and their data.
    if let Some(tr) = by[0].first().map(|x| &x["trace"]) {
        w(
            "trace_sinusoid_seed0.json",
            &serde_json::to_string(tr).map_err(|e| e.to_string())?,
        )?;
        let truth = |p: &[(f64, f64)]| -> Vec<(f64, f64)> {
            p.iter().map(|&(t, _)| (t, nominal)).collect()
        };
        let mk = |i: usize, title: &str| -> Panel {
            let p = pts(&tr["nmin"][i], 1);
            Panel {
                title: title.into(),
                x_label: "time (s)".into(),
                y_label: "alpha_e (deg)".into(),
                series: vec![
                    Series::line("alpha_e (paper's method)", "#1f5fbf", p.clone()),
                    Series::dashed("nominal misalignment", "black", truth(&p)),
                ],
            }
        };
        w(
            "fig7.svg",
            &render(&[
                mk(0, "Fig. 7 (top): N_min = 100"),
                mk(1, "N_min = 300 (Table I)"),
                mk(2, "Fig. 7 (bottom): N_min = 500"),
            ]),
        )?;
        let kmean = res["sinusoid"]["per_seed"][0]["stiffness_mean_n_per_m"]
            .as_f64()
            .unwrap_or(f64::NAN);
        let traj = pts(&tr["trajectory"], 1);
        let forces = pts(&tr["trajectory"], 2);
        // The cut only (past the first millimetre), in mm, both detrended by the straight line
        // fitted to the compensated trajectory (the tilt would hide millimetres of deflection).
        let cut: Vec<(f64, f64, f64)> = traj
            .iter()
            .zip(&forces)
            .filter(|((u, _), _)| *u > 1e-3)
            .map(|(&(u, h), &(_, f))| (u * 1000.0, h * 1000.0, (h + f / kmean) * 1000.0))
            .collect();
        let (a, b) = line_fit(cut.iter().map(|&(u, _, c)| (u, c)));
        let raw: Vec<(f64, f64)> = cut.iter().map(|&(u, h, _)| (u, h - a - b * u)).collect();
        let comp: Vec<(f64, f64)> = cut.iter().map(|&(u, _, c)| (u, c - a - b * u)).collect();
        let none = pts(&tr["none"], 1);
        w(
            "fig8.svg",
            &render(&[
                Panel {
                    title:
                        "Fig. 8 (top): cutter trajectory before and after stiffness compensation"
                            .into(),
                    x_label: "along x_c (mm)".into(),
                    y_label: "along z_c, minus the fitted line (mm)".into(),
                    series: vec![
                        Series::line("before (measured)", "#c03030", raw),
                        Series::line(
                            &format!("after (eq. 1, k = {kmean:.0} N/m)"),
                            "#1f5fbf",
                            comp,
                        ),
                    ],
                },
                Panel {
                    title: "Fig. 8 (bottom): estimated misalignment".into(),
                    x_label: "time (s)".into(),
                    y_label: "alpha_e (deg)".into(),
                    series: vec![
                        Series::line("without compensation", "#c03030", none.clone()),
                        Series::line("with compensation (paper)", "#1f5fbf", pts(&tr["paper"], 1)),
                        Series::line("best (joint fit)", "#2a9d3a", pts(&tr["best"], 1)),
                        Series::dashed("true", "black", truth(&none)),
                    ],
                },
            ]),
        )?;
        w(
            "fig9.svg",
            &render(&[Panel {
                title:
                    "Fig. 9: estimated stiffness (paper's fit; 0 where the correlation test fails)"
                        .into(),
                x_label: "time (s)".into(),
                y_label: "k (N/m)".into(),
                series: vec![
                    Series::dots("paper's fit of (dz, df)", "#1f5fbf", pts(&tr["paper"], 2)),
                    Series::dots(
                        "best (joint fit on positions)",
                        "#2a9d3a",
                        pts(&tr["best"], 2),
                    ),
                ],
            }]),
        )?;
    }
    for (v, name) in [
        (&by[2], "trace_correction_table1_seed0.json"),
        (&by[3], "trace_correction_fig10_seed0.json"),
    ] {
        if let Some(tr) = v.first().map(|x| &x["trace"]) {
            w(name, &serde_json::to_string(tr).map_err(|e| e.to_string())?)?;
        }
    }
    let corr_panel = |v: &[Value], title: &str| -> Option<Panel> {
        let tr = &v.first()?["trace"];
        Some(Panel {
            title: title.into(),
            x_label: "time (s)".into(),
            y_label: "misalignment (deg)".into(),
            series: vec![
                Series::line("true alpha", "black", pts(&tr["true_alpha"], 1)),
                Series::line("alpha_e (estimate)", "#1f5fbf", pts(&tr["alpha_e"], 1)),
                Series::dashed(
                    "+0.5 deg",
                    "#888888",
                    pts(&tr["true_alpha"], 1)
                        .iter()
                        .map(|p| (p.0, 0.5))
                        .collect(),
                ),
                Series::dashed(
                    "-0.5 deg",
                    "#888888",
                    pts(&tr["true_alpha"], 1)
                        .iter()
                        .map(|p| (p.0, -0.5))
                        .collect(),
                ),
            ],
        })
    };
    let panels: Vec<Panel> = [
        corr_panel(
            &by[3],
            "Fig. 10: plane registration with correction (vel_max 1 deg/s)",
        ),
        corr_panel(
            &by[2],
            "Table I's vel_max 0.05 deg/s (long back-and-forth cut)",
        ),
    ]
    .into_iter()
    .flatten()
    .collect();
    if !panels.is_empty() {
        w("fig10.svg", &render(&panels))?;
    }
    w("report.md", &markdown(&res, cfg))?;
    Ok(())
}

fn markdown(r: &Value, cfg: &Config) -> String {
    let s = &r["sinusoid"];
    let m = &r["meta"];
    let mut o = String::new();
    let _ = writeln!(o, "# The paper's experiments, rerun closed loop\n");
    let _ = writeln!(
        o,
        "Flight software on the calibrated simulator (`repro/{}`{}), {} seeds per experiment{}, {} threads, {:.0} s of wall time. Regenerate with `cargo run --release -p repro -- --out DIR`.\n",
        m["scenario"].as_str().unwrap_or("?"),
        if m["overrides"].as_array().is_some_and(|a| !a.is_empty()) {
            format!(" with {}", m["overrides"])
        } else {
            String::new()
        },
        m["seeds"],
        if m["quick"].as_bool() == Some(true) {
            " (quick: short runs)"
        } else {
            ""
        },
        m["threads"],
        m["wall_seconds"].as_f64().unwrap_or(0.0),
    );
    let _ = writeln!(
        o,
        "## Second experiment: sinusoidal force, 10 deg nominal (Figs. 8, 9)\n"
    );
    let _ = writeln!(
        o,
        "Std of alpha_e minus the true alpha over each run's estimates, mean over seeds (± the std over seeds). The three methods see the same samples of each closed-loop run (the flight component runs `best`; `none` and `paper` are the same estimator with METHOD 0 and 1 on its samples).\n"
    );
    let _ = writeln!(o, "| quantity | paper | ours (mean ± seed std) | target |");
    let _ = writeln!(o, "|---|---|---|---|");
    let row = |o: &mut String, name: &str, p: &str, k: &str, d: usize, target: &str| {
        let _ = writeln!(
            o,
            "| {name} | {p} | {} ± {} | {target} |",
            f(&s[k], d),
            f(&s[format!("{k}_seed_std")], d)
        );
    };
    row(
        &mut o,
        "std alpha_e, no compensation (deg)",
        "1.94",
        "uncompensated_std_deg",
        2,
        "1.94 ± 0.2",
    );
    row(
        &mut o,
        "std alpha_e, paper's compensation (deg)",
        "0.74",
        "paper_std_deg",
        2,
        "0.74 ± 0.15",
    );
    row(
        &mut o,
        "std alpha_e, best (deg)",
        "—",
        "best_std_deg",
        3,
        "≤ 0.3",
    );
    row(
        &mut o,
        "fitted stiffness mean (N/m)",
        "12,358",
        "stiffness_mean_n_per_m",
        0,
        "12,358 ± 15 %",
    );
    row(
        &mut o,
        "fitted stiffness std (N/m)",
        "2,740",
        "stiffness_std_n_per_m",
        0,
        "like 2,740",
    );
    row(
        &mut o,
        "fraction of zero k (correlation test fails)",
        "some",
        "stiffness_zero_fraction",
        3,
        "",
    );
    row(
        &mut o,
        "mean alpha_e − alpha, no compensation (deg)",
        "—",
        "uncompensated_mean_error_deg",
        3,
        "",
    );
    row(
        &mut o,
        "mean alpha_e − alpha, paper (deg)",
        "—",
        "paper_mean_error_deg",
        3,
        "",
    );
    row(
        &mut o,
        "mean alpha_e − alpha, best (deg)",
        "—",
        "best_mean_error_deg",
        3,
        "",
    );
    row(
        &mut o,
        "best's fitted stiffness mean (N/m)",
        "—",
        "best_stiffness_mean_n_per_m",
        0,
        "",
    );
    let _ = writeln!(
        o,
        "\nThe blanket's true small-compression stiffness is {} N/m: the paper's fit of adjacent differences is attenuated by force noise that compresses nothing (the cutting ripple), which is why its k comes out high and its compensation removes only part of the deflection; the joint fit on positions is not. Limits of the experiment, worst seed: {} steps with a joint torque saturated, {} steps through the blanket, peak compression {:.0} % of the thickness, smallest cut fraction {:.3}.\n",
        f(&s["true_stiffness_n_per_m"], 0),
        f(&s["torque_saturated_steps_max"], 0),
        f(&s["dig_in_steps_max"], 0),
        100.0 * s["max_compression_fraction"].as_f64().unwrap_or(f64::NAN),
        s["cut_fraction_min"].as_f64().unwrap_or(f64::NAN),
    );
    let none = s["uncompensated_std_deg"].as_f64().unwrap_or(f64::NAN);
    if !(paper::UNCOMPENSATED_STD - 0.2..=paper::UNCOMPENSATED_STD + 0.2).contains(&none) {
        let _ = writeln!(
            o,
            "**Calibration not met for the uncompensated std** ({none:.2} deg against {} ± 0.2). The search and its results are in `repro/paper_sinusoid.toml`.\n",
            paper::UNCOMPENSATED_STD
        );
    }
    let _ = writeln!(
        o,
        "What sets the uncompensated std: the least-squares slope error of a deflection A sin(2 pi u / lambda) over a window of length L has a std over the phase of (6 A / L) |j1(pi L / lambda)| / sqrt(2), at most 1.85 A / L near pi L / lambda = 2. `cargo run --release -p repro --example diag_sinusoid -- 4` prints, from the sim's truth, the deflection amplitude A (measured once for `repro/paper_sinusoid.toml` as committed, 4 seeds: 2.8 to 2.9 mm; the force loop tracks 94 % of the {} N amplitude, over {:.0} N/m), the window's length L (146 to 154 mm: 300 samples at 4.75 cm/s, 91 to 97 % of them above l_min) and duration (3.0 to 3.3 s), and the predicted std (1.96 to 2.07 deg) beside the measured one (1.87 to 2.03). The first calibration's 0.87 to 1.0 deg had A = 1.5 mm (a tape seam 35 % stiffer centred on the cut, a viscoelastic branch and stiffening: 10,600 N/m under the tip) over L = 157 mm (14 % of the samples below l_min at 4.5 cm/s), which predicts 1.0 deg.\n",
        cfg.base.force.amplitude_n, cfg.base.blanket.stiffness_n_per_m,
    );
    let _ = writeln!(o, "![Fig. 8](fig8.svg)\n\n![Fig. 9](fig9.svg)\n");
    let _ = writeln!(o, "## Fig. 7: N_min (the paper's method)\n");
    let _ = writeln!(
        o,
        "| N_min | std alpha_e − alpha (deg) | first estimate after the cut starts (s) |"
    );
    let _ = writeln!(o, "|---|---|---|");
    for n in r["nmin"].as_array().into_iter().flatten() {
        let _ = writeln!(
            o,
            "| {} | {} ± {} | {} |",
            n["n_min"],
            f(&n["std_deg"], 3),
            f(&n["std_deg_seed_std"], 3),
            f(&n["first_estimate_s"], 2)
        );
    }
    let _ = writeln!(
        o,
        "\nThe paper: N_min trades accuracy (500) against responsiveness (100); about {} s of data before the first estimate at 300.\n\n![Fig. 7](fig7.svg)\n",
        paper::FIRST_ESTIMATE_S
    );
    let t = &r["table2"];
    let _ = writeln!(
        o,
        "## Table II: misalignment sweep (one plate and seed, constant force)\n"
    );
    let _ = writeln!(
        o,
        "| nominal (deg) | paper mean | paper step | ours mean (best) | ours step | true step | ours offset | paper's method mean | cut fraction |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|");
    let mut prev: Option<f64> = None;
    for (i, (nom, pm)) in paper::TABLE2.iter().enumerate() {
        let row = &t["rows"][i];
        let pstep = prev.map_or("—".to_string(), |p| format!("{:.2}", pm - p));
        prev = Some(*pm);
        let _ = writeln!(
            o,
            "| {nom:.0} | {pm:.2} | {pstep} | {} | {} | {} | {} | {} | {} |",
            f(&row["mean_deg"], 3),
            f(&row["step_deg"], 3),
            f(&row["true_step_deg"], 3),
            f(&row["offset_deg"], 3),
            f(&row["paper_mean_deg"], 3),
            f(&row["run"]["cut_fraction"], 3),
        );
    }
    let _ = writeln!(
        o,
        "\nStep errors (step − 2 deg), seed 0: rms {} deg, max {} deg (paper: rms 0.141, max 0.31; goal: rms ≤ 0.05, max ≤ 0.1). Over {} seeds: mean rms {}, worst rms {}, worst max {}; every cut complete in every seed: {}. Offsets from nominal (common mode, seed 0): mean {} deg, std {} deg.\n",
        f(&t["step_rms_error_deg"], 3),
        f(&t["step_max_error_deg"], 3),
        t["over_seeds"]["seeds"],
        f(&t["over_seeds"]["step_rms_error_deg_mean"], 3),
        f(&t["over_seeds"]["step_rms_error_deg_max"], 3),
        f(&t["over_seeds"]["step_max_error_deg_max"], 3),
        t["over_seeds"]["every_cut_complete"],
        f(&t["offset_mean_deg"], 3),
        f(&t["offset_std_deg"], 3),
    );
    let _ = writeln!(
        o,
        "Against the true steps (the sim knows the true alpha of each run, which moves by 2.03 to 2.09 deg a step: the kinematic calibration error and the wrist's compliance under friction turn the cutter slightly differently at each angle), the estimator's own step errors are: seed 0 rms {} deg, max {} deg; over the seeds mean rms {}, worst max {}.\n",
        f(&t["step_vs_truth_rms_error_deg"], 3),
        f(&t["step_vs_truth_max_error_deg"], 3),
        f(&t["over_seeds"]["step_vs_truth_rms_error_deg_mean"], 3),
        f(&t["over_seeds"]["step_vs_truth_max_error_deg_max"], 3),
    );
    let _ = writeln!(
        o,
        "Steps and offsets count only cuts that covered at least {} of the commanded path (a whole cut reads about 0.94 to 0.98: the tip lags the commanded speed a little). Each cut is 39 cm at 3 cm/s, where every second sample falls below l_min and the window spans about 25 cm (at the sinusoid's 4.8 cm/s every cut is whole as well, but the window is half as long: 4 seeds gave step errors of rms 0.061 deg there).\n",
        crate::experiments::COMPLETE
    );
    let _ = writeln!(
        o,
        "The cut fraction is the controller's cut distance over the commanded path (the summary's `cut_fraction`); the controller feeds the estimated slope forward and re-acquires a lost contact, so the steep angles (the surface falls away at up to 1.1 cm/s at 20 deg) are cut through as well.\n"
    );
    let _ = writeln!(o, "## Fig. 10: correction from 14 deg\n");
    let _ = writeln!(
        o,
        "| vel_max (deg/s) | alpha_e_lower (deg) | which | cut (s) | start (deg) | max abs alpha, last 10 s (deg) | time to within 0.5 deg, held (s) | seeds within 0.5 | alpha_e − alpha during the run (deg) |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|");
    for c in r["correction"].as_array().into_iter().flatten() {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} (worst {}) | {} | {}/{} | {} ± {} |",
            f(&c["vel_max_deg_s"], 2),
            f(&c["alpha_lower_deg"], 2),
            c["which"].as_str().unwrap_or(""),
            f(&c["cut_s"], 0),
            f(&c["start_deg"], 2),
            f(&c["max_abs_last_10s_deg"], 3),
            f(&c["max_abs_last_10s_deg_worst_seed"], 3),
            f(&c["time_to_within_0_5_deg_s"], 1),
            c["seeds_within_0_5"],
            c["seeds"],
            f(&c["estimate_error_mean_deg"], 3),
            f(&c["estimate_error_std_deg"], 3),
        );
    }
    let _ = writeln!(
        o,
        "\nAll run at 3 cm/s, at the calibrated constant force (at 3 cm/s every second sample falls below l_min, so the window spans about twice as long; Fig. 10's one cut of 36 s at the sinusoid's 4.8 cm/s would be 1.7 m, beyond the arm's workspace). Fig. 10's run is one cut of 1.08 m. Table I's needs a cut of some 10 m, so it runs back and forth over 24 cm legs; each reversal turns the friction (mu F_n, about 12 N at 24.5 N) on the tool, whose torque on the compliant wrist servo (J6, kp 50 N m/rad) tilts the cutter by about 1.8 deg and back: the true alpha swings with the direction of cutting, the estimate follows it (its error column), and no correction at 0.05 deg/s can hold 0.5 deg against that. The controller's dig-in margin is raised to 16 N for every run (`PRELUDE` in repro/src/experiments.rs): at 24.5 N on the 14 deg plate the uphill legs read a dig-in at the default 10 N and retracted."
    );
    let _ = writeln!(
        o,
        "\nThe paper: from about 14 deg, about 4 s of data, then a smooth correction held within 0.5 deg, in one cut (Fig. 10). Table I's 0.05 deg/s needs about 220 s to reach 3 deg and some 90 s more to 0.5 deg (about 13 m of cutting at 4.3 cm/s), so it runs here over back-and-forth legs; {} deg/s is the value that completes the correction within one cut as Fig. 10 shows. Algorithm 2 stops correcting below alpha_e_lower (Table I: 0.5 deg), so the true alpha settles anywhere within 0.5 deg plus the estimate's error of it, just above 0.5 in some seeds; the `fig10_held` row halves the dead band, which holds it within 0.5 deg.\n\n![Fig. 10](fig10.svg)\n",
        crate::experiments::VEL_FIG10
    );
    let p = &r["patch"];
    let _ = writeln!(
        o,
        "## Patch: both axes with the kinematic calibration error on\n"
    );
    let _ = writeln!(
        o,
        "The plate-frame estimate at the end of the patch (registration's `PLATE_FRAME` fit: a plane through every contact point since the start, in the base frame, reported about the cutter's current axes) minus the truth, over {} seeds (worst |error|, rms): alpha {} deg ({} rms), beta {} deg ({} rms; {} seeds with beta). Goal: within 0.3 deg on both axes. The last window's own estimate (one straight side, alpha only): alpha {} deg worst ({} rms).\n",
        p["seeds"],
        f(&p["alpha_error_deg"], 3),
        f(&p["alpha_error_rms_deg"], 3),
        f(&p["beta_error_deg"], 3),
        f(&p["beta_error_rms_deg"], 3),
        p["seeds_with_beta"],
        f(&p["window_alpha_error_deg"], 3),
        f(&p["window_alpha_error_rms_deg"], 3),
    );
    let b = &cfg.base.blanket;
    let _ = writeln!(o, "## The calibrated configuration\n");
    let _ = writeln!(
        o,
        "Blanket {:.1} mm thick, k = {:.0} N/m ({:.0} % spatial variation, stiffening s = {} m, viscoelastic branch {:.0} N/m / {} s, thickness variation {} m at {} m, cutting ripple {} N / {} s); force {} ± {} N, period {} s; commanded speed {} m/s. Every parameter with its reasoning: `repro/paper_sinusoid.toml`.",
        b.thickness_m * 1000.0,
        b.stiffness_n_per_m,
        b.variation * 100.0,
        b.stiffening_m,
        b.viscoelastic_stiffness_n_per_m,
        b.viscoelastic_tau_s,
        b.thickness_variation_m,
        b.waviness_wavelength_m,
        b.cutting_ripple_n,
        b.cutting_ripple_tau_s,
        cfg.base.force.mean_n,
        cfg.base.force.amplitude_n,
        cfg.base.force.period_s,
        cfg.base
            .operator
            .segment
            .iter()
            .map(|s| s.vx_mps)
            .fold(0.0, f64::max),
    );
    let _ = TABLE2_DEG;
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_fit_recovers_a_line_and_means_over_seeds() {
        let (a, b) = line_fit((0..10).map(|i| (f64::from(i), 2.0 - 0.5 * f64::from(i))));
        assert!((a - 2.0).abs() < 1e-12 && (b + 0.5).abs() < 1e-12);
        assert_eq!(line_fit(std::iter::once((1.0, 1.0))), (0.0, 0.0));
        let v = vec![json!({"x": 1.0}), json!({"x": 3.0}), json!({"x": null})];
        let mut m = serde_json::Map::new();
        over(&v, "x", &mut m);
        assert_eq!(m["x"], json!(2.0));
        assert!((m["x_seed_std"].as_f64().unwrap_or(0.0) - 2f64.sqrt()).abs() < 1e-12);
    }
}
