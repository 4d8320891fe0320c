//! The `replay` binary end to end: CSV in (header in any order, extra columns), JSON lines out
//! with the documented keys in order, a summary line, options, and clear errors.

// Test code: a failing unwrap is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::PathBuf;
use std::process::Command;

fn write_csv(name: &str, alpha_deg: f64) -> PathBuf {
    let mut g = common::Gen::new(77, alpha_deg.to_radians(), 0.0, [0.2, 0.1, 0.4]);
    g.f_amp = 2.0;
    g.k = 10_000.0;
    g.pos_noise = 2e-6;
    let mut text = String::from("note,qz,qy,qx,qw,fz_n,pz_m,py_m,px_m,t_s\n");
    for i in 0..2500 {
        let s = g.step();
        let [qw, qx, qy, qz] = s.q_cutter_to_base;
        let [px, py, pz] = s.p_base;
        let fz = if i == 100 { f64::NAN } else { s.fz_n };
        text.push_str(&format!(
            "x,{qz},{qy},{qx},{qw},{fz},{pz},{py},{px},{}\n",
            s.t_s
        ));
    }
    let path = std::env::temp_dir().join(format!("reg-replay-{}-{name}.csv", std::process::id()));
    std::fs::write(&path, text).unwrap();
    path
}

fn replay(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_replay"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

#[test]
fn replay_prints_estimates_and_summary() {
    let path = write_csv("ok", 8.0);
    let p = path.to_str().unwrap();
    let (ok, out, err) = replay(&[p]);
    assert!(ok, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert!(lines.len() > 500);
    for l in &lines[..lines.len() - 1] {
        assert!(l.starts_with("{\"t_s\":"), "{l}");
        let keys = [
            "\"alpha_e_deg\":",
            "\"stiffness_n_per_m\":",
            "\"correlation\":",
            "\"vel_corr_deg_s\":",
        ];
        let mut at = 0;
        for k in keys {
            let i = l[at..].find(k).unwrap_or_else(|| panic!("{k} in {l}"));
            at += i;
        }
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        let a = v["alpha_e_deg"].as_f64().unwrap();
        assert!((a - 8.0).abs() < 0.05, "{a}");
        assert!(v["vel_corr_deg_s"].as_f64().unwrap() > 0.0);
    }
    let last: serde_json::Value = serde_json::from_str(lines[lines.len() - 1]).unwrap();
    let s = &last["summary"];
    assert_eq!(s["estimates"].as_u64().unwrap() as usize, lines.len() - 1);
    assert_eq!(s["rejected_samples"].as_u64().unwrap(), 1);
    assert!((s["mean_alpha_e_deg"].as_f64().unwrap() - 8.0).abs() < 0.05);
    assert!(s["std_alpha_e_deg"].as_f64().unwrap() < 0.05);

    // The incremental version gives the same numbers within 1e-9 rad.
    let (ok, out2, _) = replay(&[p, "--incremental"]);
    assert!(ok);
    let l2: Vec<&str> = out2.lines().collect();
    assert_eq!(l2.len(), lines.len());
    for (a, b) in lines.iter().zip(&l2).take(lines.len() - 1) {
        let a: serde_json::Value = serde_json::from_str(a).unwrap();
        let b: serde_json::Value = serde_json::from_str(b).unwrap();
        let d = a["alpha_e_deg"].as_f64().unwrap() - b["alpha_e_deg"].as_f64().unwrap();
        assert!(d.abs().to_radians() < 1e-9);
    }

    // Options reach the estimator: a shorter window estimates sooner (more lines), and without
    // compensation no stiffness is reported.
    let (ok, out3, _) = replay(&[p, "--n-min", "100", "--no-compensation", "--f-nom", "-1.5"]);
    assert!(ok);
    let l3: Vec<&str> = out3.lines().collect();
    assert!(l3.len() > lines.len());
    assert!(l3[0].contains("\"stiffness_n_per_m\":null"));

    // --extended appends the extensions after the documented keys.
    let (ok, out4, _) = replay(&[p, "--extended"]);
    assert!(ok);
    let l4: Vec<&str> = out4.lines().collect();
    assert_eq!(l4.len(), lines.len());
    let base = lines[0].strip_suffix('}').unwrap();
    assert!(l4[0].starts_with(base), "{}", l4[0]);
    let v: serde_json::Value = serde_json::from_str(l4[0]).unwrap();
    assert_eq!(v["observability"], "about_yc");
    assert!(v["beta_deg"].is_null());
    assert!(v["alpha_sigma_deg"].as_f64().unwrap() > 0.0);
    assert_eq!(v["normal_base"].as_array().unwrap().len(), 3);
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn replay_errors_are_clear() {
    let path = std::env::temp_dir().join(format!("reg-replay-{}-bad.csv", std::process::id()));
    std::fs::write(
        &path,
        "t_s,px_m,py_m,pz_m,fz_n,qw,qx,qy,qz\n0,0,0,0,1,1,0,0,0\n0.01,0.001,0,zz,1,1,0,0,0\n",
    )
    .unwrap();
    let p = path.to_str().unwrap();
    let (ok, _, err) = replay(&[p]);
    assert!(!ok);
    assert!(
        err.contains("line 3") && err.contains("pz_m") && err.contains("zz"),
        "{err}"
    );
    std::fs::write(&path, "t_s,px_m\n1,2\n").unwrap();
    let (ok, _, err) = replay(&[p]);
    assert!(!ok);
    assert!(err.contains("py_m"), "{err}");
    // Parameter errors name the parameter (the CSV must parse first).
    std::fs::write(&path, "t_s,px_m,py_m,pz_m,fz_n,qw,qx,qy,qz\n").unwrap();
    let (ok, _, err) = replay(&[p, "--n-min", "5000"]);
    assert!(!ok);
    assert!(err.contains("n_min"), "{err}");
    let (ok, _, err) = replay(&[p, "--corr-threshold", "2"]);
    assert!(!ok);
    assert!(err.contains("corr_threshold"), "{err}");
    std::fs::remove_file(&path).unwrap();
}
