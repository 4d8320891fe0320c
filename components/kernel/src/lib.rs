//! The component framework kernel: F Prime's `Fw` and core `Svc` in Rust.
//!
//! A deployment is a set of *components* (plain structs implementing [`Component`]) wired
//! by a *static topology* (the [`topology!`] macro): instances with base ids, typed port
//! connections, rate groups and the kernel's services. See `ARCHITECTURE.md` at the
//! repository root for the concepts and how to add a component.
//!
//! Three layers, as F Prime separates them: [`fw`], the core (components, ports, the
//! topology's checks, commands, events, telemetry, parameters, time, packets; `no_std`
//! and allocation-free); [`svc`], the services built on it (dispatcher, event log,
//! telemetry, parameters, rate groups, health, sequencer, framing); and, with the `std`
//! feature, the tools around them: active components on threads, the wall-clock driver,
//! the dictionary's JSON (native and F Prime's), the README generator and the [`harness`] for component unit
//! tests. The core's modules are also re-exported at the crate's root
//! (`kernel::component`, `kernel::packet`, ...).
#![cfg_attr(not(feature = "std"), no_std)]
// Flight code: an index that can fail or a cast that can truncate must be rewritten or
// allowed with its reason.
#![cfg_attr(
    not(test),
    warn(clippy::indexing_slicing, clippy::cast_possible_truncation)
)]

// The generated code names the kernel `::kernel`, here too.
extern crate self as kernel;

pub mod fw;
pub mod svc;

#[cfg(feature = "std")]
pub mod active;
#[cfg(feature = "std")]
pub mod cross;
#[cfg(feature = "std")]
#[allow(unsafe_code)]
pub mod rt;
// The std tools below run off the flight run path, over the static descriptors.
#[cfg(feature = "std")]
#[allow(clippy::indexing_slicing, clippy::cast_possible_truncation)]
pub mod dictionary;
#[cfg(feature = "std")]
#[allow(clippy::indexing_slicing, clippy::cast_possible_truncation)]
pub mod docs;
#[cfg(feature = "std")]
#[allow(clippy::indexing_slicing, clippy::cast_possible_truncation)]
pub mod fprime_dict;
#[cfg(feature = "std")]
#[allow(clippy::indexing_slicing, clippy::cast_possible_truncation)]
pub mod harness;

pub use fw::{bus, codec, component, defs, packet, ports, queue, time, tlm, topology, value};

pub use bus::{Bus, TlmSlot};
pub use component::{CmdReply, Component, ComponentKind, Ctx, Outbox, PortNum};
pub use defs::{
    ArgDef, ChannelDef, ChannelSet, CmdStatus, CommandDef, CommandSet, EventDef, EventSet,
    NoChannels, NoCommands, NoEvents, NoParams, ParamDef, ParamSet, Severity,
};
pub use kernel_macros::{params, topology};
pub use ports::Ports;
pub use queue::Queue;
pub use time::{Clock, SimClock, Time, TimeBase};
pub use tlm::{Pose, Quat, TlmData, TlmType, TlmValue, Vec3};
pub use value::{Scalar, Value, ValueType};

#[doc(hidden)]
pub mod __private {
    pub use heapless;
    pub use postcard;
    pub use serde;
}
