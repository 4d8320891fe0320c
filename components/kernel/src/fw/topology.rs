//! The static topology: the [`topology!`](crate::topology!) macro declares a deployment's
//! instances (with base ids), their connections, the kernel services and the rate groups in
//! one place, and expands to a struct whose routing, command dispatch, parameter loading,
//! dictionary and schedule are generated code. Nothing is created or discovered at run time.
//!
//! Routing semantics (the architecture invariants): within a rate group, a message sent on
//! an output port is delivered right after the sending handler returns, in the order of
//! the declaration; a handler is never re-entered; a routing loop is bounded by
//! [`MAX_ROUTING_PASSES`]; a `feedback` connection (to an earlier member of the schedule)
//! is delivered at the start of the group's next cycle. Between rate groups (each may run
//! on its own thread) a connection is queued as declared, `latest` or `fifo(N)`, and
//! delivered at the start of the receiving group's next cycle; commands, events, responses
//! and parameter updates cross the same way, through the kernel's channels
//! (`kernel::cross`). A group's thread touches only its own instances and bus.
//!
//! This module holds the build-time checks the macro calls (`const fn`s whose failure is a
//! compile error naming the instance and the port) and the deployment's descriptors.

use crate::component::ComponentKind;
use crate::defs::{
    ChannelDef, CommandDef, EventDef, INSTANCE_SPAN, LOCAL_ID_LIMIT, MAX_EVENT_ARGS, ParamDef,
};
use crate::ports::{ConnectionDef, InputDef, InputKind, OutputDef, RateGroupDef, Sources};

/// The most routing passes after one handler before the rest waits for the next slot.
pub const MAX_ROUTING_PASSES: usize = 16;

/// How many messages a feedback connection holds from one cycle to the next (more are
/// dropped and counted).
pub const FEEDBACK_DEPTH: usize = 4;

/// A whole deployment, as the dictionary lists it.
#[derive(Clone, Copy, Debug)]
pub struct DeploymentDef {
    /// The deployment's name.
    pub name: &'static str,
    /// Its instances.
    pub instances: &'static [InstanceDef],
    /// Its connections.
    pub connections: &'static [ConnectionDef],
    /// Its rate groups, fastest first.
    pub rate_groups: &'static [RateGroupDef],
    /// The rate group each instance runs in, in instance order (an instance outside every
    /// group runs in its callers' group, or the dispatcher's).
    pub instance_groups: &'static [usize],
    /// The base period of the rate-group driver (us).
    pub base_period_us: u64,
}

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
    /// Its input ports.
    pub inputs: &'static [InputDef],
    /// Its output ports.
    pub outputs: &'static [OutputDef],
    /// Its rate-group entry points.
    pub sched: &'static [&'static str],
}

impl InstanceDef {
    /// The event with local id `local`: one of the component's, or the kernel's
    /// `COMMAND_ARG_INVALID` that every instance with commands can emit.
    pub fn event(&self, local: u32) -> Option<&'static EventDef> {
        let own = self.events;
        let mut i = 0;
        while i < own.len() {
            if own[i].local == local {
                return Some(&own[i]);
            }
            i += 1;
        }
        if local == crate::defs::ARG_INVALID_EVENT && self.has_commands() {
            return Some(&crate::defs::ARG_INVALID_DEF);
        }
        None
    }

    /// Whether the instance takes commands (its own or `PRM_SET`s).
    pub const fn has_commands(&self) -> bool {
        !self.commands.is_empty() || !self.params.is_empty()
    }

    /// Every event this instance can emit: its own, then the kernel's.
    pub fn all_events(&self) -> impl Iterator<Item = &'static EventDef> {
        let kernel: &'static [EventDef] = if !self.has_commands() {
            &[]
        } else {
            core::slice::from_ref(&crate::defs::ARG_INVALID_DEF)
        };
        self.events.iter().chain(kernel.iter())
    }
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

/// A message built at compile time (const fns cannot format).
struct Msg {
    buf: [u8; 256],
    len: usize,
}

impl Msg {
    const fn new() -> Self {
        Self {
            buf: [0; 256],
            len: 0,
        }
    }

    const fn s(mut self, s: &str) -> Self {
        let b = s.as_bytes();
        let mut i = 0;
        while i < b.len() && self.len < self.buf.len() {
            self.buf[self.len] = b[i];
            self.len += 1;
            i += 1;
        }
        self
    }

    const fn n(self, mut v: usize) -> Self {
        let mut digits = [0u8; 20];
        let mut k = 0;
        loop {
            digits[k] = b'0' + (v % 10) as u8;
            k += 1;
            v /= 10;
            if v == 0 || k == digits.len() {
                break;
            }
        }
        let mut out = self;
        while k > 0 {
            k -= 1;
            if out.len < out.buf.len() {
                out.buf[out.len] = digits[k];
                out.len += 1;
            }
        }
        out
    }

    #[allow(clippy::panic)] // compile-time checks: a panic here is a build error
    const fn fail(&self) -> ! {
        let (head, _) = self.buf.split_at(self.len);
        match core::str::from_utf8(head) {
            Ok(s) => panic!("{}", s),
            Err(_) => panic!("topology: wiring error"),
        }
    }
}

const fn str_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

const fn find_output(outs: &[OutputDef], name: &str) -> Option<usize> {
    let mut i = 0;
    while i < outs.len() {
        if str_eq(outs[i].name, name) {
            return Some(i);
        }
        i += 1;
    }
    None
}

const fn find_input(ins: &[InputDef], name: &str) -> Option<usize> {
    let mut i = 0;
    while i < ins.len() {
        if str_eq(ins[i].name, name) {
            return Some(i);
        }
        i += 1;
    }
    None
}

/// Checks one connection `conn` against the declared ports: the output port and its port
/// number exist, the input port and its port number exist, and the arrow matches the
/// input's kind (`->` to sync or guarded, `=>` to async).
#[allow(clippy::too_many_arguments)]
pub const fn check_connection(
    outs: &[OutputDef],
    ins: &[InputDef],
    conn: &str,
    port: &str,
    sp: usize,
    handler: &str,
    dp: usize,
    queued: bool,
) {
    let head = Msg::new().s("topology: `").s(conn).s("`: ");
    match find_output(outs, port) {
        None => head
            .s("the source has no output port `")
            .s(port)
            .s("`")
            .fail(),
        Some(o) if sp >= outs[o].size => head
            .s("port number ")
            .n(sp)
            .s(" is outside the output port array `")
            .s(port)
            .s("` (")
            .n(outs[o].size)
            .s(" ports)")
            .fail(),
        Some(_) => {}
    }
    match find_input(ins, handler) {
        None => head
            .s("the destination has no input port `")
            .s(handler)
            .s("` (declared in its `ports!`)")
            .fail(),
        Some(i) => {
            let def = &ins[i];
            if dp >= def.size {
                head.s("port number ")
                    .n(dp)
                    .s(" is outside the input port array `")
                    .s(handler)
                    .s("` (")
                    .n(def.size)
                    .s(" ports)")
                    .fail()
            }
            if queued && !matches!(def.kind, InputKind::Async) {
                head.s("`=>` queues, but input `")
                    .s(handler)
                    .s("` is ")
                    .s(def.kind.name())
                    .s(": connect it with `->`")
                    .fail()
            }
            if !queued && matches!(def.kind, InputKind::Async) {
                head.s("`->` calls, but input `")
                    .s(handler)
                    .s("` is async: connect it with `=>`")
                    .fail()
            }
        }
    }
}

/// Checks that each port number of instance `inst`'s inputs has the sources it needs
/// (`conns`: one `(input, port number)` per connection into it).
pub const fn check_sources(ins: &[InputDef], inst: &str, conns: &[(&str, usize)]) {
    let mut i = 0;
    while i < ins.len() {
        let def = &ins[i];
        let mut p = 0;
        while p < def.size {
            let mut count = 0;
            let mut k = 0;
            while k < conns.len() {
                if conns[k].1 == p && str_eq(conns[k].0, def.name) {
                    count += 1;
                }
                k += 1;
            }
            let bad = match def.sources {
                Sources::One => count != 1,
                Sources::Optional => count > 1,
                Sources::Many => false,
            };
            if bad {
                let m = Msg::new()
                    .s("topology: input `")
                    .s(inst)
                    .s(".")
                    .s(def.name)
                    .s("[")
                    .n(p)
                    .s("]` ");
                if count == 0 {
                    m.s("is not connected (it needs exactly one source; declare it `optional` if it may stay open)").fail()
                } else {
                    m.s("is connected ")
                        .n(count)
                        .s(" times (it takes exactly one source; declare it `many` to allow more)")
                        .fail()
                }
            }
            p += 1;
        }
        i += 1;
    }
}

/// Checks that the rate groups run exactly the entry points instance `inst` declares
/// (`scheduled`: the entries the topology lists for it): each declared entry once, nothing
/// undeclared, and an instance with entry points in some rate group.
pub const fn check_schedule(declared: &[&str], inst: &str, scheduled: &[&str]) {
    let mut i = 0;
    while i < scheduled.len() {
        let mut found = false;
        let mut k = 0;
        while k < declared.len() {
            if str_eq(declared[k], scheduled[i]) {
                found = true;
            }
            k += 1;
        }
        if !found {
            Msg::new()
                .s("topology: `")
                .s(inst)
                .s(".")
                .s(scheduled[i])
                .s("` is in a rate group, but `")
                .s(scheduled[i])
                .s("` is not one of the component's `sched` entry points")
                .fail()
        }
        i += 1;
    }
    let mut k = 0;
    while k < declared.len() {
        let mut found = false;
        let mut i = 0;
        while i < scheduled.len() {
            if str_eq(declared[k], scheduled[i]) {
                found = true;
            }
            i += 1;
        }
        if !found {
            let m = Msg::new().s("topology: instance `").s(inst).s("` ");
            if scheduled.is_empty() {
                m.s("is in no rate group (its component declares `sched` entry points)")
                    .fail()
            } else {
                m.s("has entry point `")
                    .s(declared[k])
                    .s("` in no rate group")
                    .fail()
            }
        }
        k += 1;
    }
}

#[doc(inline)]
pub use kernel_macros::topology;

/// The grammar of [`topology!`](crate::topology!) and its build-time rules, each shown
/// failing to compile (the error points at the offending line and names the instance and
/// the port).
///
/// ```text
/// kernel::topology! {
///     /// The deployment (doc comments and attributes pass through).
///     pub struct Name<G: Bound> {                  // generics are optional
///         instances {
///             inst: Type = 0x1000 {                // base id: a multiple of 0x1000
///                 Port[n] -> dst.handler[m],       // sync: the handler is called
///                 Port[n] => dst.queue[m],         // async: pushed on the queue
///                 Port[n] -> dst.handler[m] feedback, // to an earlier member: next cycle
///                 Port[n] -> dst.handler[m] latest,   // to another rate group: the newest
///                 Port[n] -> dst.handler[m] fifo(16), // value, or a FIFO of 16 (overflow
///                 Port[n] => dst.queue[m] fifo(16),   // counted), at its next cycle
///             },
///             ...
///         }
///         services { dispatcher: a, event_log: b, telemetry: c, params: d, rate_groups: e }
///         rate_groups(base_period_us = 1000) {
///             1: [inst, other, inst.phase],        // fastest first; `inst.phase` runs
///             10: [...],                           // a declared phase method
///         }
///     }
/// }
/// ```
///
/// It generates `Name` (one [`Slot`](crate::component::Slot) per instance, a bus per rate
/// group, the record the groups share), a `NameParts` struct with one field per instance
/// for `Name::new`, one view per rate group (`NameGroup0`, `NameGroup1`, ...: its
/// instances, its bus, its routing; `Name::groups` splits the deployment into them), the
/// hooks of `Name::run_threaded` (`NameHooks`), and the descriptors `INSTANCES`,
/// `INSTANCE_GROUPS`, `CONNECTIONS`, `RATE_GROUPS` and `DEPLOYMENT` for the dictionary.
/// `Name::tick` runs the groups due in lockstep on the calling thread (simulated time:
/// deterministic); `Name::run_threaded` runs each on its own thread against the wall
/// clock (`kernel::rt`). An instance outside every group's schedule (only called) runs in
/// the group of its callers, or the dispatcher's.
///
/// A deployment that follows the rules builds and runs:
///
/// ```
/// use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
///     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Good {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] feedback },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, prm, framer] }
///     }
/// }
/// let mut t = Good::new(GoodParts {
///     seq: Sequencer::from_text("", Good::INSTANCES), disp: Dispatcher::new(),
///     evlog: EventLog::new(), tlm: TlmChan::new(), prm: ParamDb::new(),
///     rg: RateGroups::new(), framer: Framer::new(),
/// });
/// t.start();
/// t.tick(kernel::Time::zero(kernel::TimeBase::Sim));
/// assert_eq!(t.ticks, 1);
/// assert_eq!(Good::CONNECTIONS.len(), 2);
/// assert!(Good::CONNECTIONS[1].feedback);
/// ```
///
/// A connection between ports of different types (a `CommandPacket` into a handler of
/// `CmdResponse`s):
///
/// ```compile_fail,E0308
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> framer.on_response[0] },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] feedback },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
///
/// An output port number outside its port array (`Command` has one port):
///
/// ```compile_fail,E0080
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[1] -> disp.on_command[1] },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] feedback },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
///
/// An input port number outside its port array (`on_command` has four ports):
///
/// ```compile_fail,E0080
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[7] },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] feedback },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
///
/// The wrong arrow: `=>` into a sync input:
///
/// ```compile_fail,E0080
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] => disp.on_command[1] },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] feedback },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
///
/// An input that needs exactly one source left unconnected (`seq.on_status[0]`):
///
/// ```compile_fail,E0080
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] },
///             disp: Dispatcher = 0x2000 {},
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
///
/// ... or connected twice:
///
/// ```compile_fail,E0080
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] },
///             disp: Dispatcher = 0x2000 {
///                 Status[1] -> seq.on_status[0] feedback,
///                 Status[2] -> seq.on_status[0] feedback,
///             },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
///
/// An instance in no rate group (`prm` has a `schedule` entry point):
///
/// ```compile_fail,E0080
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] feedback },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, framer] }
///     }
/// }
/// ```
///
/// ... or in two:
///
/// ```compile_fail
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] feedback },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, prm, framer], 10: [prm] }
///     }
/// }
/// ```
///
/// A sync connection between two rate groups that does not say how it is queued (`seq`
/// runs at 1 kHz, `disp` at 100 Hz: declare `latest` or `fifo(N)`):
///
/// ```compile_fail
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] fifo(4) },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq], 10: [disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
///
/// ... which builds once declared (and runs each group on its own thread):
///
/// ```
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct TwoGroups {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] fifo(8) },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] fifo(4) },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq], 10: [disp, evlog, tlm, prm, framer] }
///     }
/// }
/// assert_eq!(TwoGroups::CONNECTIONS[0].cross, "fifo(8)");
/// assert_eq!(TwoGroups::INSTANCE_GROUPS, &[0, 1, 1, 1, 1, 1, 1]);
/// ```
///
/// `latest` or `fifo(N)` on a connection within one rate group:
///
/// ```compile_fail
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] latest },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] feedback },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
///
/// `feedback` between rate groups (it is a within-group latch: declare `latest`):
///
/// ```compile_fail
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] fifo(8) },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] feedback },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq], 10: [disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
///
/// A rate-group divisor that does not divide the base rate (1000 Hz / 3):
///
/// ```compile_fail
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] feedback },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 3: [seq, disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
///
/// Two instances with the same base id (so the same opcodes), or overlapping id ranges:
///
/// ```compile_fail
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] },
///             disp: Dispatcher = 0x1000 { Status[1] -> seq.on_status[0] feedback },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
///
/// A sync connection going backward in the schedule (`disp` runs after `seq`) that is
/// not marked `feedback`:
///
/// ```compile_fail
/// # use kernel::svc::{dispatcher::Dispatcher, event_log::EventLog, link::Framer,
/// #     param_db::ParamDb, rate_group::RateGroups, sequencer::Sequencer, tlm_chan::TlmChan};
/// kernel::topology! {
///     pub struct Bad {
///         instances {
///             seq: Sequencer = 0x1000 { Command[0] -> disp.on_command[1] },
///             disp: Dispatcher = 0x2000 { Status[1] -> seq.on_status[0] },
///             evlog: EventLog = 0x3000 {},
///             tlm: TlmChan = 0x4000 {},
///             prm: ParamDb = 0x5000 {},
///             rg: RateGroups = 0x6000 {},
///             framer: Framer = 0x7000 {},
///         }
///         services { dispatcher: disp, event_log: evlog, telemetry: tlm, params: prm, rate_groups: rg }
///         rate_groups(base_period_us = 1000) { 1: [seq, disp, evlog, tlm, prm, framer] }
///     }
/// }
/// ```
pub mod rules {}
