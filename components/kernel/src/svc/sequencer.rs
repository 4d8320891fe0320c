//! The command sequencer: runs a sequence of time-tagged commands, one at a time, waiting
//! for each response, and stops on the first failure with a WARNING_HI event.
//!
//! A sequence is text, resolved against the deployment's dictionary
//! ([`InstanceDef`]s) when it is loaded, into a fixed-capacity list of
//! [`CommandPacket`]s; running it allocates nothing.
//!
//! # The sequence format
//!
//! One command per line; `#` starts a comment; blank lines are ignored.
//!
//! ```text
//! # time   command                      arguments
//! R0       counter.RESET                         # right away
//! R1.5     counter.STEP_PRM_SET         5        # 1.5 s after the previous command completed
//! A12      evlog.SET_FILTER             3        # at 12 s on the deployment's clock
//! R0.25    0x1000                                # a raw opcode, no arguments
//! R0       0x00101000                   0a1b     # a raw opcode with hex argument bytes
//! ```
//!
//! - The time tag is `R<seconds>` (relative: after the previous command *completed*; for the
//!   first command, after RUN) or `A<seconds>` (absolute, on the deployment's clock; a time
//!   already past means "now"). Seconds are decimal, at most microsecond resolution.
//! - A command is named as in the dictionary: `instance.COMMAND` (the command's name in
//!   SCREAMING_SNAKE_CASE, or as declared), including the kernel's per-instance commands
//!   `instance.PARAM_PRM_SET` and `instance.EVENT_THROTTLE_CLEAR`. Its arguments follow,
//!   one token per declared argument, parsed as the argument's scalar type (`bool`,
//!   integers, floats); they are postcard-encoded exactly as the ground would.
//! - Or a command is a raw global opcode (decimal or `0x` hex), optionally followed by
//!   its argument bytes as one hex string.
//!
//! Any error (unknown instance or command, wrong argument count or value, too many
//! commands) refuses the whole sequence with the line number: a sequence either loads
//! entirely or not at all.
//!
//! # Running
//!
//! `RUN` starts the loaded sequence (BUSY if one is running); `CANCEL` stops it. At each
//! activation of its rate group the sequencer sends the next command when its time has
//! come (at most one command per activation: routing stays bounded), then waits for its
//! response on [`Sequencer::on_status`]. A response other than OK, or none within the
//! `TIMEOUT_MS` parameter, stops the sequence with a WARNING_HI event.
//!
//! Wiring: `Command[0] => cmd_disp.cmd_in[1]` and, on the dispatcher,
//! `Status[1] -> seq.on_status[0]`.
//!
//! # Uplinking a sequence
//!
//! The ground replaces the loaded sequence with one of its own, step by step, as uplink
//! data products on [`Sequencer::on_load`] (wired from a deframer data port), each the
//! postcard of an [`UploadStep`]: step 0 clears what was loaded, each next step must be
//! the next index, and when the last (`total`) arrives the `LOADED` event goes down; then
//! `RUN` runs it. A step out of order, malformed or arriving while a sequence runs is
//! refused with `LOAD_REFUSED` (and an incomplete upload refuses `RUN`). A step's line is
//! its index plus one (the ground maps it back to its file).

use crate::bus::CmdResponse;
use crate::component::{CmdReply, CmdToken, Component, ComponentKind, Ctx, PortNum};
use crate::defs::{CmdStatus, PRM_SET_BASE, THROTTLE_CLEAR, encode_scalar};
use crate::packet::{CommandPacket, DataPacket, MAX_CMD_ARGS};
use crate::topology::InstanceDef;
use crate::value::{Value, ValueType};

/// The most commands in one sequence.
pub const MAX_STEPS: usize = 64;

/// Sequence numbers the sequencer gives its commands start here (the ground's are expected
/// below), so that the dispatcher's `(opcode, seq)` matching cannot confuse the two.
pub const SEQ_BASE: u32 = 0x8000_0000;

crate::commands! {
    /// Commands of the sequencer.
    pub enum SequencerCmd {
        /// Runs the loaded sequence from its first command.
        Run = 0x00 {},
        /// Stops the running sequence.
        Cancel = 0x01 {},
    }
}

crate::events! {
    /// Events of the sequencer.
    pub enum SequencerEvent {
        /// A sequence started.
        Started = 0x00 { steps: u32 } ActivityHi "sequence started: {} commands",
        /// A command of the sequence was sent.
        CommandSent = 0x01 { index: u32, opcode: u32 } ActivityLo "sequence command {} (opcode {}) sent",
        /// Every command of the sequence completed.
        Completed = 0x02 { steps: u32 } ActivityHi "sequence completed: {} commands",
        /// A command failed: the sequence stopped.
        Failed = 0x03 { index: u32, opcode: u32, status: u8 } WarningHi "sequence stopped: command {} (opcode {}) failed with status {}",
        /// A command's response did not come in time: the sequence stopped.
        Timeout = 0x04 { index: u32, opcode: u32 } WarningHi "sequence stopped: no response to command {} (opcode {}) in time",
        /// The sequence was cancelled by command.
        Cancelled = 0x05 { index: u32 } WarningLo "sequence cancelled before command {}",
        /// RUN found no valid sequence (`line` 0: none was given).
        NotLoaded = 0x06 { line: u32, reason: u8 } WarningHi "no sequence to run (load error at line {}, reason {})",
        /// A sequence uplinked by the ground is loaded whole.
        Loaded = 0x07 { steps: u32 } ActivityHi "sequence uplinked: {} commands loaded",
        /// An uplinked step was refused (reason: 1 a sequence is running, 2 malformed,
        /// 3 out of order, 4 too many steps, 5 RUN before the upload completed).
        LoadRefused = 0x08 { index: u32, reason: u8 } WarningLo "uplinked sequence step {} refused (reason {})",
    }
}

crate::telemetry! {
    /// Channels of the sequencer.
    pub enum SequencerTlm {
        /// 0 idle, 1 waiting for a command's time, 2 waiting for a command's response.
        State = 0x00: u8 [on_change],
        /// The index of the current (or last) command.
        Index = 0x01: u32 [on_change],
        /// Commands in the loaded sequence.
        Steps = 0x02: u32 [on_change],
        /// Sequences completed.
        Completed = 0x03: u32 [on_change],
        /// Sequences stopped by a failure or a timeout.
        Failed = 0x04: u32 [on_change],
    }
}

crate::params! {
    /// Parameters of the sequencer.
    pub enum SequencerParam {
        /// How long to wait for a command's response.
        TimeoutMs = 0x00: u32 = 5000, range(1, 3600000) in "ms",
    }
}

crate::ports! {
    impl Sequencer {
        sched [schedule],
        inputs {
            /// The dispatcher's response to each command the sequencer sent.
            sync on_status: CmdResponse [1],
            /// One step of a sequence uplinked by the ground (an [`UploadStep`]).
            sync on_load: DataPacket [1] optional,
        }
        /// Output ports of the sequencer.
        #[derive(Clone, Debug, PartialEq)]
        outputs SequencerOut {
            /// A command for the dispatcher.
            Command: CommandPacket [1],
        }
    }
}

/// When a step runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum When {
    /// This many microseconds after the previous command completed (or after RUN).
    Relative(u64),
    /// At this time on the deployment's clock, in microseconds.
    Absolute(u64),
}

/// One command of a sequence.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Step {
    /// When it runs.
    pub when: When,
    /// The command (its `seq` is set when it is sent).
    pub cmd: CommandPacket,
    /// Its line in the sequence text.
    pub line: u32,
}

/// A loaded sequence.
pub type Sequence = heapless::Vec<Step, MAX_STEPS>;

/// The most argument bytes of one uplinked step (the step fits one data product).
pub const UPLOAD_ARGS: usize = 40;

/// One step of a sequence uplinked by the ground, the payload of a data product for
/// [`Sequencer::on_load`] (postcard).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct UploadStep {
    /// Its index, from 0 (step 0 starts a new upload).
    pub index: u8,
    /// How many steps the sequence has.
    pub total: u8,
    /// `A` (absolute, on the deployment's clock) rather than `R` (relative).
    pub absolute: bool,
    /// Its time tag (µs).
    pub time_us: u64,
    /// The command's global opcode.
    pub opcode: u32,
    /// The command's postcard-encoded arguments.
    pub args: heapless::Vec<u8, UPLOAD_ARGS>,
}

impl UploadStep {
    /// The step of `s` at `index` of `total`; `None` if its arguments are longer than
    /// [`UPLOAD_ARGS`] or the counts exceed a byte.
    pub fn from_step(s: &Step, index: usize, total: usize) -> Option<Self> {
        let (absolute, time_us) = match s.when {
            When::Relative(t) => (false, t),
            When::Absolute(t) => (true, t),
        };
        Some(Self {
            index: u8::try_from(index).ok()?,
            total: u8::try_from(total).ok()?,
            absolute,
            time_us,
            opcode: s.cmd.opcode,
            args: heapless::Vec::from_slice(&s.cmd.args).ok()?,
        })
    }

    /// The data product for deframer port `port`; `None` if it does not fit.
    pub fn encode(&self, port: u8) -> Option<DataPacket> {
        let mut buf = [0u8; crate::packet::MAX_DATA];
        let bytes = postcard::to_slice(self, &mut buf).ok()?;
        DataPacket::new(port, bytes)
    }
}

/// Why a sequence did not load.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum SeqErrorKind {
    /// No sequence was given.
    Empty = 0,
    /// The time tag is not `R<seconds>` or `A<seconds>`.
    BadTime = 1,
    /// No instance has this name.
    UnknownInstance = 2,
    /// The instance has no command of this name.
    UnknownCommand = 3,
    /// The number of arguments differs from the command's.
    ArgCount = 4,
    /// An argument does not parse as its type.
    BadArg = 5,
    /// An argument's type cannot be written in a sequence (use a raw opcode and hex).
    UnsupportedArgType = 6,
    /// The arguments are longer than a command packet carries.
    ArgsTooLong = 7,
    /// More than [`MAX_STEPS`] commands.
    TooManySteps = 8,
    /// A raw opcode or its hex arguments do not parse.
    BadRaw = 9,
    /// The file could not be read.
    Io = 10,
}

/// A load error and the line (1-based) it is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SeqError {
    /// The line, 1-based (0 when not about a line).
    pub line: u32,
    /// What is wrong.
    pub kind: SeqErrorKind,
}

impl core::fmt::Display for SeqError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "sequence line {}: {:?}", self.line, self.kind)
    }
}

/// Parses a sequence, resolving command names against `instances` (a topology's
/// `INSTANCES`). Allocation-free.
pub fn parse(text: &str, instances: &[InstanceDef]) -> Result<Sequence, SeqError> {
    let mut seq = Sequence::new();
    for (i, raw) in text.lines().enumerate() {
        let line = u32::try_from(i + 1).unwrap_or(u32::MAX);
        let err = |kind| SeqError { line, kind };
        let content = raw.split('#').next().unwrap_or("");
        let mut toks = content.split_whitespace();
        let Some(time) = toks.next() else { continue };
        let when = parse_time(time).ok_or(err(SeqErrorKind::BadTime))?;
        let name = toks.next().ok_or(err(SeqErrorKind::UnknownCommand))?;
        let cmd = if name.starts_with(|c: char| c.is_ascii_digit()) {
            parse_raw(name, toks).ok_or(err(SeqErrorKind::BadRaw))?
        } else {
            parse_named(name, toks, instances).map_err(err)?
        };
        seq.push(Step { when, cmd, line })
            .map_err(|_| err(SeqErrorKind::TooManySteps))?;
    }
    if seq.is_empty() {
        return Err(SeqError {
            line: 0,
            kind: SeqErrorKind::Empty,
        });
    }
    Ok(seq)
}

/// `R1.5` -> relative 1.5 s; `A12` -> absolute 12 s (in microseconds).
fn parse_time(tok: &str) -> Option<When> {
    let (kind, num) = tok.split_at_checked(1)?;
    let us = parse_secs_us(num)?;
    match kind {
        "R" | "r" => Some(When::Relative(us)),
        "A" | "a" => Some(When::Absolute(us)),
        _ => None,
    }
}

/// Decimal seconds to microseconds, exactly (no float rounding): `1.5` -> 1_500_000.
fn parse_secs_us(s: &str) -> Option<u64> {
    let (whole, frac) = s.split_once('.').unwrap_or((s, ""));
    if whole.is_empty() && frac.is_empty() {
        return None;
    }
    if !whole.bytes().all(|b| b.is_ascii_digit()) || !frac.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    if frac.len() > 6 {
        return None;
    }
    let w: u64 = if whole.is_empty() {
        0
    } else {
        whole.parse().ok()?
    };
    let mut f: u64 = if frac.is_empty() {
        0
    } else {
        frac.parse().ok()?
    };
    for _ in frac.len()..6 {
        f *= 10;
    }
    w.checked_mul(1_000_000)?.checked_add(f)
}

fn parse_u32(s: &str) -> Option<u32> {
    match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(h) => u32::from_str_radix(h, 16).ok(),
        None => s.parse().ok(),
    }
}

fn parse_raw<'a>(op: &str, mut rest: impl Iterator<Item = &'a str>) -> Option<CommandPacket> {
    let opcode = parse_u32(op)?;
    let mut args = heapless::Vec::<u8, MAX_CMD_ARGS>::new();
    if let Some(hex) = rest.next() {
        let b = hex.as_bytes();
        if b.len() % 2 != 0 {
            return None;
        }
        for pair in b.chunks_exact(2) {
            let s = core::str::from_utf8(pair).ok()?;
            args.push(u8::from_str_radix(s, 16).ok()?).ok()?;
        }
    }
    if rest.next().is_some() {
        return None;
    }
    Some(CommandPacket {
        opcode,
        seq: 0,
        args,
    })
}

/// The dictionary's SCREAMING_SNAKE_CASE of `name`, compared with `tok` without allocating.
fn screaming_eq(name: &str, tok: &str) -> bool {
    let mut prev_lower = false;
    let mut out = tok.chars();
    for ch in name.chars() {
        if ch.is_uppercase() && prev_lower && out.next() != Some('_') {
            return false;
        }
        prev_lower = ch.is_lowercase() || ch.is_ascii_digit();
        if out.next() != Some(ch.to_ascii_uppercase()) {
            return false;
        }
    }
    out.next().is_none()
}

fn name_eq(name: &str, tok: &str) -> bool {
    name == tok || screaming_eq(name, tok)
}

fn parse_named<'a>(
    name: &str,
    args: impl Iterator<Item = &'a str>,
    instances: &[InstanceDef],
) -> Result<CommandPacket, SeqErrorKind> {
    let (inst, cmd) = name.split_once('.').ok_or(SeqErrorKind::UnknownInstance)?;
    let inst = instances
        .iter()
        .find(|i| i.name == inst)
        .ok_or(SeqErrorKind::UnknownInstance)?;
    let mut buf = heapless::Vec::<u8, MAX_CMD_ARGS>::new();
    // The component's own commands.
    if let Some(def) = inst.commands.iter().find(|c| name_eq(c.name, cmd)) {
        let mut args = args;
        for a in def.args {
            let ty = scalar_type(a.ty).ok_or(SeqErrorKind::UnsupportedArgType)?;
            let tok = args.next().ok_or(SeqErrorKind::ArgCount)?;
            push_scalar(&mut buf, ty, tok)?;
        }
        if args.next().is_some() {
            return Err(SeqErrorKind::ArgCount);
        }
        return Ok(CommandPacket {
            opcode: inst.base + def.local,
            seq: 0,
            args: buf,
        });
    }
    // The kernel's per-instance commands.
    if cmd == "EVENT_THROTTLE_CLEAR" && !inst.events.is_empty() {
        let mut args = args;
        if args.next().is_some() {
            return Err(SeqErrorKind::ArgCount);
        }
        return Ok(CommandPacket {
            opcode: inst.base + THROTTLE_CLEAR,
            seq: 0,
            args: buf,
        });
    }
    if let Some(pname) = cmd.strip_suffix("_PRM_SET") {
        if let Some((i, p)) = inst
            .params
            .iter()
            .enumerate()
            .find(|(_, p)| name_eq(p.name, pname))
        {
            let mut args = args;
            let tok = args.next().ok_or(SeqErrorKind::ArgCount)?;
            if args.next().is_some() {
                return Err(SeqErrorKind::ArgCount);
            }
            push_scalar(&mut buf, p.ty, tok)?;
            let index = u32::try_from(i).map_err(|_| SeqErrorKind::UnknownCommand)?;
            return Ok(CommandPacket {
                opcode: inst.base + PRM_SET_BASE + index,
                seq: 0,
                args: buf,
            });
        }
    }
    Err(SeqErrorKind::UnknownCommand)
}

fn scalar_type(ty: &str) -> Option<ValueType> {
    Some(match ty {
        "bool" => ValueType::Bool,
        "u8" => ValueType::U8,
        "u16" => ValueType::U16,
        "u32" => ValueType::U32,
        "u64" => ValueType::U64,
        "i8" => ValueType::I8,
        "i16" => ValueType::I16,
        "i32" => ValueType::I32,
        "i64" => ValueType::I64,
        "f32" => ValueType::F32,
        "f64" => ValueType::F64,
        _ => return None,
    })
}

fn parse_value(ty: ValueType, s: &str) -> Option<Value> {
    Some(match ty {
        ValueType::Bool => Value::Bool(s.parse().ok()?),
        ValueType::U8 => Value::U8(s.parse().ok()?),
        ValueType::U16 => Value::U16(s.parse().ok()?),
        ValueType::U32 => Value::U32(parse_u32(s)?),
        ValueType::U64 => Value::U64(s.parse().ok()?),
        ValueType::I8 => Value::I8(s.parse().ok()?),
        ValueType::I16 => Value::I16(s.parse().ok()?),
        ValueType::I32 => Value::I32(s.parse().ok()?),
        ValueType::I64 => Value::I64(s.parse().ok()?),
        ValueType::F32 => Value::F32(s.parse().ok()?),
        ValueType::F64 => Value::F64(s.parse().ok()?),
    })
}

fn push_scalar(
    buf: &mut heapless::Vec<u8, MAX_CMD_ARGS>,
    ty: ValueType,
    tok: &str,
) -> Result<(), SeqErrorKind> {
    let v = parse_value(ty, tok).ok_or(SeqErrorKind::BadArg)?;
    let mut tmp = [0u8; 16];
    let n = encode_scalar(&v, &mut tmp).map_err(|_| SeqErrorKind::BadArg)?;
    buf.extend_from_slice(tmp.get(..n).ok_or(SeqErrorKind::BadArg)?)
        .map_err(|_| SeqErrorKind::ArgsTooLong)
}

/// What the sequencer is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeqState {
    /// No sequence is running.
    Idle,
    /// Step `index` is due at `due_us`.
    Waiting {
        /// The step.
        index: usize,
        /// When it is due, in microseconds on the deployment's clock.
        due_us: u64,
    },
    /// Step `index` was sent with sequence number `seq`; its response is due by `deadline_us`.
    Awaiting {
        /// The step.
        index: usize,
        /// The sequence number the command was sent with.
        seq: u32,
        /// When waiting for the response gives up.
        deadline_us: u64,
    },
}

impl SeqState {
    fn code(self) -> u8 {
        match self {
            Self::Idle => 0,
            Self::Waiting { .. } => 1,
            Self::Awaiting { .. } => 2,
        }
    }
}

/// The command sequencer.
#[derive(Debug)]
pub struct Sequencer {
    steps: Sequence,
    load_error: Option<SeqError>,
    state: SeqState,
    index: usize,
    timeout_us: u64,
    next_seq: u32,
    completed: u32,
    failed: u32,
    /// The step count of the sequence being uplinked, if one is.
    upload_total: Option<usize>,
}

impl Sequencer {
    /// A sequencer with `seq` loaded (or the load error to report on RUN).
    pub fn new(seq: Result<Sequence, SeqError>) -> Self {
        let (steps, load_error) = match seq {
            Ok(s) => (s, None),
            Err(e) => (Sequence::new(), Some(e)),
        };
        Self {
            steps,
            load_error,
            state: SeqState::Idle,
            index: 0,
            timeout_us: 5_000_000,
            next_seq: SEQ_BASE,
            completed: 0,
            failed: 0,
            upload_total: None,
        }
    }

    /// A sequencer with the sequence in `text` loaded against `instances`.
    pub fn from_text(text: &str, instances: &[InstanceDef]) -> Self {
        Self::new(parse(text, instances))
    }

    /// A sequencer with the sequence file at `path` loaded (at start-up: reading it
    /// allocates; running it does not).
    #[cfg(feature = "std")]
    pub fn from_file(path: impl AsRef<std::path::Path>, instances: &[InstanceDef]) -> Self {
        match std::fs::read_to_string(path) {
            Ok(text) => Self::from_text(&text, instances),
            Err(_) => Self::new(Err(SeqError {
                line: 0,
                kind: SeqErrorKind::Io,
            })),
        }
    }

    /// The loaded sequence.
    pub fn steps(&self) -> &[Step] {
        &self.steps
    }

    /// Why the sequence did not load, if it did not.
    pub fn load_error(&self) -> Option<SeqError> {
        self.load_error
    }

    /// What the sequencer is doing.
    pub fn state(&self) -> SeqState {
        self.state
    }

    /// Input port: a command response from the dispatcher.
    pub fn on_status(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, r: &CmdResponse) {
        let SeqState::Awaiting { index, seq, .. } = self.state else {
            return;
        };
        let Some(step) = self.steps.get(index) else {
            self.state = SeqState::Idle;
            return;
        };
        if r.seq != seq || r.opcode != step.cmd.opcode {
            return;
        }
        if r.status != CmdStatus::Ok {
            self.failed = self.failed.saturating_add(1);
            self.state = SeqState::Idle;
            ctx.event(SequencerEvent::Failed {
                index: crate::value::sat_u32(index),
                opcode: r.opcode,
                status: r.status as u8,
            });
            return;
        }
        let next = index + 1;
        self.index = next;
        self.schedule_step(ctx, next);
    }

    /// Input port: one step of a sequence the ground uplinks (see the module's
    /// documentation).
    pub fn on_load(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, d: &DataPacket) {
        let refuse = |ctx: &mut Ctx<'_, Self>, index: u32, reason: u8| {
            ctx.event(SequencerEvent::LoadRefused { index, reason });
        };
        let Ok(u) = postcard::from_bytes::<UploadStep>(&d.bytes) else {
            refuse(ctx, 0, 2);
            return;
        };
        let index = u32::from(u.index);
        if self.state != SeqState::Idle {
            refuse(ctx, index, 1);
            return;
        }
        if u.index == 0 {
            self.steps.clear();
            self.load_error = None;
            self.upload_total = Some(usize::from(u.total));
        }
        if self.upload_total.is_none() || usize::from(u.index) != self.steps.len() {
            refuse(ctx, index, 3);
            return;
        }
        let mut args = heapless::Vec::new();
        // UPLOAD_ARGS < MAX_CMD_ARGS: always fits.
        let _ = args.extend_from_slice(&u.args);
        let step = Step {
            when: if u.absolute {
                When::Absolute(u.time_us)
            } else {
                When::Relative(u.time_us)
            },
            cmd: CommandPacket {
                opcode: u.opcode,
                seq: 0,
                args,
            },
            line: index.saturating_add(1),
        };
        if self.steps.push(step).is_err() {
            refuse(ctx, index, 4);
            return;
        }
        if Some(self.steps.len()) == self.upload_total {
            ctx.event(SequencerEvent::Loaded {
                steps: crate::value::sat_u32(self.steps.len()),
            });
        }
    }

    /// Prepares step `index` (or completes the sequence when there is none).
    fn schedule_step(&mut self, ctx: &mut Ctx<'_, Self>, index: usize) {
        let now = ctx.now().as_micros();
        self.state = match self.steps.get(index) {
            None => {
                self.completed = self.completed.saturating_add(1);
                ctx.event(SequencerEvent::Completed {
                    steps: crate::value::sat_u32(self.steps.len()),
                });
                SeqState::Idle
            }
            Some(step) => SeqState::Waiting {
                index,
                due_us: match step.when {
                    When::Relative(us) => now.saturating_add(us),
                    When::Absolute(us) => us,
                },
            },
        };
    }
}

impl Component for Sequencer {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = SequencerOut;
    type Cmd = SequencerCmd;
    type Event = SequencerEvent;
    type Tlm = SequencerTlm;
    type Param = SequencerParam;

    fn command(&mut self, ctx: &mut Ctx<'_, Self>, cmd: SequencerCmd, _t: CmdToken) -> CmdReply {
        match cmd {
            SequencerCmd::Run {} => {
                if self.state != SeqState::Idle {
                    return CmdReply::Done(CmdStatus::Busy);
                }
                if let Some(total) = self.upload_total.filter(|t| self.steps.len() < *t) {
                    ctx.event(SequencerEvent::LoadRefused {
                        index: crate::value::sat_u32(total),
                        reason: 5,
                    });
                    return CmdReply::Done(CmdStatus::ExecutionError);
                }
                if self.steps.is_empty() {
                    let e = self.load_error.unwrap_or(SeqError {
                        line: 0,
                        kind: SeqErrorKind::Empty,
                    });
                    ctx.event(SequencerEvent::NotLoaded {
                        line: e.line,
                        reason: e.kind as u8,
                    });
                    return CmdReply::Done(CmdStatus::ExecutionError);
                }
                ctx.event(SequencerEvent::Started {
                    steps: crate::value::sat_u32(self.steps.len()),
                });
                self.index = 0;
                self.schedule_step(ctx, 0);
                CmdReply::Done(CmdStatus::Ok)
            }
            SequencerCmd::Cancel {} => {
                if self.state == SeqState::Idle {
                    return CmdReply::Done(CmdStatus::ExecutionError);
                }
                self.state = SeqState::Idle;
                ctx.event(SequencerEvent::Cancelled {
                    index: crate::value::sat_u32(self.index),
                });
                CmdReply::Done(CmdStatus::Ok)
            }
        }
    }

    fn set_param(&mut self, _ctx: &mut Ctx<'_, Self>, p: SequencerParam) -> Result<(), CmdStatus> {
        match p {
            SequencerParam::TimeoutMs(ms) => self.timeout_us = u64::from(ms) * 1000,
        }
        Ok(())
    }

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        let now = ctx.now().as_micros();
        match self.state {
            SeqState::Idle => {}
            SeqState::Waiting { index, due_us } if now >= due_us => {
                if let Some(step) = self.steps.get(index) {
                    let seq = self.next_seq;
                    self.next_seq = self.next_seq.wrapping_add(1) | SEQ_BASE;
                    let mut cmd = step.cmd.clone();
                    cmd.seq = seq;
                    let opcode = cmd.opcode;
                    if ctx.send(SequencerOut::Command(0, cmd)) {
                        ctx.event(SequencerEvent::CommandSent {
                            index: crate::value::sat_u32(index),
                            opcode,
                        });
                        self.state = SeqState::Awaiting {
                            index,
                            seq,
                            deadline_us: now.saturating_add(self.timeout_us),
                        };
                    }
                    // A full outbox (counted by `send`) retries at the next activation.
                } else {
                    self.state = SeqState::Idle;
                }
            }
            SeqState::Waiting { .. } => {}
            SeqState::Awaiting {
                index, deadline_us, ..
            } if now >= deadline_us => {
                self.failed = self.failed.saturating_add(1);
                self.state = SeqState::Idle;
                ctx.event(SequencerEvent::Timeout {
                    index: crate::value::sat_u32(index),
                    opcode: self.steps.get(index).map_or(0, |s| s.cmd.opcode),
                });
            }
            SeqState::Awaiting { .. } => {}
        }
        ctx.tlm(SequencerTlm::State(self.state.code()));
        ctx.tlm(SequencerTlm::Index(crate::value::sat_u32(self.index)));
        ctx.tlm(SequencerTlm::Steps(crate::value::sat_u32(self.steps.len())));
        ctx.tlm(SequencerTlm::Completed(self.completed));
        ctx.tlm(SequencerTlm::Failed(self.failed));
    }
}
