//! The ground tool of the link.
//!
//! ```text
//! ground [--link URL] [--key FILE] [--dictionary FILE] [--uplink CH] [--downlink CH]
//!        [--delay S] [--force] SUBCOMMAND
//!   demo [--seconds S] [--delay S] [--realtime] [--out DIR] [--quiet] [--mirror URL]
//!   cmd NAME [ARG ...] [--at T] [--timeout S]
//!   seq FILE [--check]
//!   teleop --script FILE [--timeout S]
//!   monitor [--plain] [--seconds S]
//!   plot LOG --out DIR
//!   log record FILE [--seconds S] | log play FILE [--speed X] | log export-csv FILE --out DIR
//!   heartbeat [--period S] [--seconds S]
//!   dictionary                      # the dictionary in use: source, hash, counts
//!   keygen FILE
//!   relay --ground URL --flight URL [--up-delay S] [--down-delay S] [--jitter S]
//!         [--loss P] [--dup P] [--reorder P] [--seed N]
//! ```
//!
//! Defaults: `--link` LCM's default URL (`LCM_DEFAULT_URL` or udpm), `--key link.key`,
//! the dictionary of the flight software the tool was built with (a warning when the
//! flight's downlinked hash differs: `cmd`, `seq`, `teleop` and `demo` then refuse with
//! exit code 9, unless `--force`). `--delay S` sets the one-way delay instead of measuring
//! it from the downlink's time tags.
//!
//! `cmd` prints progress on stderr and one JSON line on stdout; it exits 0 only for an OK
//! response: 2 refused before sending (unknown name, bad argument; nothing is sent),
//! 3 INVALID_OPCODE, 4 VALIDATION_ERROR, 5 FORMAT_ERROR, 6 EXECUTION_ERROR, 7 BUSY, 8 no
//! response in time. `seq` exits 0 when the sequence completed, 1 when a step failed
//! (named), 2 when the file does not check, 6 when the flight refused it, 8 without
//! progress. `monitor --plain` prints one JSON line per downlinked response, event and
//! telemetry value (and a `link` line each second with the age of the last frame,
//! `"up": false` after 5 s of silence). Any other error: a message and exit 1.

use ground::client::{DownlinkReceiver, packet_json};
use ground::delay::{DelayConfig, DelayLine};
use ground::dict::Dictionary;
use ground::keyfile::{self, TxSeq, unix_us};
use ground::session::{LcmWire, SeqSource, Session};
use ground::transport::{DOWNLINK, LcmEnd, UPLINK};
use kernel::packet::Body;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn usage() -> ! {
    eprintln!(
        "usage: ground [--link URL] [--key FILE] [--dictionary FILE] [--uplink CH] [--downlink CH] [--delay S] [--force] SUBCOMMAND\n\
         \x20 demo [--seconds S] [--delay S] [--realtime] [--out DIR] [--quiet] [--mirror URL]\n\
         \x20 cmd NAME [ARG ...] [--at T] [--timeout S]\n\
         \x20 seq FILE [--check]\n\
         \x20 teleop --script FILE [--timeout S]\n\
         \x20 monitor [--plain] [--seconds S]\n\
         \x20 plot LOG --out DIR\n\
         \x20 log record FILE [--seconds S] | log play FILE [--speed X] | log export-csv FILE --out DIR\n\
         \x20 heartbeat [--period S] [--seconds S]\n\
         \x20 dictionary\n\
         \x20 keygen FILE\n\
         \x20 relay --ground URL --flight URL [--up-delay S] [--down-delay S] [--jitter S] [--loss P] [--dup P] [--reorder P] [--seed N]"
    );
    std::process::exit(2)
}

/// What every subcommand on the link shares.
struct Globals {
    link: Option<String>,
    key: Option<PathBuf>,
    dictionary: Option<PathBuf>,
    up: String,
    down: String,
    delay_s: Option<f64>,
    force: bool,
}

/// Exit code when the flight software's dictionary differs from the one in use.
const EXIT_DICTIONARY: i32 = 9;

impl Globals {
    fn url(&self) -> String {
        self.link.clone().unwrap_or_else(lcm::url::Url::default_url)
    }
    fn key_path(&self) -> PathBuf {
        self.key
            .clone()
            .unwrap_or_else(|| PathBuf::from("link.key"))
    }
    fn dict(&self) -> Dictionary {
        match &self.dictionary {
            Some(p) => Dictionary::load(p).unwrap_or_else(|e| fail(e)),
            None => Dictionary::builtin(),
        }
    }
    /// A session and its wire on the link.
    fn session(&self) -> (Session, LcmWire) {
        let kp = self.key_path();
        let k = keyfile::load(&kp).unwrap_or_else(|e| fail(e));
        let wire =
            LcmWire::new(&self.url(), Some(&self.up), Some(&self.down)).unwrap_or_else(|e| fail(e));
        let mut s = Session::new(k, self.dict(), SeqSource::Persisted(TxSeq::open(&kp)));
        s.print_warnings = true;
        s.configured_delay_us = self.delay_s.map(|d| (d.max(0.0) * 1e6).round() as u64);
        (s, wire)
    }

    /// A session whose dictionary was checked against the flight's downlinked hash
    /// (waiting up to 3 s for it): a mismatch refuses (exit 9) unless `--force`.
    fn checked_session(&self) -> (Session, LcmWire) {
        let (mut s, mut wire) = self.session();
        if s.await_hash(&mut wire, 3.0).is_none() {
            eprintln!(
                "ground: warning: the flight software's dictionary hash did not come down within 3 s: not checked"
            );
        }
        if let Err(e) = s.check_dictionary() {
            if !self.force {
                eprintln!("ground: {e}");
                std::process::exit(EXIT_DICTIONARY)
            }
        }
        (s, wire)
    }
}

fn refuse(e: impl std::fmt::Display) -> ! {
    eprintln!("ground: {e}");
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
    let mut g = Globals {
        link: None,
        key: None,
        dictionary: None,
        up: UPLINK.to_string(),
        down: DOWNLINK.to_string(),
        delay_s: None,
        force: false,
    };
    let mut i = 0;
    while i < args.len() {
        let v = || args.get(i + 1).cloned().unwrap_or_else(|| usage());
        match args[i].as_str() {
            "--link" => g.link = Some(v()),
            "--key" => g.key = Some(PathBuf::from(v())),
            "--dictionary" => g.dictionary = Some(PathBuf::from(v())),
            "--uplink" => g.up = v(),
            "--downlink" => g.down = v(),
            "--delay" => g.delay_s = Some(num(args.get(i + 1), "--delay")),
            "--force" => {
                g.force = true;
                i += 1;
                continue;
            }
            "-h" | "--help" => usage(),
            _ => break,
        }
        i += 2;
    }
    let rest = args.get(i..).unwrap_or_default();
    let sub = rest.get(1..).unwrap_or_default();
    match rest.first().map(String::as_str) {
        Some("keygen") => {
            let Some(p) = rest.get(1) else { usage() };
            match keyfile::keygen(p.as_ref()) {
                Ok(k) => println!("{}", json!({"key": p, "key_id": k.id()})),
                Err(e) => fail(e),
            }
        }
        Some("relay") => relay(sub),
        Some("demo") => demo(sub, &g),
        Some("cmd") => cmd(sub, &g),
        Some("seq") => seq(sub, &g),
        Some("teleop") => teleop(sub, &g),
        Some("log") => log(sub, &g),
        Some("dictionary") => {
            let d = g.dict();
            println!(
                "{}",
                json!({"source": d.source, "hash": format!("{:08x}", d.hash), "commands": d.commands.len(), "events": d.events.len(), "channels": d.channels.len()})
            );
        }
        Some("plot") => {
            let k = keyfile::load(&g.key_path()).ok();
            if let Err(e) = ground::plot::run(sub, k.as_ref()) {
                fail(e)
            }
        }
        Some(c @ ("monitor" | "heartbeat")) => {
            let kp = g.key_path();
            let k = keyfile::load(&kp).unwrap_or_else(|e| fail(e));
            let mut end = LcmEnd::new(&g.url(), &g.down, &g.up).unwrap_or_else(|e| fail(e));
            let mut rx = DownlinkReceiver::new(k.clone(), 60.0);
            if c == "monitor" && !sub.iter().any(|a| a == "--plain") {
                let seconds = match sub.iter().position(|a| a == "--seconds") {
                    Some(i) => num(sub.get(i + 1), "--seconds"),
                    None => f64::INFINITY,
                };
                drop((end, rx, k));
                let (mut s, wire) = g.session();
                // Warnings go to the monitor's events, not over the screen.
                s.print_warnings = false;
                let mut link = ground::monitor::SessionLink::new(s, wire);
                let mut state = ground::state::GroundState::new();
                if let Err(e) = ground::monitor::run(&mut link, &mut state, seconds) {
                    fail(e)
                }
                return;
            }
            if c == "heartbeat" {
                heartbeat(sub, &k, &kp, &mut end)
            } else {
                monitor(sub, &mut end, &mut rx)
            }
        }
        _ => usage(),
    }
}

/// `--name VALUE` options and the positional arguments of a subcommand.
fn split_opts(
    args: &[String],
    with_value: &[&str],
    flags: &[&str],
) -> (Vec<(String, String)>, Vec<String>) {
    let mut opts = Vec::new();
    let mut pos = Vec::new();
    let mut i = 0;
    while i < args.len() {
        let a = &args[i];
        if with_value.contains(&a.as_str()) {
            let Some(v) = args.get(i + 1) else {
                refuse(format!("{a} needs a value"))
            };
            opts.push((a.clone(), v.clone()));
            i += 2;
        } else if flags.contains(&a.as_str()) {
            opts.push((a.clone(), String::new()));
            i += 1;
        } else {
            pos.push(a.clone());
            i += 1;
        }
    }
    (opts, pos)
}

fn opt<'a>(opts: &'a [(String, String)], name: &str) -> Option<&'a String> {
    opts.iter().rev().find(|(n, _)| n == name).map(|(_, v)| v)
}

fn opt_num(opts: &[(String, String)], name: &str) -> Option<f64> {
    opt(opts, name).map(|v| {
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .unwrap_or_else(|| refuse(format!("{name} needs a number, not {v:?}")))
    })
}

fn demo(args: &[String], g: &Globals) {
    let (opts, pos) = split_opts(
        args,
        &["--seconds", "--delay", "--out", "--mirror"],
        &["--realtime", "--quiet"],
    );
    if !pos.is_empty() {
        usage()
    }
    let mut o = ground::demo::DemoOptions::new();
    o.seconds = opt_num(&opts, "--seconds");
    o.delay_s = opt_num(&opts, "--delay").or(g.delay_s).unwrap_or(o.delay_s);
    o.realtime = opt(&opts, "--realtime").is_some();
    o.verbose = opt(&opts, "--quiet").is_none();
    // Real time on a terminal: the live monitor; otherwise (tests, CI) the progress bar.
    o.live = o.realtime && {
        use std::io::IsTerminal;
        std::io::stdin().is_terminal() && std::io::stdout().is_terminal()
    };
    if let Some(d) = opt(&opts, "--out") {
        o.out = PathBuf::from(d);
    }
    o.dictionary = g.dictionary.as_ref().map(|_| g.dict());
    o.mirror = opt(&opts, "--mirror").cloned();
    o.force = g.force;
    match ground::demo::run(&o) {
        Ok(s) => {
            println!("{}", s.text());
            println!("{}", s.json());
        }
        Err(ground::demo::DemoError::Dictionary(e)) => {
            eprintln!("ground: {e}");
            std::process::exit(EXIT_DICTIONARY)
        }
        Err(e) => fail(e),
    }
}

fn cmd(args: &[String], g: &Globals) {
    let (opts, pos) = split_opts(args, &["--at", "--timeout"], &[]);
    let Some((name, cargs)) = pos.split_first() else {
        usage()
    };
    let dict = g.dict();
    // Refused before anything is opened or sent.
    if let Err(e) = dict.encode(name, cargs, 0) {
        refuse(e)
    }
    let timeout = opt_num(&opts, "--timeout").unwrap_or(30.0);
    let at = opt_num(&opts, "--at");
    let (mut s, mut wire) = g.checked_session();
    match ground::cmd::command(&mut s, &mut wire, name, cargs, at, timeout, &mut |m| {
        eprintln!("ground: {m}")
    }) {
        Ok(r) => {
            println!("{}", r.json());
            std::process::exit(r.exit_code())
        }
        Err(ground::session::SendError::Invalid(e)) => refuse(e),
        Err(e) => fail(e),
    }
}

fn seq(args: &[String], g: &Globals) {
    let (opts, pos) = split_opts(args, &[], &["--check"]);
    let [file] = pos.as_slice() else { usage() };
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| refuse(format!("{file}: {e}")));
    let dict = g.dict();
    let steps = ground::seq::check(&text, &dict).unwrap_or_else(|e| refuse(format!("{file}: {e}")));
    if opt(&opts, "--check").is_some() {
        println!(
            "{}",
            json!({"sequence": file, "steps": steps.len(), "ok": true})
        );
        return;
    }
    let (mut s, mut wire) = g.checked_session();
    if !s.await_link(&mut wire, 10.0) {
        fail("no downlink from the flight software within 10 s");
    }
    let out = ground::seq::run(&mut s, &mut wire, &steps, &mut |m| eprintln!("ground: {m}"));
    let failing = match &out {
        ground::seq::Outcome::Failed {
            index, line, name, ..
        }
        | ground::seq::Outcome::TimedOut { index, line, name } => {
            json!({"index": index, "line": line, "command": name})
        }
        _ => json!(null),
    };
    println!(
        "{}",
        json!({"sequence": file, "steps": steps.len(), "outcome": out.to_string(), "failing_step": failing})
    );
    if out.exit_code() != 0 {
        eprintln!("ground: {file}: {out}");
    }
    std::process::exit(out.exit_code())
}

fn teleop(args: &[String], g: &Globals) {
    let (opts, pos) = split_opts(args, &["--script", "--timeout"], &[]);
    if !pos.is_empty() {
        usage()
    }
    let Some(file) = opt(&opts, "--script") else {
        refuse("teleop needs --script FILE (keyboard jogging is in the monitor)")
    };
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| refuse(format!("{file}: {e}")));
    let script =
        ground::teleop::parse_script(&text).unwrap_or_else(|e| refuse(format!("{file}: {e}")));
    let timeout = opt_num(&opts, "--timeout").unwrap_or(10.0);
    let (mut s, mut wire) = g.checked_session();
    let mut model = ground::teleop::TeleopModel::new();
    match ground::teleop::run_script(&mut s, &mut wire, &script, &mut model, timeout, &mut |m| {
        eprintln!("ground: {m}")
    }) {
        Ok(r) => println!("{}", r.json()),
        Err(e) => fail(e),
    }
}

fn log(args: &[String], g: &Globals) {
    let (opts, pos) = split_opts(args, &["--seconds", "--speed", "--out"], &[]);
    let (Some(verb), Some(file)) = (pos.first(), pos.get(1)) else {
        usage()
    };
    let path = Path::new(file);
    match verb.as_str() {
        "record" => {
            let secs = opt_num(&opts, "--seconds").unwrap_or(f64::INFINITY);
            match ground::log::record(&g.url(), path, secs) {
                Ok(n) => println!("{}", json!({"log": file, "events": n})),
                Err(e) => fail(e),
            }
        }
        "play" => match ground::log::play(path, &g.url(), opt_num(&opts, "--speed")) {
            Ok(n) => println!("{}", json!({"log": file, "events": n})),
            Err(e) => fail(e),
        },
        "export-csv" => {
            let Some(out) = opt(&opts, "--out") else {
                refuse("export-csv needs --out DIR")
            };
            let k = keyfile::load(&g.key_path()).unwrap_or_else(|e| fail(e));
            match ground::log::export_csv(path, Path::new(out), &k, &g.dict()) {
                Ok(x) => println!(
                    "{}",
                    json!({"log": file, "files": x.files, "rows": x.rows, "events": x.events, "rejected": x.rejected, "log_events": x.log_events})
                ),
                Err(e) => fail(e),
            }
        }
        _ => usage(),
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
