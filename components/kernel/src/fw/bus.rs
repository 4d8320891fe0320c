//! The bus: what components emit besides their typed output ports (events, command
//! responses, parameter updates, telemetry slots) and the counters of anything dropped.
//! One per rate group (and one per test harness); the services drain it.

use crate::defs::{CmdStatus, EventArgs, Severity};
use crate::queue::Queue;
use crate::time::Time;
use crate::tlm::TlmValue;
use crate::value::Value;
use serde::{Deserialize, Serialize};

/// Capacity of the event bus (events between two drains by the event log).
pub const EVENT_BUS_CAPACITY: usize = 64;
/// Capacity of the command-response bus.
pub const RESPONSE_BUS_CAPACITY: usize = 16;
/// Capacity of the parameter-update bus.
pub const PARAM_BUS_CAPACITY: usize = 16;

/// One occurrence of an event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventRecord {
    /// Global event id (instance base id + local id).
    pub id: u32,
    /// Its severity.
    pub severity: Severity,
    /// When it happened.
    pub time: Time,
    /// Its arguments, in the order of its format string.
    pub args: EventArgs,
}

/// The response to one command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CmdResponse {
    /// The command's global opcode.
    pub opcode: u32,
    /// The sequence number the sender gave the command.
    pub seq: u32,
    /// How it ended.
    pub status: CmdStatus,
}

/// A parameter value accepted by its component (for the parameter database to stage).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamUpdate {
    /// Global parameter id.
    pub id: u32,
    /// The new value.
    pub value: Value,
}

/// The latest value of one telemetry channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TlmSlot {
    /// Global channel id.
    pub id: u32,
    /// The latest value (flattened; empty until written).
    pub value: TlmValue,
    /// When it was written.
    pub time: Time,
    /// A value was ever written.
    pub valid: bool,
    /// Written since the channel service last packed it.
    pub updated: bool,
}

impl TlmSlot {
    /// An empty slot for channel `id`.
    pub const fn new(id: u32) -> Self {
        Self {
            id,
            value: TlmValue::new(),
            time: Time::zero(crate::time::TimeBase::None),
            valid: false,
            updated: false,
        }
    }
}

/// Counts of things dropped or refused anywhere in the deployment. Never silent: the health
/// service reports them as telemetry and raises an event when one grows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DropCounters {
    /// Output-port messages dropped because a component's outbox was full.
    pub outbox: u32,
    /// Messages sent on an output port number that is not connected.
    pub unconnected: u32,
    /// Messages dropped because an async input queue was full.
    pub async_queue: u32,
    /// Events suppressed by their throttle.
    pub throttled: u32,
    /// Routing passes cut short by the pass bound (a message loop between components).
    pub routing_bound: u32,
}

impl DropCounters {
    /// The field-wise (saturating) sum of two sets of counters.
    pub fn plus(&self, o: &Self) -> Self {
        Self {
            outbox: self.outbox.saturating_add(o.outbox),
            unconnected: self.unconnected.saturating_add(o.unconnected),
            async_queue: self.async_queue.saturating_add(o.async_queue),
            throttled: self.throttled.saturating_add(o.throttled),
            routing_bound: self.routing_bound.saturating_add(o.routing_bound),
        }
    }
}

/// The bus shared by the components of one rate group (one per group: a group's thread
/// touches only its own; what crosses goes through `kernel::cross`).
#[derive(Debug, Default)]
pub struct Bus {
    /// The current time, set by the scheduler before each slot.
    pub now: Time,
    /// Events waiting for the event log.
    pub events: Queue<EventRecord, EVENT_BUS_CAPACITY>,
    /// Command responses waiting for the dispatcher.
    pub responses: Queue<CmdResponse, RESPONSE_BUS_CAPACITY>,
    /// Parameter updates waiting for the parameter database.
    pub params: Queue<ParamUpdate, PARAM_BUS_CAPACITY>,
    /// Everything dropped so far.
    pub drops: DropCounters,
    /// The other rate groups' drops (sum), as they last published them (each group has
    /// its own bus; the topology refreshes this at the start of each cycle).
    pub remote: DropCounters,
    /// The sum of the other groups' drop-counter versions when `remote` was last summed.
    pub remote_version: u32,
    /// Counts every message, event, response and parameter update put anywhere for
    /// routing (wrapping): the topology routes again only while it changes.
    pub activity: u32,
}

impl Bus {
    /// Notes that something was put somewhere for routing.
    pub fn touch(&mut self) {
        self.activity = self.activity.wrapping_add(1);
    }

    /// An empty bus at time zero.
    pub fn new() -> Self {
        Self::default()
    }

    /// This bus's drop counters plus the other rate groups' (what the health service
    /// reports for the whole deployment).
    pub fn all_drops(&self) -> DropCounters {
        self.drops.plus(&self.remote)
    }

    /// All drop counts of this bus, including its queues' own overflows, as one total
    /// (this rate group's; the deployment's `total_dropped` sums every group's).
    pub fn total_dropped(&self) -> u64 {
        let d = &self.drops;
        [
            d.outbox,
            d.unconnected,
            d.async_queue,
            d.routing_bound,
            self.events.dropped(),
            self.responses.dropped(),
            self.params.dropped(),
        ]
        .iter()
        .map(|&x| u64::from(x))
        .sum()
    }
}
