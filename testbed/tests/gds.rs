//! The flight software against the real F Prime GDS (fprime-gds 4.4.1 in `.venv`, from
//! `scripts/setup.sh`): `fprime-gds -n -g none --dictionary D.json --framing-selection
//! fprime` on a free loopback port with its own ZMQ endpoints, `flight --sim --realtime
//! --gds` against it, then the GDS's own tools: `fprime-cli command-send` without and
//! with arguments (their `OpCodeCompleted` events come down), `fprime-cli events` and
//! `fprime-cli channels` decode names and values (structured channels included), a pytest
//! with the `fprime_test_api` fixture sends commands and awaits telemetry, and the GDS's
//! logs hold no error or traceback. (Reconnection after the GDS goes away is tested
//! against a fake peer in `gds_link.rs`.) Every process started is stopped (its process
//! group killed). Skipped when the venv has no fprime-gds, except under `CI=true`, where that
//! fails.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A child in its own process group, killed (the whole group: the GDS's comm process
/// ignores SIGTERM) when dropped.
struct Group(Child);

impl Drop for Group {
    fn drop(&mut self) {
        let pg = format!("-{}", self.0.id());
        let _ = Command::new("kill").args(["-KILL", "--", &pg]).status();
        let _ = self.0.wait();
    }
}

fn spawn(mut c: Command, out: &Path) -> Group {
    let f = std::fs::File::create(out).unwrap();
    let e = f.try_clone().unwrap();
    c.stdout(f).stderr(e).stdin(Stdio::null()).process_group(0);
    c.env("PYTHONUNBUFFERED", "1");
    Group(c.spawn().unwrap_or_else(|e| panic!("{c:?}: {e}")))
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_default()
}

fn wait_for(what: &str, secs: u64, mut ok: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !ok() {
        assert!(
            t0.elapsed() < Duration::from_secs(secs),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn the_f_prime_gds_commands_and_monitors_the_flight_software() {
    let venv = repo().join(".venv/bin");
    if !venv.join("fprime-gds").exists() {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "fprime-gds missing from .venv under CI: scripts/setup.sh installs it"
        );
        eprintln!("skipped: no fprime-gds in .venv (run scripts/setup.sh)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("gds-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("logs")).unwrap();
    let flight = env!("CARGO_BIN_EXE_flight");
    // The dictionary, from the binary's command line.
    let out = Command::new(flight)
        .args(["dictionary", "--format", "fprime"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let dict = dir.join("D.json");
    std::fs::write(&dict, &out.stdout).unwrap();
    let d: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let opcode = |name: &str| {
        d["commands"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == name)
            .unwrap()["opcode"]
            .as_u64()
            .unwrap()
    };
    let port = free_port().to_string();
    let zin = format!("ipc://{}/zmq-in", dir.display());
    let zout = format!("ipc://{}/zmq-out", dir.display());
    let dict_s = dict.to_str().unwrap();
    let gds_common = |c: &mut Command| {
        c.current_dir(&dir)
            .args(["--dictionary", dict_s, "--zmq-transport", &zin, &zout]);
    };

    let mut c = Command::new(venv.join("fprime-gds"));
    c.args([
        "-n",
        "-g",
        "none",
        "--framing-selection",
        "fprime",
        "--ip-address",
        "127.0.0.1",
    ]);
    c.args(["--ip-port", &port, "-l", "logs", "--log-directly"]);
    gds_common(&mut c);
    let _gds = spawn(c, &dir.join("gds.out"));
    // The flight connects (and retries until the GDS listens).
    let mut c = Command::new(flight);
    let sc = repo().join("sim/scenarios/patch.toml");
    c.current_dir(&dir).arg("--sim").arg(&sc);
    c.args([
        "--realtime",
        "--seconds",
        "300",
        "--gds",
        &format!("127.0.0.1:{port}"),
    ]);
    let _fsw = spawn(c, &dir.join("flight.out"));
    wait_for("the flight to connect to the GDS", 60, || {
        read(&dir.join("logs/comm.py.log")).contains("tcp_handler: Server connected")
    });

    // The listeners print a sample of what they decode; their logs hold all of it.
    let listen = |what: &str| {
        let mut c = Command::new(venv.join("fprime-cli"));
        let logs = dir.join(format!("cli-{what}"));
        c.arg(what).arg("-l").arg(&logs).arg("--log-directly");
        gds_common(&mut c);
        spawn(c, &dir.join(format!("{what}.txt")))
    };
    let _events = listen("events");
    let _channels = listen("channels");
    let channels = dir.join("cli-channels/channel.log");
    let events = dir.join("cli-events/event.log");
    wait_for("channels decoded by fprime-cli channels", 60, || {
        read(&channels).contains(",arm.TIP_POSE,")
            && read(&dir.join("channels.txt")).contains("arm.")
    });

    // Commands without and with arguments.
    let send = |args: &[&str]| {
        let mut c = Command::new(venv.join("fprime-cli"));
        c.arg("command-send").args(args);
        gds_common(&mut c);
        let o = c.output().unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    send(&["cmd_disp.NOOP"]);
    send(&["ctrl.SET_FORCE", "--arguments", "12.5"]);
    let (noop, set_force) = (opcode("cmd_disp.NOOP"), opcode("ctrl.SET_FORCE"));
    wait_for(
        "both commands completed, as fprime-cli events shows",
        30,
        || {
            let e = read(&events);
            e.contains(&format!("opcode {noop} completed"))
                && e.contains(&format!("opcode {set_force} completed"))
                && e.lines()
                    .any(|l| l.contains(",ctrl.FORCE_SET,") && l.contains("12.5"))
        },
    );
    let e = read(&events);
    assert!(e.contains("cmd_disp.OpCodeDispatched"), "{e}");
    assert!(!e.contains("cmd_disp.OpCodeError"), "{e}");
    // The start-up sequence sets the force too (5 N, at about 0.6 s): the one the test sent
    // is the FORCE_SET with its argument.
    assert!(
        e.lines()
            .any(|l| l.contains(",ctrl.FORCE_SET,") && l.contains("desired force 12.5 N")),
        "the argument went up and came back down: {e}"
    );
    wait_for("fp_deframer.COMMANDS counting the commands", 30, || {
        read(&channels)
            .lines()
            .any(|l| l.contains(",fp_deframer.COMMANDS,") && l.trim_end().ends_with(",2"))
    });
    let ch = read(&channels);
    let pose = ch.lines().find(|l| l.contains(",arm.TIP_POSE,")).unwrap();
    for member in ["'p'", "'q'", "'x'", "'w'"] {
        assert!(
            pose.contains(member),
            "a structured channel, decoded by member: {pose}"
        );
    }
    assert!(
        ch.lines().any(|l| l.contains(",arm.Q,") && l.contains('[')),
        "an array channel"
    );

    // The test API: a pytest with the fprime_test_api fixture.
    std::fs::write(
        dir.join("test_flight_gds.py"),
        r#"
import time

def test_noop_and_telemetry(fprime_test_api):
    # The fixture's ZMQ sockets connect as the test starts, and a message sent before the
    # connection is up is dropped (ZMQ's slow joiner): wait until telemetry comes in, then a
    # moment more for the outgoing socket, before the first command.
    assert fprime_test_api.await_telemetry("fp_framer.FRAMES", start=0, timeout=10) is not None
    time.sleep(1.0)
    fprime_test_api.send_and_assert_command("cmd_disp.NOOP", commander="cmd_disp", max_delay=2.0)
    # Three commands came through the GDS so far: two by fprime-cli, this one. (The count
    # can go down before the completion event does, so search from the test's start.)
    assert fprime_test_api.await_telemetry("fp_deframer.COMMANDS", 3, start=0, timeout=5) is not None
    # A channel updated at every packing, awaited from now.
    assert fprime_test_api.await_telemetry("fp_framer.FRAMES", timeout=5) is not None

def test_a_command_with_an_argument(fprime_test_api):
    fprime_test_api.send_and_assert_command("ctrl.SET_FORCE", [10.0], commander="cmd_disp")
    fprime_test_api.assert_event("ctrl.FORCE_SET", timeout=5)
"#,
    )
    .unwrap();
    let mut c = Command::new(venv.join("python"));
    c.args([
        "-m",
        "pytest",
        "-q",
        "-p",
        "no:cacheprovider",
        "test_flight_gds.py",
        "--logs",
        "pytest-logs",
    ]);
    gds_common(&mut c);
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "pytest with fprime_test_api: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );

    // The GDS logged no error and no traceback.
    let mut logs = read(&dir.join("gds.out"));
    for f in std::fs::read_dir(dir.join("logs")).unwrap().flatten() {
        if f.path().extension().is_some_and(|x| x == "log") {
            logs.push_str(&read(&f.path()));
        }
    }
    assert!(
        !logs.contains("ERROR") && !logs.contains("Traceback"),
        "{logs}"
    );
    assert!(!logs.contains("Checksum validation failed"), "{logs}");
    drop((_events, _channels, _fsw, _gds));
    let _ = std::fs::remove_dir_all(&dir);
}
