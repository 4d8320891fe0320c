//! Contact kept over the paper's whole range (issue 14, item 1), closed loop: the flight
//! software on the simulator cuts the whole commanded path of the misalignment sweep at every
//! angle from 2 to 20 deg and tilted the other way (-10, -20 deg), where at the operator's
//! 4.2 cm/s burst the surface falls away (or rises) at up to 1.5 cm/s along z_c; every
//! shipped scenario cuts its whole commanded path; and a contact lost all the same (the
//! slope feed-forward off and the force loop's old 1 cm/s clamp) is reported at WARNING_HI,
//! counted, and re-acquired by approaching again.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use testbed::run::{FlightRun, Options, scenario_dir};

/// The least fraction of the commanded path that counts as the whole of it cut.
const WHOLE_PATH: f64 = 0.98;

fn run(name: &str) -> serde_json::Value {
    run_path(&scenario_dir().join(format!("{name}.toml")))
}

fn run_path(path: &std::path::Path) -> serde_json::Value {
    let mut r = FlightRun::new(Options::new(path)).unwrap();
    r.run();
    r.summary()
}

/// sweep_20 tilted the other way (-20 deg: the surface rises at up to 1.5 cm/s along z_c),
/// written to a temporary file. Not shipped: the simulator's reference driver (its own test
/// fixture, not the flight controller) cannot hold its force bound there.
fn sweep_m20() -> std::path::PathBuf {
    let text = std::fs::read_to_string(scenario_dir().join("sweep_20.toml")).unwrap();
    assert!(text.contains("misalignment_y_deg = 20.0\n"));
    let text = text
        .replace(
            "misalignment_y_deg = 20.0\n",
            "misalignment_y_deg = -20.0\n",
        )
        .replace("name = \"sweep_20\"", "name = \"sweep_m20\"");
    let dir = std::env::temp_dir().join(format!("contact-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("sweep_m20.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn f(s: &serde_json::Value, k: &str) -> f64 {
    s[k].as_f64()
        .unwrap_or_else(|| panic!("{k} missing in {s}"))
}

fn assert_no_faults(s: &serde_json::Value) {
    assert_eq!(s["faults"], serde_json::json!([]), "faults in {s}");
    assert_eq!(s["events"]["WARNING_HI"], 0, "{s}");
    assert_eq!(s["events"]["FATAL"], 0, "{s}");
}

#[test]
fn the_sweep_from_2_to_20_deg_and_tilted_the_other_way_cuts_its_whole_path() {
    let mut names: Vec<String> = (1..=10).map(|i| format!("sweep_{:02}", 2 * i)).collect();
    names.push("sweep_m10".into());
    names.push("sweep_m20".into());
    for name in &names {
        let s = if name == "sweep_m20" {
            run_path(&sweep_m20())
        } else {
            run(name)
        };
        println!(
            "{name}: cut_fraction {} of {} m, contact_losses {}, estimates {}",
            s["cut_fraction"], s["commanded_path_m"], s["contact_losses"], s["estimates"]
        );
        assert!(f(&s, "commanded_path_m") > 0.25, "{name}: {s}");
        assert!(f(&s, "cut_fraction") >= WHOLE_PATH, "{name}: {s}");
        assert_eq!(s["contact_losses"], 0, "{name}: {s}");
        assert!(f(&s, "estimates") > 100.0, "{name}: {s}");
        assert_no_faults(&s);
    }
}

#[test]
fn every_shipped_scenario_cuts_its_whole_commanded_path() {
    let mut names: Vec<String> = std::fs::read_dir(scenario_dir())
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "toml").then(|| p.file_stem().unwrap().to_string_lossy().into())
        })
        .collect();
    names.sort();
    assert!(names.len() >= 20, "{names:?}");
    for name in &names {
        let s = run(name);
        assert!(f(&s, "cut_fraction") >= WHOLE_PATH, "{name}: {s}");
        assert_eq!(s["contact_losses"], 0, "{name}: {s}");
    }
}

#[test]
fn a_contact_lost_all_the_same_is_reported_counted_and_re_acquired() {
    // The controller as it was: no slope feed-forward, the force loop clamped at 1 cm/s.
    let mut r = FlightRun::new(Options::new(scenario_dir().join("sweep_18.toml"))).unwrap();
    r.uplink("ctrl.SLOPE_FEED_FORWARD_PRM_SET false").unwrap();
    r.uplink("ctrl.MAX_SURFACE_SLOPE_DEG_PRM_SET 0.0").unwrap();
    r.run();
    let s = r.summary();
    println!("sweep_18 without feed-forward, 1 cm/s clamp: {s}");
    let losses = s["contact_losses"].as_u64().unwrap();
    assert!(losses >= 1, "{s}");
    assert!(
        s["faults"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n == "ctrl.CONTACT_LOST"),
        "{s}"
    );
    assert!(s["events"]["WARNING_HI"].as_u64().unwrap() >= losses, "{s}");
    // Re-acquired each time: the cut goes on (before re-acquiring, the run cut 0.02 of
    // 0.296 m and held for the rest of it).
    assert_eq!(r.tlm("ctrl.MODE").unwrap().as_f64(), 3.0, "{s}");
    assert!(f(&s, "cut_fraction") > 0.5, "{s}");
    // The normal force stayed bounded throughout (no force-limit event).
    assert!(
        !s["faults"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n == "ctrl.FORCE_LIMIT"),
        "{s}"
    );
}
