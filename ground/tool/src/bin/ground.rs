//! The ground tool of the link.
//!
//! ```text
//! ground keygen FILE
//! ground --link URL --key FILE [--uplink CH] [--downlink CH] cmd NAME [ARG ...] [--timeout S]
//! ground --link URL --key FILE [--uplink CH] [--downlink CH] monitor [--plain] [--seconds S]
//! ground [--key FILE] plot LOG --out DIR [--downlink CH]
//! ground --link URL --key FILE [--uplink CH] [--downlink CH] heartbeat [--period S] [--seconds S]
//! ground relay --ground URL --flight URL [--up-delay S] [--down-delay S] [--jitter S]
//!        [--loss P] [--dup P] [--reorder P] [--seed N]
//! ```
//!
//! `cmd` exits 0 only for an OK response; `monitor --plain` prints one JSON line per
//! downlinked response, event and telemetry value (and a `link` line each second with the
//! age of the last frame, `"up": false` after 5 s of silence).

use ground::client::{DownlinkReceiver, encode_command, packet_json, seal_packet};
use ground::delay::{DelayConfig, DelayLine};
use ground::keyfile::{self, TxSeq, unix_us};
use ground::transport::{DOWNLINK, LcmEnd, UPLINK};
use kernel::packet::Body;
use serde_json::json;
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn usage() -> ! {
    eprintln!(
        "usage: ground keygen FILE\n       ground --link URL --key FILE cmd NAME [ARG ...]\n       ground --link URL --key FILE monitor [--plain] [--seconds S]\n       ground [--key FILE] plot LOG --out DIR\n       ground --link URL --key FILE heartbeat [--period S] [--seconds S]\n       ground relay --ground URL --flight URL [--up-delay S] [--down-delay S] [--jitter S] [--loss P] [--dup P] [--reorder P] [--seed N]"
    );
    std::process::exit(2)
}

fn fail(e: impl std::fmt::Display) -> ! {
    eprintln!("ground: {e}");
    std::process::exit(1)
}

fn num<T: std::str::FromStr>(v: Option<&String>, name: &str) -> T {
    match v.map(|s| s.parse::<T>()) {
        Some(Ok(x)) => x,
        _ => fail(format!("{name} needs a valid value")),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut link = None;
    let mut key = None;
    let (mut up, mut down) = (UPLINK.to_string(), DOWNLINK.to_string());
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--link" => link = args.get(i + 1).cloned(),
            "--key" => key = args.get(i + 1).map(PathBuf::from),
            "--uplink" => up = args.get(i + 1).cloned().unwrap_or_else(|| usage()),
            "--downlink" => down = args.get(i + 1).cloned().unwrap_or_else(|| usage()),
            _ => break,
        }
        i += 2;
    }
    let rest = args.get(i..).unwrap_or_default();
    match rest.first().map(String::as_str) {
        Some("keygen") => {
            let Some(p) = rest.get(1) else { usage() };
            match keyfile::keygen(p.as_ref()) {
                Ok(k) => println!("{}", json!({"key": p, "key_id": k.id()})),
                Err(e) => fail(e),
            }
        }
        Some("relay") => relay(rest.get(1..).unwrap_or_default()),
        Some("plot") => {
            let k = key.map(|kp| keyfile::load(&kp).unwrap_or_else(|e| fail(e)));
            if let Err(e) = ground::plot::run(rest.get(1..).unwrap_or_default(), k.as_ref()) {
                fail(e)
            }
        }
        Some(c @ ("cmd" | "monitor" | "heartbeat")) => {
            let (Some(url), Some(kp)) = (link, key) else {
                fail("cmd and monitor need --link URL and --key FILE")
            };
            let k = keyfile::load(&kp).unwrap_or_else(|e| fail(e));
            let mut end = LcmEnd::new(&url, &down, &up).unwrap_or_else(|e| fail(e));
            let mut rx = DownlinkReceiver::new(k.clone(), 60.0);
            if c == "monitor" && !rest.iter().any(|a| a == "--plain") {
                let seconds = match rest.iter().position(|a| a == "--seconds") {
                    Some(i) => num(rest.get(i + 1), "--seconds"),
                    None => f64::INFINITY,
                };
                let mut link = ground::monitor::LcmLink::new(end, rx, k, &kp);
                let mut state = ground::state::GroundState::new();
                if let Err(e) = ground::monitor::run(&mut link, &mut state, seconds) {
                    fail(e)
                }
                return;
            }
            if c == "cmd" {
                cmd(
                    rest.get(1..).unwrap_or_default(),
                    &k,
                    &kp,
                    &mut end,
                    &mut rx,
                )
            } else if c == "heartbeat" {
                heartbeat(rest.get(1..).unwrap_or_default(), &k, &kp, &mut end)
            } else {
                monitor(rest.get(1..).unwrap_or_default(), &mut end, &mut rx)
            }
        }
        _ => usage(),
    }
}

fn cmd(
    args: &[String],
    key: &link::LinkKey,
    kp: &std::path::Path,
    end: &mut LcmEnd,
    rx: &mut DownlinkReceiver,
) {
    let Some(name) = args.first() else { usage() };
    let mut timeout = 30.0;
    let mut cargs = Vec::new();
    let mut i = 1;
    while i < args.len() {
        if args[i] == "--timeout" {
            timeout = num(args.get(i + 1), "--timeout");
            i += 2;
        } else {
            cargs.push(args[i].clone());
            i += 1;
        }
    }
    let mut seq = TxSeq::open(kp);
    let n = seq.take().unwrap_or_else(|e| fail(e));
    let cseq = (n & 0x7FFF_FFFF) as u32;
    let c = encode_command(name, &cargs, cseq).unwrap_or_else(|e| fail(e));
    let op = c.opcode;
    let frame = seal_packet(key, n, unix_us(), Body::Command(c)).unwrap_or_else(|e| fail(e));
    let t0 = Instant::now();
    end.send(&frame);
    let deadline = t0 + Duration::from_secs_f64(timeout);
    let mut result = None;
    while result.is_none() && Instant::now() < deadline {
        end.recv(Duration::from_millis(5), 64, &mut |b| {
            if let Ok(Some(p)) = rx.open(b, unix_us()) {
                if let Body::Response(r) = p.body {
                    if r.seq == cseq && r.opcode == op {
                        result = Some(r);
                    }
                }
            }
        });
    }
    match result {
        Some(r) => {
            let rtt = t0.elapsed().as_secs_f64();
            println!(
                "{}",
                json!({"command": name, "status": r.status.name(), "seq": r.seq, "round_trip_s": rtt})
            );
            std::process::exit(if r.status == kernel::CmdStatus::Ok {
                0
            } else {
                1
            })
        }
        None => fail(format!("{name}: no response within {timeout} s")),
    }
}

/// Sends an empty authenticated uplink frame every period: keeps the flight's link up
/// (no loss of signal) while nothing else goes up.
fn heartbeat(args: &[String], key: &link::LinkKey, kp: &std::path::Path, end: &mut LcmEnd) {
    let (mut period, mut seconds) = (1.0f64, f64::INFINITY);
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--period" => period = num(args.get(i + 1), "--period"),
            "--seconds" => seconds = num(args.get(i + 1), "--seconds"),
            _ => usage(),
        }
        i += 2;
    }
    let mut seq = TxSeq::open(kp);
    let t0 = Instant::now();
    let mut f = link::FrameBuf::new();
    while t0.elapsed().as_secs_f64() < seconds {
        let n = seq.take().unwrap_or_else(|e| fail(e));
        if link::frame::seal(key, link::Direction::Up, n, unix_us(), &[], &mut f).is_some() {
            end.send(&f);
        }
        std::thread::sleep(Duration::from_secs_f64(period.max(0.01)));
    }
}

fn monitor(args: &[String], end: &mut LcmEnd, rx: &mut DownlinkReceiver) {
    let mut plain = false;
    let mut seconds = f64::INFINITY;
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--plain" => plain = true,
            "--seconds" => {
                seconds = num(args.get(i + 1), "--seconds");
                i += 1;
            }
            _ => usage(),
        }
        i += 1;
    }
    if !plain {
        fail("monitor: the terminal UI is started from main");
    }
    let t0 = Instant::now();
    let mut next_status = t0 + Duration::from_secs(1);
    let mut last_rej = [0u64; 6];
    // A closed stdout (`monitor --plain | head`) ends the monitor quietly.
    let out = std::cell::Cell::new(true);
    let emit = |v: serde_json::Value| {
        use std::io::Write;
        if out.get() && writeln!(std::io::stdout().lock(), "{v}").is_err() {
            out.set(false);
        }
    };
    while t0.elapsed().as_secs_f64() < seconds && out.get() {
        end.recv(Duration::from_millis(20), 256, &mut |b| match rx.open(b, unix_us()) {
            Ok(Some(p)) => match &p.body {
                Body::Telemetry(_) => {
                    let j = packet_json(&p);
                    for e in j["entries"].as_array().into_iter().flatten() {
                        emit(json!({"type": "telemetry", "name": e["name"], "time_s": e["time_s"], "value": e["value"]}));
                    }
                }
                _ => emit(packet_json(&p)),
            },
            Ok(None) => {}
            Err(_) => {}
        });
        if Instant::now() >= next_status {
            next_status += Duration::from_secs(1);
            let age = rx
                .last_us
                .map(|t| unix_us().saturating_sub(t) as f64 * 1e-6);
            let up = age.is_some_and(|a| a < 5.0);
            let rej: serde_json::Map<String, serde_json::Value> = link::Reject::ALL
                .iter()
                .map(|r| (r.name().to_string(), json!(rx.rejected[r.index()])))
                .collect();
            if !up || rx.rejected != last_rej {
                emit(
                    json!({"type": "link", "up": up, "last_frame_age_s": age, "accepted": rx.accepted, "rejected": rej}),
                );
            }
            last_rej = rx.rejected;
        }
    }
}

fn relay(args: &[String]) {
    let (mut g, mut f) = (None, None);
    let mut upc = DelayConfig::delay(2.5);
    let mut downc = DelayConfig::delay(2.5);
    let mut i = 0;
    while i < args.len() {
        let v = args.get(i + 1);
        match args[i].as_str() {
            "--ground" => g = v.cloned(),
            "--flight" => f = v.cloned(),
            "--up-delay" => upc.delay_s = num(v, "--up-delay"),
            "--down-delay" => downc.delay_s = num(v, "--down-delay"),
            "--jitter" => {
                (upc.jitter_s, downc.jitter_s) = {
                    let j = num(v, "--jitter");
                    (j, j)
                }
            }
            "--loss" => {
                (upc.loss, downc.loss) = {
                    let j = num(v, "--loss");
                    (j, j)
                }
            }
            "--dup" => {
                (upc.dup, downc.dup) = {
                    let j = num(v, "--dup");
                    (j, j)
                }
            }
            "--reorder" => {
                (upc.reorder, downc.reorder) = {
                    let j = num(v, "--reorder");
                    (j, j)
                }
            }
            "--seed" => {
                let s: u64 = num(v, "--seed");
                upc.seed = s;
                downc.seed = s.wrapping_add(1);
            }
            _ => usage(),
        }
        i += 2;
    }
    let (Some(g), Some(f)) = (g, f) else { usage() };
    let mut gend = LcmEnd::new(&g, UPLINK, DOWNLINK).unwrap_or_else(|e| fail(e));
    let mut fend = LcmEnd::new(&f, DOWNLINK, UPLINK).unwrap_or_else(|e| fail(e));
    let mut upl = DelayLine::new(upc);
    let mut downl = DelayLine::new(downc);
    eprintln!(
        "ground relay: {g} <-> {f}, up {} s, down {} s",
        upc.delay_s, downc.delay_s
    );
    loop {
        gend.recv(Duration::from_micros(200), 256, &mut |b| {
            upl.push(Instant::now(), b)
        });
        fend.recv(Duration::from_micros(200), 256, &mut |b| {
            downl.push(Instant::now(), b)
        });
        let now = Instant::now();
        upl.pop_due(now, &mut |b| fend.send(b));
        downl.pop_due(now, &mut |b| gend.send(b));
    }
}
