//! The ground's view of the flight dictionary and packets: commands encoded by name
//! (`ctrl.STOP`, `reg.VEL_MAX_DEG_S_PRM_SET 0.1`), downlink frames authenticated (MAC,
//! freshness, anti-replay window) and their packets decoded by name into JSON.

use kernel::packet::{Body, CommandPacket, Packet};
use kernel::topology::InstanceDef;
use link::frame::{self, Direction};
use link::{LinkKey, Reject, ReplayWindow};
use serde_json::{Value as Json, json};
use wam::ports::{FtCounts, JointCmd, JointFeedback};

/// Hardware that is never run: the ground only needs the deployment's dictionary.
#[derive(Debug)]
pub struct NoHardware;

impl wam::ArmHardware for NoHardware {
    fn cycle(&mut self, _cmd: &JointCmd) -> Result<(), wam::hw::Refusal> {
        Err(wam::hw::Refusal::NonFinite)
    }
    fn feedback(&self) -> JointFeedback {
        JointFeedback {
            q: Default::default(),
            qd: Default::default(),
            seq: 0,
        }
    }
    fn ft_counts(&self) -> FtCounts {
        FtCounts {
            counts: [0.0; 6],
            saturated: [false; 6],
            seq: 0,
        }
    }
}

/// The flight deployment's instances (the dictionary).
pub fn instances() -> &'static [InstanceDef] {
    topology::flight::Flight::<NoHardware>::INSTANCES
}

/// A command by name and arguments, encoded (sequence number `seq`).
pub fn encode_command(name: &str, args: &[String], seq: u32) -> Result<CommandPacket, String> {
    let line = format!("R0 {name} {}\n", args.join(" "));
    let s = kernel::svc::sequencer::parse(&line, instances()).map_err(|e| describe(name, &e))?;
    let mut cmd = s.first().ok_or("no command")?.cmd.clone();
    check_ranges(name, args, cmd.opcode)?;
    cmd.seq = seq;
    Ok(cmd)
}

/// Refuses, before anything is sent, an argument outside the range the dictionary
/// declares for it, naming the argument and its range (the flight side would answer
/// VALIDATION_ERROR a round trip later).
fn check_ranges(name: &str, args: &[String], opcode: u32) -> Result<(), String> {
    let Some(def) = instances().iter().find_map(|i| {
        i.commands
            .iter()
            .find(|c| opcode.checked_sub(i.base) == Some(c.local))
    }) else {
        return Ok(());
    };
    for (a, text) in def.args.iter().zip(args) {
        let (Some((lo, hi)), Ok(v)) = (a.range, text.parse::<f64>()) else {
            continue;
        };
        let (lo, hi) = (lo.as_f64(), hi.as_f64());
        if !(lo..=hi).contains(&v) {
            let unit = if a.unit.is_empty() {
                String::new()
            } else {
                format!(" {}", a.unit)
            };
            return Err(format!(
                "{name}: argument {} = {text} is outside its range {lo} ..= {hi}{unit}",
                a.name
            ));
        }
    }
    Ok(())
}

/// An uplink frame carrying one packet.
pub fn seal_packet(
    key: &LinkKey,
    seq: u64,
    time_us: u64,
    body: Body,
) -> Result<link::FrameBuf, String> {
    let mut buf = [0u8; kernel::packet::MAX_PACKET];
    let n = Packet::new(
        seq as u32,
        kernel::Time::from_micros(kernel::TimeBase::Sim, 0),
        body,
    )
    .encode(&mut buf)
    .map_err(|e| e.to_string())?;
    let mut out = link::FrameBuf::new();
    frame::seal(
        key,
        Direction::Up,
        seq,
        time_us,
        buf.get(..n).unwrap_or_default(),
        &mut out,
    )
    .ok_or("packet too long")?;
    Ok(out)
}

fn qualified(id: u32, pick: impl Fn(&InstanceDef, u32) -> Option<&'static str>) -> String {
    instances()
        .iter()
        .find_map(|i| {
            let l = id.checked_sub(i.base)?;
            pick(i, l).map(|n| format!("{}.{}", i.name, kernel::dictionary::screaming(n)))
        })
        .unwrap_or_else(|| format!("{id:#x}"))
}

/// The dictionary name of a global opcode.
pub fn command_name(op: u32) -> String {
    qualified(op, |i, l| {
        i.commands.iter().find(|c| c.local == l).map(|c| c.name)
    })
}

/// A packet as JSON, names from the dictionary.
pub fn packet_json(p: &Packet) -> Json {
    match &p.body {
        Body::Response(r) => json!({
            "type": "response", "command": command_name(r.opcode), "opcode": r.opcode,
            "seq": r.seq, "status": r.status.name(),
        }),
        Body::Event(e) => {
            let def = instances().iter().find_map(|i| {
                let l = e.id.checked_sub(i.base)?;
                i.events.iter().find(|d| d.local == l).map(|d| (i.name, d))
            });
            let args: Vec<kernel::Value> = e.args.iter().copied().collect();
            let (name, text) = match def {
                Some((inst, d)) => (
                    format!("{inst}.{}", kernel::dictionary::screaming(d.name)),
                    kernel::dictionary::format_event(d.format, &args),
                ),
                None => (format!("{:#x}", e.id), String::new()),
            };
            json!({
                "type": "event", "name": name, "severity": e.severity.name(),
                "time_s": e.time.as_secs_f64(), "text": text,
            })
        }
        Body::Telemetry(t) => {
            let entries: Vec<Json> = t
                .entries
                .iter()
                .map(|en| {
                    let name = qualified(en.id, |i, l| {
                        i.channels.iter().find(|c| c.local == l).map(|c| c.name)
                    });
                    let v: Vec<f64> = (0..)
                        .map_while(|k| en.value.get(k))
                        .map(|v| v.as_f64())
                        .collect();
                    let value = if v.len() == 1 { json!(v[0]) } else { json!(v) };
                    json!({"name": name, "time_s": en.time.as_secs_f64(), "value": value})
                })
                .collect();
            json!({"type": "telemetry", "entries": entries})
        }
        Body::Command(c) => {
            json!({"type": "command", "command": command_name(c.opcode), "seq": c.seq})
        }
        Body::Data(d) => json!({"type": "data", "port": d.port, "len": d.bytes.len()}),
    }
}

/// The ground's receiving end of the downlink: authenticates frames and keeps their
/// anti-replay window.
#[derive(Debug)]
pub struct DownlinkReceiver {
    key: LinkKey,
    window: ReplayWindow,
    fresh_us: u64,
    /// Frames refused, by [`Reject::index`].
    pub rejected: [u64; 6],
    /// Frames accepted.
    pub accepted: u64,
    /// Unix time (µs) of the last accepted frame.
    pub last_us: Option<u64>,
}

impl DownlinkReceiver {
    /// A receiver for `key`, refusing frames more than `fresh_s` from the ground clock.
    pub fn new(key: LinkKey, fresh_s: f64) -> Self {
        Self {
            key,
            window: ReplayWindow::new(0),
            fresh_us: (fresh_s * 1e6) as u64,
            rejected: [0; 6],
            accepted: 0,
            last_us: None,
        }
    }

    /// Opens one frame received at Unix time `now_us`: its packet, or why it was refused.
    pub fn open(&mut self, bytes: &[u8], now_us: u64) -> Result<Option<Packet>, Reject> {
        let r = frame::open(&self.key, Direction::Down, bytes, now_us, self.fresh_us).and_then(
            |(h, p)| {
                if self.window.accept(h.seq) {
                    Ok(p)
                } else {
                    Err(Reject::Replay)
                }
            },
        );
        match r {
            Ok(p) => {
                self.accepted += 1;
                self.last_us = Some(now_us);
                if p.is_empty() {
                    return Ok(None);
                }
                Packet::decode(p).map(Some).map_err(|_| Reject::Malformed)
            }
            Err(e) => {
                if let Some(n) = self.rejected.get_mut(e.index()) {
                    *n += 1;
                }
                Err(e)
            }
        }
    }
}

/// A readable reason why `name` and its arguments do not make a command of the dictionary.
fn describe(name: &str, e: &kernel::svc::sequencer::SeqError) -> String {
    use kernel::svc::sequencer::SeqErrorKind as K;
    match e.kind {
        K::UnknownInstance => format!("{name}: no such instance in the flight dictionary"),
        K::UnknownCommand => format!("{name}: no such command in the flight dictionary"),
        K::BadArg => format!("{name}: an argument does not parse as its type"),
        K::ArgCount => format!("{name}: wrong number of arguments"),
        K::ArgsTooLong => format!("{name}: the arguments are too long for one command"),
        ref other => format!("{name}: {other:?}"),
    }
}

#[cfg(test)]
mod range_tests {
    use super::*;

    #[test]
    fn an_argument_outside_its_declared_range_is_refused_before_sending_naming_it() {
        let e = encode_command("ctrl.SET_FORCE", &["500".into()], 1).unwrap_err();
        assert!(e.contains("force_n") && e.contains("0 ..= 150 N"), "{e}");
        assert!(encode_command("ctrl.SET_FORCE", &["5".into()], 1).is_ok());
        let e = encode_command("ctrl.NOPE", &[], 1).unwrap_err();
        assert!(e.contains("no such command"), "{e}");
    }
}
