//! The component framework kernel: F Prime's `Fw` and core `Svc` in Rust.
//!
//! A deployment is a set of *components* (plain structs implementing [`Component`]) wired
//! by a *static topology* (the [`topology!`] macro): instances with base ids, typed port
//! connections, rate groups and the kernel's services. See `ARCHITECTURE.md` at the
//! repository root for the concepts and how to add a component.
//!
//! The core (components, ports, commands, events, telemetry, parameters, time, packets)
//! is `no_std` and allocation-free; the `std` feature adds the wall clock, files,
//! the dictionary's JSON and the [`harness`] for component unit tests.
#![cfg_attr(not(feature = "std"), no_std)]

// The generated code names the kernel `::kernel`, here too.
extern crate self as kernel;

#[cfg(feature = "std")]
pub mod active;
pub mod bus;
pub mod component;
pub mod defs;
#[cfg(feature = "std")]
pub mod dictionary;
#[cfg(feature = "std")]
pub mod docs;
#[cfg(feature = "std")]
pub mod harness;
mod macros;
pub mod packet;
pub mod ports;
pub mod queue;
pub mod svc;
pub mod time;
pub mod tlm;
pub mod topology;
pub mod value;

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
