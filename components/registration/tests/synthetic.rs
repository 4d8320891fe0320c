//! Accuracy on synthetic data of known geometry: straight cuts from -20 to 20 deg, stiffness
//! compensation under a sinusoidal force on a known k, observability on straight cuts and after a
//! corner, the uncertainty's calibration, and the closed-loop correction's sign.

// Test code: a failing unwrap is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::Gen;
use registration::{
    Compensation, EstimationMethod, Estimator, Method, Observability, Params, Update,
};

fn both() -> [Method; 2] {
    [Method::Svd, Method::Incremental]
}

fn run(g: &mut Gen, p: Params, ticks: usize) -> Vec<registration::Estimate> {
    let mut est = Estimator::new(p).unwrap();
    let mut out = Vec::new();
    for _ in 0..ticks {
        if let Update::Estimate(e) = est.push(g.step()) {
            out.push(e);
        }
    }
    out
}

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

#[test]
fn straight_cuts_minus_20_to_20_deg_within_0_05_deg() {
    for method in both() {
        let mut worst: f64 = 0.0;
        for (i, deg) in (-20..=20).step_by(4).enumerate() {
            let alpha = (deg as f64).to_radians();
            let mut g = Gen::new(100 + i as u64, alpha, 0.0, [0.4, -0.2, 0.3]);
            let p = Params {
                method,
                ..Params::default()
            };
            let est = run(&mut g, p, 2000);
            assert!(est.len() > 300, "{deg} deg: only {} estimates", est.len());
            for e in &est {
                let err = (e.alpha_e_rad - alpha).to_degrees();
                worst = worst.max(err.abs());
                assert!(err.abs() < 0.05, "{method:?} {deg} deg: error {err} deg");
                assert_eq!(e.observability, Observability::AboutYc);
                assert_eq!(e.beta_rad, None);
                assert_eq!(e.corr_x_deg_s, 0.0);
            }
        }
        println!("{method:?}: worst straight-cut error {worst:.4} deg");
    }
}

#[test]
fn compensation_cuts_the_std_and_recovers_k() {
    let alpha = 10f64.to_radians();
    let k_true = 5000.0;
    let make = || {
        let mut g = Gen::new(7, alpha, 0.0, [0.5, 0.1, 0.2]);
        g.f0 = 6.0;
        g.f_amp = 4.0;
        g.f_period = 8.0;
        g.k = k_true;
        g.pos_noise = 2e-6;
        g.force_noise = 0.01;
        g
    };
    for method in both() {
        let on = run(
            &mut make(),
            Params {
                method,
                ..Params::default()
            },
            8000,
        );
        let off = run(
            &mut make(),
            Params {
                method,
                compensation: false,
                ..Params::default()
            },
            8000,
        );
        let a_on: Vec<f64> = on.iter().map(|e| e.alpha_e_deg()).collect();
        let a_off: Vec<f64> = off.iter().map(|e| e.alpha_e_deg()).collect();
        let (m_on, s_on) = mean_std(&a_on);
        let (m_off, s_off) = mean_std(&a_off);
        let rms =
            |a: &[f64]| (a.iter().map(|x| (x - 10.0).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
        println!(
            "{method:?}: compensated mean {m_on:.4} std {s_on:.4}; uncompensated mean {m_off:.4} std {s_off:.4}"
        );
        // The force-correlated deflection biases the uncompensated estimate.
        assert!(rms(&a_off) > 0.1, "uncompensated rms error {}", rms(&a_off));
        assert!(rms(&a_on) * 2.5 < rms(&a_off));
        assert!(s_on * 2.5 <= s_off, "std {s_on} vs {s_off}");
        assert!((m_on - 10.0).abs() < 0.05);
        let ks: Vec<f64> = on.iter().filter_map(|e| e.stiffness_n_per_m()).collect();
        assert!(
            ks.len() * 2 > on.len(),
            "compensation applied on {} of {}",
            ks.len(),
            on.len()
        );
        for k in &ks {
            assert!((k - k_true).abs() < 0.1 * k_true, "k = {k}");
        }
        for e in &on {
            // Physically the correlation of dz with df is negative.
            if let Some(r) = e.correlation {
                assert!(r < 0.0);
            }
        }
    }
}

#[test]
fn compensation_sign_restores_the_plate_on_a_known_k() {
    // Pressing harder moves the tip along -z_c; the shifted samples must lie on the plate.
    // With no noise, the compensated estimate is exact to rounding while the raw one is not.
    let alpha = 6f64.to_radians();
    let mut g = Gen::new(3, alpha, 0.0, [0.0; 3]);
    g.f0 = 6.0;
    g.f_amp = 3.0;
    g.f_period = 5.0;
    g.k = 8000.0;
    g.pos_noise = 0.0;
    g.force_noise = 0.0;
    let est = run(
        &mut g,
        Params {
            method: Method::Incremental,
            f_nom_n: 6.0,
            ..Params::default()
        },
        4000,
    );
    let mut applied = 0;
    for e in &est {
        if let Compensation::Applied { k_n_per_m } = e.compensation {
            applied += 1;
            assert!((k_n_per_m - 8000.0).abs() < 0.1 * 8000.0, "k = {k_n_per_m}");
        }
    }
    assert!(applied * 2 > est.len());
    let errs: Vec<f64> = est
        .iter()
        .filter(|e| e.stiffness_n_per_m().is_some())
        .map(|e| (e.alpha_e_rad - alpha).abs().to_degrees())
        .collect();
    let worst = errs.iter().cloned().fold(0.0, f64::max);
    assert!(worst < 0.02, "worst compensated error {worst} deg");
}

#[test]
fn collinear_data_never_claim_the_x_component() {
    for method in both() {
        for seed in 0..4 {
            let mut g = Gen::new(50 + seed, 8f64.to_radians(), 3f64.to_radians(), [1.0; 3]);
            let est = run(
                &mut g,
                Params {
                    method,
                    ..Params::default()
                },
                2500,
            );
            assert!(!est.is_empty());
            for e in &est {
                assert_eq!(e.observability, Observability::AboutYc);
                assert_eq!(e.beta_rad, None);
                assert_eq!(e.corr_x_deg_s, 0.0);
                assert_eq!(e.normal_cutter[1], 0.0);
            }
        }
    }
}

#[test]
fn a_corner_makes_the_normal_observable_and_right() {
    let (alpha, beta) = (5f64.to_radians(), (-2.5f64).to_radians());
    for method in both() {
        let mut g = Gen::new(11, alpha, beta, [0.3, 0.3, 0.0]);
        g.pos_noise = 5e-5;
        let mut est = Estimator::new(Params {
            method,
            ..Params::default()
        })
        .unwrap();
        let mut straight = 0;
        let mut full = 0;
        for tick in 0..4000 {
            if tick == 1500 {
                // Turn the corner: now cut along y_c.
                g.dir_c = [0.0, 1.0, 0.0];
            }
            if let Update::Estimate(e) = est.push(g.step()) {
                match e.observability {
                    Observability::AboutYc => {
                        // After the corner, until beta is determined too, alpha alone (from
                        // the plane fit); it must be right.
                        let ea = (e.alpha_e_rad - alpha).to_degrees();
                        assert!(ea.abs() < 0.2, "tick {tick}: {ea}");
                        straight += 1;
                    }
                    Observability::Full => {
                        assert!(tick >= 1500);
                        full += 1;
                        let ea = (e.alpha_e_rad - alpha).to_degrees();
                        let eb = (e.beta_rad.unwrap() - beta).to_degrees();
                        assert!(ea.abs() < 0.2 && eb.abs() < 0.2, "tick {tick}: {ea} {eb}");
                        // The correction acts about both axes (beta < 0: negative about x_c).
                        assert!(e.corr_x_deg_s < 0.0);
                        assert!(e.corr_y_deg_s > 0.0);
                        assert!(e.beta_sigma_rad.unwrap() > 0.0);
                    }
                }
            }
        }
        assert!(straight > 100 && full > 100, "{straight} {full}");
        println!("{method:?}: corner: {straight} straight-cut estimates, {full} full-normal");
    }
}

#[test]
fn uncertainty_is_calibrated_on_white_noise() {
    // Independent runs: the first estimate of each; z = error / sigma should have RMS near 1.
    let mut z2 = 0.0;
    let runs = 60;
    for seed in 0..runs {
        let alpha = 7f64.to_radians();
        let mut g = Gen::new(1000 + seed, alpha, 0.0, [0.0; 3]);
        g.force_noise = 0.0;
        g.pos_noise = 2e-4;
        // White noise only: no model error.
        let mut est = Estimator::new(Params {
            compensation: false,
            model_error_m: 0.0,
            ..Params::default()
        })
        .unwrap();
        loop {
            if let Update::Estimate(e) = est.push(g.step()) {
                let z = (e.alpha_e_rad - alpha) / e.alpha_sigma_rad;
                z2 += z * z;
                break;
            }
        }
    }
    let rms = (z2 / runs as f64).sqrt();
    println!("uncertainty calibration: rms(error / sigma) = {rms:.3} over {runs} runs");
    assert!((0.7..1.4).contains(&rms), "rms z = {rms}");
}

#[test]
fn positive_correction_reduces_alpha_in_closed_loop() {
    for alpha_deg in [6.0f64, -6.0] {
        let mut g = Gen::new(21, alpha_deg.to_radians(), 0.0, [0.0; 3]);
        let p = Params {
            vel_max_deg_s: 1.0,
            method: Method::Incremental,
            ..Params::default()
        };
        let mut est = Estimator::new(p).unwrap();
        let mut corr = 0.0;
        let mut first = None;
        for _ in 0..9000 {
            // The robot applies the last correction velocity about its own y_c.
            g.rotate_cutter(0.0, (corr * g.dt).to_radians());
            if let Update::Estimate(e) = est.push(g.step()) {
                let truth = g.truth().0.to_degrees();
                assert!(
                    (e.alpha_e_deg() - truth).abs() < 0.2,
                    "{} vs {truth}",
                    e.alpha_e_deg()
                );
                first.get_or_insert(e.corr_y_deg_s);
                corr = e.corr_y_deg_s;
            }
        }
        assert_eq!(first.unwrap().signum(), alpha_deg.signum());
        let final_truth = g.truth().0.to_degrees();
        println!("closed loop from {alpha_deg} deg: final misalignment {final_truth:.3} deg");
        assert!(
            final_truth.abs() < 0.6,
            "final misalignment {final_truth} deg"
        );
    }
}

#[test]
fn paper_fit_recovers_k_at_even_speed_and_slope_fit_at_uneven_speed() {
    // The paper's plain fit of dz on df assumes the plate's slope adds nothing that varies with
    // df; at an even speed that holds. At an uneven speed the slope times the varying step leaks
    // into dz, which the slope-corrected fit removes.
    let k_true = 8000.0;
    let make = |speed_var: f64| {
        let mut g = Gen::new(3, 6f64.to_radians(), 0.0, [0.0; 3]);
        g.f0 = 6.0;
        g.f_amp = 3.0;
        g.f_period = 5.0;
        g.k = k_true;
        g.pos_noise = 1e-6;
        g.force_noise = 0.0;
        g.speed_var = speed_var;
        g
    };
    let ks = |g: &mut Gen, slope_corrected_fit: bool| -> Vec<f64> {
        run(
            g,
            Params {
                estimation: if slope_corrected_fit {
                    EstimationMethod::SlopeCorrected
                } else {
                    EstimationMethod::Paper
                },
                ..Params::default()
            },
            4000,
        )
        .iter()
        .filter_map(|e| e.stiffness_n_per_m())
        .collect()
    };
    for (speed_var, slope) in [(0.0, false), (0.0, true), (0.5, true)] {
        let k = ks(&mut make(speed_var), slope);
        assert!(k.len() > 1000, "{speed_var} {slope}: {}", k.len());
        let worst = k
            .iter()
            .map(|k| (k - k_true).abs() / k_true)
            .fold(0.0, f64::max);
        println!("speed_var {speed_var} slope-corrected {slope}: worst k error {worst:.4}");
        assert!(worst < 0.1);
    }
    let paper_uneven = ks(&mut make(0.5), false);
    let worst = paper_uneven
        .iter()
        .map(|k| (k - k_true).abs() / k_true)
        .fold(0.0, f64::max);
    println!("speed_var 0.5 paper fit: worst k error {worst:.4}");
}

#[test]
fn a_corner_with_the_cutter_yawed_never_mixes_the_sides() {
    // As on the patch: cut along x_c, stop, yaw the cutter 90 deg about z_c, cut along the new
    // x_c. Windows spanning both sides must give either the full normal or nothing: the paper's
    // straight-cut alpha of a diagonal principal direction would mix in beta.
    let (alpha, beta) = (6f64.to_radians(), (-4f64).to_radians());
    for method in both() {
        let mut g = Gen::new(44, alpha, beta, [0.2, -0.1, 0.0]);
        g.pos_noise = 5e-5;
        let mut est = Estimator::new(Params {
            method,
            ..Params::default()
        })
        .unwrap();
        let (mut straight, mut full, mut refused) = (0, 0, 0);
        let speed = g.speed;
        for tick in 0..5000 {
            if (1500..1590).contains(&tick) {
                g.speed = 0.0;
                g.yaw_cutter(1f64.to_radians());
            } else {
                g.speed = speed;
            }
            match est.push(g.step()) {
                Update::Estimate(e) => {
                    let (ta, tb) = g.truth();
                    let ea = (e.alpha_e_rad - ta).to_degrees();
                    assert!(ea.abs() < 0.2, "tick {tick}: alpha error {ea} deg ({e:?})");
                    if let Some(b) = e.beta_rad {
                        let eb = (b - tb).to_degrees();
                        assert!(eb.abs() < 0.2, "tick {tick}: beta error {eb} deg");
                        full += 1;
                    } else {
                        straight += 1;
                    }
                }
                Update::NoEstimate(registration::NoEstimateReason::CutNotAlongXc { .. }) => {
                    refused += 1
                }
                _ => {}
            }
        }
        println!("{method:?}: yawed corner: {straight} straight, {full} full, {refused} refused");
        assert!(straight > 100 && full > 100 && refused > 10);
    }
}
