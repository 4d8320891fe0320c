//! Command sequences from the ground: a sequence file (the on-board sequencer's format,
//! `kernel::svc::sequencer`: one `R<s>`/`A<s>` time tag, command name and arguments a
//! line, `#` comments) checked line by line against the tool's dictionary, uplinked step
//! by step to the on-board sequencer (data products on
//! [`topology::flight::SEQUENCE_DATA_PORT`], each a `kernel::svc::sequencer::UploadStep`),
//! started with `seq.RUN`, and followed through its events (`seq.LOADED`,
//! `seq.COMMAND_SENT`, each step's response, `seq.COMPLETED`, or `seq.FAILED` /
//! `seq.TIMEOUT` / `seq.LOAD_REFUSED`) to completion or the failing step.

use crate::dict::Dictionary;
use crate::session::{Session, Wire};
use kernel::CmdStatus;
use kernel::packet::CommandPacket;
use kernel::svc::sequencer::{MAX_STEPS, Step, UPLOAD_ARGS, UploadStep, When};
use std::time::Duration;

/// One step of a sequence file.
#[derive(Clone, Debug, PartialEq)]
pub struct FileStep {
    /// Its line in the file (1-based).
    pub line: u32,
    /// The command's name.
    pub name: String,
    /// The step as the sequencer holds it.
    pub step: Step,
}

/// Parses and checks a sequence text against `dict`: every error names its line.
pub fn check(text: &str, dict: &Dictionary) -> Result<Vec<FileStep>, String> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = u32::try_from(i + 1).unwrap_or(u32::MAX);
        let body = raw.split('#').next().unwrap_or("").trim();
        if body.is_empty() {
            continue;
        }
        let mut tok = body.split_whitespace();
        let tag = tok.next().unwrap_or("");
        let bad_time = || {
            format!(
                "line {line}: time tag {tag:?} is not R<seconds> or A<seconds> (e.g. R0, R1.5, A12)"
            )
        };
        let (kind, secs) = tag.split_at_checked(1).ok_or_else(bad_time)?;
        let s: f64 = secs.parse().map_err(|_| bad_time())?;
        if !(s.is_finite() && s >= 0.0) {
            return Err(bad_time());
        }
        let us = (s * 1e6).round() as u64;
        let when = match kind {
            "R" | "r" => When::Relative(us),
            "A" | "a" => When::Absolute(us),
            _ => return Err(bad_time()),
        };
        let Some(name) = tok.next() else {
            return Err(format!("line {line}: a time tag without a command"));
        };
        let args: Vec<String> = tok.map(String::from).collect();
        let cmd: CommandPacket = dict
            .encode(name, &args, 0)
            .map_err(|e| format!("line {line}: {e}"))?;
        if cmd.args.len() > UPLOAD_ARGS {
            return Err(format!(
                "line {line}: {name}: arguments too long to uplink ({} bytes, at most {UPLOAD_ARGS})",
                cmd.args.len()
            ));
        }
        out.push(FileStep {
            line,
            name: name.to_string(),
            step: Step { when, cmd, line },
        });
    }
    if out.is_empty() {
        return Err("the sequence has no commands".into());
    }
    if out.len() > MAX_STEPS {
        return Err(format!(
            "the sequence has {} commands; the on-board sequencer holds at most {MAX_STEPS}",
            out.len()
        ));
    }
    Ok(out)
}

/// How a sequence ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Every step completed.
    Completed,
    /// A step failed (its index, file line, name and status).
    Failed {
        /// Its index (from 0).
        index: usize,
        /// Its line in the file.
        line: u32,
        /// The command's name.
        name: String,
        /// Its response status.
        status: CmdStatus,
    },
    /// A step got no response on board in time (the sequencer's timeout).
    TimedOut {
        /// Its index.
        index: usize,
        /// Its line in the file.
        line: u32,
        /// The command's name.
        name: String,
    },
    /// The flight refused the upload or the run (why).
    Refused(String),
    /// Nothing more came down in time (the ground gave up).
    NoProgress(String),
}

impl Outcome {
    /// The tool's exit code: 0 completed, 1 a step failed or timed out, 6 refused,
    /// 8 no progress.
    pub fn exit_code(&self) -> i32 {
        match self {
            Self::Completed => 0,
            Self::Failed { .. } | Self::TimedOut { .. } => 1,
            Self::Refused(_) => 6,
            Self::NoProgress(_) => 8,
        }
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Completed => f.write_str("sequence completed"),
            Self::Failed {
                index,
                line,
                name,
                status,
            } => write!(
                f,
                "sequence stopped at step {} (line {line}: {name}): {}",
                index + 1,
                status.name()
            ),
            Self::TimedOut { index, line, name } => write!(
                f,
                "sequence stopped at step {} (line {line}: {name}): no response on board in time",
                index + 1
            ),
            Self::Refused(why) => write!(f, "sequence refused: {why}"),
            Self::NoProgress(why) => write!(f, "sequence: {why}"),
        }
    }
}

/// The status with code `code` (unknown codes read as EXECUTION_ERROR).
pub fn status_of(code: usize) -> CmdStatus {
    match code {
        0 => CmdStatus::Ok,
        1 => CmdStatus::InvalidOpcode,
        2 => CmdStatus::ValidationError,
        3 => CmdStatus::FormatError,
        5 => CmdStatus::Busy,
        _ => CmdStatus::ExecutionError,
    }
}

fn arg(e: &crate::session::EventRec, k: usize) -> usize {
    e.args.get(k).map_or(0, |v| v.as_f64() as usize)
}

/// Uplinks `steps` to the on-board sequencer, runs them and follows them to the end;
/// `progress` is told each line of progress (for the terminal).
pub fn run(
    s: &mut Session,
    wire: &mut dyn Wire,
    steps: &[FileStep],
    progress: &mut dyn FnMut(&str),
) -> Outcome {
    let first_event = s.events.len();
    let total = steps.len();
    for (i, fs) in steps.iter().enumerate() {
        let Some(d) = UploadStep::from_step(&fs.step, i, total)
            .and_then(|u| u.encode(topology::flight::SEQUENCE_DATA_PORT))
        else {
            return Outcome::Refused(format!(
                "line {}: step does not fit a data product",
                fs.line
            ));
        };
        if let Err(e) = s.send_data(wire, d) {
            return Outcome::NoProgress(e);
        }
    }
    let delay = s.one_way_delay_s();
    progress(&format!(
        "uplinked {total} steps; on board in {delay:.3} s (one-way delay)"
    ));
    let run = match s.send_command(wire, "seq.RUN", &[]) {
        Ok(r) => r,
        Err(e) => return Outcome::Refused(e.to_string()),
    };
    let patience = |s: &Session, extra_us: u64| {
        let rtt = 2.0 * s.one_way_delay_s();
        (rtt + 15.0) + extra_us as f64 * 1e-6
    };
    let mut deadline_s = patience(s, 0);
    let mut last_progress = wire.now_us();
    let mut seen = first_event;
    let mut responses_seen = 0usize;
    let step_at = |i: usize| steps.get(i);
    loop {
        s.pump(wire, Duration::from_millis(10));
        let now = wire.now_us();
        while seen < s.events.len() {
            let e = s.events[seen].clone();
            seen += 1;
            last_progress = now;
            match e.name.as_str() {
                "seq.LOADED" => progress(&format!("on board at {:.3} s: {}", e.time_s, e.text)),
                "seq.STARTED" => progress(&format!("on board at {:.3} s: {}", e.time_s, e.text)),
                "seq.COMMAND_SENT" => {
                    let i = arg(&e, 0);
                    if let Some(fs) = step_at(i) {
                        progress(&format!(
                            "on board at {:.3} s: step {} (line {}: {}) sent",
                            e.time_s,
                            i + 1,
                            fs.line,
                            fs.name
                        ));
                        let wait = match step_at(i + 1).map(|n| n.step.when) {
                            Some(When::Relative(us)) => us,
                            _ => 0,
                        };
                        deadline_s = patience(s, wait) + 5.0;
                    }
                }
                "seq.COMPLETED" => {
                    progress(&format!("on board at {:.3} s: {}", e.time_s, e.text));
                    return Outcome::Completed;
                }
                "seq.FAILED" => {
                    let i = arg(&e, 0);
                    let code = arg(&e, 2);
                    let status = status_of(code);
                    let (line, name) =
                        step_at(i).map_or((0, String::new()), |f| (f.line, f.name.clone()));
                    return Outcome::Failed {
                        index: i,
                        line,
                        name,
                        status,
                    };
                }
                "seq.TIMEOUT" => {
                    let i = arg(&e, 0);
                    let (line, name) =
                        step_at(i).map_or((0, String::new()), |f| (f.line, f.name.clone()));
                    return Outcome::TimedOut {
                        index: i,
                        line,
                        name,
                    };
                }
                "seq.LOAD_REFUSED" => {
                    let busy = if arg(&e, 1) == 1 { "BUSY: " } else { "" };
                    return Outcome::Refused(format!(
                        "{busy}{} (on board at {:.3} s)",
                        e.text, e.time_s
                    ));
                }
                "seq.NOT_LOADED" | "seq.CANCELLED" => {
                    return Outcome::Refused(e.text.clone());
                }
                _ => {}
            }
        }
        // Our RUN's response (the steps' responses carry the sequencer's numbers,
        // `SEQ_BASE` and up: the events above report them).
        if let Some(r) = s
            .history
            .iter()
            .find(|c| c.seq == run.seq && c.opcode == run.opcode)
            .and_then(|c| c.response)
        {
            if responses_seen == 0 {
                responses_seen = 1;
                last_progress = now;
                progress(&format!(
                    "seq.RUN: {} (round trip {:.3} s)",
                    r.0.name(),
                    r.1.saturating_sub(run.sent_us) as f64 * 1e-6
                ));
                if r.0 != CmdStatus::Ok {
                    // The events that say why come with it; give them a moment.
                    for _ in 0..50 {
                        s.pump(wire, Duration::from_millis(10));
                    }
                    let why = s.events[seen..]
                        .iter()
                        .find(|e| e.name.starts_with("seq."))
                        .map_or(String::new(), |e| format!(": {}", e.text));
                    return Outcome::Refused(format!("seq.RUN answered {}{why}", r.0.name()));
                }
            }
        }
        if now.saturating_sub(last_progress) as f64 * 1e-6 > deadline_s {
            return Outcome::NoProgress(format!(
                "nothing from the on-board sequencer for {deadline_s:.1} s"
            ));
        }
    }
}
