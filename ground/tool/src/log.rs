//! LCM event logs of the link (the standard format `lcm-logger` writes and the reference
//! `lcm-logplayer` reads; `lcm::eventlog`): recorded from the bus (`ground log record`:
//! every frame on the uplink and downlink channels, as it passed), or by a session
//! ([`crate::session::Session::record`]); played back onto a bus (`ground log play`,
//! at the recorded pace times a speed); exported as CSV (`ground log export-csv`): the
//! downlink frames authenticated with the link key and decoded with the dictionary into
//! `telemetry.csv` (one column per channel, structured channels flattened as the flight's
//! `--telemetry-csv` does, one row per on-board time at which values came, each column
//! holding its latest value), `events.csv` and `commands.csv` (what the ground sent, and
//! the responses).

use crate::dict::Dictionary;
use crate::session::{SeqSource, Session};
use crate::transport::{DOWNLINK, UPLINK, regex_escape};
use kernel::packet::{Body, Packet};
use lcm::eventlog::{LogReader, LogWriter, Speed};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Records every message on the link's channels of bus `url` into `path` for `seconds`
/// (or until the process ends); returns how many.
pub fn record(url: &str, path: &Path, seconds: f64) -> Result<u64, String> {
    let mut bus = lcm::Lcm::new(url).map_err(|e| format!("{url}: {e}"))?;
    for ch in [UPLINK, DOWNLINK] {
        bus.subscribe(&regex_escape(ch))
            .map_err(|e| e.to_string())?;
    }
    let f = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut w = LogWriter::new(std::io::BufWriter::new(f));
    let t0 = Instant::now();
    let mut n = 0u64;
    let mut err = None;
    while t0.elapsed().as_secs_f64() < seconds && err.is_none() {
        let _ = bus.recv_with(Some(Duration::from_millis(100)), |m| {
            let t = crate::keyfile::unix_us() as i64;
            match w.write_event(t, m.channel, m.data) {
                Ok(()) => n += 1,
                Err(e) => err = Some(e.to_string()),
            }
        });
        if n % 64 == 0 {
            let _ = w.flush();
        }
    }
    w.flush().map_err(|e| e.to_string())?;
    match err {
        Some(e) => Err(format!("{}: {e}", path.display())),
        None => Ok(n),
    }
}

fn open(path: &Path) -> Result<LogReader<std::io::BufReader<std::fs::File>>, String> {
    let f = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(LogReader::new(std::io::BufReader::new(f)))
}

fn corrupt(path: &Path, e: &lcm::eventlog::LogError) -> String {
    format!("{}: not a valid LCM event log, {e}", path.display())
}

/// Publishes every event of the log at `path` onto bus `url` at the recorded pace times
/// `speed` (`None`: as fast as possible); returns how many.
pub fn play(path: &Path, url: &str, speed: Option<f64>) -> Result<u64, String> {
    let mut r = open(path)?;
    let bus = lcm::Lcm::new(url).map_err(|e| format!("{url}: {e}"))?;
    let mut p = bus.publisher().map_err(|e| e.to_string())?;
    let speed = speed.map_or(Speed::Max, Speed::Scaled);
    lcm::eventlog::replay(&mut r, speed, &mut p).map_err(|e| match e {
        lcm::eventlog::ReplayError::Log(l) => corrupt(path, &l),
        other => format!("{}: {other}", path.display()),
    })
}

/// What an export wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Export {
    /// The files written.
    pub files: Vec<PathBuf>,
    /// Telemetry rows.
    pub rows: usize,
    /// Events.
    pub events: usize,
    /// Downlink frames refused (wrong key, corrupt).
    pub rejected: u64,
    /// Log events read.
    pub log_events: u64,
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Exports the log at `path` as CSV into `dir` (see the module's documentation), opening
/// the frames with `key` and naming with `dict`.
pub fn export_csv(
    path: &Path,
    dir: &Path,
    key: &link::LinkKey,
    dict: &Dictionary,
) -> Result<Export, String> {
    let mut r = open(path)?;
    let mut s = Session::new(key.clone(), dict.clone(), SeqSource::Counter(0));
    // The ground's own uplink, opened as the flight would (without its replay window).
    let mut up_cmds = Vec::new();
    // Column layout: every dictionary channel flattened, in slot order.
    let mut columns = Vec::new();
    let mut offset: BTreeMap<u32, usize> = BTreeMap::new();
    for id in &dict.channel_order {
        if let Some(c) = dict.channels.get(id) {
            offset.insert(*id, columns.len());
            columns.extend(c.columns.iter().cloned());
        }
    }
    let mut current = vec![f64::NAN; columns.len()];
    let mut rows: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    let mut n = 0u64;
    loop {
        let ev = match r.next_event() {
            Ok(Some(ev)) => ev,
            Ok(None) => break,
            Err(e) => return Err(corrupt(path, &e)),
        };
        n += 1;
        let t = u64::try_from(ev.utime).unwrap_or(0);
        if ev.channel == DOWNLINK {
            let Some(p) = s.receive(&ev.data, t) else {
                continue;
            };
            if let Body::Telemetry(tp) = &p.body {
                // Values in time order: rows keyed by on-board time (µs).
                let mut entries: Vec<_> = tp.entries.iter().collect();
                entries.sort_by_key(|e| e.time.as_micros());
                for en in entries {
                    if let Some(&o) = offset.get(&en.id) {
                        for k in 0.. {
                            let Some(v) = en.value.get(k) else { break };
                            if let Some(c) = current.get_mut(o + k) {
                                *c = v.as_f64();
                            }
                        }
                    }
                    rows.insert(en.time.as_micros(), current.clone());
                }
            }
        } else if ev.channel == UPLINK {
            if let Ok((_, payload)) =
                link::frame::open(key, link::Direction::Up, &ev.data, t, u64::MAX / 4)
            {
                if let Ok(Packet {
                    body: Body::Command(c),
                    ..
                }) = Packet::decode(payload)
                {
                    up_cmds.push((t, c.seq, c.opcode));
                }
            }
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let write = |name: &str, text: &str| -> Result<PathBuf, String> {
        let p = dir.join(name);
        let mut f = std::fs::File::create(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        f.write_all(text.as_bytes())
            .map_err(|e| format!("{}: {e}", p.display()))?;
        Ok(p)
    };
    let mut tlm = format!("t_s,{}\n", columns.join(","));
    for (t, row) in &rows {
        tlm.push_str(&format!("{}", *t as f64 * 1e-6));
        for v in row {
            if v.is_nan() {
                tlm.push(',');
            } else {
                tlm.push_str(&format!(",{v}"));
            }
        }
        tlm.push('\n');
    }
    let mut evs = String::from("t_s,severity,name,text\n");
    for e in &s.events {
        evs.push_str(&format!(
            "{},{},{},{}\n",
            e.time_s,
            e.severity,
            e.name,
            csv_field(&e.text)
        ));
    }
    let mut cmds = String::from("sent_unix_s,command,seq,status,round_trip_s\n");
    // Responses by (seq, opcode), from the decoded downlink.
    for (t, seq, op) in &up_cmds {
        let resp = s.responses.iter().find(|r| r.1 == *seq && r.2 == *op);
        cmds.push_str(&format!(
            "{},{},{seq},{},{}\n",
            *t as f64 * 1e-6,
            dict.command_name(*op),
            resp.map_or("", |r| r.3.name()),
            resp.map_or(String::new(), |r| format!(
                "{}",
                r.0.saturating_sub(*t) as f64 * 1e-6
            ))
        ));
    }
    let files = vec![
        write("telemetry.csv", &tlm)?,
        write("events.csv", &evs)?,
        write("commands.csv", &cmds)?,
    ];
    Ok(Export {
        files,
        rows: rows.len(),
        events: s.events.len(),
        rejected: s.stats.rejected_total(),
        log_events: n,
    })
}
