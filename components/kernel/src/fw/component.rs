//! Components and their context: the [`Component`] trait every component implements, the
//! [`Ctx`] handed to each handler (typed output ports, events, telemetry, responses, time),
//! and [`Slot`], the storage of one instance in a topology.
//!
//! Ports: a component's *output ports* are the variants of its `Out` enum, each carrying a
//! port number and a typed value; its *input ports* are its methods
//! `fn on_x(&mut self, ctx: &mut Ctx<Self>, port: PortNum, value: &T)` (sync) or
//! [`AsyncPort`] fields (async: queued, drained by the component when dispatched). The
//! topology's connections are generated code that moves each output to the connected input
//! with a direct, statically dispatched call: a type mismatch does not compile.

use crate::bus::{Bus, CmdResponse, EventRecord, ParamUpdate, TlmSlot};
use crate::defs::{
    ChannelSet, CmdStatus, CommandSet, EventSet, PRM_SET_BASE, ParamSet, THROTTLE_CLEAR,
    decode_scalar,
};
use crate::queue::Queue;
use crate::time::Time;

/// A port number within a port array.
pub type PortNum = usize;

/// Capacity of each component's outbox (messages sent between two routings).
pub const OUTBOX_CAPACITY: usize = 16;

/// The outbox holding a component's output-port messages until the topology routes them:
/// a linear buffer (the topology reads every message in place, by reference, and then
/// clears it: a large message is copied once, into the outbox, and never out of it).
/// Overflow is refused and counted.
#[derive(Debug)]
pub struct Outbox<O> {
    items: heapless::Vec<O, OUTBOX_CAPACITY>,
    dropped: u32,
    high_water: u16,
}

impl<O> Default for Outbox<O> {
    fn default() -> Self {
        Self::new()
    }
}

impl<O> Outbox<O> {
    /// An empty outbox.
    pub const fn new() -> Self {
        Self {
            items: heapless::Vec::new(),
            dropped: 0,
            high_water: 0,
        }
    }

    /// Appends a message; `false` (and counted) if the outbox is full.
    #[inline]
    pub fn push(&mut self, item: O) -> bool {
        match self.items.push(item) {
            Ok(()) => {
                let len = u16::try_from(self.items.len()).unwrap_or(u16::MAX);
                if len > self.high_water {
                    self.high_water = len;
                }
                true
            }
            Err(_) => {
                self.dropped = self.dropped.saturating_add(1);
                false
            }
        }
    }

    /// Takes the oldest message out (tests and tools; the topology reads in place with
    /// [`as_slice`](Self::as_slice) and then [`clear`](Self::clear)s).
    pub fn pop(&mut self) -> Option<O> {
        if self.items.is_empty() {
            None
        } else {
            Some(self.items.remove(0))
        }
    }

    /// The messages waiting, oldest first.
    #[inline(always)]
    pub fn as_slice(&self) -> &[O] {
        &self.items
    }

    /// Forgets every message (after they were routed).
    #[inline(always)]
    pub fn clear(&mut self) {
        self.items.clear();
    }

    /// Messages waiting.
    #[inline(always)]
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// True when no message waits.
    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The capacity.
    pub const fn capacity(&self) -> usize {
        OUTBOX_CAPACITY
    }

    /// Messages refused because the outbox was full.
    pub fn dropped(&self) -> u32 {
        self.dropped
    }

    /// The most messages it ever held at once.
    pub fn high_water(&self) -> usize {
        usize::from(self.high_water)
    }

    /// The messages waiting, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &O> {
        self.items.iter()
    }
}

/// How a component runs, as in F Prime.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ComponentKind {
    /// Called synchronously only; has no queue.
    Passive,
    /// Has bounded async input queues, drained when its rate group dispatches it.
    Queued,
    /// Has bounded async input queues and its own thread.
    Active,
}

impl ComponentKind {
    /// The kind's name in the dictionary.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Passive => "passive",
            Self::Queued => "queued",
            Self::Active => "active",
        }
    }
}

/// Identifies a command whose response is still to come (see [`CmdReply::Pending`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CmdToken {
    /// The command's global opcode.
    pub opcode: u32,
    /// The sender's sequence number.
    pub seq: u32,
}

/// What a command handler answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CmdReply {
    /// The command is finished with this status.
    Done(CmdStatus),
    /// The command goes on; the component answers later with [`Ctx::respond`].
    Pending,
}

/// A component: its output ports, commands, events, telemetry and parameters, and the
/// handlers the kernel calls. Input ports are the component's own methods.
pub trait Component: Sized {
    /// How the component runs.
    const KIND: ComponentKind;
    /// The output ports: an enum whose variants are `Port(PortNum, T)`.
    type Out;
    /// The commands (a [`commands!`](crate::commands) enum, or [`NoCommands`](crate::NoCommands)).
    type Cmd: CommandSet;
    /// The events (an [`events!`](crate::events) enum, or [`NoEvents`](crate::NoEvents)).
    type Event: EventSet;
    /// The telemetry channels (a [`telemetry!`](crate::telemetry) enum, or [`NoChannels`](crate::NoChannels)).
    type Tlm: ChannelSet;
    /// The parameters (a [`params!`](crate::params) enum, or [`NoParams`](crate::NoParams)).
    type Param: ParamSet;

    /// Called once when the topology is built, with the instance's place in it (name, base
    /// id, the deployment's connections), so that a component need not be told again what
    /// the topology already says (the health service's watched ports, an active
    /// component's thread).
    fn wired(&mut self, _wiring: &crate::ports::Wiring) {}

    /// The rate-group input: called once per activation of the component's rate group.
    fn schedule(&mut self, _ctx: &mut Ctx<'_, Self>) {}

    /// Drains the async input queues (queued and active components).
    fn dispatch(&mut self, _ctx: &mut Ctx<'_, Self>) {}

    /// Executes a decoded command.
    fn command(&mut self, _ctx: &mut Ctx<'_, Self>, _cmd: Self::Cmd, _token: CmdToken) -> CmdReply {
        CmdReply::Done(CmdStatus::InvalidOpcode)
    }

    /// Called after `EVENT_THROTTLE_CLEAR` cleared this instance's throttles (a proxy
    /// passes it on to where its events are really emitted).
    fn throttles_cleared(&mut self, _ctx: &mut Ctx<'_, Self>) {}

    /// Applies a parameter value that is already known to be within its declared range.
    /// Return an error to refuse it (e.g. inconsistent with another parameter).
    fn set_param(&mut self, _ctx: &mut Ctx<'_, Self>, _p: Self::Param) -> Result<(), CmdStatus> {
        Ok(())
    }
}

/// What a handler can do besides changing its own state: send on its output ports, emit
/// events and telemetry, answer commands, read the time.
pub struct Ctx<'a, C: Component> {
    base: u32,
    out: &'a mut Outbox<C::Out>,
    tlm: &'a mut [TlmSlot],
    throttle: &'a mut [u16],
    bus: &'a mut Bus,
}

impl<'a, C: Component> Ctx<'a, C> {
    /// A context over an instance's storage. `tlm` and `throttle` have one entry per
    /// channel and per event of `C`, in declaration order.
    pub fn new(
        base: u32,
        out: &'a mut Outbox<C::Out>,
        tlm: &'a mut [TlmSlot],
        throttle: &'a mut [u16],
        bus: &'a mut Bus,
    ) -> Self {
        Self {
            base,
            out,
            tlm,
            throttle,
            bus,
        }
    }

    /// The current time.
    pub fn now(&self) -> Time {
        self.bus.now
    }

    /// The instance's base id.
    pub fn base_id(&self) -> u32 {
        self.base
    }

    /// Sends a message on an output port. Returns `false` (and counts a drop) if the
    /// outbox is full.
    pub fn send(&mut self, msg: C::Out) -> bool {
        self.bus.touch();
        let ok = self.out.push(msg);
        if !ok {
            self.bus.drops.outbox = self.bus.drops.outbox.saturating_add(1);
        }
        ok
    }

    /// Emits an event (unless its throttle is exhausted).
    pub fn event(&mut self, ev: C::Event) {
        let i = ev.index();
        let Some(def) = C::Event::DEFS.get(i) else {
            return;
        };
        if def.throttle > 0 {
            let Some(count) = self.throttle.get_mut(i) else {
                return;
            };
            if *count >= def.throttle {
                self.bus.drops.throttled = self.bus.drops.throttled.saturating_add(1);
                return;
            }
            *count += 1;
        }
        let rec = EventRecord {
            id: self.base + def.local,
            severity: def.severity,
            time: self.bus.now,
            args: ev.args(),
        };
        self.bus.touch();
        self.bus.events.push(rec);
    }

    /// Writes a telemetry channel (a scalar write stores one scalar; a structured one its
    /// scalars in place; `on_change` compares bit for bit first). Always inlined: at a
    /// call site the channel is known, so the write folds to that channel's stores.
    #[inline(always)]
    pub fn tlm(&mut self, ch: C::Tlm) {
        let i = ch.index();
        let (Some(def), Some(slot)) = (C::Tlm::DEFS.get(i), self.tlm.get_mut(i)) else {
            return;
        };
        if !ch.store(&mut slot.value, def.on_change && slot.valid) {
            return;
        }
        slot.time = self.bus.now;
        slot.valid = true;
        slot.updated = true;
    }

    /// Writes telemetry slot `index` directly (for proxies re-emitting another thread's
    /// telemetry).
    #[cfg(feature = "std")]
    pub(crate) fn tlm_slot(&mut self, index: usize, value: crate::tlm::TlmValue, time: Time) {
        if let Some(slot) = self.tlm.get_mut(index) {
            slot.value = value;
            slot.time = time;
            slot.valid = true;
            slot.updated = true;
        }
    }

    /// Answers a command that was left [`CmdReply::Pending`].
    pub fn respond(&mut self, token: CmdToken, status: CmdStatus) {
        self.bus.touch();
        self.bus.responses.push(CmdResponse {
            opcode: token.opcode,
            seq: token.seq,
            status,
        });
    }

    /// Clears all of this component's event throttles.
    pub fn clear_throttles(&mut self) {
        self.throttle.iter_mut().for_each(|t| *t = 0);
    }

    /// The bus, for the kernel's services (event log, parameter database, health).
    pub fn bus(&mut self) -> &mut Bus {
        self.bus
    }
}

/// Runs one command addressed to component `c`: decodes it (INVALID_OPCODE, FORMAT_ERROR),
/// handles the kernel's per-component commands (`PRM_SET` with range validation,
/// `EVENT_THROTTLE_CLEAR`), or calls [`Component::command`]. A finished command's response
/// goes onto the bus.
pub fn run_command<C: Component>(
    c: &mut C,
    ctx: &mut Ctx<'_, C>,
    opcode: u32,
    seq: u32,
    args: &[u8],
) -> CmdReply {
    let token = CmdToken { opcode, seq };
    let reply = match opcode.checked_sub(ctx.base) {
        None => CmdReply::Done(CmdStatus::InvalidOpcode),
        Some(THROTTLE_CLEAR) if args.is_empty() => {
            ctx.clear_throttles();
            c.throttles_cleared(ctx);
            CmdReply::Done(CmdStatus::Ok)
        }
        Some(THROTTLE_CLEAR) => CmdReply::Done(CmdStatus::FormatError),
        Some(local)
            if local >= PRM_SET_BASE
                && ((local - PRM_SET_BASE) as usize) < C::Param::DEFS.len() =>
        {
            CmdReply::Done(set_param_cmd(c, ctx, (local - PRM_SET_BASE) as usize, args))
        }
        Some(local) => match C::Cmd::decode(local, args) {
            Ok(cmd) => c.command(ctx, cmd, token),
            Err(e) => {
                if let Some(i) = e.arg {
                    arg_invalid::<C>(ctx, opcode, local, i, args);
                }
                CmdReply::Done(e.status)
            }
        },
    };
    if let CmdReply::Done(status) = reply {
        ctx.respond(token, status);
    }
    reply
}

/// Emits the kernel's `COMMAND_ARG_INVALID` event for argument `i` of command `local`.
fn arg_invalid<C: Component>(ctx: &mut Ctx<'_, C>, opcode: u32, local: u32, i: u8, args: &[u8]) {
    let Some(def) = C::Cmd::DEFS.iter().find(|d| d.local == local) else {
        return;
    };
    let Some(arg) = def.args.get(usize::from(i)) else {
        return;
    };
    let (lo, hi) = arg
        .range
        .map_or((f64::NAN, f64::NAN), |(a, b)| (a.as_f64(), b.as_f64()));
    // The offending value, decoded again as the scalars before it (all ranged arguments
    // are scalars; unranged ones before it are skipped by re-decoding the prefix).
    let value = nth_scalar(def.args, usize::from(i), args).unwrap_or(f64::NAN);
    let mut ev = crate::defs::EventArgs::new();
    for v in [
        crate::Value::U32(opcode),
        crate::Value::U8(i),
        crate::Value::F64(value),
        crate::Value::F64(lo),
        crate::Value::F64(hi),
    ] {
        let _ = ev.push(v);
    }
    let rec = EventRecord {
        id: ctx.base + crate::defs::ARG_INVALID_EVENT,
        severity: crate::defs::ARG_INVALID_DEF.severity,
        time: ctx.bus.now,
        args: ev,
    };
    ctx.bus.touch();
    ctx.bus.events.push(rec);
}

/// The value of argument `n` of a command whose arguments before it are scalars, as f64.
fn nth_scalar(defs: &[crate::ArgDef], n: usize, mut bytes: &[u8]) -> Option<f64> {
    for (k, d) in defs.iter().enumerate() {
        let ty = crate::value::ValueType::from_name(d.ty)?;
        let (v, rest) = crate::defs::take_scalar(ty, bytes)?;
        if k == n {
            return Some(v.as_f64());
        }
        bytes = rest;
    }
    None
}

fn set_param_cmd<C: Component>(
    c: &mut C,
    ctx: &mut Ctx<'_, C>,
    index: usize,
    args: &[u8],
) -> CmdStatus {
    let Some(def) = C::Param::DEFS.get(index) else {
        return CmdStatus::InvalidOpcode;
    };
    let Some(value) = decode_scalar(def.ty, args) else {
        return CmdStatus::FormatError;
    };
    if !value.in_range(&def.min, &def.max) {
        let mut ev = crate::defs::EventArgs::new();
        for v in [
            crate::Value::U32(ctx.base + PRM_SET_BASE + crate::value::sat_u32(index)),
            crate::Value::U8(0),
            crate::Value::F64(value.as_f64()),
            crate::Value::F64(def.min.as_f64()),
            crate::Value::F64(def.max.as_f64()),
        ] {
            let _ = ev.push(v);
        }
        ctx.bus.touch();
        ctx.bus.events.push(EventRecord {
            id: ctx.base + crate::defs::ARG_INVALID_EVENT,
            severity: crate::defs::ARG_INVALID_DEF.severity,
            time: ctx.bus.now,
            args: ev,
        });
        return CmdStatus::ValidationError;
    }
    match apply_param(c, ctx, index, value) {
        Ok(()) => {
            ctx.bus.params.push(ParamUpdate {
                id: ctx.base + def.local,
                value,
            });
            CmdStatus::Ok
        }
        Err(s) => s,
    }
}

/// Checks `value` against parameter `index`'s type and range, then gives it to the
/// component. Used by `PRM_SET` and when loading parameters at start-up.
pub fn apply_param<C: Component>(
    c: &mut C,
    ctx: &mut Ctx<'_, C>,
    index: usize,
    value: crate::Value,
) -> Result<(), CmdStatus> {
    let def = C::Param::DEFS.get(index).ok_or(CmdStatus::InvalidOpcode)?;
    if value.ty() != def.ty {
        return Err(CmdStatus::FormatError);
    }
    if !value.in_range(&def.min, &def.max) {
        return Err(CmdStatus::ValidationError);
    }
    let p = C::Param::from_value(index, &value).ok_or(CmdStatus::FormatError)?;
    c.set_param(ctx, p)
}

/// An async input port: a bounded queue of `(port number, value)` that the component
/// drains in [`Component::dispatch`]. Overflow is counted on the bus by the sender's side.
pub type AsyncPort<T, const N: usize> = Queue<(PortNum, T), N>;

/// The storage of one instance in a topology: the component, its outbox, its telemetry
/// slots and its event throttle counters (sized by the component's own declarations, so a
/// generic component needs no const-generic arithmetic).
pub struct Slot<C: Component> {
    /// The component.
    pub comp: C,
    /// Messages sent and not yet routed.
    pub out: Outbox<C::Out>,
    /// The latest value of each channel.
    pub tlm: <C::Tlm as ChannelSet>::Slots,
    /// How many times each event was emitted since its throttle was cleared.
    pub throttle: <C::Event as EventSet>::Throttles,
    /// The instance's base id.
    pub base: u32,
}

impl<C: Component> Slot<C> {
    /// Stores `comp` as the instance with base id `base`.
    pub fn new(comp: C, base: u32) -> Self {
        let mut tlm = <C::Tlm as ChannelSet>::SLOTS;
        for (slot, def) in tlm.as_mut().iter_mut().zip(C::Tlm::DEFS) {
            slot.id = base + def.local;
        }
        Self {
            comp,
            out: Outbox::new(),
            tlm,
            throttle: <C::Event as EventSet>::THROTTLES,
            base,
        }
    }

    /// The component and a context over this instance's storage and `bus`.
    pub fn split<'a>(&'a mut self, bus: &'a mut Bus) -> (&'a mut C, Ctx<'a, C>) {
        let Self {
            comp,
            out,
            tlm,
            throttle,
            base,
        } = self;
        (
            comp,
            Ctx::new(*base, out, tlm.as_mut(), throttle.as_mut(), bus),
        )
    }

    /// This instance's telemetry slots.
    pub fn telemetry(&self) -> &[TlmSlot] {
        self.tlm.as_ref()
    }

    /// This instance's telemetry slots, mutable (for the telemetry service's packing).
    pub fn telemetry_mut(&mut self) -> &mut [TlmSlot] {
        self.tlm.as_mut()
    }
}
