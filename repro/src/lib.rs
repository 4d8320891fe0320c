//! Reruns the paper's experiments (Li and Kazanzides) closed loop — the flight software on the
//! calibrated simulator — over N seeds on all cores, and writes `report.md` (each of the
//! paper's figures and tables beside ours, with the paper's numbers), `results.json` and SVG
//! figures in the paper's style. The binary is `repro --out DIR [--seeds N] [--quick]`.
//!
//! Every experiment derives from one calibrated configuration,
//! `repro/paper_sinusoid.toml` (documented parameter by parameter there and in
//! `docs/results.md`); the patch also reads `sim/scenarios/patch.toml` for its path.

pub mod experiments;
pub mod report;
pub mod run;
pub mod stats;
pub mod svg;

use std::path::{Path, PathBuf};

/// The calibrated configuration, `repro/paper_sinusoid.toml`.
pub fn calibrated_scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("paper_sinusoid.toml")
}

/// The scenario directory of the repository.
pub fn scenario_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim/scenarios")
}

/// Loads a scenario, applying `key=value` overrides (TOML paths such as
/// `blanket.stiffness_n_per_m=7000`; values parsed as TOML, so numbers and strings work).
pub fn load_with(path: &Path, sets: &[String]) -> Result<sim::Scenario, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if sets.is_empty() {
        return sim::Scenario::from_toml_str(&text).map_err(|e| e.to_string());
    }
    let mut doc: toml::Table = text.parse().map_err(|e| format!("{e}"))?;
    for s in sets {
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| format!("--set {s}: expected key=value"))?;
        let val: toml::Value = format!("v = {v}")
            .parse::<toml::Table>()
            .map_err(|e| format!("--set {s}: {e}"))?
            .remove("v")
            .ok_or_else(|| format!("--set {s}: no value"))?;
        let mut parts: Vec<&str> = k.split('.').collect();
        let last = parts.pop().ok_or_else(|| format!("--set {s}: empty key"))?;
        let mut t = &mut doc;
        for p in parts {
            t = t
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .ok_or_else(|| format!("--set {s}: {p} is not a table"))?;
        }
        t.insert(last.to_string(), val);
    }
    let text = toml::to_string(&doc).map_err(|e| e.to_string())?;
    sim::Scenario::from_toml_str(&text).map_err(|e| e.to_string())
}
