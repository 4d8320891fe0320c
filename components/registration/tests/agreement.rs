//! The incremental estimator equals the paper's SVD version within 1e-9 rad on the same data:
//! random cuts, huge offsets with millimetre spreads, exactly collinear (degenerate) windows,
//! square-ish planar windows, corners, long runs (many shadow swaps) and parameter changes.

// Test code: a failing unwrap is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::Gen;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use registration::{Estimator, Method, Params, Sample, Update};

const TOL: f64 = 1e-9;

struct Pair {
    svd: Box<Estimator>,
    inc: Box<Estimator>,
    compared: usize,
    full: usize,
    compensated: usize,
}

impl Pair {
    fn new(p: Params) -> Self {
        Self {
            svd: Box::new(
                Estimator::new(Params {
                    method: Method::Svd,
                    ..p
                })
                .unwrap(),
            ),
            inc: Box::new(
                Estimator::new(Params {
                    method: Method::Incremental,
                    ..p
                })
                .unwrap(),
            ),
            compared: 0,
            full: 0,
            compensated: 0,
        }
    }

    fn push(&mut self, s: Sample) {
        let a = self.svd.push(s);
        let b = self.inc.push(s);
        match (a, b) {
            (Update::Estimate(x), Update::Estimate(y)) => {
                assert!(
                    (x.alpha_e_rad - y.alpha_e_rad).abs() <= TOL,
                    "alpha {} vs {} at t {}",
                    x.alpha_e_rad,
                    y.alpha_e_rad,
                    x.t_s
                );
                assert_eq!(x.observability, y.observability, "t {}", x.t_s);
                match (x.beta_rad, y.beta_rad) {
                    (Some(bx), Some(by)) => {
                        assert!((bx - by).abs() <= TOL, "beta {bx} vs {by}");
                        self.full += 1;
                    }
                    (None, None) => {}
                    other => panic!("beta {other:?}"),
                }
                assert_eq!(
                    std::mem::discriminant(&x.compensation),
                    std::mem::discriminant(&y.compensation),
                    "{:?} vs {:?}",
                    x.compensation,
                    y.compensation
                );
                if let (Some(kx), Some(ky)) = (x.stiffness_n_per_m(), y.stiffness_n_per_m()) {
                    assert!((kx - ky).abs() <= 1e-7 * kx.abs(), "k {kx} vs {ky}");
                    self.compensated += 1;
                }
                match (x.correlation, y.correlation) {
                    (Some(rx), Some(ry)) => assert!((rx - ry).abs() <= 1e-7, "r {rx} vs {ry}"),
                    (None, None) => {}
                    other => panic!("correlation {other:?}"),
                }
                // The sigma of noiseless data is at the sums' rounding floor (about 1e-9 rad).
                assert!(
                    (x.alpha_sigma_rad - y.alpha_sigma_rad).abs()
                        <= 1e-8 + 1e-6 * x.alpha_sigma_rad,
                    "sigma {} vs {} at t {}",
                    x.alpha_sigma_rad,
                    y.alpha_sigma_rad,
                    x.t_s
                );
                self.compared += 1;
            }
            (a, b) => assert_eq!(
                std::mem::discriminant(&a),
                std::mem::discriminant(&b),
                "{a:?} vs {b:?}"
            ),
        }
    }
}

#[test]
fn random_cuts_with_compliance() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for seed in 0..12 {
        let alpha = rng.random_range(-20.0f64..20.0).to_radians();
        let beta = rng.random_range(-5.0f64..5.0).to_radians();
        let mut g = Gen::new(seed, alpha, beta, [rng.random_range(-2.0..2.0), 0.5, -0.7]);
        g.f_amp = rng.random_range(0.0..4.0);
        g.f_period = rng.random_range(2.0..10.0);
        g.k = rng.random_range(3000.0..30000.0);
        g.pos_noise = rng.random_range(1e-6..2e-4);
        let mut pair = Pair::new(Params {
            n_min: rng.random_range(50..600),
            ..Params::default()
        });
        for _ in 0..3000 {
            pair.push(g.step());
        }
        assert!(pair.compared > 300, "seed {seed}: {}", pair.compared);
    }
}

#[test]
fn huge_offsets_with_millimetre_spreads() {
    let mut g = Gen::new(5, 7f64.to_radians(), 0.0, [1.0e3, -1.0e3, 1.0e3]);
    g.speed = 0.002; // 20 um a tick
    g.pos_noise = 1e-6;
    g.f_amp = 1.0;
    g.k = 12_400.0;
    let mut pair = Pair::new(Params {
        l_min_m: 1e-5,
        min_spread_m: 1e-4,
        observe_spread_m: 5e-4,
        ..Params::default()
    });
    for _ in 0..5000 {
        pair.push(g.step());
    }
    assert!(pair.compared > 3000);
    assert!(pair.compensated > 0);
}

#[test]
fn exactly_collinear_and_noiseless() {
    // lambda_2 = lambda_3 = 0 up to rounding; constant force (no compensation possible).
    let mut g = Gen::new(8, -12f64.to_radians(), 0.0, [3.0, 2.0, 1.0]);
    g.pos_noise = 0.0;
    g.force_noise = 0.0;
    g.k = f64::INFINITY;
    let mut pair = Pair::new(Params::default());
    for _ in 0..3000 {
        pair.push(g.step());
    }
    assert!(pair.compared > 1000);
    assert_eq!(pair.full, 0);
}

#[test]
fn square_ish_planar_windows_and_corners() {
    // Zig-zag between x_c and y_c: lambda_1 close to lambda_2, the cutting direction is
    // ill-conditioned but the normal is not; then long straight stretches and corners.
    let mut g = Gen::new(13, 4f64.to_radians(), -3f64.to_radians(), [0.1, 0.2, 0.3]);
    g.pos_noise = 3e-5;
    // No model error: every planar window counts as observable, so many are compared.
    let mut pair = Pair::new(Params {
        model_error_m: 0.0,
        ..Params::default()
    });
    for tick in 0..6000 {
        g.dir_c = match (tick / 40) % 4 {
            _ if tick > 3000 && tick < 4500 => [1.0, 0.0, 0.0],
            _ if tick >= 4500 => [0.0, -1.0, 0.0],
            0 => [1.0, 0.0, 0.0],
            1 => [0.0, 1.0, 0.0],
            2 => [1.0, 0.0, 0.0],
            _ => [0.0, -1.0, 0.0],
        };
        pair.push(g.step());
    }
    assert!(pair.full > 500, "{}", pair.full);
}

#[test]
fn parameter_changes_mid_run() {
    let mut g = Gen::new(17, 9f64.to_radians(), 0.0, [0.0; 3]);
    g.f_amp = 3.0;
    g.k = 9000.0;
    g.pos_noise = 5e-6;
    let mut pair = Pair::new(Params::default());
    for tick in 0..4000 {
        if tick == 1500 || tick == 2500 {
            let p = Params {
                f_nom_n: if tick == 1500 { 4.0 } else { -2.0 },
                n_min: if tick == 1500 { 200 } else { 450 },
                ..*pair.svd.params()
            };
            pair.svd
                .set_params(Params {
                    method: Method::Svd,
                    ..p
                })
                .unwrap();
            pair.inc
                .set_params(Params {
                    method: Method::Incremental,
                    ..p
                })
                .unwrap();
        }
        pair.push(g.step());
    }
    assert!(pair.compared > 1500);
    assert!(pair.compensated > 500);
}
