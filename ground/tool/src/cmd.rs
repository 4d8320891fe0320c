//! `ground cmd NAME [ARG ...] [--at T]`: one command, validated against the dictionary
//! before anything is sent, with when it will reach the robot (sent plus the one-way
//! delay, measured from the downlink's time tags or configured), then its response and
//! round trip. `--at T` makes it a timed command, at on-board time T: a one-step sequence
//! `A<T> NAME ARGS` uplinked to the on-board sequencer (which runs it at T whatever the
//! link does then); when the sequencer is busy, the ground holds the command until T
//! minus the one-way delay and says so.

use crate::seq::{FileStep, Outcome};
use crate::session::{SendError, SentCommand, Session, Wire, exit_code};
use kernel::CmdStatus;
use kernel::svc::sequencer::{Step, When};
use serde_json::{Value as Json, json};
use std::time::Duration;

/// How a timed command was carried out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Timing {
    /// Sent now, executed on arrival.
    Now,
    /// Held by the on-board sequencer until its time.
    OnBoard,
    /// Held on the ground until its time minus the one-way delay.
    HeldOnGround,
}

/// What happened to one command.
#[derive(Clone, Debug, PartialEq)]
pub struct CmdReport {
    /// The command's name.
    pub name: String,
    /// When it went up (Unix µs).
    pub sent_us: u64,
    /// The one-way delay assumed when it went (s).
    pub delay_s: f64,
    /// When it was expected to execute, on-board time (s), if the flight clock was known.
    pub expected_on_board_s: Option<f64>,
    /// How it was timed.
    pub timing: Timing,
    /// Its response status (`None`: none came in time).
    pub status: Option<CmdStatus>,
    /// Its round trip (s): from sending to the response.
    pub round_trip_s: Option<f64>,
    /// When it executed on board (s), when known (timed commands: the sequencer's event).
    pub executed_on_board_s: Option<f64>,
}

impl CmdReport {
    /// The tool's exit code ([`exit_code`]).
    pub fn exit_code(&self) -> i32 {
        exit_code(self.status)
    }

    /// The report as one JSON object.
    pub fn json(&self) -> Json {
        json!({
            "command": self.name,
            "status": self.status.map_or("NO_RESPONSE", CmdStatus::name),
            "round_trip_s": self.round_trip_s,
            "sent_unix_s": self.sent_us as f64 * 1e-6,
            "one_way_delay_s": self.delay_s,
            "expected_on_board_s": self.expected_on_board_s,
            "executed_on_board_s": self.executed_on_board_s,
            "timing": match self.timing {
                Timing::Now => "now",
                Timing::OnBoard => "on_board_sequencer",
                Timing::HeldOnGround => "held_on_ground",
            },
        })
    }
}

fn report(s: &Session, sent: &SentCommand, got: Option<SentCommand>, timing: Timing) -> CmdReport {
    let r = got.as_ref().and_then(|c| c.response);
    CmdReport {
        name: sent.name.clone(),
        sent_us: sent.sent_us,
        delay_s: sent.expected_on_board_us.saturating_sub(sent.sent_us) as f64 * 1e-6,
        expected_on_board_s: s
            .on_board_us(sent.expected_on_board_us)
            .map(|t| t as f64 * 1e-6),
        timing,
        status: r.map(|x| x.0),
        round_trip_s: got.and_then(|c| c.round_trip_s()),
        executed_on_board_s: None,
    }
}

/// Sends `name` with `args` now (or at on-board time `at_s`), waits for its response at
/// most `timeout_s` (on the wire's clock); `progress` is told what happens.
pub fn command(
    s: &mut Session,
    wire: &mut dyn Wire,
    name: &str,
    args: &[String],
    at_s: Option<f64>,
    timeout_s: f64,
    progress: &mut dyn FnMut(&str),
) -> Result<CmdReport, SendError> {
    // Refused before anything is sent.
    let cmd = s.dict.encode(name, args, 0).map_err(SendError::Invalid)?;
    if s.configured_delay_us.is_none() || at_s.is_some() {
        // The delay and the flight clock come from the downlink's time tags.
        if !s.await_link(wire, timeout_s.min(5.0)) {
            progress("no downlink yet: the one-way delay and the flight clock are unknown");
        }
    }
    if let Some(at) = at_s {
        return timed(s, wire, name, args, cmd, at, timeout_s, progress);
    }
    let sent = s.send_command(wire, name, args)?;
    announce(s, &sent, progress);
    let got = s.await_response(wire, &sent, timeout_s);
    Ok(report(s, &sent, got, Timing::Now))
}

fn announce(s: &Session, sent: &SentCommand, progress: &mut dyn FnMut(&str)) {
    let delay = sent.expected_on_board_us.saturating_sub(sent.sent_us) as f64 * 1e-6;
    match s.on_board_us(sent.expected_on_board_us) {
        Some(t) => progress(&format!(
            "{}: sent; reaches the robot in {delay:.3} s, at on-board time {:.3} s",
            sent.name,
            t as f64 * 1e-6
        )),
        None => progress(&format!("{}: sent; one-way delay unknown", sent.name)),
    }
}

#[allow(clippy::too_many_arguments)]
fn timed(
    s: &mut Session,
    wire: &mut dyn Wire,
    name: &str,
    args: &[String],
    cmd: kernel::packet::CommandPacket,
    at_s: f64,
    timeout_s: f64,
    progress: &mut dyn FnMut(&str),
) -> Result<CmdReport, SendError> {
    let at_us = (at_s.max(0.0) * 1e6).round() as u64;
    let now = wire.now_us();
    let delay = s.one_way_delay_us().unwrap_or(0);
    if let Some(ob) = s.on_board_us(now + delay) {
        if ob > at_us {
            progress(&format!(
                "{name}: on-board time {at_s:.3} s is past by the time it arrives ({:.3} s): it runs on arrival",
                ob as f64 * 1e-6
            ));
        }
    }
    // The sequencer takes it when idle (its state on `seq.STATE`, 0 idle).
    let idle = s
        .value("seq.STATE")
        .is_none_or(|(_, v)| v.first() == Some(&0.0));
    if idle {
        progress(&format!(
            "{name}: timed for on-board time {at_s:.3} s, held by the on-board sequencer"
        ));
        let step = FileStep {
            line: 1,
            name: name.to_string(),
            step: Step {
                when: When::Absolute(at_us),
                cmd,
                line: 1,
            },
        };
        let t0 = wire.now_us();
        let first = s.events.len();
        let out = crate::seq::run(s, wire, &[step], progress);
        let executed = s.events[first..]
            .iter()
            .find(|e| e.name == "seq.COMMAND_SENT")
            .map(|e| e.time_s);
        let status = match &out {
            Outcome::Completed => Some(CmdStatus::Ok),
            Outcome::Failed { status, .. } => Some(*status),
            Outcome::Refused(why) if why.contains("BUSY") => None,
            Outcome::Refused(_) => Some(CmdStatus::ExecutionError),
            Outcome::TimedOut { .. } | Outcome::NoProgress(_) => None,
        };
        if !matches!(&out, Outcome::Refused(w) if w.contains("BUSY")) {
            return Ok(CmdReport {
                name: name.to_string(),
                sent_us: t0,
                delay_s: delay as f64 * 1e-6,
                expected_on_board_s: Some(at_s),
                timing: Timing::OnBoard,
                status,
                round_trip_s: Some(wire.now_us().saturating_sub(t0) as f64 * 1e-6),
                executed_on_board_s: executed,
            });
        }
        progress("the on-board sequencer is busy: holding the command on the ground");
    }
    // Held on the ground until T minus the one-way delay.
    let Some(send_at) = s.ground_us(at_us).map(|t| t.saturating_sub(delay)) else {
        return Err(SendError::Link(
            "the flight clock is unknown (no downlink): cannot time the command".into(),
        ));
    };
    progress(&format!(
        "{name}: held on the ground until {:.3} s from now (on-board time {at_s:.3} s minus the {:.3} s delay)",
        send_at.saturating_sub(wire.now_us()) as f64 * 1e-6,
        delay as f64 * 1e-6
    ));
    while wire.now_us() < send_at {
        let left = send_at.saturating_sub(wire.now_us());
        s.pump(wire, Duration::from_micros(left.min(10_000)));
    }
    let sent = s.send_command(wire, name, args)?;
    announce(s, &sent, progress);
    let got = s.await_response(wire, &sent, timeout_s);
    Ok(report(s, &sent, got, Timing::HeldOnGround))
}
