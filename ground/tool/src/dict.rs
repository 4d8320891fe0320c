//! The dictionary the ground tool works with: the flight software's it was built with
//! (`topology::flight::Flight`'s deployment dictionary), or a file written by
//! `flight dictionary` (`ground --dictionary FILE`). Everything the tool does by name goes
//! through it: commands validated and encoded (an unknown name gets the nearest names, a
//! bad argument is named with its type and range), events and channels named, structured
//! channels flattened into columns. Its [`Dictionary::hash`] is compared with the one the
//! flight software downlinks (`downlink.DICTIONARY_HASH`).

use kernel::packet::CommandPacket;
use serde_json::Value as Json;
use std::collections::HashMap;
use std::path::Path;

/// The channel on which the flight software downlinks its dictionary's hash.
pub const HASH_CHANNEL: &str = "downlink.DICTIONARY_HASH";

/// One argument of a command.
#[derive(Clone, Debug, PartialEq)]
pub struct ArgDef {
    /// Its name.
    pub name: String,
    /// Its scalar type (`f64`, `u8`, `bool`, ...).
    pub ty: String,
    /// Its declared range, if any.
    pub range: Option<(f64, f64)>,
    /// Its unit (may be empty).
    pub unit: String,
}

/// One command.
#[derive(Clone, Debug, PartialEq)]
pub struct CommandDef {
    /// `instance.COMMAND`.
    pub name: String,
    /// The global opcode.
    pub opcode: u32,
    /// Its arguments, in order.
    pub args: Vec<ArgDef>,
    /// What it does.
    pub description: String,
}

/// One event.
#[derive(Clone, Debug, PartialEq)]
pub struct EventDef {
    /// `instance.EVENT`.
    pub name: String,
    /// Its severity's name.
    pub severity: String,
    /// Its format, one `{}` per argument.
    pub format: String,
}

/// One telemetry channel.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelDef {
    /// `instance.CHANNEL`.
    pub name: String,
    /// Its unit (may be empty).
    pub unit: String,
    /// Its flattened columns (`arm.Q[0]`, `arm.TIP_POSE.p.x`; a scalar: its name).
    pub columns: Vec<String>,
}

/// Why a command line is not a command of the dictionary.
#[derive(Clone, Debug, PartialEq)]
pub enum CmdError {
    /// No command has this name; the nearest names.
    Unknown {
        /// The name given.
        name: String,
        /// The nearest names in the dictionary (edit distance), best first.
        nearest: Vec<String>,
    },
    /// The number of arguments differs.
    ArgCount {
        /// The command.
        name: String,
        /// How many it takes (with their names and types).
        expected: Vec<String>,
        /// How many were given.
        given: usize,
    },
    /// An argument does not parse as its type or is outside its range.
    BadArg {
        /// The command.
        name: String,
        /// The argument's name.
        arg: String,
        /// The text given.
        value: String,
        /// Its type and range, as text (`f64 in 0 ..= 150 N`).
        allowed: String,
    },
}

impl std::fmt::Display for CmdError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Unknown { name, nearest } if nearest.is_empty() => {
                write!(f, "{name}: no such command in the dictionary")
            }
            Self::Unknown { name, nearest } => write!(
                f,
                "{name}: no such command in the dictionary; did you mean {}?",
                nearest.join(", ")
            ),
            Self::ArgCount {
                name,
                expected,
                given,
            } => write!(
                f,
                "{name}: takes {} argument(s) ({}), {given} given",
                expected.len(),
                if expected.is_empty() {
                    "none".to_string()
                } else {
                    expected.join(", ")
                }
            ),
            Self::BadArg {
                name,
                arg,
                value,
                allowed,
            } => write!(
                f,
                "{name}: argument {arg} = {value} is not allowed: {arg} is {allowed}"
            ),
        }
    }
}

/// A dictionary: commands, events and channels by name and id.
#[derive(Clone, Debug)]
pub struct Dictionary {
    /// Where it came from (`built-in` or the file).
    pub source: String,
    /// Its hash (see [`kernel::dictionary::hash`]).
    pub hash: u32,
    /// Every command.
    pub commands: Vec<CommandDef>,
    /// Every event, by global id.
    pub events: HashMap<u32, EventDef>,
    /// Every channel, by global id.
    pub channels: HashMap<u32, ChannelDef>,
    /// Every channel, in the dictionary's (slot) order.
    pub channel_order: Vec<u32>,
    channel_ids: HashMap<String, u32>,
}

impl Dictionary {
    /// The dictionary of the flight software this tool was built with.
    pub fn builtin() -> Self {
        let j = topology::flight::Flight::<crate::client::NoHardware>::dictionary();
        // The built-in JSON always has the shape `from_json` reads.
        Self::from_json(&j, "built-in").unwrap_or_else(|_| Self::empty())
    }

    fn empty() -> Self {
        Self {
            source: String::new(),
            hash: 0,
            commands: Vec::new(),
            events: HashMap::new(),
            channels: HashMap::new(),
            channel_order: Vec::new(),
            channel_ids: HashMap::new(),
        }
    }

    /// A dictionary file written by `flight dictionary`.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let j: Json = serde_json::from_str(&text)
            .map_err(|e| format!("{}: not a dictionary (JSON: {e})", path.display()))?;
        Self::from_json(&j, &path.display().to_string())
    }

    /// The dictionary in `j` (the JSON of `flight dictionary`).
    pub fn from_json(j: &Json, source: &str) -> Result<Self, String> {
        let bad = |what: &str| format!("{source}: not a flight dictionary ({what})");
        let s = |v: &Json| v.as_str().unwrap_or_default().to_string();
        let id = |v: &Json| v.as_u64().and_then(|x| u32::try_from(x).ok());
        let mut d = Self::empty();
        d.source = source.to_string();
        d.hash = kernel::dictionary::hash(j);
        for c in j["commands"].as_array().ok_or_else(|| bad("no commands"))? {
            let args = c["args"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|a| ArgDef {
                    name: s(&a["name"]),
                    ty: s(&a["type"]),
                    range: a["min"].as_f64().zip(a["max"].as_f64()),
                    unit: s(&a["unit"]),
                })
                .collect();
            d.commands.push(CommandDef {
                name: s(&c["name"]),
                opcode: id(&c["opcode"]).ok_or_else(|| bad("a command without opcode"))?,
                args,
                description: s(&c["description"]),
            });
        }
        for e in j["events"].as_array().ok_or_else(|| bad("no events"))? {
            let i = id(&e["id"]).ok_or_else(|| bad("an event without id"))?;
            d.events.insert(
                i,
                EventDef {
                    name: s(&e["name"]),
                    severity: s(&e["severity"]),
                    format: s(&e["format"]),
                },
            );
        }
        for c in j["channels"].as_array().ok_or_else(|| bad("no channels"))? {
            let i = id(&c["id"]).ok_or_else(|| bad("a channel without id"))?;
            let name = s(&c["name"]);
            let mut columns = Vec::new();
            flatten(&c["type"], &name, &mut columns);
            d.channel_order.push(i);
            d.channel_ids.insert(name.clone(), i);
            d.channels.insert(
                i,
                ChannelDef {
                    name,
                    unit: s(&c["unit"]),
                    columns,
                },
            );
        }
        Ok(d)
    }

    /// The command called `name`.
    pub fn command(&self, name: &str) -> Option<&CommandDef> {
        self.commands.iter().find(|c| c.name == name)
    }

    /// The command with global opcode `op`.
    pub fn command_by_opcode(&self, op: u32) -> Option<&CommandDef> {
        self.commands.iter().find(|c| c.opcode == op)
    }

    /// The name of opcode `op` (hex when the dictionary has none).
    pub fn command_name(&self, op: u32) -> String {
        self.command_by_opcode(op)
            .map_or_else(|| format!("{op:#x}"), |c| c.name.clone())
    }

    /// The name of channel `id` (hex when the dictionary has none).
    pub fn channel_name(&self, id: u32) -> String {
        self.channels
            .get(&id)
            .map_or_else(|| format!("{id:#x}"), |c| c.name.clone())
    }

    /// The id of the channel called `name`.
    pub fn channel_id(&self, name: &str) -> Option<u32> {
        self.channel_ids.get(name).copied()
    }

    /// Up to `n` command names nearest `name` (edit distance, case-insensitive; a name
    /// containing the given text counts as near), best first.
    pub fn nearest(&self, name: &str, n: usize) -> Vec<String> {
        let q = name.to_ascii_uppercase();
        let mut scored: Vec<(usize, &str)> = self
            .commands
            .iter()
            .map(|c| {
                let u = c.name.to_ascii_uppercase();
                let cmd_part = u.rsplit('.').next().unwrap_or(&u).to_string();
                let q_cmd = q.rsplit('.').next().unwrap_or(&q).to_string();
                let mut d = edit_distance(&q, &u).min(edit_distance(&q_cmd, &cmd_part) + 1);
                if q_cmd.len() >= 3 && u.contains(&q_cmd) {
                    d = d.min(2);
                }
                (d, c.name.as_str())
            })
            .collect();
        scored.sort();
        let limit = (q.len() / 2).max(3);
        scored
            .into_iter()
            .filter(|(d, _)| *d <= limit)
            .take(n)
            .map(|(_, s)| s.to_string())
            .collect()
    }

    /// Validates a command and its arguments against the dictionary and encodes it
    /// (postcard, as the flight's generated decoding reads it) with sequence number `seq`.
    pub fn encode(&self, name: &str, args: &[String], seq: u32) -> Result<CommandPacket, CmdError> {
        let Some(def) = self.command(name) else {
            return Err(CmdError::Unknown {
                name: name.to_string(),
                nearest: self.nearest(name, 3),
            });
        };
        if def.args.len() != args.len() {
            return Err(CmdError::ArgCount {
                name: name.to_string(),
                expected: def
                    .args
                    .iter()
                    .map(|a| format!("{}: {}", a.name, allowed(a)))
                    .collect(),
                given: args.len(),
            });
        }
        let mut bytes = Vec::new();
        for (a, text) in def.args.iter().zip(args) {
            let bad = || CmdError::BadArg {
                name: name.to_string(),
                arg: a.name.clone(),
                value: text.clone(),
                allowed: allowed(a),
            };
            encode_arg(&a.ty, text, &mut bytes).ok_or_else(bad)?;
            if let (Some((lo, hi)), Ok(v)) = (a.range, text.parse::<f64>()) {
                if !(lo..=hi).contains(&v) {
                    return Err(bad());
                }
            }
        }
        let args = heapless::Vec::from_slice(&bytes).map_err(|_| CmdError::BadArg {
            name: name.to_string(),
            arg: "(all)".into(),
            value: args.join(" "),
            allowed: format!("at most {} bytes encoded", kernel::packet::MAX_CMD_ARGS),
        })?;
        Ok(CommandPacket {
            opcode: def.opcode,
            seq,
            args,
        })
    }

    /// An event's name and text from its id and arguments.
    pub fn event_text(&self, id: u32, args: &[kernel::Value]) -> (String, String) {
        match self.events.get(&id) {
            Some(d) => (
                d.name.clone(),
                kernel::dictionary::format_event(&d.format, args),
            ),
            None => (format!("{id:#x}"), String::new()),
        }
    }
}

/// An argument's type, range and unit as text: `f64 in 0 ..= 150 N`.
fn allowed(a: &ArgDef) -> String {
    let unit = if a.unit.is_empty() {
        String::new()
    } else {
        format!(" {}", a.unit)
    };
    match a.range {
        Some((lo, hi)) => format!("{} in {lo} ..= {hi}{unit}", a.ty),
        None => format!("{}{unit}", a.ty),
    }
}

/// The flattened column names of a channel of JSON type `ty` called `name`.
pub fn flatten(ty: &Json, name: &str, out: &mut Vec<String>) {
    match ty["kind"].as_str() {
        Some("array") => {
            let n = ty["len"].as_u64().unwrap_or(0);
            out.extend((0..n).map(|i| format!("{name}[{i}]")));
        }
        Some("struct") => {
            for f in ty["fields"].as_array().into_iter().flatten() {
                let fname = f["name"].as_str().unwrap_or("?");
                flatten(&f["ty"], &format!("{name}.{fname}"), out);
            }
        }
        _ => out.push(name.to_string()),
    }
}

fn varint(mut v: u64, out: &mut Vec<u8>) {
    loop {
        let b = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(b);
            return;
        }
        out.push(b | 0x80);
    }
}

/// Appends the postcard encoding of `text` as a scalar of type `ty`; `None` if it does not
/// parse as one.
fn encode_arg(ty: &str, text: &str, out: &mut Vec<u8>) -> Option<()> {
    fn zigzag(v: i64) -> u64 {
        ((v << 1) ^ (v >> 63)) as u64
    }
    match ty {
        "bool" => out.push(u8::from(match text {
            "true" | "1" => true,
            "false" | "0" => false,
            _ => return None,
        })),
        "u8" => out.push(text.parse::<u8>().ok()?),
        "i8" => out.push(text.parse::<i8>().ok()? as u8),
        "u16" => varint(u64::from(text.parse::<u16>().ok()?), out),
        "u32" => varint(u64::from(text.parse::<u32>().ok()?), out),
        "u64" => varint(text.parse::<u64>().ok()?, out),
        "i16" => varint(zigzag(i64::from(text.parse::<i16>().ok()?)), out),
        "i32" => varint(zigzag(i64::from(text.parse::<i32>().ok()?)), out),
        "i64" => varint(zigzag(text.parse::<i64>().ok()?), out),
        "f32" => {
            let v = text.parse::<f32>().ok().filter(|v| v.is_finite())?;
            out.extend_from_slice(&v.to_le_bytes());
        }
        "f64" => {
            let v = text.parse::<f64>().ok().filter(|v| v.is_finite())?;
            out.extend_from_slice(&v.to_le_bytes());
        }
        _ => return None,
    }
    Some(())
}

/// The Levenshtein distance between `a` and `b`.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_builtin_dictionary_encodes_as_the_flight_sequencer_does() {
        let d = Dictionary::builtin();
        for (line, name, args) in [
            (
                "ctrl.JOG 0.01 0 -0.05",
                "ctrl.JOG",
                vec!["0.01", "0", "-0.05"],
            ),
            ("ctrl.SET_FORCE 5", "ctrl.SET_FORCE", vec!["5"]),
            ("arm.ENABLE", "arm.ENABLE", vec![]),
            (
                "reg.COMPENSATION_PRM_SET true",
                "reg.COMPENSATION_PRM_SET",
                vec!["true"],
            ),
        ] {
            let args: Vec<String> = args.into_iter().map(String::from).collect();
            let mine = d.encode(name, &args, 0).unwrap();
            let theirs =
                kernel::svc::sequencer::parse(&format!("R0 {line}\n"), crate::client::instances())
                    .unwrap();
            assert_eq!(mine, theirs[0].cmd, "{line}");
        }
    }

    #[test]
    fn an_unknown_name_suggests_the_nearest_and_a_bad_argument_names_its_range() {
        let d = Dictionary::builtin();
        let e = d.encode("ctrl.SET_FORC", &["5".into()], 0).unwrap_err();
        let CmdError::Unknown { nearest, .. } = &e else {
            panic!("{e}")
        };
        assert_eq!(nearest[0], "ctrl.SET_FORCE", "{e}");
        let e = d.encode("ctrl.SET_FORCE", &["500".into()], 0).unwrap_err();
        let t = e.to_string();
        assert!(t.contains("force_n") && t.contains("0 ..= 150 N"), "{t}");
        let e = d.encode("ctrl.SET_FORCE", &["abc".into()], 0).unwrap_err();
        assert!(e.to_string().contains("force_n"), "{e}");
        let e = d.encode("ctrl.SET_FORCE", &[], 0).unwrap_err();
        assert!(e.to_string().contains("takes 1 argument"), "{e}");
    }

    #[test]
    fn the_builtin_hash_is_the_flight_deployments() {
        assert_eq!(
            Dictionary::builtin().hash,
            testbed::SimFlight::dictionary_hash()
        );
        // A file written from the same JSON has the same hash.
        let text = serde_json::to_string_pretty(&testbed::SimFlight::dictionary()).unwrap();
        let j: Json = serde_json::from_str(&text).unwrap();
        assert_eq!(
            Dictionary::from_json(&j, "f").unwrap().hash,
            Dictionary::builtin().hash
        );
    }
}
