//! Port declarations: what a component's input and output ports are (name, kind, type,
//! array size, queue depth, how many sources an input needs), declared once per component
//! with [`ports!`](macro@crate::ports) and read by the topology (to check the wiring at build
//! time), the dictionary (to list ports and connections) and the generated READMEs.
//!
//! Also the descriptors of a deployment's wiring ([`ConnectionDef`]) and schedule
//! ([`RateGroupDef`]), which the topology generates.

/// How an input port is invoked, as in F Prime.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputKind {
    /// Called on the sender's thread, right after the sending handler returns.
    Sync,
    /// Like sync, for a component that guards its state (the topology serialises every
    /// call, so on one thread this is the same as sync; the kind documents the intent).
    Guarded,
    /// Pushed onto a bounded queue that the component drains when its rate group runs it;
    /// a full queue drops the message and counts it.
    Async,
}

impl InputKind {
    /// The kind's name in the dictionary.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Sync => "sync",
            Self::Guarded => "guarded",
            Self::Async => "async",
        }
    }

    /// Whether a connection to this input is a queue (`=>`) rather than a call (`->`).
    pub const fn is_queued(self) -> bool {
        matches!(self, Self::Async)
    }
}

/// How many connections each port number of an input needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sources {
    /// Exactly one (the default): an unconnected or doubly connected port does not build.
    One,
    /// Zero or one.
    Optional,
    /// Any number (e.g. a dispatcher's command input shared by several senders).
    Many,
}

impl Sources {
    /// The multiplicity's name in the dictionary.
    pub const fn name(self) -> &'static str {
        match self {
            Self::One => "one",
            Self::Optional => "optional",
            Self::Many => "many",
        }
    }
}

/// One input port (an array of `size` port numbers) of a component.
#[derive(Clone, Copy, Debug)]
pub struct InputDef {
    /// The handler method (sync, guarded) or the queue field (async).
    pub name: &'static str,
    /// How it is invoked.
    pub kind: InputKind,
    /// The Rust type of what it takes.
    pub ty: &'static str,
    /// How many port numbers it has.
    pub size: usize,
    /// How many connections each port number needs.
    pub sources: Sources,
    /// The queue's depth (async inputs; 0 otherwise).
    pub depth: usize,
    /// What it is for.
    pub doc: &'static str,
}

impl InputDef {
    /// An input with the defaults (one source per port number, no queue).
    pub const fn new(
        name: &'static str,
        kind: InputKind,
        ty: &'static str,
        size: usize,
        doc: &'static str,
    ) -> Self {
        Self {
            name,
            kind,
            ty,
            size,
            sources: Sources::One,
            depth: 0,
            doc,
        }
    }
}

/// One output port (an array of `size` port numbers) of a component.
#[derive(Clone, Copy, Debug)]
pub struct OutputDef {
    /// The variant of the component's output enum.
    pub name: &'static str,
    /// The Rust type of what it sends.
    pub ty: &'static str,
    /// How many port numbers it has.
    pub size: usize,
    /// What it is for.
    pub doc: &'static str,
}

/// A component's ports, declared with [`ports!`](macro@crate::ports).
pub trait Ports {
    /// The rate-group entry points: `schedule` (with the async queues drained first) and
    /// any further phases a rate group may call as `instance.method`.
    const SCHED: &'static [&'static str];
    /// The input ports.
    const INPUTS: &'static [InputDef];
    /// The output ports.
    const OUTPUTS: &'static [OutputDef];
}

/// One end of a connection: instance, port and port number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PortRef {
    /// The instance's name.
    pub instance: &'static str,
    /// The port's name.
    pub port: &'static str,
    /// The port number within the port array.
    pub index: usize,
}

/// One connection of a deployment, as the dictionary lists it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConnectionDef {
    /// The output port.
    pub from: PortRef,
    /// The input port.
    pub to: PortRef,
    /// Queued (`=>`, to an async input) rather than called (`->`).
    pub queued: bool,
    /// A feedback connection: from a later member of the schedule to an earlier one,
    /// delivered at the start of the next cycle.
    pub feedback: bool,
    /// How a connection between two rate groups is queued: `"latest"`, `"fifo(N)"`
    /// (empty within one group). Delivered at the start of the receiving group's cycle.
    pub cross: &'static str,
}

/// One entry of a rate group: an instance and the entry point it runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemberDef {
    /// The instance's name.
    pub instance: &'static str,
    /// The entry point (`schedule`, or a phase such as `actuate`).
    pub entry: &'static str,
}

/// One rate group of a deployment.
#[derive(Clone, Copy, Debug)]
pub struct RateGroupDef {
    /// The base ticks per activation.
    pub divisor: u64,
    /// Its members, in the order they run.
    pub members: &'static [MemberDef],
}

/// An instance's place in its deployment, handed to [`Component::wired`](crate::Component::wired)
/// once when the topology is built: what a component would otherwise be told twice.
#[derive(Clone, Copy, Debug)]
pub struct Wiring {
    /// The instance's name.
    pub instance: &'static str,
    /// Its base id.
    pub base: u32,
    /// Every connection of the deployment.
    pub connections: &'static [ConnectionDef],
}

impl Wiring {
    /// The port numbers of this instance's output `port` that are connected.
    pub fn connected_outputs<'a>(&'a self, port: &'a str) -> impl Iterator<Item = usize> + 'a {
        self.connections
            .iter()
            .filter(move |c| c.from.instance == self.instance && c.from.port == port)
            .map(|c| c.from.index)
    }
}
