//! What the multi-process udpm tests share: the namespace check, the `ground` binary and a
//! child process killed when dropped.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// Panics unless this runs inside a private network namespace (loopback only).
pub fn require_netns() {
    let dev = std::fs::read_to_string("/proc/self/net/dev").unwrap();
    let ifaces: Vec<&str> = dev
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next())
        .map(str::trim)
        .collect();
    assert!(
        ifaces.iter().all(|i| *i == "lo"),
        "udpm tests must run inside a private network namespace: scripts/netns.sh cargo test -p testbed --offline ({ifaces:?})"
    );
}

/// The `ground` binary, next to `flight` (built on demand if the workspace was not).
pub fn ground_bin() -> PathBuf {
    let flight = PathBuf::from(env!("CARGO_BIN_EXE_flight"));
    let g = flight.with_file_name("ground");
    if !g.exists() {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let profile_release = flight
            .parent()
            .and_then(|p| p.file_name())
            .is_some_and(|n| n == "release");
        let mut c = Command::new(cargo);
        c.args(["build", "--offline", "-p", "ground", "--bin", "ground"]);
        if profile_release {
            c.arg("--release");
        }
        assert!(
            c.status().unwrap().success(),
            "could not build the ground binary"
        );
    }
    g
}

/// A child process, killed and reaped when dropped.
pub struct Kill(pub Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A fresh directory `name-PID` under the temp dir and a new link key in it, made by
/// `ground keygen`: (the directory, the key file).
pub fn fresh_key(ground: &std::path::Path, name: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let key = dir.join("link.key");
    assert!(
        Command::new(ground)
            .arg("keygen")
            .arg(&key)
            .status()
            .unwrap()
            .success()
    );
    (dir, key)
}

/// The flight software (`flight --sim correction_14 --link F_URL`) for `seconds`, and
/// `ground relay` between the ground's bus `g_url` and the flight's `f_url` with the two
/// delays; both killed when dropped. Returns once the relay has had time to start.
pub fn flight_and_relay(
    ground: &std::path::Path,
    key: &std::path::Path,
    seconds: u32,
    (g_url, f_url): (&str, &str),
    (up_delay_s, down_delay_s): (f64, f64),
) -> (Kill, Kill) {
    let scenario = testbed::run::scenario_dir().join("correction_14.toml");
    let flight = Kill(
        Command::new(env!("CARGO_BIN_EXE_flight"))
            .args(["--sim"])
            .arg(&scenario)
            .args(["--seconds", &seconds.to_string(), "--link", f_url, "--key"])
            .arg(key)
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let relay = Kill(
        Command::new(ground)
            .args(["relay", "--ground", g_url, "--flight", f_url])
            .args(["--up-delay", &up_delay_s.to_string()])
            .args(["--down-delay", &down_delay_s.to_string()])
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    std::thread::sleep(Duration::from_millis(1500));
    (flight, relay)
}
