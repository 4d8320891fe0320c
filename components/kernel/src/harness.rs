//! The unit-test harness: builds one component alone, every output port recorded and
//! every input invocable. A test invokes inputs (by handler and port number), sends
//! commands and checks their responses, sets the time, drains queues, and reads the
//! ordered history of everything the component sent — with port numbers — and the events
//! and telemetry it emitted, by name and value.
//!
//! ```
//! use kernel::harness::Harness;
//! use kernel::svc::dispatcher::{Dispatcher, DispatcherCmd};
//! use kernel::CmdStatus;
//! let mut h = Harness::new(Dispatcher::new());
//! assert_eq!(h.command(DispatcherCmd::Noop {}), Some(CmdStatus::Ok));
//! ```
#![allow(clippy::panic, clippy::expect_used, clippy::unwrap_used)]

use crate::bus::{Bus, CmdResponse, EventRecord, ParamUpdate, TlmSlot};
use crate::component::{CmdReply, Component, Ctx, Outbox, run_command};
use crate::defs::{
    ChannelSet, CmdStatus, CommandSet, EventSet, PRM_SET_BASE, ParamSet, THROTTLE_CLEAR,
    encode_scalar,
};
use crate::time::{Time, TimeBase};
use crate::tlm::{TlmData, TlmValue};
use crate::value::Value;

/// One entry of a harness's history.
#[derive(Clone, Debug, PartialEq)]
pub enum Record<O> {
    /// A message on an output port (the variant carries the port number).
    Sent(O),
    /// An event.
    Event(EventRecord),
    /// A telemetry write that changed the channel's slot.
    Tlm {
        /// Channel name.
        name: &'static str,
        /// Value written (flattened).
        value: TlmValue,
        /// Time tag.
        time: Time,
    },
    /// A command response.
    Response(CmdResponse),
    /// A parameter value accepted by the component.
    Param(ParamUpdate),
}

/// A component under test, with every port mocked.
pub struct Harness<C: Component> {
    /// The component under test.
    pub comp: C,
    /// The bus the component writes to (services' tests read and fill it directly).
    pub bus: Bus,
    out: Outbox<C::Out>,
    tlm: Vec<TlmSlot>,
    throttle: Vec<u16>,
    base: u32,
    history: Vec<Record<C::Out>>,
    seq: u32,
}

impl<C: Component> Harness<C> {
    /// A harness around `comp` with base id 0x1000, at simulated time zero.
    pub fn new(comp: C) -> Self {
        Self::with_base(comp, 0x1000)
    }

    /// A harness around `comp` with base id `base`.
    pub fn with_base(comp: C, base: u32) -> Self {
        let tlm = C::Tlm::DEFS
            .iter()
            .map(|d| TlmSlot::new(base + d.local))
            .collect();
        let mut bus = Bus::new();
        bus.now = Time::zero(TimeBase::Sim);
        Self {
            comp,
            bus,
            out: Outbox::new(),
            tlm,
            throttle: vec![0; C::Event::DEFS.len()],
            base,
            history: Vec::new(),
            seq: 0,
        }
    }

    /// The instance base id.
    pub fn base(&self) -> u32 {
        self.base
    }

    /// Sets the time the component sees.
    pub fn set_time(&mut self, t: Time) {
        self.bus.now = t;
    }

    /// Sets the (simulated) time in seconds.
    pub fn set_time_s(&mut self, s: f64) {
        self.bus.now = Time::from_micros(TimeBase::Sim, (s * 1e6).round() as u64);
    }

    /// Advances the time by `us` microseconds.
    pub fn advance_us(&mut self, us: u64) {
        self.bus.now = self.bus.now.add_micros(us);
    }

    /// Calls `f` with the component and its context — the way to invoke an input port:
    /// `h.invoke(|c, ctx| c.on_state(ctx, 0, &state))`. Records what it emitted.
    pub fn invoke<R>(&mut self, f: impl FnOnce(&mut C, &mut Ctx<'_, C>) -> R) -> R {
        let r = {
            let mut ctx = Ctx::new(
                self.base,
                &mut self.out,
                &mut self.tlm,
                &mut self.throttle,
                &mut self.bus,
            );
            f(&mut self.comp, &mut ctx)
        };
        self.collect();
        r
    }

    /// Invokes the rate-group input once.
    pub fn schedule(&mut self) {
        self.invoke(|c, ctx| c.schedule(ctx));
    }

    /// Drains the component's async queues (deterministically, now).
    pub fn dispatch(&mut self) {
        self.invoke(|c, ctx| c.dispatch(ctx));
    }

    /// Sends a command through the same decoding path as the flight dispatcher; returns
    /// its status, or `None` if the component left it pending.
    pub fn command(&mut self, cmd: C::Cmd) -> Option<CmdStatus> {
        let mut buf = [0u8; 256];
        let n = cmd
            .encode_args(&mut buf)
            .expect("command arguments fit 256 bytes");
        self.command_raw(cmd.local(), &buf[..n])
    }

    /// Sends a command by local opcode with raw argument bytes.
    pub fn command_raw(&mut self, local: u32, args: &[u8]) -> Option<CmdStatus> {
        self.seq += 1;
        let (op, seq) = (self.base + local, self.seq);
        let reply = self.invoke(|c, ctx| run_command(c, ctx, op, seq, args));
        match reply {
            CmdReply::Done(s) => Some(s),
            CmdReply::Pending => None,
        }
    }

    /// Sets a parameter by name through its `PRM_SET` command; returns the status.
    pub fn set_param(&mut self, name: &str, value: Value) -> CmdStatus {
        let i = C::Param::DEFS
            .iter()
            .position(|d| d.name == name)
            .unwrap_or_else(|| panic!("no parameter named {name}"));
        let mut buf = [0u8; 16];
        let n = encode_scalar(&value, &mut buf).expect("a scalar fits 16 bytes");
        self.command_raw(PRM_SET_BASE + i as u32, &buf[..n])
            .expect("PRM_SET never pends")
    }

    /// Gives the component every parameter's default, as a topology does at start-up.
    pub fn load_defaults(&mut self) {
        for (i, def) in C::Param::DEFS.iter().enumerate() {
            let v = def.default;
            self.invoke(|c, ctx| crate::component::apply_param(c, ctx, i, v))
                .unwrap_or_else(|e| panic!("default of {} refused: {e:?}", def.name));
        }
    }

    /// Clears the event throttles through the kernel's command.
    pub fn clear_throttles(&mut self) -> Option<CmdStatus> {
        self.command_raw(THROTTLE_CLEAR, &[])
    }

    fn collect(&mut self) {
        while let Some(o) = self.out.pop() {
            self.history.push(Record::Sent(o));
        }
        while let Some(e) = self.bus.events.pop() {
            self.history.push(Record::Event(e));
        }
        for (slot, def) in self.tlm.iter_mut().zip(C::Tlm::DEFS) {
            if slot.updated {
                slot.updated = false;
                self.history.push(Record::Tlm {
                    name: def.name,
                    value: slot.value,
                    time: slot.time,
                });
            }
        }
        while let Some(r) = self.bus.responses.pop() {
            self.history.push(Record::Response(r));
        }
        while let Some(p) = self.bus.params.pop() {
            self.history.push(Record::Param(p));
        }
    }

    /// Everything recorded, in order.
    pub fn history(&self) -> &[Record<C::Out>] {
        &self.history
    }

    /// Forgets the history.
    pub fn clear_history(&mut self) {
        self.history.clear();
    }

    /// The output-port messages, in the order sent.
    pub fn sent(&self) -> Vec<&C::Out> {
        self.pick(|r| match r {
            Record::Sent(x) => Some(x),
            _ => None,
        })
    }

    /// Takes the output-port messages out of the history.
    pub fn take_sent(&mut self) -> Vec<C::Out> {
        let mut sent = Vec::new();
        for r in std::mem::take(&mut self.history) {
            match r {
                Record::Sent(o) => sent.push(o),
                other => self.history.push(other),
            }
        }
        sent
    }

    /// The entries of one kind of record, in order.
    fn pick<'a, T>(&'a self, f: impl Fn(&'a Record<C::Out>) -> Option<&'a T>) -> Vec<&'a T> {
        self.history.iter().filter_map(f).collect()
    }

    /// The events, in order.
    pub fn events(&self) -> Vec<&EventRecord> {
        self.pick(|r| match r {
            Record::Event(x) => Some(x),
            _ => None,
        })
    }

    /// The name of an event of this component.
    pub fn event_name(&self, e: &EventRecord) -> &'static str {
        C::Event::DEFS
            .iter()
            .chain(core::iter::once(&crate::defs::ARG_INVALID_DEF))
            .find(|d| self.base + d.local == e.id)
            .map_or("?", |d| d.name)
    }

    /// The names of the events, in order.
    pub fn event_names(&self) -> Vec<&'static str> {
        self.events()
            .into_iter()
            .map(|e| self.event_name(e))
            .collect()
    }

    /// The events named `name`, in order.
    pub fn events_named(&self, name: &str) -> Vec<&EventRecord> {
        self.events()
            .into_iter()
            .filter(|e| self.event_name(e) == name)
            .collect()
    }

    /// Panics (listing the whole history) unless an event named `name` was emitted.
    #[track_caller]
    pub fn assert_event(&self, name: &str) -> &EventRecord {
        match self.events_named(name).last() {
            Some(e) => e,
            None => panic!("no event {name}; events were {:?}", self.event_names()),
        }
    }

    /// Panics unless no event named `name` was emitted.
    #[track_caller]
    pub fn assert_no_event(&self, name: &str) {
        assert!(
            self.events_named(name).is_empty(),
            "unexpected event {name}; events were {:?}",
            self.event_names()
        );
    }

    fn channel_index(name: &str) -> usize {
        C::Tlm::DEFS
            .iter()
            .position(|d| d.name == name)
            .unwrap_or_else(|| panic!("no channel named {name}"))
    }

    /// The values written to scalar channel `name`, in order (panics for a structured
    /// channel: use [`tlm_values`](Self::tlm_values)).
    #[track_caller]
    pub fn tlm_history(&self, name: &str) -> Vec<Value> {
        let i = Self::channel_index(name);
        assert!(
            C::Tlm::DEFS.get(i).is_some_and(|d| d.ty.is_scalar()),
            "channel {name} is not a scalar"
        );
        self.tlm_values(name)
            .iter()
            .filter_map(TlmValue::as_scalar)
            .collect()
    }

    /// The values written to channel `name` (any shape, flattened), in order.
    pub fn tlm_values(&self, name: &str) -> Vec<TlmValue> {
        Self::channel_index(name);
        self.history
            .iter()
            .filter_map(|r| match r {
                Record::Tlm { name: n, value, .. } if *n == name => Some(*value),
                _ => None,
            })
            .collect()
    }

    /// The latest value of scalar channel `name`, if it was ever written (None for a
    /// structured channel: use [`tlm_as`](Self::tlm_as) or [`tlm_value`](Self::tlm_value)).
    pub fn tlm(&self, name: &str) -> Option<Value> {
        self.tlm_value(name).and_then(|v| v.as_scalar())
    }

    /// The latest value of channel `name` (any shape, flattened), if it was ever written.
    pub fn tlm_value(&self, name: &str) -> Option<TlmValue> {
        let i = Self::channel_index(name);
        self.tlm.get(i).filter(|s| s.valid).map(|s| s.value)
    }

    /// The latest value of channel `name` as `T` (e.g. `[f64; 7]`, `Pose`); panics if it
    /// was never written or does not have `T`'s shape.
    #[track_caller]
    pub fn tlm_as<T: TlmData>(&self, name: &str) -> T {
        let v = self
            .tlm_value(name)
            .unwrap_or_else(|| panic!("channel {name} never written"));
        v.to::<T>()
            .unwrap_or_else(|| panic!("channel {name} holds {v:?}, not a {}", T::TYPE))
    }

    /// The latest value of channel `name` as `f64` (panics if never written).
    #[track_caller]
    pub fn tlm_f64(&self, name: &str) -> f64 {
        self.tlm(name)
            .unwrap_or_else(|| panic!("channel {name} never written"))
            .as_f64()
    }

    /// The command responses, in order.
    pub fn responses(&self) -> Vec<&CmdResponse> {
        self.pick(|r| match r {
            Record::Response(x) => Some(x),
            _ => None,
        })
    }

    /// The accepted parameter values, in order.
    pub fn param_updates(&self) -> Vec<&ParamUpdate> {
        self.pick(|r| match r {
            Record::Param(x) => Some(x),
            _ => None,
        })
    }

    /// An event of this component as text, its format string filled in.
    pub fn event_text(&self, e: &EventRecord) -> String {
        let fmt = C::Event::DEFS
            .iter()
            .find(|d| self.base + d.local == e.id)
            .map_or("?", |d| d.format);
        crate::dictionary::format_event(fmt, &e.args)
    }
}
