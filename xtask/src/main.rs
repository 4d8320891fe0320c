//! `cargo xtask`: one entry point for the project's automation.
//!
//! ```text
//! cargo xtask ci          # what CI runs: .ci/run (lint, no_std builds, the test command)
//! cargo xtask test        # the README's test command: scripts/test.sh
//! cargo xtask readmes     # regenerate every component README's generated tables
//! cargo xtask dictionary  # print the flight deployment's dictionary
//! cargo xtask demo        # the README's run command: the closed-loop flight demo
//! cargo xtask perf        # the performance figures of issue 10, as one JSON line
//! cargo xtask latency     # the 1 kHz group's lateness under load, with and without
//!                         # real-time priority (60 s runs), as one JSON line
//! ```

mod latency;
mod perf;

use std::process::{Command, ExitCode};

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn run(cmd: &mut Command) -> ExitCode {
    match cmd.current_dir(root()).status() {
        Ok(s) if s.success() => ExitCode::SUCCESS,
        Ok(s) => {
            eprintln!("xtask: {cmd:?} failed: {s}");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("xtask: cannot run {cmd:?}: {e}");
            ExitCode::FAILURE
        }
    }
}

fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

fn main() -> ExitCode {
    let task = std::env::args().nth(1).unwrap_or_default();
    match task.as_str() {
        "ci" => run(Command::new("bash").arg(".ci/run")),
        "test" => run(&mut Command::new("scripts/test.sh")),
        "readmes" => run(cargo().env("UPDATE_README", "1").args([
            "test",
            "--workspace",
            "--quiet",
            "readme",
        ])),
        "dictionary" => run(cargo().args([
            "run",
            "--quiet",
            "--release",
            "-p",
            "testbed",
            "--bin",
            "flight",
            "--",
            "dictionary",
        ])),
        "demo" => run(cargo().args([
            "run",
            "--quiet",
            "--release",
            "-p",
            "testbed",
            "--bin",
            "flight",
            "--",
            "--sim",
            "sim/scenarios/correction_14.toml",
            "--human",
        ])),
        "perf" => perf::run(&root()),
        "latency" => latency::run(&root(), &std::env::args().skip(2).collect::<Vec<_>>()),
        _ => {
            eprintln!(
                "usage: cargo xtask (ci | test | readmes | dictionary | demo | perf | latency [--seconds S])"
            );
            ExitCode::from(2)
        }
    }
}
