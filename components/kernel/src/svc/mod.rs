//! The kernel's services (F Prime's core `Svc`): command dispatcher, event log, telemetry
//! channel service, parameter database, rate groups, health, the command sequencer, and
//! the ground links (the native one, `link`, and F Prime's, `fprime`).
//! Each is an ordinary component, tested through the harness; the traits below are the
//! hooks through which a topology hands them the bus.

pub mod dispatcher;
#[cfg(feature = "std")]
pub mod driver;
pub mod event_log;
pub mod fprime;
pub mod health;
pub mod link;
pub mod param_db;
pub mod rate_group;
pub mod sequencer;
pub mod tlm_chan;

use crate::bus::{CmdResponse, EventRecord, ParamUpdate, TlmSlot};
use crate::component::{Component, Ctx, Outbox, PortNum};
use crate::packet::CommandPacket;
use crate::time::Time;
use crate::value::Value;

/// The most commands the topology dispatches in one routing pass.
pub const MAX_COMMANDS_PER_PASS: usize = 8;

/// The command dispatcher's hooks.
pub trait DispatchService: Component {
    /// Queues a command that came in on input port `port`; `false` if the queue is full.
    fn accept(&mut self, port: PortNum, cmd: CommandPacket) -> bool;
    /// The next command to dispatch, with the port it came in on.
    fn next(&mut self) -> Option<(PortNum, CommandPacket)>;
    /// Called after the topology ran `cmd` (`found`: some instance owns its opcode).
    fn dispatched(
        &mut self,
        ctx: &mut Ctx<'_, Self>,
        port: PortNum,
        cmd: &CommandPacket,
        found: bool,
    );
    /// A command's response.
    fn on_response(&mut self, ctx: &mut Ctx<'_, Self>, r: &CmdResponse);
}

/// The event log's hook.
pub trait EventService: Component {
    /// An event from anywhere in the deployment.
    fn on_event(&mut self, ctx: &mut Ctx<'_, Self>, e: &EventRecord);
}

/// The telemetry channel service's hooks.
pub trait TelemetryService: Component {
    /// True when a packing of the deployment's channels is due.
    fn wants_pack(&self) -> bool;
    /// Packs the updated channels among `slots` into packets sent on `out`.
    fn pack<'s>(
        &mut self,
        out: &mut Outbox<Self::Out>,
        now: Time,
        slots: impl Iterator<Item = &'s mut TlmSlot>,
    );
}

/// The parameter database's hooks.
pub trait ParamService: Component {
    /// Loads the stored parameters (at start-up).
    fn load(&mut self, ctx: &mut Ctx<'_, Self>);
    /// The stored value of parameter `id`, if any.
    fn value(&self, id: u32) -> Option<Value>;
    /// Stages a value a component accepted.
    fn stage(&mut self, ctx: &mut Ctx<'_, Self>, p: ParamUpdate);
    /// A stored value of parameter `id` was refused by its component at load (wrong type,
    /// out of range, or refused): the default is in effect instead.
    fn rejected(&mut self, ctx: &mut Ctx<'_, Self>, id: u32);
}

/// What one rate group recorded of its cycles so far (cumulative), as the rate-group
/// service reads it (the group may run on another thread: `kernel::cross::SharedStats`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GroupStats {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles that ran longer than the group's period.
    pub slips: u32,
    /// The longest cycle (ns).
    pub max_ns: u64,
    /// The last slipping cycle's length (ns).
    pub last_slip_ns: u64,
    /// Deadlines the wall-clock driver skipped (the group's thread woke a whole period late).
    pub deadline_misses: u64,
    /// The group's period (ns).
    pub period_ns: u64,
    /// The OS error with which real-time scheduling was refused to the group's thread
    /// (0: granted or not asked).
    pub realtime_refused: i32,
}

/// The rate-group service's hook.
pub trait RateGroupService: Component {
    /// Rate group `group` reports what it recorded so far (called once a cycle of the
    /// service's own group, for every group).
    fn report(&mut self, ctx: &mut Ctx<'_, Self>, group: usize, stats: GroupStats);
}
