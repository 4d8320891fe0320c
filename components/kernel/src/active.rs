//! Active components: a component that runs on its own thread, as F Prime's active
//! components do (e.g. a logger that blocks on a file).
//!
//! [`Active<C>`] is the proxy the topology holds. Its async input ports
//! ([`Active::input`], [`Active::ping_in`]) hand each message to the component's thread
//! through a bounded channel (allocated at start-up; a full channel refuses the message and
//! counts it). On its thread the component handles messages, commands, parameters and
//! schedule ticks with an ordinary [`Ctx`]; what it emits (output-port messages, events,
//! telemetry, command responses) comes back through a second bounded channel and is
//! re-emitted by the proxy when the rate group dispatches it, on the topology's thread.
//! Commands to an active component are answered later ([`CmdReply::Pending`]).
//!
//! In lockstep mode ([`Active::lockstep`]) the proxy waits, when dispatched, until the
//! thread has handled everything sent to it: runs in simulated time stay deterministic.

use crate::bus::{Bus, CmdResponse, EventRecord, ParamUpdate, TlmSlot};
use crate::component::{
    CmdReply, CmdToken, Component, ComponentKind, Ctx, Outbox, PortNum, run_command,
};
use crate::defs::{ChannelSet, CmdStatus, CommandSet, EventSet};
use crate::time::Time;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};

/// Capacity of the channel to an active component's thread.
pub const INBOX: usize = 32;
/// Capacity of the channel back from it.
pub const OUTBOX: usize = 64;

/// A component that can run on its own thread.
pub trait ActiveComponent: Component + Send + 'static
where
    Self::Out: Send,
    Self::Cmd: Send,
    Self::Param: Send,
{
    /// The messages its async input port carries.
    type Msg: Send + 'static;

    /// Handles one message from its input port, on its own thread.
    fn handle(&mut self, ctx: &mut Ctx<'_, Self>, port: PortNum, msg: Self::Msg);

    /// The output-port message answering health ping `key` on port `port`.
    fn pong(port: PortNum, key: u32) -> Option<Self::Out>;
}

/// Work for the component's thread (the item type of its input channel).
#[doc(hidden)]
pub enum Work<C: ActiveComponent>
where
    C::Out: Send,
    C::Cmd: Send,
    C::Param: Send,
{
    Msg(PortNum, C::Msg),
    Ping(PortNum, u32),
    Schedule(Time),
    Command(
        Time,
        u32,
        u32,
        heapless::Vec<u8, { crate::packet::MAX_CMD_ARGS }>,
    ),
    Param(Time, C::Param),
    ClearThrottles,
    Barrier(u64),
    Stop,
}

/// What the thread sends back.
enum Report<O> {
    Out(O),
    Event(EventRecord),
    Tlm(usize, crate::tlm::TlmValue, Time),
    Response(CmdResponse),
    Param(ParamUpdate),
    Barrier(u64),
}

/// An async input port whose messages go to an active component's thread.
pub struct ThreadPort<T, W> {
    tx: SyncSender<W>,
    wrap: fn(PortNum, T) -> W,
    refused: u32,
}

impl<T, W> ThreadPort<T, W> {
    /// Hands `(port, value)` to the thread; `false` (counted) if its channel is full.
    pub fn push(&mut self, (port, value): (PortNum, T)) -> bool {
        match self.tx.try_send((self.wrap)(port, value)) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.refused = self.refused.saturating_add(1);
                false
            }
        }
    }

    /// Messages refused because the channel was full.
    pub fn refused(&self) -> u32 {
        self.refused
    }
}

type WorkOf<C> = Work<C>;

/// The proxy of an active component: what the topology holds.
pub struct Active<C: ActiveComponent>
where
    C::Out: Send,
    C::Cmd: Send,
    C::Param: Send,
{
    /// Async input: messages for the component's thread.
    pub input: ThreadPort<C::Msg, WorkOf<C>>,
    /// Async input: health pings (answered from the component's thread).
    pub ping_in: ThreadPort<u32, WorkOf<C>>,
    tx: SyncSender<Work<C>>,
    rx: Receiver<Report<C::Out>>,
    /// The component and its ends of the channels until its thread starts.
    #[allow(clippy::type_complexity)]
    pending: Option<(C, Receiver<Work<C>>, SyncSender<Report<C::Out>>)>,
    thread: Option<std::thread::JoinHandle<()>>,
    spawn_error: Option<std::io::ErrorKind>,
    lockstep: bool,
    barrier: u64,
    refused: u32,
}

impl<C: ActiveComponent> Active<C>
where
    C::Out: Send,
    C::Cmd: Send,
    C::Param: Send,
{
    /// The proxy of `comp`, whose thread the topology starts when it wires the instance
    /// (named after it, with its base id: nothing to repeat here). The channels are
    /// allocated now, at start-up.
    pub fn new(comp: C) -> Self {
        let (tx, work_rx) = sync_channel::<Work<C>>(INBOX);
        let (report_tx, rx) = sync_channel::<Report<C::Out>>(OUTBOX);
        Self {
            input: ThreadPort {
                tx: tx.clone(),
                wrap: |p, m| Work::Msg(p, m),
                refused: 0,
            },
            ping_in: ThreadPort {
                tx: tx.clone(),
                wrap: |p, k| Work::Ping(p, k),
                refused: 0,
            },
            tx,
            rx,
            pending: Some((comp, work_rx, report_tx)),
            thread: None,
            spawn_error: None,
            lockstep: false,
            barrier: 0,
            refused: 0,
        }
    }

    /// Starts the component's thread, named `name`, as the instance with base id `base`
    /// (what the topology does when it wires the instance; for a proxy used without a
    /// topology). A second call does nothing.
    pub fn start(&mut self, name: &str, base: u32) -> std::io::Result<()> {
        let Some((comp, work_rx, report_tx)) = self.pending.take() else {
            return Ok(());
        };
        let thread = std::thread::Builder::new()
            .name(name.to_string())
            .spawn(move || worker(comp, base, work_rx, report_tx))?;
        self.thread = Some(thread);
        Ok(())
    }

    /// Whether the component's thread is running (false before wiring, or if the OS
    /// refused the thread: then [`Active::spawn_error`] says why, every command is answered
    /// EXECUTION_ERROR and nothing waits for the thread).
    pub fn is_running(&self) -> bool {
        self.thread.is_some()
    }

    /// Why the component's thread could not start, if it could not.
    pub fn spawn_error(&self) -> Option<std::io::ErrorKind> {
        self.spawn_error
    }

    /// In lockstep mode, each dispatch waits until the thread has handled everything sent
    /// before it (deterministic runs in simulated time). Off by default.
    pub fn lockstep(mut self, on: bool) -> Self {
        self.lockstep = on;
        self
    }

    /// Work refused because the thread's channel was full (input, pings, commands, ticks).
    pub fn refused(&self) -> u32 {
        self.refused
            .saturating_add(self.input.refused())
            .saturating_add(self.ping_in.refused())
    }

    fn send(&mut self, w: Work<C>) -> bool {
        match self.tx.try_send(w) {
            Ok(()) => true,
            Err(_) => {
                self.refused = self.refused.saturating_add(1);
                false
            }
        }
    }

    fn emit(ctx: &mut Ctx<'_, Self>, r: Report<C::Out>) {
        match r {
            Report::Out(o) => {
                ctx.send(o);
            }
            Report::Event(e) => {
                let bus = ctx.bus();
                bus.touch();
                bus.events.push(e);
            }
            Report::Tlm(i, v, t) => ctx.tlm_slot(i, v, t),
            Report::Response(r) => ctx.respond(
                CmdToken {
                    opcode: r.opcode,
                    seq: r.seq,
                },
                r.status,
            ),
            Report::Param(p) => {
                let bus = ctx.bus();
                bus.touch();
                bus.params.push(p);
            }
            Report::Barrier(_) => {}
        }
    }
}

impl<C: ActiveComponent> Drop for Active<C>
where
    C::Out: Send,
    C::Cmd: Send,
    C::Param: Send,
{
    fn drop(&mut self) {
        // Ask the thread to stop, draining what it reports meanwhile so it is never blocked.
        while let Err(TrySendError::Full(_)) = self.tx.try_send(Work::Stop) {
            while self.rx.try_recv().is_ok() {}
            std::thread::yield_now();
        }
        if let Some(t) = self.thread.take() {
            while !t.is_finished() {
                while self.rx.try_recv().is_ok() {}
                std::thread::yield_now();
            }
            let _ = t.join();
        }
    }
}

fn worker<C: ActiveComponent>(
    mut comp: C,
    base: u32,
    rx: Receiver<Work<C>>,
    tx: SyncSender<Report<C::Out>>,
) where
    C::Out: Send,
    C::Cmd: Send,
    C::Param: Send,
{
    let mut out: Outbox<C::Out> = Outbox::new();
    let mut tlm: Vec<TlmSlot> = C::Tlm::DEFS
        .iter()
        .map(|d| TlmSlot::new(base + d.local))
        .collect();
    let mut throttle = vec![0u16; C::Event::DEFS.len()];
    let mut bus = Bus::new();
    while let Ok(w) = rx.recv() {
        let mut barrier = None;
        {
            // Messages and pings carry no time: the thread keeps the time of the last
            // tick, command or parameter.
            if let Work::Schedule(t) | Work::Command(t, ..) | Work::Param(t, _) = &w {
                bus.now = *t;
            }
            let mut ctx = Ctx::new(base, &mut out, &mut tlm, &mut throttle, &mut bus);
            match w {
                Work::Msg(port, m) => comp.handle(&mut ctx, port, m),
                Work::Ping(port, key) => {
                    if let Some(o) = C::pong(port, key) {
                        ctx.send(o);
                    }
                }
                Work::Schedule(_) => {
                    comp.dispatch(&mut ctx);
                    comp.schedule(&mut ctx);
                }
                Work::Command(_, opcode, seq, args) => {
                    let _ = run_command(&mut comp, &mut ctx, opcode, seq, &args);
                }
                Work::Param(_, p) => {
                    // The proxy already accepted the value (in range); a refusal by the
                    // component itself is counted with the drops, never silent.
                    if comp.set_param(&mut ctx, p).is_err() {
                        let d = &mut ctx.bus().drops;
                        d.async_queue = d.async_queue.saturating_add(1);
                    }
                }
                Work::ClearThrottles => ctx.clear_throttles(),
                Work::Barrier(k) => barrier = Some(k),
                Work::Stop => return,
            }
        }
        // Ship everything back (blocking: the thread waits for the topology, never the
        // other way round).
        let ship = |r| tx.send(r).is_ok();
        while let Some(o) = out.pop() {
            if !ship(Report::Out(o)) {
                return;
            }
        }
        while let Some(e) = bus.events.pop() {
            if !ship(Report::Event(e)) {
                return;
            }
        }
        for (i, s) in tlm.iter_mut().enumerate() {
            if s.updated {
                s.updated = false;
                if !ship(Report::Tlm(i, s.value, s.time)) {
                    return;
                }
            }
        }
        while let Some(r) = bus.responses.pop() {
            if !ship(Report::Response(r)) {
                return;
            }
        }
        while let Some(p) = bus.params.pop() {
            if !ship(Report::Param(p)) {
                return;
            }
        }
        if let Some(k) = barrier {
            if !ship(Report::Barrier(k)) {
                return;
            }
        }
    }
}

/// How many port numbers an active component's `input` has.
pub const INPUT_PORTS: usize = 4;

/// An active component's ports: its own outputs (re-emitted by the proxy), and the two
/// async inputs through which messages and health pings reach its thread.
impl<C: ActiveComponent + crate::ports::Ports> crate::ports::Ports for Active<C>
where
    C::Out: Send,
    C::Cmd: Send,
    C::Param: Send,
{
    const SCHED: &'static [&'static str] = &["schedule"];
    const INPUTS: &'static [crate::ports::InputDef] = &[
        crate::ports::InputDef {
            name: "input",
            kind: crate::ports::InputKind::Async,
            ty: "ActiveComponent::Msg",
            size: INPUT_PORTS,
            sources: crate::ports::Sources::Optional,
            depth: INBOX,
            doc: "Messages for the component's thread.",
        },
        crate::ports::InputDef {
            name: "ping_in",
            kind: crate::ports::InputKind::Async,
            ty: "u32",
            size: 1,
            sources: crate::ports::Sources::Optional,
            depth: INBOX,
            doc: "Health pings for the component's thread.",
        },
    ];
    const OUTPUTS: &'static [crate::ports::OutputDef] = C::OUTPUTS;
}

impl<C: ActiveComponent> Component for Active<C>
where
    C::Out: Send,
    C::Cmd: Send,
    C::Param: Send,
{
    const KIND: ComponentKind = ComponentKind::Active;
    type Out = C::Out;
    type Cmd = C::Cmd;
    type Event = C::Event;
    type Tlm = C::Tlm;
    type Param = C::Param;

    /// Starts the thread, named after the instance, with its base id; the component is
    /// wired first.
    fn wired(&mut self, wiring: &crate::ports::Wiring) {
        if let Some((comp, _, _)) = &mut self.pending {
            comp.wired(wiring);
        }
        if let Err(e) = self.start(wiring.instance, wiring.base) {
            self.spawn_error = Some(e.kind());
        }
    }

    /// Forwards the rate-group tick to the thread.
    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        let now = ctx.now();
        let _ = self.send(Work::Schedule(now));
    }

    /// Re-emits what the thread reported (in lockstep: after it caught up).
    fn dispatch(&mut self, ctx: &mut Ctx<'_, Self>) {
        if self.lockstep && self.thread.is_some() {
            self.barrier += 1;
            let k = self.barrier;
            // A blocking send: in lockstep the topology waits for the thread by design.
            if self.tx.send(Work::Barrier(k)).is_ok() {
                while let Ok(r) = self.rx.recv() {
                    let done = matches!(r, Report::Barrier(b) if b == k);
                    Self::emit(ctx, r);
                    if done {
                        break;
                    }
                }
            }
        }
        for _ in 0..OUTBOX {
            match self.rx.try_recv() {
                Ok(r) => Self::emit(ctx, r),
                Err(_) => break,
            }
        }
    }

    fn command(&mut self, ctx: &mut Ctx<'_, Self>, cmd: C::Cmd, token: CmdToken) -> CmdReply {
        if self.thread.is_none() {
            return CmdReply::Done(CmdStatus::ExecutionError);
        }
        let mut args = heapless::Vec::new();
        let _ = args.resize_default(crate::packet::MAX_CMD_ARGS);
        let Ok(n) = cmd.encode_args(&mut args) else {
            return CmdReply::Done(CmdStatus::FormatError);
        };
        args.truncate(n);
        if self.send(Work::Command(ctx.now(), token.opcode, token.seq, args)) {
            CmdReply::Pending
        } else {
            CmdReply::Done(CmdStatus::Busy)
        }
    }

    fn throttles_cleared(&mut self, _ctx: &mut Ctx<'_, Self>) {
        let _ = self.send(Work::ClearThrottles);
    }

    fn set_param(&mut self, ctx: &mut Ctx<'_, Self>, p: C::Param) -> Result<(), CmdStatus> {
        if self.send(Work::Param(ctx.now(), p)) {
            Ok(())
        } else {
            Err(CmdStatus::Busy)
        }
    }
}
