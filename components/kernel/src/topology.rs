//! The static topology: the [`topology!`](crate::topology!) macro declares a deployment's
//! instances (with base ids), their connections, the kernel services and the rate groups in
//! one place, and expands to a struct whose routing, command dispatch, parameter loading,
//! dictionary and schedule are generated code. Nothing is created or discovered at run time.
//!
//! Routing semantics (the architecture invariants): a message sent on an output port is
//! delivered right after the sending handler returns, in the order of the declaration; a
//! handler is never re-entered; a routing loop is bounded by [`MAX_ROUTING_PASSES`].

use crate::component::ComponentKind;
use crate::defs::{
    ChannelDef, CommandDef, EventDef, INSTANCE_SPAN, LOCAL_ID_LIMIT, MAX_EVENT_ARGS, ParamDef,
};

/// The most routing passes after one handler before the rest waits for the next slot.
pub const MAX_ROUTING_PASSES: usize = 16;

/// One instance of a deployment, as the dictionary lists it.
#[derive(Clone, Copy, Debug)]
pub struct InstanceDef {
    /// The instance's name.
    pub name: &'static str,
    /// The component type's name.
    pub ty: &'static str,
    /// The instance's base id.
    pub base: u32,
    /// How it runs.
    pub kind: ComponentKind,
    /// Its commands.
    pub commands: &'static [CommandDef],
    /// Its events.
    pub events: &'static [EventDef],
    /// Its telemetry channels.
    pub channels: &'static [ChannelDef],
    /// Its parameters.
    pub params: &'static [ParamDef],
}

/// Checks a deployment at compile time (the `topology!` macro calls it in a `const`):
/// base ids are spaced so that no two instances share an opcode or id, local ids are below
/// the kernel's reserved range and unique within each component, and events fit.
/// A violation stops the build with a message naming the problem.
#[allow(clippy::panic)] // compile-time checks: a panic here is a build error
pub const fn check(instances: &[InstanceDef]) {
    let mut i = 0;
    while i < instances.len() {
        let a = &instances[i];
        if a.base % INSTANCE_SPAN != 0 {
            panic!("topology: an instance base id is not a multiple of 0x1000");
        }
        let mut j = i + 1;
        while j < instances.len() {
            if instances[j].base == a.base {
                panic!("topology: two instances have the same base id (duplicate opcodes)");
            }
            j += 1;
        }
        check_locals_cmd(a.commands);
        let mut k = 0;
        while k < a.events.len() {
            if a.events[k].local >= LOCAL_ID_LIMIT {
                panic!("topology: an event id is in the kernel's reserved range");
            }
            if a.events[k].args.len() > MAX_EVENT_ARGS {
                panic!("topology: an event has more than 8 arguments");
            }
            let mut m = k + 1;
            while m < a.events.len() {
                if a.events[m].local == a.events[k].local {
                    panic!("topology: duplicate event id within a component");
                }
                m += 1;
            }
            k += 1;
        }
        let mut k = 0;
        while k < a.channels.len() {
            let mut m = k + 1;
            while m < a.channels.len() {
                if a.channels[m].local == a.channels[k].local {
                    panic!("topology: duplicate channel id within a component");
                }
                m += 1;
            }
            if a.channels[k].local >= LOCAL_ID_LIMIT {
                panic!("topology: a channel id is in the kernel's reserved range");
            }
            k += 1;
        }
        let mut k = 0;
        while k < a.params.len() {
            let mut m = k + 1;
            while m < a.params.len() {
                if a.params[m].local == a.params[k].local {
                    panic!("topology: duplicate parameter id within a component");
                }
                m += 1;
            }
            k += 1;
        }
        i += 1;
    }
}

#[allow(clippy::panic)] // compile-time checks: a panic here is a build error
const fn check_locals_cmd(cmds: &[CommandDef]) {
    let mut k = 0;
    while k < cmds.len() {
        if cmds[k].local >= LOCAL_ID_LIMIT {
            panic!("topology: a command opcode is in the kernel's reserved range (>= 0xE00)");
        }
        let mut m = k + 1;
        while m < cmds.len() {
            if cmds[m].local == cmds[k].local {
                panic!("topology: duplicate command opcode within a component");
            }
            m += 1;
        }
        k += 1;
    }
}

/// Declares a deployment. See `ARCHITECTURE.md` and the example deployment in
/// `topology/src/example.rs`.
///
/// A connection between ports of different types does not compile, and the error points
/// at the connection (here `Ping[0]`, a `u32`, into a handler taking a `CmdResponse`):
///
/// ```compile_fail,E0308
/// use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, health::Health,
///     param_db::ParamDb, rate_group::RateGroups, tlm_chan::TlmChan, link::Framer};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             health: Health = 0x1000 { Ping[0] -> framer.on_response[0] },
///             framer: Framer = 0x2000 {},
///             disp: Dispatcher = 0x3000 {},
///             evlog: EventLog = 0x4000 {},
///             tlm: TlmChan = 0x5000 {},
///             prm: ParamDb = 0x6000 {},
///             rg: RateGroups = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [health] }
///     }
/// }
/// ```
///
/// Two instances with the same base id (so the same opcodes) stop the build too:
///
/// ```compile_fail,E0080
/// use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, health::Health,
///     param_db::ParamDb, rate_group::RateGroups, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Dup {
///         instances {
///             health: Health = 0x1000 {},
///             disp: Dispatcher = 0x1000 {},
///             evlog: EventLog = 0x4000 {},
///             tlm: TlmChan = 0x5000 {},
///             prm: ParamDb = 0x6000 {},
///             rg: RateGroups = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [health] }
///     }
/// }
/// ```
///
/// The same deployment with distinct base ids builds:
///
/// ```
/// use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, health::Health,
///     param_db::ParamDb, rate_group::RateGroups, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Good {
///         instances {
///             health: Health = 0x1000 {},
///             disp: Dispatcher = 0x2000 {},
///             evlog: EventLog = 0x4000 {},
///             tlm: TlmChan = 0x5000 {},
///             prm: ParamDb = 0x6000 {},
///             rg: RateGroups = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [health] }
///     }
/// }
/// let mut t = Good::new(Health::new(0, 3), Dispatcher::new(), EventLog::new(), TlmChan::new(),
///     ParamDb::new(), RateGroups::new());
/// t.start();
/// t.tick(kernel::Time::zero(kernel::TimeBase::Sim));
/// assert_eq!(t.ticks, 1);
/// ```
///
/// ```text
/// kernel::topology! {
///     /// The deployment.
///     pub struct Toy {
///         instances {
///             counter: Counter = 0x1000 { Value[0] -> printer.on_value[0] },
///             printer: Printer = 0x2000 {},
///             cmd_disp: CommandDispatcher = 0x3000 {},
///             ...
///         }
///         services {
///             dispatcher: cmd_disp, event_log: evlog, telemetry: tlm_chan,
///             params: prm_db, rate_groups: rg,
///         }
///         rate_groups(base_period_us = 1000) {
///             1: [counter],
///             10: [printer, tlm_chan],
///         }
///     }
/// }
/// ```
///
/// A deployment may be generic (over its hardware, say): `pub struct Flight<H: ArmHardware>`
/// (each parameter `Name: path::Bound`), carried to the struct and its `impl`. An instance
/// whose type names a parameter states its component's channel and event sets, whose sizes
/// its storage needs and which cannot depend on a parameter: `hw: ArmIo<H> = 0x1000
/// sets(ArmIoTlm, ArmIoEvent) { .. }` (checked against the component's own at build time).
/// A generic deployment's id checks run when it is instantiated.
///
/// A rate-group member written `inst.method` calls `inst.method(&mut ctx)` instead of
/// dispatching and scheduling `inst`: one instance can run twice in a cycle (the arm
/// driver's `arm` reads, `arm.actuate` writes). A connection to a member that runs earlier
/// in the schedule is marked `feedback` after it (`Command[0] -> hw.on_joint_cmd[0]
/// feedback`): the receiver sees it at its next cycle. (Here it is delivered at once, like
/// every sync connection; the handler of a feedback input must only store.)
///
/// `Port[n] -> dst.handler[m]` is a sync connection (the handler is called);
/// `Port[n] => dst.field[m]` an async one (pushed onto the [`AsyncPort`](crate::component::AsyncPort)
/// `field`). A connection whose types differ does not compile, and the error points at it.
#[macro_export]
macro_rules! topology {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident < $($gen:ident : $bound:path),+ $(,)? > { $($body:tt)* }
    ) => {
        $crate::topology!(@go [$(#[$meta])*] [$vis] $name [$($gen),+] [$($gen: $bound),+] { $($body)* });
    };
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident { $($body:tt)* }
    ) => {
        $crate::topology!(@go [$(#[$meta])*] [$vis] $name [] [] { $($body)* });
    };
    // `$gens`: the generic parameters as one token tree, for use inside repetitions.
    (
        @go [$(#[$meta:meta])*] [$vis:vis] $name:ident $gens:tt [$($gen:ident : $bound:path),*] {
            instances {
                $(
                    $inst:ident : $ty:ty = $base:literal $( sets ( $tset:ty , $eset:ty ) )? {
                        $( $port:ident [$sp:literal] $arrow:tt $dst:ident . $handler:ident [$dp:literal] $($fb:ident)? ),* $(,)?
                    }
                ),+ $(,)?
            }
            services {
                dispatcher: $disp:ident,
                event_log: $evlog:ident,
                telemetry: $tlmchan:ident,
                params: $prmdb:ident,
                rate_groups: $rg:ident $(,)?
            }
            rate_groups(base_period_us = $period:literal) {
                $( $div:literal : [ $($member:ident $(. $method:ident)?),* $(,)? ] ),+ $(,)?
            }
        }
    ) => {
        $(#[$meta])*
        $vis struct $name < $($gen: $bound),* > {
            $(
                #[allow(missing_docs)]
                pub $inst: $crate::component::Slot<
                    $ty,
                    { $crate::__slot_len!(tlm, $ty $(, $tset)?) },
                    { $crate::__slot_len!(events, $ty $(, $eset)?) },
                >,
            )+
            /// The deployment's bus.
            pub bus: $crate::Bus,
            /// Rate-group ticks so far.
            pub ticks: u64,
            /// Measures execution time in nanoseconds (a constant 0 by default, so that
            /// telemetry stays deterministic in simulated time).
            pub timer: fn() -> u64,
        }

        $crate::__topology_check!($name $(, $gen)*);

        impl < $($gen: $bound),* > $name < $($gen),* > {
            /// The compile-time checks of [`topology::check`]($crate::topology::check),
            /// forced in `new` (for a generic deployment, when it is instantiated).
            const CHECK: () = $crate::topology::check(Self::INSTANCES);

            /// The deployment's instances, for the dictionary.
            pub const INSTANCES: &'static [$crate::topology::InstanceDef] = &[
                $($crate::topology::InstanceDef {
                    name: stringify!($inst),
                    ty: stringify!($ty),
                    base: $base,
                    kind: <$ty as $crate::Component>::KIND,
                    commands: <<$ty as $crate::Component>::Cmd as $crate::CommandSet>::DEFS,
                    events: <<$ty as $crate::Component>::Event as $crate::EventSet>::DEFS,
                    channels: <<$ty as $crate::Component>::Tlm as $crate::ChannelSet>::DEFS,
                    params: <<$ty as $crate::Component>::Param as $crate::ParamSet>::DEFS,
                },)+
            ];

            /// The rate groups' divisors of the base rate, fastest first.
            pub const RATE_DIVISORS: &'static [u64] = &[$($div),+];

            /// The base period of the rate-group driver, in microseconds.
            pub const BASE_PERIOD_US: u64 = $period;

            /// Builds the deployment from its components (start-up: the only place that
            /// may allocate is the components' own constructors).
            #[allow(clippy::too_many_arguments)]
            pub fn new($($inst: $ty),+) -> Self {
                #[allow(clippy::let_unit_value)]
                let () = Self::CHECK;
                Self {
                    $($inst: $crate::component::Slot::new($inst, $base),)+
                    bus: $crate::Bus::new(),
                    ticks: 0,
                    timer: || 0,
                }
            }

            /// Starts the deployment: the parameter database loads its file, then every
            /// component gets its parameters.
            pub fn start(&mut self) {
                {
                    let (c, mut ctx) = self.$prmdb.split(&mut self.bus);
                    <_ as $crate::svc::ParamService>::load(c, &mut ctx);
                }
                self.load_params();
            }

            /// Gives every component its parameters: the stored value where the parameter
            /// database has a valid one, else the default.
            pub fn load_params(&mut self) {
                $(
                    for (i, def) in <<$ty as $crate::Component>::Param as $crate::ParamSet>::DEFS.iter().enumerate() {
                        let stored = <_ as $crate::svc::ParamService>::value(&self.$prmdb.comp, $base + def.local);
                        let (c, mut ctx) = self.$inst.split(&mut self.bus);
                        let applied = match stored {
                            Some(v) => $crate::component::apply_param(c, &mut ctx, i, v).is_ok(),
                            None => false,
                        };
                        if !applied {
                            let _ = $crate::component::apply_param(c, &mut ctx, i, def.default);
                        }
                        if stored.is_some() && !applied {
                            let (db, mut ctx) = self.$prmdb.split(&mut self.bus);
                            <_ as $crate::svc::ParamService>::rejected(db, &mut ctx, $base + def.local);
                        }
                    }
                )+
                self.propagate();
            }

            /// Runs one base tick: every rate group whose divisor divides the tick count,
            /// fastest first; each member dispatched (drains its async queues) and
            /// scheduled, its outputs routed before the next member runs.
            #[allow(clippy::modulo_one)]
            pub fn tick(&mut self, now: $crate::Time) {
                self.bus.now = now;
                let k = self.ticks;
                let mut group = 0usize;
                $(
                    if k % $div == 0 {
                        let t0 = (self.timer)();
                        $(
                            $crate::__member!(self, $member $(, $method)?);
                            self.propagate();
                        )*
                        let elapsed = (self.timer)().saturating_sub(t0);
                        let (c, mut ctx) = self.$rg.split(&mut self.bus);
                        <_ as $crate::svc::RateGroupService>::record(
                            c, &mut ctx, group, elapsed, $div * $period * 1000,
                        );
                        self.propagate();
                    }
                    group += 1;
                )+
                let _ = group;
                self.ticks = k + 1;
            }

            /// Hands a command to the dispatcher as if it came in on the dispatcher's
            /// input port `port` (0: the ground), and routes everything that follows.
            pub fn command(&mut self, port: $crate::PortNum, cmd: $crate::packet::CommandPacket) -> bool {
                self.bus.touch();
                let accepted = <_ as $crate::svc::DispatchService>::accept(&mut self.$disp.comp, port, cmd);
                if !accepted {
                    self.bus.drops.async_queue = self.bus.drops.async_queue.saturating_add(1);
                }
                self.propagate();
                accepted
            }

            /// Routes until nothing moves (bounded by the routing-pass limit).
            pub fn propagate(&mut self) {
                for _ in 0..$crate::topology::MAX_ROUTING_PASSES {
                    let before = self.bus.activity;
                    let moved = self.route_ports() | self.route_services();
                    // Done when nothing moved, or when what moved made nothing new.
                    if !moved || self.bus.activity == before {
                        return;
                    }
                }
                self.bus.drops.routing_bound = self.bus.drops.routing_bound.saturating_add(1);
            }

            fn route_ports(&mut self) -> bool {
                let mut moved = false;
                $(
                    {
                        $crate::__out_alias!($gens, $ty);
                        let n = self.$inst.out.len();
                        for _ in 0..n {
                            let Some(msg) = self.$inst.out.pop() else { break };
                            moved = true;
                            #[allow(unused_mut)]
                            let mut delivered = false;
                            $(
                                $( $crate::__feedback!($fb); )?
                                $crate::__connect!(self, msg, delivered, Out $gens, $port, $sp, $arrow, $dst, $handler, $dp);
                            )*
                            if !delivered {
                                self.bus.drops.unconnected = self.bus.drops.unconnected.saturating_add(1);
                            }
                        }
                    }
                )+
                moved
            }

            fn route_services(&mut self) -> bool {
                let mut moved = false;
                // Commands waiting at the dispatcher go to their instance.
                for i in 0..=$crate::svc::MAX_COMMANDS_PER_PASS {
                    if i == $crate::svc::MAX_COMMANDS_PER_PASS {
                        // More may wait: route again.
                        self.bus.touch();
                        break;
                    }
                    let Some((port, cmd)) = <_ as $crate::svc::DispatchService>::next(&mut self.$disp.comp) else { break };
                    moved = true;
                    let found = self.run_command(&cmd);
                    let (c, mut ctx) = self.$disp.split(&mut self.bus);
                    <_ as $crate::svc::DispatchService>::dispatched(c, &mut ctx, port, &cmd, found);
                }
                // Responses go back to the dispatcher.
                let n = self.bus.responses.len();
                for _ in 0..n {
                    let Some(r) = self.bus.responses.pop() else { break };
                    moved = true;
                    let (c, mut ctx) = self.$disp.split(&mut self.bus);
                    <_ as $crate::svc::DispatchService>::on_response(c, &mut ctx, &r);
                }
                // Events go to the event log.
                let n = self.bus.events.len();
                for _ in 0..n {
                    let Some(e) = self.bus.events.pop() else { break };
                    moved = true;
                    let (c, mut ctx) = self.$evlog.split(&mut self.bus);
                    <_ as $crate::svc::EventService>::on_event(c, &mut ctx, &e);
                }
                // Accepted parameter values are staged in the parameter database.
                let n = self.bus.params.len();
                for _ in 0..n {
                    let Some(p) = self.bus.params.pop() else { break };
                    moved = true;
                    let (c, mut ctx) = self.$prmdb.split(&mut self.bus);
                    <_ as $crate::svc::ParamService>::stage(c, &mut ctx, p);
                }
                // The telemetry service packs when it asked to.
                if <_ as $crate::svc::TelemetryService>::wants_pack(&self.$tlmchan.comp) {
                    moved = true;
                    let now = self.bus.now;
                    let slots = ::core::iter::empty()$(.chain(self.$inst.tlm.iter_mut()))+;
                    <_ as $crate::svc::TelemetryService>::pack(
                        &mut self.$tlmchan.comp, &mut self.$tlmchan.out, now, slots,
                    );
                }
                moved
            }

            /// Runs a command on the instance its opcode belongs to; `false` if none.
            fn run_command(&mut self, cmd: &$crate::packet::CommandPacket) -> bool {
                $(
                    if cmd.opcode >= $base && cmd.opcode - $base < $crate::defs::INSTANCE_SPAN {
                        let (c, mut ctx) = self.$inst.split(&mut self.bus);
                        let _ = $crate::component::run_command(c, &mut ctx, cmd.opcode, cmd.seq, &cmd.args);
                        return true;
                    }
                )+
                false
            }

            /// Every telemetry slot of the deployment, in instance order.
            pub fn telemetry(&self) -> impl Iterator<Item = &$crate::TlmSlot> {
                ::core::iter::empty()$(.chain(self.$inst.tlm.iter()))+
            }
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __connect {
    ($self:ident, $msg:ident, $delivered:ident, $out:ident [$($g:ident),*], $port:ident, $sp:literal, ->, $dst:ident, $handler:ident, $dp:literal) => {
        if let $out::<$($g),*>::$port(n, v) = &$msg {
            if *n == $sp {
                $delivered = true;
                let (c, mut ctx) = $self.$dst.split(&mut $self.bus);
                c.$handler(&mut ctx, $dp, v);
            }
        }
    };
    ($self:ident, $msg:ident, $delivered:ident, $out:ident [$($g:ident),*], $port:ident, $sp:literal, =>, $dst:ident, $handler:ident, $dp:literal) => {
        if let $out::<$($g),*>::$port(n, v) = &$msg {
            if *n == $sp {
                $delivered = true;
                $self.bus.touch();
                if !$self
                    .$dst
                    .comp
                    .$handler
                    .push(($dp, ::core::clone::Clone::clone(v)))
                {
                    $self.bus.drops.async_queue = $self.bus.drops.async_queue.saturating_add(1);
                }
            }
        }
    };
}

/// The output type of component `C` (`G`: the deployment's generic parameters, so that a
/// type alias inside the generated code may name them).
#[doc(hidden)]
pub struct OutOf<C, G>(core::marker::PhantomData<(C, G)>);

/// See [`OutOf`].
#[doc(hidden)]
pub trait Outs {
    /// The component's output type.
    type Out;
}

impl<C: crate::Component, G> Outs for OutOf<C, G> {
    type Out = C::Out;
}

/// `type Out<G..> = <C as Component>::Out`, generic over the deployment's parameters so
/// that it may name them (a local item cannot use the outer impl's parameters).
#[doc(hidden)]
#[macro_export]
macro_rules! __out_alias {
    ([$($g:ident),*], $ty:ty) => {
        #[allow(dead_code, type_alias_bounds)]
        type Out<$($g),*> = <$crate::topology::OutOf<$ty, ($($g,)*)> as $crate::topology::Outs>::Out;
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __slot_len {
    (tlm, $ty:ty) => {
        <<$ty as $crate::Component>::Tlm as $crate::ChannelSet>::DEFS.len()
    };
    (tlm, $ty:ty, $set:ty) => {
        <$set as $crate::ChannelSet>::DEFS.len()
    };
    (events, $ty:ty) => {
        <<$ty as $crate::Component>::Event as $crate::EventSet>::DEFS.len()
    };
    (events, $ty:ty, $set:ty) => {
        <$set as $crate::EventSet>::DEFS.len()
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __topology_check {
    ($name:ident) => {
        const _: () = $crate::topology::check($name::INSTANCES);
    };
    // A generic deployment is checked when it is instantiated (`new`).
    ($name:ident, $($g:ident),+) => {};
}

#[doc(hidden)]
#[macro_export]
macro_rules! __member {
    ($self:ident, $m:ident) => {{
        let (c, mut ctx) = $self.$m.split(&mut $self.bus);
        $crate::Component::dispatch(c, &mut ctx);
        $crate::Component::schedule(c, &mut ctx);
    }};
    ($self:ident, $m:ident, $method:ident) => {{
        let (c, mut ctx) = $self.$m.split(&mut $self.bus);
        c.$method(&mut ctx);
    }};
}

/// The only marker a connection may carry: `feedback` (delivered to an earlier member of
/// the schedule, which sees it at its next cycle).
#[doc(hidden)]
#[macro_export]
macro_rules! __feedback {
    (feedback) => {};
}
