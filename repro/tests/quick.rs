//! `repro --quick` (two seeds, short runs) writes the report, the figures and a results.json
//! with the documented structure and values in coarse physical bounds.

// Test code: a failing unwrap is a failing test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use serde_json::Value;

fn f(v: &Value, path: &str) -> f64 {
    let mut x = v;
    for p in path.split('.') {
        x = match p.parse::<usize>() {
            Ok(i) => &x[i],
            Err(_) => &x[p],
        };
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path} is not a number: {x}"))
}

#[test]
fn quick_run_writes_the_documented_results() {
    let dir = std::env::temp_dir().join(format!("repro-quick-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_repro"))
        .args(["--quick", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The progress bar went to stderr: 2 seeds x 6 jobs (sinusoid, Table II, patch and three
    // corrections).
    assert!(String::from_utf8_lossy(&out.stderr).contains("12/12"));
    for name in ["report.md", "fig7.svg", "fig8.svg", "fig9.svg", "fig10.svg"] {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        assert!(text.len() > 500, "{name}");
    }
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for needle in [
        "Table II", "Fig. 7", "Fig. 8", "Fig. 10", "1.94", "0.74", "12,358",
    ] {
        assert!(report.contains(needle), "report lacks {needle}");
    }
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
    assert_eq!(r["meta"]["seeds"], 2);

    let s = &r["sinusoid"];
    let (none, paper, best) = (
        f(s, "uncompensated_std_deg"),
        f(s, "paper_std_deg"),
        f(s, "best_std_deg"),
    );
    assert!(none > 0.2 && none < 5.0, "{none}");
    assert!(paper > 0.0 && paper < none, "{paper} {none}");
    assert!(best > 0.0 && best < paper, "{best} {paper}");
    for k in [
        "uncompensated_std_deg_seed_std",
        "paper_std_deg_seed_std",
        "best_std_deg_seed_std",
        "stiffness_mean_n_per_m_seed_std",
        "stiffness_std_n_per_m_seed_std",
    ] {
        assert!(f(s, k) >= 0.0, "{k}");
    }
    let k = f(s, "stiffness_mean_n_per_m");
    assert!(k > 3000.0 && k < 40000.0, "{k}");
    assert!(f(s, "stiffness_std_n_per_m") > 0.0);
    assert_eq!(f(s, "torque_saturated_steps_max"), 0.0);
    assert_eq!(f(s, "dig_in_steps_max"), 0.0);

    let rows = r["table2"]["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 10);
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(f(row, "nominal_deg"), 2.0 * (i + 1) as f64);
        for key in ["mean_deg", "step_deg", "offset_deg"] {
            assert!(row.get(key).is_some(), "row {i} lacks {key}");
        }
    }
    // The shallow angles cut their whole path and estimate close to the truth.
    let m = f(&rows[0], "mean_deg");
    let t = f(&rows[0], "true_mean_deg");
    assert!((m - t).abs() < 0.5, "{m} {t}");
    assert!(f(&rows[0], "run.cut_fraction") > 0.9);
    for key in [
        "step_rms_error_deg",
        "step_max_error_deg",
        "offset_mean_deg",
        "offset_std_deg",
    ] {
        assert!(f(&r["table2"], key).is_finite(), "{key}");
    }

    let c = r["correction"].as_array().unwrap();
    assert_eq!(c.len(), 3);
    assert_eq!(f(&c[0], "vel_max_deg_s"), 0.05);
    assert_eq!(f(&c[1], "vel_max_deg_s"), 1.0);
    assert_eq!(f(&c[2], "vel_max_deg_s"), 1.0);
    assert_eq!(f(&c[0], "alpha_lower_deg"), 0.5);
    assert_eq!(f(&c[1], "alpha_lower_deg"), 0.5);
    assert_eq!(f(&c[2], "alpha_lower_deg"), 0.25);
    for row in c {
        assert!((f(row, "start_deg") - 14.0).abs() < 0.5);
        assert!(f(row, "max_abs_last_10s_deg") < 14.5);
        assert!(row.get("time_to_within_0_5_deg_s").is_some());
    }
    // 1 deg/s corrects more within the same (short) time than 0.05 deg/s.
    assert!(f(&c[1], "max_abs_last_10s_deg") < f(&c[0], "max_abs_last_10s_deg") - 1.0);

    let n = r["nmin"].as_array().unwrap();
    assert_eq!(n.len(), 3);
    let firsts: Vec<f64> = n.iter().map(|x| f(x, "first_estimate_s")).collect();
    assert_eq!(
        n.iter().map(|x| f(x, "n_min")).collect::<Vec<_>>(),
        [100.0, 300.0, 500.0]
    );
    assert!(firsts[0] < firsts[1] && firsts[1] < firsts[2], "{firsts:?}");
    // Fig. 7: the longer window is the quieter.
    assert!(f(&n[2], "std_deg") < f(&n[0], "std_deg"));

    let p = &r["patch"];
    assert!(f(p, "alpha_error_deg") < 3.0);
    assert!(p.get("beta_error_deg").is_some());
    assert_eq!(p["calibration_error"], true);
    let _ = std::fs::remove_dir_all(&dir);
}
