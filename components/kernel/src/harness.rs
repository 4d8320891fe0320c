//! The unit-test harness: builds one component alone, every output port recorded and
//! every input invocable. Tests speak the component's own types: inputs are invoked
//! through their handlers (`h.port(Comp::on_state, 0, &state)`, checked by the compiler)
//! or pushed onto their async queues (`h.push(|c| &mut c.seg_in, 0, v)`), parameters are
//! set with the parameter enum (`h.set_param(CompParam::Gain(2.0))`, through the `PRM_SET`
//! command's decoding), telemetry is read by the channel's variant (`h.tlm(CompTlm::Out)`,
//! typed), and events are asserted with the event enum's patterns
//! ([`assert_event!`](crate::assert_event), [`assert_no_event!`](crate::assert_no_event)).
//! Where a name is needed (panic messages), it is the dictionary's name.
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
use crate::component::{AsyncPort, CmdReply, Component, Ctx, Outbox, PortNum, run_command};
use crate::defs::{
    ARG_INVALID_EVENT, ChannelSet, CmdStatus, CommandSet, EventSet, PRM_SET_BASE, ParamSet,
    THROTTLE_CLEAR, encode_scalar,
};
use crate::dictionary::screaming;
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
        /// The channel's index in the component's channel set.
        channel: usize,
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

    /// Calls `f` with the component and its context, and records what it emitted: for
    /// entry points that are no port (a service's internal steps). Inputs go through
    /// [`port`](Self::port) and [`push`](Self::push), phases through [`phase`](Self::phase).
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

    /// Invokes the sync (or guarded) input `handler` on port number `port` with `v`:
    /// `h.port(Comp::on_state, 0, &state)`. The handler is the component's method, so the
    /// compiler checks the message's type.
    pub fn port<T: ?Sized>(
        &mut self,
        handler: impl FnOnce(&mut C, &mut Ctx<'_, C>, PortNum, &T),
        port: PortNum,
        v: &T,
    ) {
        self.invoke(|c, ctx| handler(c, ctx, port, v));
    }

    /// Queues `v` on the async input `input` selects, as port number `port` (the
    /// component handles it at the next [`dispatch`](Self::dispatch)):
    /// `h.push(|c| &mut c.seg_in, 0, v)`. False (and counted by the queue) if it is full.
    pub fn push<T, const N: usize>(
        &mut self,
        input: impl FnOnce(&mut C) -> &mut AsyncPort<T, N>,
        port: PortNum,
        v: T,
    ) -> bool {
        input(&mut self.comp).push((port, v))
    }

    /// Runs one of the component's scheduled phases (`h.phase(Comp::actuate)`).
    pub fn phase(&mut self, phase: impl FnOnce(&mut C, &mut Ctx<'_, C>)) {
        self.invoke(phase);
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

    /// Sets a parameter through its `PRM_SET` command, the ground's path (type and range
    /// checked by the kernel): `h.set_param(CompParam::Gain(2.0))`; returns the status.
    pub fn set_param(&mut self, p: C::Param) -> CmdStatus {
        let mut buf = [0u8; 16];
        let n = encode_scalar(&p.value(), &mut buf).expect("a scalar fits 16 bytes");
        self.command_raw(PRM_SET_BASE + p.index() as u32, &buf[..n])
            .expect("PRM_SET never pends")
    }

    /// Sends a parameter's `PRM_SET` command with a value of any type (a test of the
    /// kernel's type check); the parameter is named by its enum's variant.
    pub fn set_param_value<T: Default>(&mut self, p: fn(T) -> C::Param, v: Value) -> CmdStatus {
        let i = p(T::default()).index();
        let mut buf = [0u8; 16];
        let n = encode_scalar(&v, &mut buf).expect("a scalar fits 16 bytes");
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
        for (i, slot) in self.tlm.iter_mut().enumerate() {
            if slot.updated {
                slot.updated = false;
                self.history.push(Record::Tlm {
                    channel: i,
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

    /// The events as recorded (id, time, arguments), in order.
    pub fn events(&self) -> Vec<&EventRecord> {
        self.pick(|r| match r {
            Record::Event(x) => Some(x),
            _ => None,
        })
    }

    /// The index in `C::Event::DEFS` of an event record of this instance.
    fn event_index(&self, e: &EventRecord) -> Option<usize> {
        C::Event::DEFS
            .iter()
            .position(|d| self.base + d.local == e.id)
    }

    /// The component's events, decoded back into its event enum, in order (the kernel's
    /// own events, such as [`arg_invalid`](Self::arg_invalid), are not in it). Read them
    /// with [`assert_event!`](crate::assert_event) or `matches!`.
    #[track_caller]
    pub fn emitted(&self) -> Vec<C::Event> {
        self.events()
            .into_iter()
            .filter_map(|e| {
                let i = self.event_index(e)?;
                let ev = C::Event::decode(i, &e.args);
                Some(ev.unwrap_or_else(|| panic!("event {e:?} does not decode")))
            })
            .collect()
    }

    /// The kernel's `COMMAND_ARG_INVALID` events of this instance (a command argument
    /// outside its declared range), in order.
    pub fn arg_invalid(&self) -> Vec<ArgInvalid> {
        self.events()
            .into_iter()
            .filter(|e| e.id == self.base + ARG_INVALID_EVENT)
            .map(|e| match e.args.as_slice() {
                [
                    Value::U32(opcode),
                    Value::U8(arg),
                    Value::F64(value),
                    Value::F64(min),
                    Value::F64(max),
                ] => ArgInvalid {
                    opcode: *opcode,
                    arg: *arg,
                    value: *value,
                    min: *min,
                    max: *max,
                },
                other => panic!("COMMAND_ARG_INVALID with arguments {other:?}"),
            })
            .collect()
    }

    /// The dictionary name of an event of this component (e.g. `FILTER_SET`).
    pub fn event_name(&self, e: &C::Event) -> String {
        C::Event::DEFS
            .get(e.index())
            .map_or_else(|| "?".into(), |d| screaming(d.name))
    }

    /// Every event of this instance, by its dictionary name with its arguments, for the
    /// messages of failed assertions.
    pub fn event_summary(&self) -> Vec<String> {
        self.events()
            .into_iter()
            .map(|e| {
                let name = C::Event::DEFS
                    .iter()
                    .chain(core::iter::once(&crate::defs::ARG_INVALID_DEF))
                    .find(|d| self.base + d.local == e.id)
                    .map_or_else(|| format!("{:#x}", e.id), |d| screaming(d.name));
                let args: Vec<String> = e.args.iter().map(ToString::to_string).collect();
                format!("{name}({})", args.join(", "))
            })
            .collect()
    }

    /// The index of a channel given by its variant's constructor (e.g. `CompTlm::Out`).
    fn channel<T: TlmData + Default>(ch: fn(T) -> C::Tlm) -> usize {
        ch(T::default()).index()
    }

    /// The dictionary name of channel `i`.
    fn channel_name(i: usize) -> String {
        C::Tlm::DEFS
            .get(i)
            .map_or_else(|| "?".into(), |d| screaming(d.name))
    }

    /// The latest value of a channel, given by its variant's constructor
    /// (`h.tlm(CompTlm::Out)`), if it was ever written: scalars and structured channels
    /// alike (`[f64; 7]`, `Pose`, ...).
    pub fn tlm<T: TlmData + Default>(&self, ch: fn(T) -> C::Tlm) -> Option<T> {
        let i = Self::channel::<T>(ch);
        self.tlm
            .get(i)
            .filter(|s| s.valid)
            .and_then(|s| s.value.to::<T>())
    }

    /// The latest value of a channel; panics, naming it, if it was never written.
    #[track_caller]
    pub fn tlm_last<T: TlmData + Default>(&self, ch: fn(T) -> C::Tlm) -> T {
        self.tlm(ch).unwrap_or_else(|| {
            panic!(
                "channel {} never written",
                Self::channel_name(Self::channel::<T>(ch))
            )
        })
    }

    /// The values written to a channel, in order (writes that changed its slot).
    pub fn tlm_history<T: TlmData + Default>(&self, ch: fn(T) -> C::Tlm) -> Vec<T> {
        let i = Self::channel::<T>(ch);
        self.history
            .iter()
            .filter_map(|r| match r {
                Record::Tlm { channel, value, .. } if *channel == i => value.to::<T>(),
                _ => None,
            })
            .collect()
    }

    /// The latest value of the channel with dictionary name `name` (e.g. `CUTOFF_HZ`), if
    /// it was ever written; panics if the component has no such channel.
    #[track_caller]
    pub fn tlm_named(&self, name: &str) -> Option<TlmValue> {
        let i = C::Tlm::DEFS
            .iter()
            .position(|d| screaming(d.name) == name)
            .unwrap_or_else(|| panic!("no channel named {name}"));
        self.tlm.get(i).filter(|s| s.valid).map(|s| s.value)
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

/// A decoded `COMMAND_ARG_INVALID` event: the kernel refused a command whose argument was
/// outside its declared range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArgInvalid {
    /// The command's opcode (the instance's base plus its local opcode).
    pub opcode: u32,
    /// The argument's position.
    pub arg: u8,
    /// The value sent.
    pub value: f64,
    /// The smallest allowed value.
    pub min: f64,
    /// The largest allowed value.
    pub max: f64,
}

/// Asserts that a harness recorded an event matching a pattern of the component's event
/// enum, and returns the first match (`assert_event!(h, Ev::Started { .. })`), or, with
/// `=> expr`, `expr` evaluated with the pattern's bindings
/// (`let n = assert_event!(h, Ev::Started { n } => n);`). Panics listing every event of
/// the instance (by dictionary name) when none matches.
///
/// ```
/// kernel::events! {
///     /// Events of a toy.
///     pub enum ToyEvent {
///         /// Started.
///         Started = 0x00 { n: u32 } ActivityHi "started {}",
///     }
/// }
/// # use kernel::*;
/// pub struct Toy;
/// kernel::ports! { impl Toy { sched [], inputs {}
///     /// Outputs.
///     #[derive(Clone, Copy, Debug, PartialEq)]
///     outputs ToyOut {} } }
/// impl Component for Toy {
///     const KIND: ComponentKind = ComponentKind::Passive;
///     type Out = ToyOut;
///     type Cmd = NoCommands;
///     type Event = ToyEvent;
///     type Tlm = NoChannels;
///     type Param = NoParams;
/// }
/// let mut h = kernel::harness::Harness::new(Toy);
/// h.invoke(|_, ctx| ctx.event(ToyEvent::Started { n: 3 }));
/// assert_eq!(kernel::assert_event!(h, ToyEvent::Started { n } => n), 3);
/// kernel::assert_no_event!(h, ToyEvent::Started { n: 4 });
/// ```
#[macro_export]
macro_rules! assert_event {
    ($h:expr, $pat:pat $(if $guard:expr)? => $val:expr) => {{
        let h = &$h;
        let found = h.emitted().into_iter().find_map(|e| match e {
            $pat $(if $guard)? => ::core::option::Option::Some($val),
            _ => ::core::option::Option::None,
        });
        match found {
            ::core::option::Option::Some(v) => v,
            ::core::option::Option::None => ::core::panic!(
                "no event matches `{}`; events were {:?}",
                stringify!($pat),
                h.event_summary()
            ),
        }
    }};
    ($h:expr, $pat:pat $(if $guard:expr)?) => {{
        let h = &$h;
        match h.emitted().into_iter().find(|e| matches!(e, $pat $(if $guard)?)) {
            ::core::option::Option::Some(e) => e,
            ::core::option::Option::None => ::core::panic!(
                "no event matches `{}`; events were {:?}",
                stringify!($pat),
                h.event_summary()
            ),
        }
    }};
}

/// Asserts that a harness recorded no event matching a pattern of the component's event
/// enum (`assert_no_event!(h, Ev::Fault { .. })`); panics listing every event otherwise.
#[macro_export]
macro_rules! assert_no_event {
    ($h:expr, $pat:pat $(if $guard:expr)?) => {{
        let h = &$h;
        if h.emitted().into_iter().any(|e| matches!(e, $pat $(if $guard)?)) {
            ::core::panic!(
                "unexpected event matching `{}`; events were {:?}",
                stringify!($pat),
                h.event_summary()
            );
        }
    }};
}

/// How many of the events a harness recorded match a pattern of the component's event
/// enum (`count_events!(h, Ev::Fault { .. })`).
#[macro_export]
macro_rules! count_events {
    ($h:expr, $pat:pat $(if $guard:expr)?) => {
        $h.emitted()
            .into_iter()
            .filter(|e| matches!(*e, $pat $(if $guard)?))
            .count()
    };
}
