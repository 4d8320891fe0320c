//! `lcm-tool`: a small command-line tool for debugging an LCM link.
//!
//! - `listen REGEX [--url URL] [--count N] [--timeout-s T]`: one JSON line per message,
//!   `{"channel":..,"bytes":..,"hex_prefix":..,"recv_utime":..}`; exits after N messages
//!   or T seconds.
//! - `publish CHANNEL (--file F | --size N) [--url URL] [--repeat K]`: publishes the file's
//!   bytes, or N bytes of the pattern `i % 251`.
//! - `log-dump FILE`: one JSON line per event,
//!   `{"event":..,"utime":..,"channel":..,"bytes":..,"hex_prefix":..}`; a corrupt log prints
//!   the events before the damage, then an error naming the byte offset, and exits 1.
//!
//! The output format is stable: other checks rely on it.

use std::io::{BufReader, Write};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use lcm::Lcm;
use lcm::eventlog::LogReader;

#[derive(Parser)]
#[command(
    name = "lcm-tool",
    about = "Listen, publish and dump logs on an LCM link"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Print one JSON line per message on channels matching REGEX (whole name).
    Listen {
        /// Channel regular expression (the whole name must match).
        regex: String,
        /// Provider URL (default: $LCM_DEFAULT_URL or udpm://239.255.76.67:7667?ttl=0).
        #[arg(long, default_value = "")]
        url: String,
        /// Exit after this many messages.
        #[arg(long)]
        count: Option<u64>,
        /// Exit after this many seconds.
        #[arg(long = "timeout-s")]
        timeout_s: Option<f64>,
    },
    /// Publish a file's bytes, or N bytes of a fixed pattern, on CHANNEL.
    Publish {
        /// Channel.
        channel: String,
        /// Publish this file's contents.
        #[arg(long, conflicts_with = "size", required_unless_present = "size")]
        file: Option<std::path::PathBuf>,
        /// Publish this many bytes of the pattern i % 251.
        #[arg(long)]
        size: Option<usize>,
        /// Provider URL (default: $LCM_DEFAULT_URL or udpm://239.255.76.67:7667?ttl=0).
        #[arg(long, default_value = "")]
        url: String,
        /// Publish this many times.
        #[arg(long, default_value_t = 1)]
        repeat: u64,
    },
    /// Print one JSON line per event of an LCM log file.
    LogDump {
        /// The log file.
        file: std::path::PathBuf,
    },
}

fn hex_prefix(b: &[u8]) -> String {
    b.iter().take(16).map(|x| format!("{x:02x}")).collect()
}

/// A JSON string literal (keys are written in the documented order, so lines are built
/// by hand; values go through serde_json for escaping).
fn json_str(s: &str) -> String {
    serde_json::Value::from(s).to_string()
}

/// The bytes `publish --size N` sends.
fn pattern(n: usize) -> Vec<u8> {
    (0..n).map(|i| (i % 251) as u8).collect()
}

fn run(cli: Cli) -> Result<(), String> {
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match cli.cmd {
        Cmd::Listen {
            regex,
            url,
            count,
            timeout_s,
        } => {
            let mut lcm = Lcm::new(&url).map_err(|e| e.to_string())?;
            lcm.subscribe(&regex).map_err(|e| e.to_string())?;
            let deadline = match timeout_s {
                Some(t) if t.is_finite() && t >= 0.0 => {
                    Some(Instant::now() + Duration::from_secs_f64(t.min(1e9)))
                }
                Some(t) => return Err(format!("bad --timeout-s {t}")),
                None => None,
            };
            let mut n = 0u64;
            while count.is_none_or(|c| n < c) {
                let left = match deadline {
                    Some(d) => match d.checked_duration_since(Instant::now()) {
                        Some(l) => Some(l),
                        None => break,
                    },
                    None => None,
                };
                let mut line = None;
                lcm.recv_with(left, |m| {
                    line = Some(format!(
                        "{{\"channel\":{},\"bytes\":{},\"hex_prefix\":\"{}\",\"recv_utime\":{}}}",
                        json_str(m.channel),
                        m.data.len(),
                        hex_prefix(m.data),
                        m.recv_utime
                    ));
                })
                .map_err(|e| e.to_string())?;
                if let Some(l) = line {
                    writeln!(out, "{l}").map_err(|e| e.to_string())?;
                    out.flush().map_err(|e| e.to_string())?;
                    n += 1;
                }
            }
            Ok(())
        }
        Cmd::Publish {
            channel,
            file,
            size,
            url,
            repeat,
        } => {
            let data = match (file, size) {
                (Some(f), _) => std::fs::read(&f).map_err(|e| format!("{}: {e}", f.display()))?,
                (None, Some(n)) => pattern(n),
                (None, None) => return Err("give --file or --size".into()),
            };
            let mut lcm = Lcm::new(&url).map_err(|e| e.to_string())?;
            for _ in 0..repeat {
                lcm.publish(&channel, &data).map_err(|e| e.to_string())?;
            }
            Ok(())
        }
        Cmd::LogDump { file } => {
            let f = std::fs::File::open(&file).map_err(|e| format!("{}: {e}", file.display()))?;
            let mut r = LogReader::new(BufReader::new(f));
            loop {
                match r.next_event() {
                    Ok(Some(ev)) => {
                        let l = format!(
                            "{{\"event\":{},\"utime\":{},\"channel\":{},\"bytes\":{},\"hex_prefix\":\"{}\"}}",
                            ev.eventnum,
                            ev.utime,
                            json_str(&ev.channel),
                            ev.data.len(),
                            hex_prefix(&ev.data)
                        );
                        writeln!(out, "{l}").map_err(|e| e.to_string())?;
                    }
                    Ok(None) => return Ok(()),
                    Err(e) => {
                        out.flush().map_err(|e| e.to_string())?;
                        return Err(format!("{}: corrupt log {e}", file.display()));
                    }
                }
            }
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lcm-tool: {e}");
            ExitCode::FAILURE
        }
    }
}
