//! Bad input never crashes and never gives a wrong estimate: invalid samples are rejected and
//! counted by reason; no motion, too little spread, an ambiguous or off-axis direction give no
//! estimate with a reason; non-physical stiffness is ignored and said so; runs are deterministic.

// Test code: a failing unwrap is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::Gen;
use registration::{
    Compensation, Estimator, Method, NoEstimateReason, Params, RejectReason, Sample, SampleField,
    Update,
};

fn good() -> Sample {
    Sample {
        t_s: 1.0,
        p_base: [0.1, 0.2, 0.3],
        fz_n: 5.0,
        q_cutter_to_base: [1.0, 0.0, 0.0, 0.0],
    }
}

#[test]
fn invalid_samples_are_rejected_and_counted() {
    let mut est = Estimator::new(Params::default()).unwrap();
    assert!(matches!(est.push(good()), Update::NoEstimate(_)));
    let cases: Vec<(Sample, RejectReason)> = vec![
        (
            Sample {
                t_s: f64::NAN,
                ..good()
            },
            RejectReason::NonFinite(SampleField::Time),
        ),
        (
            Sample {
                p_base: [0.0, f64::INFINITY, 0.0],
                ..good()
            },
            RejectReason::NonFinite(SampleField::Position),
        ),
        (
            Sample {
                fz_n: f64::NAN,
                ..good()
            },
            RejectReason::NonFinite(SampleField::Force),
        ),
        (
            Sample {
                q_cutter_to_base: [f64::NAN, 0.0, 0.0, 0.0],
                ..good()
            },
            RejectReason::NonFinite(SampleField::Quaternion),
        ),
        (
            Sample {
                p_base: [2e5, 0.0, 0.0],
                ..good()
            },
            RejectReason::OutOfRange(SampleField::Position),
        ),
        (
            Sample {
                fz_n: -2e4,
                ..good()
            },
            RejectReason::OutOfRange(SampleField::Force),
        ),
        (
            Sample {
                q_cutter_to_base: [2.0, 0.0, 0.0, 0.0],
                ..good()
            },
            RejectReason::BadQuaternion { norm: 2.0 },
        ),
        (
            Sample { t_s: 0.5, ..good() },
            RejectReason::TimeBackwards { last_t_s: 1.0 },
        ),
    ];
    for (s, want) in &cases {
        assert_eq!(est.push(*s), Update::Rejected(*want));
    }
    let c = est.counters();
    assert_eq!(c.rejected.non_finite, 4);
    assert_eq!(c.rejected.out_of_range, 2);
    assert_eq!(c.rejected.bad_quaternion, 1);
    assert_eq!(c.rejected.time_backwards, 1);
    assert_eq!(c.rejected.total(), 8);
    assert_eq!(c.pushed, 9);
    assert_eq!(est.window_len(), 1);
}

#[test]
fn garbage_interleaved_changes_nothing() {
    for method in [Method::Svd, Method::Incremental] {
        let p = Params {
            method,
            ..Params::default()
        };
        let mut clean = Estimator::new(p).unwrap();
        let mut dirty = Estimator::new(p).unwrap();
        let mut g = Gen::new(4, 5f64.to_radians(), 0.0, [0.0; 3]);
        g.f_amp = 2.0;
        let mut n = 0;
        for i in 0..2000 {
            let s = g.step();
            if i % 7 == 0 {
                let mut bad = s;
                bad.p_base[i % 3] = f64::NAN;
                assert!(matches!(dirty.push(bad), Update::Rejected(_)));
            }
            let a = clean.push(s);
            let b = dirty.push(s);
            assert_eq!(a, b);
            if matches!(a, Update::Estimate(_)) {
                n += 1;
            }
        }
        assert!(n > 500);
        assert_eq!(dirty.counters().rejected.non_finite, 286);
    }
}

#[test]
fn no_motion_is_never_sampled() {
    let mut est = Estimator::new(Params::default()).unwrap();
    est.push(good());
    for i in 0..1000 {
        let s = Sample {
            t_s: 1.0 + i as f64 * 0.01,
            p_base: [0.1, 0.2, 0.3 + 1e-5 * (i % 2) as f64],
            ..good()
        };
        assert!(matches!(est.push(s), Update::NotSampled { .. }));
    }
    assert_eq!(est.counters().not_sampled, 1000);
    assert_eq!(est.counters().estimates, 0);
}

#[test]
fn back_and_forth_gives_too_little_spread() {
    let mut est = Estimator::new(Params::default()).unwrap();
    let xs = [0.0, 5e-4, 1e-3, 5e-4];
    let mut last = None;
    for i in 0..1000 {
        let s = Sample {
            t_s: i as f64 * 0.01,
            p_base: [xs[i % 4], 0.0, 0.0],
            ..good()
        };
        last = Some(est.push(s));
    }
    match last.unwrap() {
        Update::NoEstimate(NoEstimateReason::TooLittleSpread { rms_m }) => {
            assert!(rms_m < 1e-3)
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(est.counters().estimates, 0);
}

#[test]
fn cut_along_y_is_not_read_as_alpha() {
    let mut g = Gen::new(2, 5f64.to_radians(), 0.0, [0.0; 3]);
    g.dir_c = [0.0, 1.0, 0.0];
    let mut est = Estimator::new(Params::default()).unwrap();
    let mut reasons = 0;
    for _ in 0..3000 {
        match est.push(g.step()) {
            Update::Estimate(e) => panic!("estimate {e:?}"),
            Update::NoEstimate(NoEstimateReason::CutNotAlongXc { yaw_deg }) => {
                assert!(yaw_deg > 80.0);
                reasons += 1;
            }
            _ => {}
        }
    }
    assert!(reasons > 500);
}

#[test]
fn a_3d_cloud_is_ambiguous() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut est = Estimator::new(Params::default()).unwrap();
    let mut last = None;
    for i in 0..2000u64 {
        // A seeded uniform scatter over a 2 cm cube.
        let mut h = || rng.random_range(0.0..0.02);
        let s = Sample {
            t_s: i as f64 * 0.01,
            p_base: [h(), h(), h()],
            ..good()
        };
        last = Some(est.push(s));
    }
    assert!(
        matches!(
            last.unwrap(),
            Update::NoEstimate(NoEstimateReason::AmbiguousDirection { .. })
        ),
        "{last:?}"
    );
    assert_eq!(est.counters().estimates, 0);
}

#[test]
fn non_physical_stiffness_is_ignored_with_a_reason() {
    // A negative k (the tip rises when pressing harder) and an absurdly stiff one.
    for (k, expect_negative) in [(-5000.0, true), (5.0e7, false)] {
        let mut g = Gen::new(9, 3f64.to_radians(), 0.0, [0.0; 3]);
        g.f_amp = 3.0;
        g.k = k;
        g.pos_noise = 0.0;
        g.force_noise = 0.0;
        let mut est = Estimator::new(Params::default()).unwrap();
        let mut seen = 0;
        for _ in 0..3000 {
            if let Update::Estimate(e) = est.push(g.step()) {
                assert_eq!(e.stiffness_n_per_m(), None);
                if let Compensation::NonPhysical { k_n_per_m } = e.compensation {
                    seen += 1;
                    if expect_negative {
                        assert!(k_n_per_m < 0.0);
                    } else {
                        assert!(k_n_per_m > 1e6);
                    }
                }
            }
        }
        assert!(seen > 100, "k {k}: {seen}");
        assert_eq!(est.counters().nonphysical_k, seen);
    }
}

#[test]
fn constant_force_skips_compensation() {
    let mut g = Gen::new(12, 3f64.to_radians(), 0.0, [0.0; 3]);
    g.force_noise = 0.0;
    let mut est = Estimator::new(Params::default()).unwrap();
    let mut n = 0;
    for _ in 0..2000 {
        if let Update::Estimate(e) = est.push(g.step()) {
            assert_eq!(e.compensation, Compensation::NoForceVariation);
            assert_eq!(e.correlation, None);
            n += 1;
        }
    }
    assert!(n > 100);
}

#[test]
fn set_params_validates_and_keeps_old_values_on_error() {
    let mut est = Estimator::new(Params::default()).unwrap();
    let bad = Params {
        n_min: 3,
        ..Params::default()
    };
    assert_eq!(est.set_params(bad).unwrap_err().param, "n_min");
    assert_eq!(est.params().n_min, 300);
    assert!(Estimator::new(bad).is_err());
    let ok = Params {
        n_min: 100,
        ..Params::default()
    };
    est.set_params(ok).unwrap();
    assert_eq!(est.params().n_min, 100);
}

#[test]
fn runs_are_bit_identical() {
    let run = || {
        let mut g = Gen::new(31, 11f64.to_radians(), 1f64.to_radians(), [0.0; 3]);
        g.f_amp = 2.5;
        let mut est = Estimator::new(Params {
            method: Method::Incremental,
            ..Params::default()
        })
        .unwrap();
        (0..3000)
            .map(|_| format!("{:?}", est.push(g.step())))
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn random_bits_and_extremes_never_panic_and_are_accounted_for() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2024);
    let extremes = [
        0.0,
        -0.0,
        1e-300,
        -1e-300,
        f64::MIN_POSITIVE,
        1e5,
        -1e5,
        9.9e4,
        1e4,
        -1e4,
        f64::MAX,
        f64::MIN,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1.0,
    ];
    for method in [Method::Svd, Method::Incremental] {
        let mut est = Estimator::new(Params {
            method,
            n_min: 16,
            ..Params::default()
        })
        .unwrap();
        let mut t = 0.0;
        let mut estimates = 0;
        for i in 0..20_000u32 {
            let pick = |rng: &mut rand_chacha::ChaCha8Rng| -> f64 {
                match rng.random_range(0..4) {
                    0 => f64::from_bits(rng.random()),
                    1 => extremes[rng.random_range(0..extremes.len())],
                    _ => rng.random_range(-2.0..2.0),
                }
            };
            t += 0.01;
            let q = if i % 3 == 0 {
                [
                    pick(&mut rng),
                    pick(&mut rng),
                    pick(&mut rng),
                    pick(&mut rng),
                ]
            } else {
                [1.0, 0.0, 0.0, 0.0]
            };
            let s = Sample {
                t_s: if i % 5 == 0 { pick(&mut rng) } else { t },
                p_base: [pick(&mut rng), pick(&mut rng), pick(&mut rng)],
                fz_n: pick(&mut rng),
                q_cutter_to_base: q,
            };
            if let Update::Estimate(e) = est.push(s) {
                estimates += 1;
                assert!(e.alpha_e_rad.is_finite() && e.alpha_sigma_rad >= 0.0);
                // Algorithm 2 as printed peaks at vel_max * upper / (upper - lower).
                assert!(e.corr_y_deg_s.abs() <= 0.05 * 3.0 / 2.5 + 1e-12);
            }
        }
        let c = *est.counters();
        assert_eq!(c.pushed, 20_000);
        assert_eq!(c.pushed, c.rejected.total() + c.not_sampled + c.sampled);
        assert_eq!(c.sampled, c.estimates + c.no_estimate);
        assert_eq!(c.estimates, estimates);
        assert!(c.rejected.total() > 5_000);
    }
}
