//! The framework core, as F Prime's `Fw`: components and their context, ports and the
//! topology's checks and descriptors, commands, events, telemetry and parameters (the
//! declaration macros and their descriptors), packets, time, values, bounded queues and
//! the bus. `no_std` and allocation-free; the services (`svc`) are built on it.

pub mod bus;
pub mod codec;
pub mod component;
pub mod defs;
mod macros;
pub mod packet;
pub mod ports;
pub mod queue;
pub mod time;
pub mod tlm;
// Build-time checks (const fns evaluated by the topology macro): an index out of bounds
// there is a compile error, never a run-time panic.
#[allow(clippy::indexing_slicing, clippy::cast_possible_truncation)]
pub mod topology;
pub mod value;
