//! Structured telemetry in the flight deployment: the dictionary (what `flight dictionary`
//! prints) lists the joint positions, the tip pose, the wrench, the twist, the plate normal
//! and the rate groups' times as one channel each with its structured type, none of the
//! old per-component families (`Q1`, `TIP_X`, `NORMAL_X`, `MAX_TIME_US0`, ...) remains, and
//! the telemetry CSV has their flattened columns with the values the slots hold.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::Pose;
use serde_json::{Value as Json, json};
use testbed::SimFlight as Flight;
use testbed::run::{FlightRun, Options, column_names, scenario_dir};

fn channel<'a>(d: &'a Json, name: &str) -> &'a Json {
    d["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == name)
        .unwrap_or_else(|| panic!("no channel {name} in the dictionary"))
}

fn vec3() -> Json {
    json!({"kind": "struct", "name": "Vec3", "fields": [
        {"name": "x", "ty": "f64"}, {"name": "y", "ty": "f64"}, {"name": "z", "ty": "f64"}
    ]})
}

/// The column names a ground tool derives from a dictionary type alone.
fn json_columns(name: &str, ty: &Json, out: &mut Vec<String>) {
    if ty.is_string() {
        out.push(name.to_string());
    } else if ty["kind"] == "array" {
        for i in 0..ty["len"].as_u64().unwrap() {
            json_columns(&format!("{name}[{i}]"), &ty["elem"], out);
        }
    } else if ty["kind"] == "struct" {
        for f in ty["fields"].as_array().unwrap() {
            json_columns(
                &format!("{name}.{}", f["name"].as_str().unwrap()),
                &f["ty"],
                out,
            );
        }
    } else {
        panic!("unknown type {ty}");
    }
}

#[test]
fn the_flight_dictionary_lists_structured_channels_with_their_types() {
    let d = Flight::dictionary();
    let q = channel(&d, "arm.Q");
    assert_eq!(q["type"], json!({"kind": "array", "elem": "f64", "len": 7}));
    assert_eq!(q["unit"], "rad");
    let tip = channel(&d, "arm.TIP_POSE");
    assert_eq!(
        tip["type"],
        json!({"kind": "struct", "name": "Pose", "fields": [
            {"name": "p", "ty": vec3()},
            {"name": "q", "ty": {"kind": "struct", "name": "Quat", "fields": [
                {"name": "w", "ty": "f64"}, {"name": "x", "ty": "f64"},
                {"name": "y", "ty": "f64"}, {"name": "z", "ty": "f64"}
            ]}}
        ]})
    );
    assert_eq!(channel(&d, "reg.NORMAL")["type"], vec3());
    assert_eq!(channel(&d, "ctrl.CMD_POS")["type"], vec3());
    assert_eq!(channel(&d, "ctrl.MEAS_POS")["type"], vec3());
    let wrench = channel(&d, "ft.WRENCH");
    assert_eq!(wrench["type"]["name"], "Wrench");
    assert_eq!(
        wrench["type"]["fields"][1],
        json!({"name": "m", "ty": vec3()})
    );
    assert_eq!(
        channel(&d, "ctrl.TWIST")["type"]["fields"][0],
        json!({"name": "v", "ty": vec3()})
    );
    let rg = channel(&d, "rg.MAX_TIME_US");
    assert_eq!(
        rg["type"],
        json!({"kind": "array", "elem": "u64", "len": 4})
    );
    assert_eq!(rg["update"], "on_change");
    // Scalar channels keep their plain type names.
    assert_eq!(channel(&d, "ctrl.MODE")["type"], "u8");
    // The old families are gone.
    let names: Vec<&str> = d["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    for old in [
        "arm.Q1",
        "arm.Q7",
        "arm.TIP_X",
        "arm.TIP_Z",
        "reg.NORMAL_X",
        "rg.MAX_TIME_US0",
        "ft.FX",
        "ft.MZ",
        "ctrl.CMD_X",
        "ctrl.MEAS_Z",
        "ctrl.TWIST_VX",
        "ctrl.TWIST_WZ",
    ] {
        assert!(!names.contains(&old), "{old} is still a channel");
    }
    // The CSV's columns are what the dictionary's types flatten to.
    let mut from_dict = Vec::new();
    for c in d["channels"].as_array().unwrap() {
        json_columns(c["name"].as_str().unwrap(), &c["type"], &mut from_dict);
    }
    assert_eq!(column_names(), from_dict);
}

#[test]
fn the_telemetry_csv_has_the_flattened_columns_and_the_slots_values() {
    let dir = std::env::temp_dir().join(format!("flight-structured-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("tlm.csv");
    let mut o = Options::new(scenario_dir().join("sinusoid_10.toml"));
    o.seconds = Some(3.0);
    o.csv_rate_hz = 100.0;
    o.telemetry_csv = Some(path.clone());
    let mut r = FlightRun::new(o).unwrap();
    // Stop right after the tick at 2.99 s, which wrote the CSV's last row.
    r.run_until(2.990_001);
    r.flush().unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    // The flight channels' columns, then the test bed's truth (never a flight channel).
    let want: Vec<String> = std::iter::once("t_s".to_string())
        .chain(column_names())
        .chain(
            testbed::hardware::TRUTH_CHANNELS
                .iter()
                .map(|c| format!("testbed.{}", c.name)),
        )
        .collect();
    assert_eq!(header, want);
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 250, "{} rows", rows.len());
    assert!(
        rows.iter().all(|r| r.len() == header.len()),
        "every row has every column"
    );
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let last = rows.last().unwrap();
    assert!(
        (last[0] - 2.99).abs() < 1e-9,
        "the last row is at 2.99 s: {}",
        last[0]
    );
    let q: [f64; 7] = r.tlm_as("arm.Q").unwrap();
    for (k, qk) in q.iter().enumerate() {
        let name = format!("arm.Q[{k}]");
        assert_eq!(last[col(&name)].to_bits(), qk.to_bits(), "{name}");
        assert_eq!(r.tlm(&name).unwrap().as_f64().to_bits(), qk.to_bits());
    }
    let tip: Pose = r.tlm_as("arm.TIP_POSE").unwrap();
    assert_eq!(last[col("arm.TIP_POSE.p.z")], tip.p.z);
    assert_eq!(last[col("arm.TIP_POSE.q.w")], tip.q.w);
    assert!(
        r.tlm("arm.TIP_POSE").is_none(),
        "a structured channel is not one scalar"
    );
    assert!(
        r.tlm_as::<[f64; 6]>("arm.Q").is_none(),
        "another shape does not decode"
    );
    // The tip pose is a pose: a unit quaternion in every row, the position where the
    // controller measures the tip.
    let qcols = ["w", "x", "y", "z"].map(|c| col(&format!("arm.TIP_POSE.q.{c}")));
    for row in rows.iter().skip(1) {
        let n: f64 = qcols.iter().map(|&c| row[c] * row[c]).sum();
        assert!((n - 1.0).abs() < 1e-9, "quaternion norm {n}");
    }
    let meas: kernel::Vec3 = r.tlm_as("ctrl.MEAS_POS").unwrap();
    assert!((meas.z - tip.p.z).abs() < 1e-3, "{meas:?} vs {tip:?}");
    // The wrench's normal force is the controller's measured normal force.
    let fz = last[col("ft.WRENCH.f.z")];
    assert!(
        (fz - r.tlm("ctrl.NORMAL_FORCE").unwrap().as_f64()).abs() < 1.0,
        "{fz}"
    );
    assert!(fz > 1.0, "cutting: pressing into the blanket ({fz} N)");
    let _ = std::fs::remove_dir_all(&dir);
}
