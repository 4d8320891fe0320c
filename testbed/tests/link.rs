//! The ground link in process, over LCM's memq provider: the flight deployment on the
//! simulated hardware with `--link memq://`, a ground in the test (its own memq bus, the
//! delay line in simulated time between the two). Commands round-trip in the two delays;
//! every attack is refused with its reason counted and reaches no dispatcher; a restart
//! refuses frames accepted before; a key file others can read is refused; loss of signal
//! holds; a motion stream duplicated, reordered and thinned on the way still moves the arm
//! smoothly and holds when it stops.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ground::client::{DownlinkReceiver, encode_command, seal_packet};
use ground::delay::{DelayConfig, DelayLine};
use kernel::packet::{Body, Packet};
use lcm::Lcm;
use link::{LinkKey, Reject};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use testbed::run::{FlightRun, LinkOptions, Options, scenario_dir};

fn key_file(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fsw-link-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("link.key");
    ground::keyfile::keygen(&p).unwrap();
    p
}

fn flight(key: &Path) -> FlightRun {
    let mut o = Options::new(scenario_dir().join("correction_14.toml"));
    o.link = Some(LinkOptions::new("memq://", key));
    FlightRun::new(o).unwrap()
}

/// The ground of the test: its memq bus (downlink in), the flight's publisher (uplink
/// out), a delay line each way, all in simulated time.
struct Ground {
    key: LinkKey,
    seq: u64,
    bus: Lcm,
    up: lcm::Publisher,
    upl: DelayLine,
    downl: DelayLine,
    rx: DownlinkReceiver,
    base: Instant,
    /// Packets received, with the simulated time (s) they arrived.
    got: Vec<(f64, Packet)>,
}

impl Ground {
    fn new(run: &mut FlightRun, key: &Path, up: DelayConfig, down: DelayConfig) -> Self {
        let key = ground::keyfile::load(key).unwrap();
        let mut bus = Lcm::new("memq://").unwrap();
        bus.subscribe("FSW_DOWNLINK").unwrap();
        run.set_downlink_publisher(bus.publisher().unwrap());
        Self {
            seq: run.link_utc_us(),
            up: run.uplink_publisher().unwrap(),
            bus,
            rx: DownlinkReceiver::new(key.clone(), 60.0),
            key,
            upl: DelayLine::new(up),
            downl: DelayLine::new(down),
            base: Instant::now(),
            got: Vec::new(),
        }
    }

    /// A ground on a link without delay.
    fn direct(run: &mut FlightRun, key: &Path) -> Self {
        Self::new(run, key, DelayConfig::delay(0.0), DelayConfig::delay(0.0))
    }

    fn at(&self, run: &FlightRun) -> Instant {
        self.base + Duration::from_secs_f64(run.time_s())
    }

    /// A sealed uplink frame for `body` (next sequence number, the flight clock's time).
    fn frame(&mut self, run: &FlightRun, body: Option<Body>) -> Vec<u8> {
        self.seq += 1;
        match body {
            Some(b) => seal_packet(&self.key, self.seq, run.link_utc_us(), b)
                .unwrap()
                .to_vec(),
            None => {
                let mut f = link::FrameBuf::new();
                link::frame::seal(
                    &self.key,
                    link::Direction::Up,
                    self.seq,
                    run.link_utc_us(),
                    &[],
                    &mut f,
                )
                .unwrap();
                f.to_vec()
            }
        }
    }

    /// Sends raw bytes up through the delay line.
    fn send_raw(&mut self, run: &FlightRun, bytes: &[u8]) {
        let t = self.at(run);
        self.upl.push(t, bytes);
    }

    fn send(&mut self, run: &FlightRun, body: Option<Body>) -> Vec<u8> {
        let f = self.frame(run, body);
        self.send_raw(run, &f);
        f
    }

    /// Steps flight and ground to `t_s` (simulated), calling `each` every millisecond.
    fn run_until(
        &mut self,
        run: &mut FlightRun,
        t_s: f64,
        mut each: impl FnMut(&mut FlightRun, &mut Self),
    ) {
        while run.time_s() < t_s - 1e-9 {
            let now = self.at(run);
            let up = &mut self.up;
            self.upl
                .pop_due(now, &mut |b| up.publish("FSW_UPLINK", b).unwrap());
            run.step();
            let now = self.at(run);
            while let Ok(Some(m)) = self.bus.recv_timeout(Some(Duration::ZERO)) {
                self.downl.push(now, &m.data);
            }
            let (rx, got, t) = (&mut self.rx, &mut self.got, run.time_s());
            let utc = run.link_utc_us();
            self.downl.pop_due(now, &mut |b| {
                if let Ok(Some(p)) = rx.open(b, utc) {
                    got.push((t, p));
                }
            });
            each(run, self);
        }
    }

    fn response(&self, seq: u32) -> Option<(f64, kernel::CmdStatus)> {
        self.got.iter().find_map(|(t, p)| match &p.body {
            Body::Response(r) if r.seq == seq => Some((*t, r.status)),
            _ => None,
        })
    }
}

fn cmd(name: &str, args: &[&str], seq: u32) -> Body {
    let a: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    Body::Command(encode_command(name, &a, seq).unwrap())
}

fn dispatched(run: &FlightRun) -> u64 {
    run.tlm("deframer.COMMANDS")
        .map_or(0, |v| v.as_f64() as u64)
}

#[test]
fn a_command_round_trip_through_the_delay_line_is_the_two_delays() {
    let key = key_file("rtt");
    let mut run = flight(&key);
    let mut g = Ground::new(
        &mut run,
        &key,
        DelayConfig::delay(2.5),
        DelayConfig::delay(2.5),
    );
    g.run_until(&mut run, 1.0, |_, _| {});
    let t0 = run.time_s();
    g.send(&run, Some(cmd("cmd_disp.NOOP", &[], 77)));
    g.run_until(&mut run, 6.5, |_, _| {});
    let (t, status) = g.response(77).expect("no response to the command");
    assert_eq!(status, kernel::CmdStatus::Ok);
    let rtt = t - t0;
    assert!(
        (rtt - 5.0).abs() < 0.020,
        "round trip {rtt} s, not 5.0 s within 20 ms"
    );
    // The response came back authenticated: nothing refused on the ground either.
    assert_eq!(g.rx.rejected, [0; 6]);
}

#[test]
fn every_attack_is_refused_with_its_reason_and_reaches_no_dispatcher() {
    let key = key_file("attacks");
    let mut run = flight(&key);
    let mut g = Ground::direct(&mut run, &key);
    g.run_until(&mut run, 0.5, |_, _| {});
    let good = g.send(&run, Some(cmd("cmd_disp.NOOP", &[], 1)));
    g.run_until(&mut run, 0.6, |_, _| {});
    let base = dispatched(&run);
    assert_eq!(run.topo.uplink.comp.accepted(), 1);
    assert!(base >= 1, "the good command did not reach the dispatcher");

    let mut attacks: Vec<(&str, Vec<u8>, Reject)> = Vec::new();
    attacks.push(("replayed frame", good.clone(), Reject::Replay));
    let wrong = LinkKey::new([0xA5; 32]);
    let f = seal_packet(
        &wrong,
        g.seq + 10,
        run.link_utc_us(),
        cmd("ctrl.STOP", &[], 2),
    )
    .unwrap();
    attacks.push(("wrong key", f.to_vec(), Reject::UnknownKey));
    let mut flipped = g.frame(&run, Some(cmd("ctrl.STOP", &[], 3)));
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x10;
    attacks.push(("flipped byte", flipped, Reject::BadMac));
    let full = g.frame(&run, Some(cmd("ctrl.STOP", &[], 4)));
    attacks.push((
        "truncated frame",
        full[..full.len() - 5].to_vec(),
        Reject::Malformed,
    ));
    let noise: Vec<u8> = (0..97u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    attacks.push(("random bytes", noise, Reject::Malformed));
    g.seq += 1;
    let fut = seal_packet(
        &g.key,
        g.seq,
        run.link_utc_us() + 3_600_000_000,
        cmd("ctrl.STOP", &[], 5),
    )
    .unwrap();
    attacks.push(("frame from the future", fut.to_vec(), Reject::Future));
    g.seq += 1;
    let past = seal_packet(
        &g.key,
        g.seq,
        run.link_utc_us() - 3_600_000_000,
        cmd("ctrl.STOP", &[], 6),
    )
    .unwrap();
    attacks.push(("frame from the far past", past.to_vec(), Reject::Stale));

    for (what, bytes, reason) in attacks {
        let before = run.topo.uplink.comp.rejected(reason);
        g.send_raw(&run, &bytes);
        let t = run.time_s() + 0.02;
        g.run_until(&mut run, t, |_, _| {});
        assert_eq!(
            run.topo.uplink.comp.rejected(reason),
            before + 1,
            "{what}: not refused as {reason:?}"
        );
        assert_eq!(dispatched(&run), base, "{what} reached the dispatcher");
    }
    assert_eq!(run.topo.uplink.comp.accepted(), 1);
    // Counted in telemetry and reported by the WARNING_HI event.
    assert_eq!(
        run.tlm("uplink.REJ_MALFORMED").map(|v| v.as_f64()),
        Some(2.0)
    );
    assert_eq!(run.tlm("uplink.REJ_REPLAY").map(|v| v.as_f64()), Some(1.0));
    let faults = run.faults();
    assert!(
        faults
            .iter()
            .any(|(n, c)| n == "uplink.FRAME_REJECTED" && *c >= 7),
        "{faults:?}"
    );
    // The controller never stopped: no attack's ctrl.STOP ran.
    assert_ne!(run.tlm("ctrl.MODE").map(|v| v.as_f64()), Some(1.0));
}

#[test]
fn a_restart_refuses_the_frames_accepted_before() {
    let key = key_file("restart");
    let mut run = flight(&key);
    let mut g = Ground::direct(&mut run, &key);
    g.run_until(&mut run, 0.2, |_, _| {});
    let f = g.send(&run, Some(cmd("cmd_disp.NOOP", &[], 1)));
    g.run_until(&mut run, 0.3, |_, _| {});
    assert_eq!(run.topo.uplink.comp.accepted(), 1);
    drop(run);
    // The same captured frame against the restarted flight software.
    let mut run = flight(&key);
    let mut g2 = Ground::direct(&mut run, &key);
    g2.send_raw(&run, &f);
    g2.run_until(&mut run, 0.1, |_, _| {});
    assert_eq!(run.topo.uplink.comp.rejected(Reject::Replay), 1);
    assert_eq!(run.topo.uplink.comp.accepted(), 0);
    // A new frame from the ground (time-derived sequence numbers go forward) is accepted.
    g2.seq = g.seq.max(g2.seq);
    g2.send(&run, None);
    g2.run_until(&mut run, 0.2, |_, _| {});
    assert_eq!(run.topo.uplink.comp.accepted(), 1);
}

#[test]
fn a_key_file_others_can_read_is_refused_by_both_sides() {
    use std::os::unix::fs::PermissionsExt;
    let key = key_file("mode");
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o644)).unwrap();
    let mut o = Options::new(scenario_dir().join("correction_14.toml"));
    o.link = Some(LinkOptions::new("memq://", &key));
    let e = FlightRun::new(o)
        .err()
        .expect("flight accepted a readable key file");
    assert!(e.contains("accessible to others"), "{e}");
    assert!(ground::keyfile::load(&key).is_err());
    // keygen writes mode 0600.
    let k2 = key_file("mode2");
    let mode = std::fs::metadata(&k2).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    assert_eq!(std::fs::read(&k2).unwrap().len(), 32);
}

#[test]
fn loss_of_signal_holds_with_an_event_and_the_link_comes_back() {
    let key = key_file("los");
    let mut run = flight(&key);
    let mut g = Ground::new(
        &mut run,
        &key,
        DelayConfig::delay(0.1),
        DelayConfig::delay(0.1),
    );
    g.run_until(&mut run, 2.0, |_, _| {});
    let mode_before = run.tlm("ctrl.MODE").map(|v| v.as_f64());
    assert_ne!(
        mode_before,
        Some(1.0),
        "already holding before the link came up"
    );
    g.send(&run, None);
    g.run_until(&mut run, 3.0, |_, _| {});
    assert_eq!(run.tlm("uplink.LINK_UP").map(|v| v.as_f64()), Some(1.0));
    // Nothing more from the ground: after the 10 s timeout, hold.
    g.run_until(&mut run, 13.5, |_, _| {});
    assert_eq!(run.tlm("uplink.LINK_UP").map(|v| v.as_f64()), Some(0.0));
    assert_eq!(
        run.tlm("ctrl.MODE").map(|v| v.as_f64()),
        Some(1.0),
        "not holding after loss of signal"
    );
    assert!(
        run.faults()
            .iter()
            .any(|(n, _)| n == "uplink.LOSS_OF_SIGNAL")
    );
    // The downlink told the ground (the event went down).
    assert!(g.got.iter().any(|(_, p)| matches!(&p.body, Body::Event(e) if ground::client::packet_json(p)["name"] == "uplink.LOSS_OF_SIGNAL" && e.severity == kernel::Severity::WarningHi)));
    g.send(&run, None);
    g.run_until(&mut run, 14.0, |_, _| {});
    assert_eq!(run.tlm("uplink.LINK_UP").map(|v| v.as_f64()), Some(1.0));
}

#[test]
fn a_motion_stream_duplicated_reordered_and_thinned_moves_smoothly_and_holds_when_it_stops() {
    let key = key_file("stream");
    let mut run = flight(&key);
    let up = DelayConfig {
        delay_s: 0.5,
        jitter_s: 0.05,
        loss: 0.1,
        dup: 0.2,
        reorder: 0.2,
        seed: 7,
    };
    let mut g = Ground::new(&mut run, &key, up, DelayConfig::delay(0.5));
    // Wait for the start-up sequence to bring the tool into contact and start the cut.
    g.run_until(&mut run, 4.0, |_, _| {});
    let start = 5.0;
    let stop = 9.0;
    let seg_us = 20_000u64;
    let mut next = (start * 1e6) as u64;
    let mut tip: Vec<(f64, [f64; 3])> = Vec::new();
    g.run_until(&mut run, 13.0, |run, g| {
        // Segments sent 1 s ahead of their time (more than delay + jitter + hold-back).
        let now_us = (run.time_s() * 1e6) as u64;
        while next < ((stop * 1e6) as u64).min(now_us + 1_000_000) {
            let s = teleop::Segment {
                t_start_us: next,
                duration_us: seg_us,
                vx: 0.01,
                vy: 0.0,
                yaw_rate: 0.0,
                last: false,
            };
            let d = teleop::encode_segment(topology::flight::MOTION_DATA_PORT, &s).unwrap();
            g.send(run, Some(Body::Data(d)));
            next += seg_us;
        }
        if now_us % 10_000 == 0 {
            if let Some(p) = run.tlm_as::<kernel::Pose>("arm.TIP_POSE") {
                tip.push((run.time_s(), [p.p.x, p.p.y, p.p.z]));
            }
        }
    });
    assert!(
        g.upl.stats.lost > 0 && g.upl.stats.duplicated > 0 && g.upl.stats.reordered > 0,
        "{:?}",
        g.upl.stats
    );
    let dist = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    // Bounded speed, no jump: no 10 ms step beyond 0.03 m/s.
    let mut max_v: f64 = 0.0;
    for w in tip.windows(2) {
        max_v = max_v.max(dist(w[1].1, w[0].1) / (w[1].0 - w[0].0));
    }
    assert!(max_v < 0.03, "tip moved at {max_v} m/s");
    let at = |t: f64| tip.iter().find(|(s, _)| *s >= t).unwrap().1;
    let moved = dist(at(stop), at(start));
    assert!(moved > 0.6 * 0.01 * (stop - start), "moved only {moved} m");
    // The stream stopped: the player times out and holds, the tip stands still.
    assert_eq!(run.tlm("teleop.PLAYING").map(|v| v.as_f64()), Some(0.0));
    assert!(
        dist(at(12.9), at(11.5)) < 1e-3,
        "still moving after the stream stopped"
    );
    // Nothing refused: duplicates and reordered segments within the window are accepted once.
    let rej: u32 = Reject::ALL
        .iter()
        .map(|r| run.topo.uplink.comp.rejected(*r))
        .sum();
    assert_eq!(
        rej as u64, g.upl.stats.duplicated,
        "only the duplicates are refused (as replays)"
    );
}

#[test]
fn the_embedded_operator_over_a_keyed_link_is_accepted_and_moves_the_arm() {
    let key = key_file("embedded");
    let mut o = Options::new(scenario_dir().join("correction_14.toml"));
    let mut l = LinkOptions::new("memq://", &key);
    l.embedded_operator = true;
    o.link = Some(l);
    let mut run = FlightRun::new(o).unwrap();
    run.run_until(8.0);
    let rej: u32 = Reject::ALL
        .iter()
        .map(|r| run.topo.uplink.comp.rejected(*r))
        .sum();
    assert_eq!(rej, 0);
    assert!(run.tlm("deframer.DATA_PRODUCTS").unwrap().as_f64() > 100.0);
    assert!(run.tlm("ctrl.CUT_DISTANCE").unwrap().as_f64() > 0.01);
}

#[test]
fn arbitrary_bytes_and_mutated_frames_on_the_uplink_never_reach_the_dispatcher() {
    let key = key_file("fuzz");
    let mut run = flight(&key);
    let mut g = Ground::direct(&mut run, &key);
    g.run_until(&mut run, 0.3, |_, _| {});
    let base = dispatched(&run);
    let valid = g.frame(&run, Some(cmd("ctrl.STOP", &[], 9)));
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut rnd = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let n = 3000;
    for i in 0..n {
        let bytes: Vec<u8> = if i % 2 == 0 {
            let len = (rnd() % 700) as usize;
            (0..len).map(|_| rnd() as u8).collect()
        } else {
            // A valid frame with one to four bytes changed, or cut short.
            let mut f = valid.clone();
            for _ in 0..1 + rnd() % 4 {
                let at = (rnd() as usize) % f.len();
                f[at] ^= 1 + (rnd() % 255) as u8;
            }
            if rnd() % 4 == 0 {
                f.truncate((rnd() as usize) % f.len());
            }
            f
        };
        g.send_raw(&run, &bytes);
        // No more than the flight takes per cycle (MAX_RX_PER_TICK): nothing lost on the way.
        if i % 10 == 0 {
            let t = run.time_s() + 0.001;
            g.run_until(&mut run, t, |_, _| {});
        }
    }
    let t = run.time_s() + 0.05;
    g.run_until(&mut run, t, |_, _| {});
    let rej: u32 = Reject::ALL
        .iter()
        .map(|r| run.topo.uplink.comp.rejected(*r))
        .sum();
    assert_eq!(rej, n, "every one refused");
    assert_eq!(run.topo.uplink.comp.accepted(), 0);
    assert_eq!(dispatched(&run), base);
}
