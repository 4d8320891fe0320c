//! The named estimation methods (none, paper, best, slope-corrected) on synthetic cuts of known
//! tilt and stiffness: each gives its documented answer, and the best holds where the paper's
//! difference fit is biased.

// Test code: a failing unwrap is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::Gen;
use registration::{
    Compensation, EstimationMethod, Estimator, Method, Observability, Params, Update,
};

const ALPHA_DEG: f64 = 8.0;
const K: f64 = 9000.0;

/// A straight cut at 4.3 cm/s on a blanket of stiffness `K` under a 10 +- 6 N sinusoid of
/// 4.5 s period (the paper's second experiment, in miniature).
fn cut(seed: u64, speed_var: f64, force_noise: f64) -> Gen {
    let mut g = Gen::new(seed, ALPHA_DEG.to_radians(), 0.0, [0.3, -0.2, 0.1]);
    g.speed = 0.043;
    g.speed_var = speed_var;
    g.f0 = 10.0;
    g.f_amp = 6.0;
    g.f_period = 4.5;
    g.k = K;
    g.pos_noise = 2e-6;
    g.force_noise = force_noise;
    g
}

fn run(
    g: &mut Gen,
    method: EstimationMethod,
    solver: Method,
    steps: usize,
) -> Vec<registration::Estimate> {
    run_noisy(g, method, solver, steps, 0.0)
}

/// As [`run`], with white noise of std `meas_noise` (N) added to the measured force only (the
/// deflection follows the true force).
fn run_noisy(
    g: &mut Gen,
    method: EstimationMethod,
    solver: Method,
    steps: usize,
    meas_noise: f64,
) -> Vec<registration::Estimate> {
    let mut est = Box::new(
        Estimator::new(Params {
            estimation: method,
            method: solver,
            ..Params::default()
        })
        .unwrap(),
    );
    let mut out = Vec::new();
    for _ in 0..steps {
        let mut s = g.step();
        s.fz_n += meas_noise * common::gauss(&mut g.rng);
        if let Update::Estimate(e) = est.push(s) {
            out.push(e);
        }
    }
    out
}

fn stats(v: impl Iterator<Item = f64>) -> (f64, f64, usize) {
    let v: Vec<f64> = v.collect();
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let s = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt();
    (m, s, v.len())
}

#[test]
fn none_leaves_the_deflection_in_and_fits_no_stiffness() {
    let e = run(
        &mut cut(1, 0.0, 0.0),
        EstimationMethod::None,
        Method::Svd,
        3000,
    );
    assert!(e.len() > 2000);
    assert!(e.iter().all(|e| e.compensation == Compensation::Disabled));
    let (m, s, _) = stats(e.iter().map(|e| e.alpha_e_deg()));
    // 6 N over 9 kN/m is 0.67 mm of deflection over a 129 mm window: about 0.2 deg of swing.
    println!("none: mean {m:.3} std {s:.3}");
    assert!(s > 0.1, "the force-correlated deflection shows: {s}");
    assert!((m - ALPHA_DEG).abs() < 0.2);
    // With a constant force the raw PCA is exact.
    let mut g = cut(2, 0.0, 0.0);
    g.f_amp = 0.0;
    let e = run(&mut g, EstimationMethod::None, Method::Svd, 2000);
    let (m, s, _) = stats(e.iter().map(|e| e.alpha_e_deg()));
    assert!((m - ALPHA_DEG).abs() < 0.01 && s < 0.01, "{m} {s}");
}

#[test]
fn paper_recovers_k_and_alpha_at_an_even_speed() {
    for solver in [Method::Svd, Method::Incremental] {
        let mut g = cut(3, 0.0, 0.0);
        g.pos_noise = 1e-7;
        let e = run(&mut g, EstimationMethod::Paper, solver, 3000);
        let (km, _, kn) = stats(e.iter().filter_map(|e| e.stiffness_n_per_m()));
        assert!(kn > 2000, "{kn}");
        assert!((km - K).abs() / K < 0.02, "{solver:?}: k {km}");
        let (m, s, _) = stats(e.iter().map(|e| e.alpha_e_deg()));
        println!("paper {solver:?}: k {km:.0} alpha {m:.4} +- {s:.4}");
        assert!((m - ALPHA_DEG).abs() < 0.02 && s < 0.02, "{m} {s}");
    }
}

#[test]
fn paper_has_no_plane_branch_best_has() {
    // After a corner the window spreads laterally: the best (and the former default) see the
    // full normal, the paper's method only ever reports the rotation about y_c.
    let drive = |method: EstimationMethod| -> Vec<Observability> {
        let mut g = Gen::new(
            11,
            5f64.to_radians(),
            (-2.5f64).to_radians(),
            [0.3, 0.3, 0.0],
        );
        g.pos_noise = 5e-5;
        let mut est = Box::new(
            Estimator::new(Params {
                estimation: method,
                ..Params::default()
            })
            .unwrap(),
        );
        let mut obs = Vec::new();
        for tick in 0..4000 {
            if tick == 1500 {
                g.dir_c = [0.0, 1.0, 0.0];
            }
            if let Update::Estimate(e) = est.push(g.step()) {
                obs.push(e.observability);
            }
        }
        obs
    };
    let paper = drive(EstimationMethod::Paper);
    assert!(!paper.is_empty());
    assert!(paper.iter().all(|o| *o == Observability::AboutYc));
    for m in [EstimationMethod::Best, EstimationMethod::SlopeCorrected] {
        let o = drive(m);
        assert!(
            o.iter().filter(|o| **o == Observability::Full).count() > 100,
            "{m:?}"
        );
    }
}

#[test]
fn best_is_unbiased_where_the_paper_fit_is_not() {
    // Force noise in the adjacent differences df (differencing doubles it, and the signal of
    // one 10 ms step is small) attenuates the paper's slope: k comes out high and the
    // compensation removes only part of the deflection. The joint fit on positions sees the
    // whole force swing against the same noise: no visible bias.
    for solver in [Method::Svd, Method::Incremental] {
        let paper = run_noisy(
            &mut cut(7, 0.0, 0.0),
            EstimationMethod::Paper,
            solver,
            4000,
            0.05,
        );
        let best = run_noisy(
            &mut cut(7, 0.0, 0.0),
            EstimationMethod::Best,
            solver,
            4000,
            0.05,
        );
        let (kp, _, _) = stats(paper.iter().filter_map(|e| e.stiffness_n_per_m()));
        let (kb, _, kn) = stats(best.iter().filter_map(|e| e.stiffness_n_per_m()));
        let (ap, sp, _) = stats(paper.iter().map(|e| e.alpha_e_deg()));
        let (ab, sb, _) = stats(best.iter().map(|e| e.alpha_e_deg()));
        println!(
            "{solver:?}: paper k {kp:.0} alpha {ap:.3} +- {sp:.3}; best k {kb:.0} alpha {ab:.3} +- {sb:.3}"
        );
        assert!(kn > 2500);
        assert!(kp > 1.1 * K, "the paper's fit is attenuated: {kp}");
        assert!((kb - K).abs() / K < 0.02, "best k {kb}");
        assert!(
            (ab - ALPHA_DEG).abs() < 0.02 && sb < 0.03,
            "best alpha {ab} +- {sb}"
        );
        assert!(sb < 0.5 * sp, "best {sb} vs paper {sp}");
    }
}

#[test]
fn best_solvers_agree() {
    let a = run(
        &mut cut(9, 0.4, 0.05),
        EstimationMethod::Best,
        Method::Svd,
        2500,
    );
    let b = run(
        &mut cut(9, 0.4, 0.05),
        EstimationMethod::Best,
        Method::Incremental,
        2500,
    );
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x.alpha_e_rad - y.alpha_e_rad).abs() < 1e-7);
        match (x.stiffness_n_per_m(), y.stiffness_n_per_m()) {
            (Some(p), Some(q)) => assert!((p - q).abs() / p < 1e-6, "{p} {q}"),
            (None, None) => {}
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn codes_and_names_round_trip() {
    for m in EstimationMethod::ALL {
        assert_eq!(EstimationMethod::from_code(m.code()), Some(m));
    }
    assert_eq!(EstimationMethod::from_code(4), None);
    assert_eq!(Params::default().estimation, EstimationMethod::Best);
    assert_eq!(EstimationMethod::Paper.name(), "paper");
}
