//! The paper's first experiment end to end: every misalignment-sweep scenario
//! (`sim/scenarios/sweep_*.toml`, 2 to 20 deg) runs through the simulator's reference driver,
//! its CSV goes through the registration replay, and the estimator recovers each misalignment
//! within 0.2 deg of the simulator's truth column (`true_alpha_deg` at the same row). Also the
//! patch scenario (a cut, a 90 deg yaw of the cutter at the corner, the next side): the full
//! plate normal becomes observable and both angles match the truth columns.

// Test code: a failing unwrap is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use registration::replay::{parse_csv, read_columns, run};
use registration::{Observability, Params};

/// The CSV the sim writes for a scenario (100 Hz, as `sim run --csv`).
fn sim_csv(name: &str) -> String {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../sim/scenarios");
    let path = format!("{dir}/{name}.toml");
    let sc = sim::Scenario::load(std::path::Path::new(&path)).unwrap();
    let mut csv = Vec::new();
    sim::run::run_scenario(&sc, Some(&mut csv), 100.0).unwrap();
    String::from_utf8(csv).unwrap()
}

fn sweep(angle: u32) -> (f64, f64, u64) {
    let text = sim_csv(&format!("sweep_{angle:02}"));
    let samples = parse_csv(&text).unwrap();
    let truth = read_columns(&text, &["t_s", "true_alpha_deg"]).unwrap();
    assert_eq!(samples.len(), truth.len());
    let mut errors = Vec::new();
    let summary = run(&samples, Params::default(), |e| {
        // Estimates carry the time of their sample; find its row's truth.
        let i = samples.partition_point(|s| s.t_s < e.t_s);
        assert_eq!(truth[i][0], e.t_s);
        errors.push(e.alpha_e_deg() - truth[i][1]);
    })
    .unwrap();
    assert_eq!(summary.estimates as usize, errors.len());
    assert!(
        errors.len() > 100,
        "{angle} deg: only {} estimates",
        errors.len()
    );
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let worst = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    (mean, worst, summary.rejected_samples)
}

#[test]
fn sweep_misalignments_are_recovered_within_0_2_deg() {
    for angle in (2..=20).step_by(2) {
        let (mean, worst, rejected) = sweep(angle);
        println!("sweep {angle:2} deg: mean error {mean:+.4} deg, worst {worst:.4} deg");
        assert!(mean.abs() < 0.2, "{angle} deg: mean error {mean} deg");
        assert!(worst < 0.5, "{angle} deg: worst error {worst} deg");
        assert_eq!(rejected, 0);
    }
}

#[test]
fn patch_corner_makes_the_normal_observable() {
    // Each angle must agree with the truth within its own reported uncertainty (3 sigma, plus
    // 0.05 deg for the truth's own jitter), and never by a degree or more.
    let text = sim_csv("patch");
    let samples = parse_csv(&text).unwrap();
    let truth = read_columns(&text, &["t_s", "true_alpha_deg", "true_beta_deg"]).unwrap();
    let (mut straight, mut full) = (0, 0);
    let (mut worst_a, mut worst_b, mut worst_z) = (0.0f64, 0.0f64, 0.0f64);
    run(&samples, Params::default(), |e| {
        let i = samples.partition_point(|s| s.t_s < e.t_s);
        assert_eq!(truth[i][0], e.t_s);
        let ea = e.alpha_e_deg() - truth[i][1];
        let sa = e.alpha_sigma_rad.to_degrees();
        assert!(
            ea.abs() < 3.0 * sa + 0.05,
            "t {}: alpha {ea} deg, sigma {sa}",
            e.t_s
        );
        worst_a = worst_a.max(ea.abs());
        worst_z = worst_z.max(ea.abs() / sa);
        match e.observability {
            Observability::AboutYc => {
                assert_eq!(e.beta_rad, None);
                straight += 1;
            }
            Observability::Full => {
                let eb = e.beta_rad.unwrap().to_degrees() - truth[i][2];
                let sb = e.beta_sigma_rad.unwrap().to_degrees();
                assert!(
                    eb.abs() < 3.0 * sb + 0.05,
                    "t {}: beta {eb} deg, sigma {sb}",
                    e.t_s
                );
                worst_b = worst_b.max(eb.abs());
                worst_z = worst_z.max(eb.abs() / sb);
                full += 1;
            }
        }
    })
    .unwrap();
    println!(
        "patch: {straight} about-y_c, {full} full estimates; worst alpha {worst_a:.3} deg, \
         worst beta {worst_b:.3} deg, worst error/sigma {worst_z:.2}"
    );
    assert!(straight > 20 && full > 100, "{straight} {full}");
    assert!(worst_a < 1.0 && worst_b < 1.0, "{worst_a} {worst_b}");
}
