//! Helpers shared by the integration tests: the network-namespace guard, the reference
//! implementation's paths, and the payload pattern both sides compute.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// Panics unless this process is in a private network namespace whose only interface is
/// loopback (scripts/netns.sh): udpm tests must never multicast on a real network.
pub fn require_netns() {
    let dev = std::fs::read_to_string("/proc/self/net/dev").expect("read /proc/self/net/dev");
    let ifaces: Vec<&str> = dev
        .lines()
        .skip(2)
        .filter_map(|l| l.split(':').next())
        .map(str::trim)
        .collect();
    assert!(
        ifaces.iter().all(|i| *i == "lo"),
        "udpm tests must run inside a private network namespace: \
         scripts/netns.sh cargo test -p lcm --offline (interfaces here: {ifaces:?})"
    );
}

/// The payload pattern used by the tests and the reference scripts.
pub fn pattern(n: usize) -> Vec<u8> {
    (0..n).map(|i| ((i * 31 + 7) % 256) as u8).collect()
}

/// A udpm URL on its own port (each test uses a distinct one), 2 MiB receive buffer.
pub fn url(port: u16) -> String {
    format!("udpm://239.255.76.67:{port}?ttl=0&recv_buf_size=2097152")
}

/// The repository root.
pub fn repo() -> PathBuf {
    let crate_dir = std::fs::canonicalize(env!("CARGO_MANIFEST_DIR")).expect("crate dir");
    crate_dir.join("../..").canonicalize().expect("repo root")
}

/// The reference implementation's venv; panics with the fix if it is missing.
pub fn venv_bin(name: &str) -> PathBuf {
    let p = repo().join(".venv/bin").join(name);
    assert!(
        p.exists(),
        "reference LCM missing: {} not found. Install it with scripts/setup-interop.sh \
         (a venv in .venv with the PyPI package lcm)",
        p.display()
    );
    p
}

/// A native tool of the reference package (lcm-logger, lcm-logplayer): the binary itself,
/// not the venv's Python wrapper, so that killing it stops the tool.
pub fn ref_tool(name: &str) -> PathBuf {
    venv_bin("python");
    let lib = repo().join(".venv/lib");
    for py in std::fs::read_dir(&lib).expect("read .venv/lib").flatten() {
        let p = py.path().join("site-packages/bin").join(name);
        if p.exists() {
            return p;
        }
    }
    panic!(
        "reference LCM missing: no {name} under {}/*/site-packages/bin; run scripts/setup-interop.sh",
        lib.display()
    )
}

/// A test script in tests/py.
pub fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/py")
        .join(name)
}

/// Runs the reference Python with `args`.
pub fn python(args: &[&str]) -> Command {
    let mut c = Command::new(venv_bin("python"));
    c.args(args);
    c
}

/// A child whose stdout lines arrive on a channel; killed on drop.
pub struct Proc {
    pub child: Child,
    pub lines: mpsc::Receiver<String>,
}

impl Proc {
    pub fn spawn(mut cmd: Command) -> Proc {
        let mut child = cmd
            .stdout(Stdio::piped())
            .spawn()
            .expect("spawn reference process");
        let out: ChildStdout = child.stdout.take().expect("stdout");
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for l in BufReader::new(out).lines() {
                match l {
                    Ok(l) => {
                        if tx.send(l).is_err() {
                            break;
                        }
                    }
                    Err(_) => break,
                }
            }
        });
        Proc { child, lines }
    }

    /// The next stdout line within `t`, or panics naming `what`.
    pub fn line(&self, t: Duration, what: &str) -> String {
        self.lines
            .recv_timeout(t)
            .unwrap_or_else(|_| panic!("timed out waiting for {what}"))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
