//! Scenario files: error reporting, the shipped scenarios, determinism of whole runs.

// Test helpers may fail loudly: a failure is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{parse, scenario_text};
use sim::run::{CSV_FLIGHT_COLUMNS, run_scenario};
use sim::{Scenario, ScenarioError};
use std::path::PathBuf;

fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn shipped() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(scenarios_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn unknown_field_is_an_error_naming_the_field_and_the_line() {
    let text = scenario_text("[[operator.segment]]\nduration_s = 1.0\n", false).replace(
        "cut_heading_deg = 90.0",
        "cut_heading_deg = 90.0\nmisalignmnet_y_deg = 3.0",
    );
    let line = text
        .lines()
        .position(|l| l.starts_with("misalignmnet_y_deg"))
        .unwrap()
        + 1;
    match Scenario::from_toml_str(&text) {
        Err(e @ ScenarioError::Parse { line: l, .. }) => {
            assert_eq!(l, line);
            let msg = e.to_string();
            assert!(msg.contains("misalignmnet_y_deg"), "{msg}");
            assert!(msg.contains(&format!("line {line}")), "{msg}");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn unknown_field_in_an_array_of_tables_and_wrong_types_are_located() {
    let text = scenario_text(
        "[[operator.segment]]\nduration_s = 1.0\nvz_mps = 0.01\n",
        false,
    );
    let line = text.lines().position(|l| l.starts_with("vz_mps")).unwrap() + 1;
    let e = Scenario::from_toml_str(&text).unwrap_err();
    assert!(
        matches!(e, ScenarioError::Parse { line: l, .. } if l == line),
        "{e:?}"
    );
    assert!(e.to_string().contains("vz_mps"));
    let text = scenario_text(
        "[[operator.segment]]\nduration_s = 1.0\n[[operator.segment]]\nduration_s = \"long\"\n",
        false,
    );
    let line = text.lines().position(|l| l.contains("\"long\"")).unwrap() + 1;
    let e = Scenario::from_toml_str(&text).unwrap_err();
    assert!(
        matches!(e, ScenarioError::Parse { line: l, .. } if l == line),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("field `operator.segment[1].duration_s`"),
        "{e}"
    );
}

#[test]
fn out_of_range_values_name_the_field_and_the_line() {
    let text = scenario_text(
        "[[operator.segment]]\nduration_s = 1.0\n[[operator.segment]]\nduration_s = 2.0\nvx_mps = 0.5\n",
        false,
    );
    let line = text.lines().position(|l| l.starts_with("vx_mps")).unwrap() + 1;
    match Scenario::from_toml_str(&text) {
        Err(ScenarioError::Invalid {
            field,
            line: l,
            message,
        }) => {
            assert_eq!(field, "operator.segment[1].vx_mps");
            assert_eq!(l, line);
            assert!(message.contains("max_speed"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    let text = scenario_text("[[operator.segment]]\nduration_s = 1.0\n", false)
        + "\n[blanket]\nthickness_m = -0.004\n";
    let line = text
        .lines()
        .position(|l| l.starts_with("thickness_m"))
        .unwrap()
        + 1;
    let e = Scenario::from_toml_str(&text).unwrap_err();
    assert!(
        matches!(&e, ScenarioError::Invalid { field, line: l, .. } if field == "blanket.thickness_m" && *l == line),
        "{e:?}"
    );
    assert!(e.to_string().contains(&format!("line {line}")));
    // An unreachable plate is reported, not a crash.
    let text = scenario_text("[[operator.segment]]\nduration_s = 1.0\n", false).replace(
        "origin_m = [0.55, -0.14, -0.05]",
        "origin_m = [2.5, 0.0, 0.0]",
    );
    let sc = parse(&text);
    let e = sim::Sim::new(&sc).unwrap_err();
    assert!(
        matches!(&e, ScenarioError::Invalid { field, .. } if field == "plate.origin_m"),
        "{e:?}"
    );
}

#[test]
fn the_paper_scenarios_are_shipped() {
    let names: Vec<String> = shipped()
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    for a in (2..=20).step_by(2) {
        assert!(
            names.contains(&format!("sweep_{a:02}")),
            "sweep_{a:02} missing"
        );
    }
    for n in ["sinusoid_10", "correction_14", "patch"] {
        assert!(names.contains(&n.to_string()), "{n} missing");
    }
    for p in shipped() {
        let sc = Scenario::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
        assert_eq!(sc.run.name, stem);
        if let Some(a) = stem.strip_prefix("sweep_") {
            // `sweep_m10`: tilted the other way.
            let a: f64 = match a.strip_prefix('m') {
                Some(m) => -m.parse::<f64>().unwrap(),
                None => a.parse().unwrap(),
            };
            assert_eq!(sc.plate.misalignment_y_deg, a);
            assert!((30.0..=60.0).contains(&sc.run.duration_s));
        }
    }
    let sin = Scenario::load(&scenarios_dir().join("sinusoid_10.toml")).unwrap();
    assert_eq!(sin.force.profile, "sinusoid");
    assert_eq!(sin.plate.misalignment_y_deg, 10.0);
    let cor = Scenario::load(&scenarios_dir().join("correction_14.toml")).unwrap();
    assert!(cor.run.duration_s >= 60.0);
    assert_eq!(cor.plate.misalignment_y_deg, 14.0);
}

/// Every shipped scenario runs with the reference driver without joint limits, dig-ins, loss of
/// contact or saturation, and the tip's speed comes near 4.2 cm/s in every sweep scenario.
#[test]
fn every_shipped_scenario_runs_cleanly_with_the_reference_driver() {
    for p in shipped() {
        let sc = Scenario::load(&p).unwrap();
        let s = run_scenario(&sc, None, 100.0).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let name = &s.name;
        assert_eq!(s.steps as f64, (sc.run.duration_s * 1000.0).round());
        assert_eq!(s.dig_in_ticks, 0, "{name}: dig-in");
        assert_eq!(s.limit_ticks, 0, "{name}: joint limit");
        assert_eq!(
            s.driver.limit_clamps, 0,
            "{name}: driver clamped at a limit"
        );
        assert_eq!(s.driver.solver_failures, 0, "{name}");
        assert_eq!(s.ft_sat_ticks, 0, "{name}: sensor saturated");
        assert!(
            s.min_limit_margin_rad > 0.1,
            "{name}: margin {}",
            s.min_limit_margin_rad
        );
        let contact = s.contact_ticks as f64 / s.active_ticks as f64;
        assert!(contact > 0.999, "{name}: contact {contact}");
        assert!(
            s.mean_fz_n > 2.5 && s.mean_fz_n < 7.5,
            "{name}: mean force {}",
            s.mean_fz_n
        );
        assert!(s.path_m > 0.12, "{name}: path {}", s.path_m);
        // The operator's limit is 4.2 cm/s along the cutter frame; the tip may exceed it a
        // little along a sloping plate (1 / cos alpha) and by the servo's overshoot.
        assert!(
            s.max_speed_mps < 0.05,
            "{name}: too fast {}",
            s.max_speed_mps
        );
        if name.starts_with("sweep") {
            assert!(
                s.max_speed_mps > 0.036,
                "{name}: never near 4.2 cm/s: {}",
                s.max_speed_mps
            );
        }
        if name.starts_with("sweep") || name.starts_with("sinusoid") {
            // A straight cut: the true misalignment stays where the scenario put it.
            let a = sc.plate.misalignment_y_deg;
            assert!(
                (s.alpha_start_deg - a).abs() < 0.3,
                "{name}: {}",
                s.alpha_start_deg
            );
            assert!(
                (s.alpha_end_deg - a).abs() < 0.3,
                "{name}: {}",
                s.alpha_end_deg
            );
        }
        if name.starts_with("correction") {
            assert!(
                s.alpha_end_deg.abs() < 0.6,
                "{name}: corrected to {}",
                s.alpha_end_deg
            );
        }
    }
}

fn run_to_bytes(sc: &Scenario) -> Vec<u8> {
    let mut out = Vec::new();
    run_scenario(sc, Some(&mut out), 100.0).unwrap();
    out
}

#[test]
fn same_scenario_and_seed_give_bit_identical_output() {
    let mut sc = Scenario::load(&scenarios_dir().join("sinusoid_10.toml")).unwrap();
    sc.run.duration_s = 8.0;
    let a = run_to_bytes(&sc);
    let b = run_to_bytes(&sc);
    assert!(a.len() > 10_000);
    assert!(a == b, "two runs differ");
    // The CSV header starts with the registration replay's columns.
    let text = String::from_utf8(a.clone()).unwrap();
    assert!(text.starts_with(&format!("{CSV_FLIGHT_COLUMNS},")));
    assert_eq!(
        text.lines().count(),
        1 + 800 - 30,
        "100 Hz rows after the 0.3 s tare"
    );
    // Another seed changes the noise, and so the output.
    sc.run.seed += 1;
    let c = run_to_bytes(&sc);
    assert!(a != c);
}

#[test]
fn csv_rows_hold_what_the_flight_side_would_see() {
    let mut sc = Scenario::load(&scenarios_dir().join("sweep_06.toml")).unwrap();
    sc.run.duration_s = 12.0;
    let text = String::from_utf8(run_to_bytes(&sc)).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (ifz, itf, iw, iz, itz) = (
        col("fz_n"),
        col("true_fz_n"),
        col("qw"),
        col("pz_m"),
        col("true_pz_m"),
    );
    let mut n = 0;
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        if v[0] < 4.0 {
            continue;
        }
        // The measured normal force tracks the true one along z_c within noise, drift and
        // the small tilt.
        assert!(
            (v[ifz] - v[itf]).abs() < 0.6,
            "t {}: fz {} vs {}",
            v[0],
            v[ifz],
            v[itf]
        );
        let q = &v[iw..iw + 4];
        let norm: f64 = q.iter().map(|x| x * x).sum();
        assert!((norm - 1.0).abs() < 1e-9);
        // Nominal FK of the encoders vs the true tip: the calibration error, sub-millimetre.
        assert!((v[iz] - v[itz]).abs() < 2e-3);
        n += 1;
    }
    assert!(n > 700);
}

#[test]
fn finer_physics_steps_and_faster_sensor_give_the_same_physics() {
    let mut results = Vec::new();
    for (sub, rate) in [(2, 1000.0), (8, 8000.0)] {
        let mut sc = Scenario::load(&scenarios_dir().join("sweep_10.toml")).unwrap();
        sc.run.duration_s = 9.0;
        sc.sim.substeps = sub;
        sc.sim.sensor_rate_hz = rate;
        let s = run_scenario(&sc, None, 100.0).unwrap();
        assert_eq!(s.dig_in_ticks, 0);
        results.push(s);
    }
    let (a, b) = (&results[0], &results[1]);
    assert!(
        (a.mean_fz_n - b.mean_fz_n).abs() < 0.03 * a.mean_fz_n,
        "{} vs {}",
        a.mean_fz_n,
        b.mean_fz_n
    );
    assert!(
        (a.path_m - b.path_m).abs() < 0.01 * a.path_m,
        "{} vs {}",
        a.path_m,
        b.path_m
    );
    assert!((a.alpha_end_deg - b.alpha_end_deg).abs() < 0.02);
}
