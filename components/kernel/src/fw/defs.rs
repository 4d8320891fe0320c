//! Descriptors of what a component offers the ground (commands, events, telemetry channels,
//! parameters) and the traits the declaration macros implement. The descriptors are
//! `'static` data: the dictionary and the harness read them; nothing is registered at run time.

use crate::bus::TlmSlot;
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
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArgDef {
    /// The argument's name.
    pub name: &'static str,
    /// The argument's Rust type, as written in the declaration.
    pub ty: &'static str,
    /// The valid values, inclusive (scalar command arguments declared with a range):
    /// checked by the generated decoding before the handler runs.
    pub range: Option<(Value, Value)>,
    /// The unit (empty if none).
    pub unit: &'static str,
}

impl ArgDef {
    /// An argument without a range or unit.
    pub const fn new(name: &'static str, ty: &'static str) -> Self {
        Self {
            name,
            ty,
            range: None,
            unit: "",
        }
    }
}

/// Why a command's arguments were refused before its handler ran.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArgError {
    /// The response status (FORMAT_ERROR, VALIDATION_ERROR, INVALID_OPCODE).
    pub status: CmdStatus,
    /// The argument outside its declared range (VALIDATION_ERROR), by position.
    pub arg: Option<u8>,
}

impl ArgError {
    /// A refusal with this status, naming no argument.
    pub const fn status(status: CmdStatus) -> Self {
        Self { status, arg: None }
    }
}

/// The kernel's event, on every instance with commands, for an argument outside its
/// declared range (local id in the reserved range).
pub const ARG_INVALID_EVENT: u32 = 0x0E00;

/// The descriptor of [`ARG_INVALID_EVENT`].
pub const ARG_INVALID_DEF: EventDef = EventDef {
    local: ARG_INVALID_EVENT,
    name: "CommandArgInvalid",
    severity: Severity::WarningLo,
    format: "command {} refused: argument {} = {} outside {} ..= {}",
    args: &[
        ArgDef::new("opcode", "u32"),
        ArgDef::new("arg", "u8"),
        ArgDef::new("value", "f64"),
        ArgDef::new("min", "f64"),
        ArgDef::new("max", "f64"),
    ],
    throttle: 0,
    doc: "A command argument was outside its declared range: the command was refused (VALIDATION_ERROR) and nothing else changed. `arg` is the argument's position; the dictionary names it.",
};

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
    /// Decodes a command from its local opcode and postcard-encoded arguments, checking
    /// each ranged argument against its declared range.
    fn decode(local: u32, args: &[u8]) -> Result<Self, ArgError>;
    /// The command's local opcode.
    fn local(&self) -> u32;
    /// Encodes the arguments into `buf` (postcard); returns the length.
    fn encode_args(&self, buf: &mut [u8]) -> Result<usize, postcard::Error>;
}

/// A component's set of events (implemented by [`events!`](crate::events)).
pub trait EventSet {
    /// The events' descriptors.
    const DEFS: &'static [EventDef];
    /// One instance's throttle counters: `[u16; N]` for `N` events (sized by the macro, so
    /// that generic components need no const-generic arithmetic).
    type Throttles: Copy + AsRef<[u16]> + AsMut<[u16]>;
    /// Throttle counters at zero.
    const THROTTLES: Self::Throttles;
    /// The index of this event in `DEFS`.
    fn index(&self) -> usize;
    /// The event's arguments as values, in order.
    fn args(&self) -> EventArgs;
    /// The event's declared severity.
    fn severity(&self) -> Severity {
        Self::DEFS
            .get(self.index())
            .map_or(Severity::Diagnostic, |d| d.severity)
    }
    /// The event at `index` in `DEFS` rebuilt from its arguments (the inverse of
    /// [`index`](Self::index) and [`args`](Self::args)): None if an argument is missing,
    /// has another type, or is extra.
    fn decode(index: usize, args: &[Value]) -> Option<Self>
    where
        Self: Sized;
}

/// A component's telemetry channels (implemented by [`telemetry!`](crate::telemetry)).
pub trait ChannelSet {
    /// The channels' descriptors.
    const DEFS: &'static [ChannelDef];
    /// One instance's telemetry slots: `[TlmSlot; N]` for `N` channels.
    type Slots: Copy + AsRef<[TlmSlot]> + AsMut<[TlmSlot]>;
    /// Empty slots (ids are filled in when the instance is stored).
    const SLOTS: Self::Slots;
    /// The index of this channel in `DEFS`.
    fn index(&self) -> usize;
    /// The value written, flattened.
    fn value(&self) -> TlmValue;
    /// Writes the value into `dst` (see [`TlmData::store`](crate::tlm::TlmData::store)):
    /// false, leaving `dst`, when `only_if_changed` and `dst` holds it bit for bit.
    fn store(&self, dst: &mut TlmValue, only_if_changed: bool) -> bool;
}

/// A component's parameters (implemented by [`params!`](crate::params)).
///
/// `params!` declares each parameter once: its local id, type, default, range and unit.
/// It generates the parameter enum (what `PRM_SET` hands the component's `set_param`,
/// after checking type and range), the descriptors, and the component's typed parameter
/// struct, named after the enum with an `s`, with the declared defaults:
///
/// ```
/// kernel::params! {
///     /// Parameters of a toy component.
///     pub enum ToyParam {
///         /// The gain.
///         Gain = 0x00: f64 = 1.0, range(0.0, 10.0),
///         /// The offset.
///         OffsetN = 0x01: f64 = -2.5, range(-50.0, 50.0) in "N",
///     }
/// }
/// use kernel::ParamSet;
/// assert_eq!(ToyParam::DEFS[0].default, kernel::Value::F64(1.0));
/// assert_eq!(ToyParam::DEFS[1].unit, "N");
/// let mut p = ToyParams::default();
/// assert_eq!((p.gain, p.offset_n), (1.0, -2.5));
/// p.apply(ToyParam::Gain(3.0));
/// assert_eq!(p.gain, 3.0);
/// let off = ToyParam::OffsetN(4.0);
/// assert_eq!((off.index(), off.value()), (1, kernel::Value::F64(4.0)));
/// assert_eq!(ToyParam::from_value(off.index(), &off.value()), Some(off));
/// ```
pub trait ParamSet: Sized {
    /// The parameters' descriptors.
    const DEFS: &'static [ParamDef];
    /// The parameter at `index` in `DEFS` with value `v`, if `v` has its type.
    fn from_value(index: usize, v: &Value) -> Option<Self>;
    /// The index of this parameter in `DEFS` (the inverse of [`from_value`](Self::from_value)).
    fn index(&self) -> usize;
    /// The value it carries.
    fn value(&self) -> Value;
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
    fn decode(_: u32, _: &[u8]) -> Result<Self, ArgError> {
        Err(ArgError::status(CmdStatus::InvalidOpcode))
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
    type Throttles = [u16; 0];
    const THROTTLES: [u16; 0] = [];
    fn index(&self) -> usize {
        match *self {}
    }
    fn args(&self) -> EventArgs {
        match *self {}
    }
    fn decode(_: usize, _: &[Value]) -> Option<Self> {
        None
    }
}

impl ChannelSet for NoChannels {
    const DEFS: &'static [ChannelDef] = &[];
    type Slots = [TlmSlot; 0];
    const SLOTS: [TlmSlot; 0] = [];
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
    fn index(&self) -> usize {
        match *self {}
    }
    fn value(&self) -> Value {
        match *self {}
    }
}

/// Decodes one postcard-encoded scalar of type `ty`, requiring that nothing follows it.
pub fn decode_scalar(ty: ValueType, bytes: &[u8]) -> Option<Value> {
    match take_scalar(ty, bytes) {
        Some((v, [])) => Some(v),
        _ => None,
    }
}

/// Decodes one postcard-encoded scalar of type `ty` from the front of `bytes`; returns it
/// and the bytes after it.
pub fn take_scalar(ty: ValueType, bytes: &[u8]) -> Option<(Value, &[u8])> {
    fn take<T: serde::de::DeserializeOwned + Into<Value>>(b: &[u8]) -> Option<(Value, &[u8])> {
        postcard::take_from_bytes::<T>(b)
            .ok()
            .map(|(v, rest)| (v.into(), rest))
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
