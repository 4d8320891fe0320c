//! The optional MLI effects of the blanket: each off by default (no change to the contact),
//! and each doing what its parameter says when on.

// Test code: a failing unwrap is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::Vector3;
use sim::noise::Noise;
use sim::plate::Plate;
use sim::scenario::{BlanketSpec, PlateSpec};

fn plate(b: BlanketSpec) -> Plate {
    let spec = PlateSpec {
        origin_m: [0.0, 0.0, 0.0],
        cut_heading_deg: 0.0,
        misalignment_y_deg: 0.0,
        misalignment_x_deg: 0.0,
        offset_m: 0.0,
        size_m: [0.8, 0.8],
    };
    let mut p = Plate::new(&spec, &b, &mut Noise::new(7, 2));
    p.set_step(0.0005);
    p
}

fn uniform() -> BlanketSpec {
    BlanketSpec {
        variation: 0.0,
        damping_n_s_per_m: 0.0,
        ..BlanketSpec::default()
    }
}

/// The tip `d` into the nominal 4 mm blanket at x.
fn at(x: f64, d: f64) -> Vector3<f64> {
    Vector3::new(x, 0.0, 0.004 - d)
}

#[test]
fn defaults_leave_the_contact_unchanged() {
    let b = BlanketSpec::default();
    assert_eq!(b.thickness_variation_m, 0.0);
    assert_eq!(b.stiffening_m, 0.0);
    assert_eq!(b.viscoelastic_stiffness_n_per_m, 0.0);
    assert_eq!(b.cutting_ripple_n, 0.0);
    let mut p = plate(uniform());
    let v = Vector3::new(0.03, 0.0, 0.0);
    for i in 0..100 {
        let c = p.contact(&at(0.001 * f64::from(i), 0.001), &v);
        assert!(
            (c.normal_n - 12_400.0 * 0.001).abs() < 1e-9,
            "{}",
            c.normal_n
        );
    }
    assert_eq!(p.thickness_offset(0.1, 0.2), 0.0);
}

#[test]
fn thickness_variation_has_its_std_and_shifts_the_surface() {
    let mut p = plate(BlanketSpec {
        thickness_variation_m: 0.0002,
        ..uniform()
    });
    let mut v = Vec::new();
    for i in 0..80 {
        for j in 0..80 {
            v.push(p.thickness_offset(-0.4 + 0.01 * f64::from(i), -0.4 + 0.01 * f64::from(j)));
        }
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let s = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt();
    assert!((s - 0.0002).abs() < 0.00008, "std {s}");
    // The local surface is where the force starts.
    let h = p.thickness_offset(0.05, 0.0);
    let c = p.contact(&at(0.05, 0.001), &Vector3::zeros());
    assert!((c.normal_n - 12_400.0 * (0.001 + h)).abs() < 1e-6);
}

#[test]
fn stiffening_follows_its_law() {
    let mut p = plate(BlanketSpec {
        stiffening_m: 0.01,
        ..uniform()
    });
    for d in [0.0005, 0.001, 0.002, 0.003] {
        let c = p.contact(&at(0.0, d), &Vector3::zeros());
        let want = 12_400.0 * d * (1.0 + d / 0.01);
        assert!(
            (c.normal_n - want).abs() < 1e-9,
            "{d}: {} vs {want}",
            c.normal_n
        );
    }
}

#[test]
fn the_viscoelastic_branch_gives_hysteresis() {
    let mut p = plate(BlanketSpec {
        viscoelastic_stiffness_n_per_m: 3000.0,
        viscoelastic_tau_s: 0.2,
        ..uniform()
    });
    // Press in at 5 mm/s to 2 mm, then out: at 1 mm the force is higher going in than out.
    let rate = 0.005;
    let dt = 0.0005;
    let (mut f_in, mut f_out) = (0.0, 0.0);
    let mut d: f64 = 0.0;
    while d < 0.002 {
        d += rate * dt;
        let c = p.contact(&at(0.0, d), &Vector3::new(0.0, 0.0, -rate));
        if (d - 0.001).abs() < rate * dt / 2.0 {
            f_in = c.normal_n;
        }
    }
    while d > 0.0005 {
        d -= rate * dt;
        let c = p.contact(&at(0.0, d), &Vector3::new(0.0, 0.0, rate));
        if (d - 0.001).abs() < rate * dt / 2.0 {
            f_out = c.normal_n;
        }
    }
    let elastic = 12_400.0 * 0.001;
    assert!(
        f_in > elastic + 0.5 && f_out < elastic - 0.5,
        "{f_in} {f_out}"
    );
}

#[test]
fn the_cutting_ripple_only_while_cutting() {
    let mut p = plate(BlanketSpec {
        cutting_ripple_n: 0.3,
        cutting_ripple_tau_s: 0.01,
        ..uniform()
    });
    let still: Vec<f64> = (0..2000)
        .map(|_| p.contact(&at(0.0, 0.001), &Vector3::zeros()).normal_n)
        .collect();
    assert!(still.iter().all(|f| (f - 12.4).abs() < 1e-9));
    let moving: Vec<f64> = (0..20000)
        .map(|_| {
            p.contact(&at(0.0, 0.001), &Vector3::new(0.03, 0.0, 0.0))
                .normal_n
        })
        .collect();
    let n = moving.len() as f64;
    let m = moving.iter().sum::<f64>() / n;
    let s = (moving.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt();
    assert!((s - 0.3).abs() < 0.08, "ripple std {s}");
}
