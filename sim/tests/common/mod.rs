//! Shared helpers for the simulator's integration tests.
#![allow(dead_code, clippy::panic)]

use sim::Scenario;

/// A small scenario: aligned plate, no motion unless segments are given, noise-free sensor when
/// `quiet`.
pub fn scenario_text(extra_operator: &str, quiet: bool) -> String {
    let sensor = if quiet {
        "[sensor]\nbias = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\nnoise_n = 0.0\nnoise_nm = 0.0\ndrift_n = 0.0\ndrift_nm = 0.0\n"
    } else {
        ""
    };
    format!(
        r#"[run]
name = "test"
seed = 42
duration_s = 10.0

[plate]
origin_m = [0.55, -0.14, -0.05]
cut_heading_deg = 90.0

[arm]
calibration_error_m = 0.0
calibration_error_deg = 0.0

{sensor}
[operator]
start_s = 1.0
{extra_operator}
"#
    )
}

/// Parse a scenario text, panicking with the error.
pub fn parse(text: &str) -> Scenario {
    match Scenario::from_toml_str(text) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    }
}

/// A scenario that holds still (one zero-velocity segment).
pub fn still(quiet: bool) -> Scenario {
    parse(&scenario_text(
        "[[operator.segment]]\nduration_s = 100.0\n",
        quiet,
    ))
}
