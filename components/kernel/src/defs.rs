//! Descriptors of what a component offers the ground (commands, events, telemetry channels,
//! parameters) and the traits the declaration macros implement. The descriptors are
//! `'static` data: the dictionary and the harness read them; nothing is registered at run time.

use crate::tlm::{TlmType, TlmValue};
use crate::value::{Value, ValueType};
use serde::{Deserialize, Serialize};

/// Local opcodes at and above this are the kernel's own per-component commands.
pub const LOCAL_ID_LIMIT: u32 = 0x0E00;
/// Local opcode of the first parameter's `PRM_SET` command (the i-th is this + i).
pub const PRM_SET_BASE: u32 = 0x0E00;
/// Local opcode of the per-component `EVENT_THROTTLE_CLEAR` command.
pub const THROTTLE_CLEAR: u32 = 0x0FFF;
/// The id space of one instance: ids `base .. base + INSTANCE_SPAN`.
pub const INSTANCE_SPAN: u32 = 0x1000;

/// A command's completion status, as F Prime defines them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum CmdStatus {
    /// Executed.
    Ok = 0,
    /// No command has this opcode.
    InvalidOpcode = 1,
    /// The arguments decoded but are out of range or inconsistent.
    ValidationError = 2,
    /// The arguments do not decode as the command's argument types.
    FormatError = 3,
    /// The command was valid but failed while executing.
    ExecutionError = 4,
    /// The component cannot take the command now (e.g. its queue is full).
    Busy = 5,
}

impl CmdStatus {
    /// The F Prime name of the status.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Ok => "OK",
            Self::InvalidOpcode => "INVALID_OPCODE",
            Self::ValidationError => "VALIDATION_ERROR",
            Self::FormatError => "FORMAT_ERROR",
            Self::ExecutionError => "EXECUTION_ERROR",
            Self::Busy => "BUSY",
        }
    }
}

/// Event severities, as F Prime defines them, most severe first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[repr(u8)]
pub enum Severity {
    /// The system cannot go on.
    Fatal = 0,
    /// A failure that needs attention now.
    WarningHi = 1,
    /// A failure that was handled.
    WarningLo = 2,
    /// A command was received or completed.
    Command = 3,
    /// Important activity.
    ActivityHi = 4,
    /// Routine activity.
    ActivityLo = 5,
    /// For debugging.
    Diagnostic = 6,
}

impl Severity {
    /// All severities, most severe first.
    pub const ALL: [Severity; 7] = [
        Self::Fatal,
        Self::WarningHi,
        Self::WarningLo,
        Self::Command,
        Self::ActivityHi,
        Self::ActivityLo,
        Self::Diagnostic,
    ];

    /// The F Prime name of the severity.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Fatal => "FATAL",
            Self::WarningHi => "WARNING_HI",
            Self::WarningLo => "WARNING_LO",
            Self::Command => "COMMAND",
            Self::ActivityHi => "ACTIVITY_HI",
            Self::ActivityLo => "ACTIVITY_LO",
            Self::Diagnostic => "DIAGNOSTIC",
        }
    }
}

/// A named, typed argument of a command or an event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArgDef {
    /// The argument's name.
    pub name: &'static str,
    /// The argument's Rust type, as written in the declaration.
    pub ty: &'static str,
}

/// A command: its local opcode, name, arguments and description.
#[derive(Clone, Copy, Debug)]
pub struct CommandDef {
    /// Opcode relative to the instance's base id.
    pub local: u32,
    /// The command's name (SCREAMING_SNAKE_CASE in the dictionary).
    pub name: &'static str,
    /// Arguments, in wire order.
    pub args: &'static [ArgDef],
    /// What the command does.
    pub doc: &'static str,
}

/// An event: its local id, name, severity, format string, arguments and throttle.
#[derive(Clone, Copy, Debug)]
pub struct EventDef {
    /// Id relative to the instance's base id.
    pub local: u32,
    /// The event's name.
    pub name: &'static str,
    /// How severe it is.
    pub severity: Severity,
    /// A format string with one `{}` per argument.
    pub format: &'static str,
    /// Arguments, in order.
    pub args: &'static [ArgDef],
    /// Emit at most this many until the throttle is cleared (0: never throttled).
    pub throttle: u16,
    /// What the event means.
    pub doc: &'static str,
}

/// A telemetry channel: its local id, name, type, unit and update policy.
#[derive(Clone, Copy, Debug)]
pub struct ChannelDef {
    /// Id relative to the instance's base id.
    pub local: u32,
    /// The channel's name.
    pub name: &'static str,
    /// The type of its values: a scalar, an array or a struct.
    pub ty: TlmType,
    /// Its unit ("" if none; for a structured channel, the unit of its scalars).
    pub unit: &'static str,
    /// Only record a new value when it differs from the last one.
    pub on_change: bool,
    /// What the channel holds.
    pub doc: &'static str,
}

/// A parameter: its local id, name, type, default and allowed range.
#[derive(Clone, Copy, Debug)]
pub struct ParamDef {
    /// Id relative to the instance's base id.
    pub local: u32,
    /// The parameter's name.
    pub name: &'static str,
    /// The type of its value.
    pub ty: ValueType,
    /// The value used when none was loaded.
    pub default: Value,
    /// Smallest allowed value.
    pub min: Value,
    /// Largest allowed value.
    pub max: Value,
    /// Its unit ("" if none).
    pub unit: &'static str,
    /// What the parameter sets.
    pub doc: &'static str,
}

/// A component's set of commands (implemented by [`commands!`](crate::commands)).
pub trait CommandSet: Sized {
    /// The commands' descriptors.
    const DEFS: &'static [CommandDef];
    /// Decodes a command from its local opcode and postcard-encoded arguments.
    fn decode(local: u32, args: &[u8]) -> Result<Self, CmdStatus>;
    /// The command's local opcode.
    fn local(&self) -> u32;
    /// Encodes the arguments into `buf` (postcard); returns the length.
    fn encode_args(&self, buf: &mut [u8]) -> Result<usize, postcard::Error>;
}

/// A component's set of events (implemented by [`events!`](crate::events)).
pub trait EventSet {
    /// The events' descriptors.
    const DEFS: &'static [EventDef];
    /// The index of this event in `DEFS`.
    fn index(&self) -> usize;
    /// The event's arguments as values, in order.
    fn args(&self) -> EventArgs;
}

/// A component's telemetry channels (implemented by [`telemetry!`](crate::telemetry)).
pub trait ChannelSet {
    /// The channels' descriptors.
    const DEFS: &'static [ChannelDef];
    /// The index of this channel in `DEFS`.
    fn index(&self) -> usize;
    /// The value written, flattened.
    fn value(&self) -> TlmValue;
    /// Writes the value into `dst` (see [`TlmData::store`](crate::tlm::TlmData::store)):
    /// false, leaving `dst`, when `only_if_changed` and `dst` holds it bit for bit.
    fn store(&self, dst: &mut TlmValue, only_if_changed: bool) -> bool;
}

/// A component's parameters (implemented by [`params!`](crate::params)).
pub trait ParamSet: Sized {
    /// The parameters' descriptors.
    const DEFS: &'static [ParamDef];
    /// The parameter at `index` in `DEFS` with value `v`, if `v` has its type.
    fn from_value(index: usize, v: &Value) -> Option<Self>;
}

/// The most arguments an event carries.
pub const MAX_EVENT_ARGS: usize = 8;
/// The arguments of one event occurrence.
pub type EventArgs = heapless::Vec<Value, MAX_EVENT_ARGS>;

macro_rules! empty_set {
    ($(#[$m:meta])* $name:ident) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub enum $name {}
    };
}

empty_set!(
    /// The command set of a component with no commands.
    NoCommands
);
empty_set!(
    /// The event set of a component with no events.
    NoEvents
);
empty_set!(
    /// The channel set of a component with no telemetry.
    NoChannels
);
empty_set!(
    /// The parameter set of a component with no parameters.
    NoParams
);

impl CommandSet for NoCommands {
    const DEFS: &'static [CommandDef] = &[];
    fn decode(_: u32, _: &[u8]) -> Result<Self, CmdStatus> {
        Err(CmdStatus::InvalidOpcode)
    }
    fn local(&self) -> u32 {
        match *self {}
    }
    fn encode_args(&self, _: &mut [u8]) -> Result<usize, postcard::Error> {
        match *self {}
    }
}

impl EventSet for NoEvents {
    const DEFS: &'static [EventDef] = &[];
    fn index(&self) -> usize {
        match *self {}
    }
    fn args(&self) -> EventArgs {
        match *self {}
    }
}

impl ChannelSet for NoChannels {
    const DEFS: &'static [ChannelDef] = &[];
    fn index(&self) -> usize {
        match *self {}
    }
    fn value(&self) -> TlmValue {
        match *self {}
    }
    fn store(&self, _: &mut TlmValue, _: bool) -> bool {
        match *self {}
    }
}

impl ParamSet for NoParams {
    const DEFS: &'static [ParamDef] = &[];
    fn from_value(_: usize, _: &Value) -> Option<Self> {
        None
    }
}

/// Decodes one postcard-encoded scalar of type `ty`, requiring that nothing follows it.
pub fn decode_scalar(ty: ValueType, bytes: &[u8]) -> Option<Value> {
    fn take<T: serde::de::DeserializeOwned + Into<Value>>(b: &[u8]) -> Option<Value> {
        match postcard::take_from_bytes::<T>(b) {
            Ok((v, [])) => Some(v.into()),
            _ => None,
        }
    }
    match ty {
        ValueType::Bool => take::<bool>(bytes),
        ValueType::U8 => take::<u8>(bytes),
        ValueType::U16 => take::<u16>(bytes),
        ValueType::U32 => take::<u32>(bytes),
        ValueType::U64 => take::<u64>(bytes),
        ValueType::I8 => take::<i8>(bytes),
        ValueType::I16 => take::<i16>(bytes),
        ValueType::I32 => take::<i32>(bytes),
        ValueType::I64 => take::<i64>(bytes),
        ValueType::F32 => take::<f32>(bytes),
        ValueType::F64 => take::<f64>(bytes),
    }
}

/// Encodes one scalar with postcard into `buf`; returns the length.
pub fn encode_scalar(v: &Value, buf: &mut [u8]) -> Result<usize, postcard::Error> {
    let n = match *v {
        Value::Bool(x) => postcard::to_slice(&x, buf)?.len(),
        Value::U8(x) => postcard::to_slice(&x, buf)?.len(),
        Value::U16(x) => postcard::to_slice(&x, buf)?.len(),
        Value::U32(x) => postcard::to_slice(&x, buf)?.len(),
        Value::U64(x) => postcard::to_slice(&x, buf)?.len(),
        Value::I8(x) => postcard::to_slice(&x, buf)?.len(),
        Value::I16(x) => postcard::to_slice(&x, buf)?.len(),
        Value::I32(x) => postcard::to_slice(&x, buf)?.len(),
        Value::I64(x) => postcard::to_slice(&x, buf)?.len(),
        Value::F32(x) => postcard::to_slice(&x, buf)?.len(),
        Value::F64(x) => postcard::to_slice(&x, buf)?.len(),
    };
    Ok(n)
}
