//! The command dispatcher: takes commands from the ground and the sequencer, has the
//! topology run each on the instance that owns its opcode, tracks it until its response,
//! and returns the response on the port the command came in on.
//!
//! Around each command it emits F Prime's `CmdDispatcher` events, under F Prime's names and
//! with its arguments (`OpCodeDispatched(opcode, port)`, `OpCodeCompleted(opcode)`,
//! `OpCodeError(opcode, status)`): what the F Prime GDS shows and what its test API's
//! `send_and_assert_command` waits for (`<commander>.OpCodeDispatched [opcode, *]`, then
//! `<commander>.OpCodeCompleted [opcode]`; the commander here is the dispatcher's instance
//! name). The dictionaries keep these three names verbatim (see
//! [`screaming`](crate::dictionary::screaming)).

use crate::bus::CmdResponse;
use crate::component::{AsyncPort, CmdReply, CmdToken, Component, ComponentKind, Ctx, PortNum};
use crate::defs::{CmdStatus, NoParams};
use crate::packet::CommandPacket;
use crate::svc::DispatchService;

/// The most commands in flight (dispatched, response not yet seen).
pub const MAX_PENDING: usize = 32;
/// Capacity of the dispatcher's command queue.
pub const QUEUE_DEPTH: usize = 16;

crate::commands! {
    /// Commands of the dispatcher.
    pub enum DispatcherCmd {
        /// Does nothing; answers OK (a link check).
        Noop = 0x00 {},
    }
}

crate::events! {
    /// Events of the dispatcher.
    pub enum DispatcherEvent {
        /// A command was dispatched (F Prime's `OpCodeDispatched`: opcode, input port).
        OpCodeDispatched = 0x00 { opcode: u32, port: i32 } Command "opcode {} dispatched from port {}",
        /// A command completed (F Prime's `OpCodeCompleted`).
        OpCodeCompleted = 0x01 { opcode: u32 } Command "opcode {} completed",
        /// A command failed (F Prime's `OpCodeError`): its response status (1 invalid
        /// opcode, 2 validation error, 3 format error, 4 execution error, 5 busy).
        OpCodeError = 0x02 { opcode: u32, status: u8 } WarningLo "opcode {} failed with status {}",
        /// No instance owns an opcode.
        InvalidOpcode = 0x03 { opcode: u32 } WarningLo "invalid opcode {}",
        /// The command queue was full and a command was refused.
        QueueFull = 0x04 { dropped: u32 } WarningHi "command queue full ({} dropped so far)" throttle 10,
        /// The table of commands in flight was full: the oldest one is no longer tracked
        /// (its response, if it ever comes, is not forwarded).
        Forgotten = 0x05 { opcode: u32, seq: u32 } WarningHi "opcode {} (seq {}) forgotten: too many commands in flight" throttle 10,
    }
}

crate::telemetry! {
    /// Channels of the dispatcher.
    pub enum DispatcherTlm {
        /// Commands dispatched.
        Dispatched = 0x00: u32 [on_change],
        /// Commands that ended in an error.
        Errors = 0x01: u32 [on_change],
        /// Commands refused because the queue was full.
        Refused = 0x02: u32 [on_change],
    }
}

crate::ports! {
    impl Dispatcher {
        sched [schedule],
        inputs {
            /// A command arriving on port n (0: the ground, 1: the sequencer, ...); a full
            /// queue answers BUSY on the sender's status port at once.
            sync on_command: CommandPacket [4] optional,
            /// The same, queued by the sender (a full queue drops and counts it).
            async cmd_in: CommandPacket [4] depth(QUEUE_DEPTH) optional,
        }
        /// Output ports of the dispatcher.
        #[derive(Clone, Debug, PartialEq)]
        outputs DispatcherOut {
            /// The response to a command, on the port it came in on.
            Status: CmdResponse [4],
        }
    }
}

/// The command dispatcher.
#[derive(Debug, Default)]
pub struct Dispatcher {
    /// Commands waiting to be dispatched, with their input port (async input `cmd_in`).
    pub cmd_in: AsyncPort<CommandPacket, QUEUE_DEPTH>,
    pending: heapless::Vec<(u32, u32, PortNum), MAX_PENDING>,
    dispatched: u32,
    errors: u32,
    reported_refused: u32,
}

impl Dispatcher {
    /// A dispatcher with nothing queued.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Dispatcher {
    /// Sync input port: a command arriving on port `port` (0: the ground, 1: the
    /// sequencer, ...). Queued for dispatch; if the queue is full the sender gets BUSY on
    /// its status port at once, and the refusal is counted and reported.
    pub fn on_command(&mut self, ctx: &mut Ctx<'_, Self>, port: PortNum, cmd: &CommandPacket) {
        if !DispatchService::accept(self, port, cmd.clone()) {
            let r = CmdResponse {
                opcode: cmd.opcode,
                seq: cmd.seq,
                status: CmdStatus::Busy,
            };
            ctx.send(DispatcherOut::Status(port, r));
        }
    }
}

impl Component for Dispatcher {
    const KIND: ComponentKind = ComponentKind::Queued;
    type Out = DispatcherOut;
    type Cmd = DispatcherCmd;
    type Event = DispatcherEvent;
    type Tlm = DispatcherTlm;
    type Param = NoParams;

    fn command(&mut self, _ctx: &mut Ctx<'_, Self>, cmd: DispatcherCmd, _t: CmdToken) -> CmdReply {
        match cmd {
            DispatcherCmd::Noop {} => CmdReply::Done(CmdStatus::Ok),
        }
    }

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        // The queue counts every refused push, through `accept` or an async connection.
        let refused = self.cmd_in.dropped();
        if refused != self.reported_refused {
            ctx.event(DispatcherEvent::QueueFull { dropped: refused });
            self.reported_refused = refused;
        }
        ctx.tlm(DispatcherTlm::Dispatched(self.dispatched));
        ctx.tlm(DispatcherTlm::Errors(self.errors));
        ctx.tlm(DispatcherTlm::Refused(refused));
    }
}

impl DispatchService for Dispatcher {
    fn accept(&mut self, port: PortNum, cmd: CommandPacket) -> bool {
        self.cmd_in.push((port, cmd))
    }

    fn next(&mut self) -> Option<(PortNum, CommandPacket)> {
        // Never wait for room in the table of commands in flight: a component that never
        // answers would otherwise stop all commanding, including the commands to recover.
        self.cmd_in.pop()
    }

    fn dispatched(
        &mut self,
        ctx: &mut Ctx<'_, Self>,
        port: PortNum,
        cmd: &CommandPacket,
        found: bool,
    ) {
        self.dispatched = self.dispatched.saturating_add(1);
        if self.pending.is_full() {
            // The oldest command in flight (the table is kept in dispatch order).
            let (opcode, seq, _) = self.pending.remove(0);
            ctx.event(DispatcherEvent::Forgotten { opcode, seq });
        }
        let _ = self.pending.push((cmd.opcode, cmd.seq, port));
        let port32 = i32::try_from(port).unwrap_or(i32::MAX);
        ctx.event(DispatcherEvent::OpCodeDispatched {
            opcode: cmd.opcode,
            port: port32,
        });
        if !found {
            ctx.event(DispatcherEvent::InvalidOpcode { opcode: cmd.opcode });
            ctx.respond(
                CmdToken {
                    opcode: cmd.opcode,
                    seq: cmd.seq,
                },
                CmdStatus::InvalidOpcode,
            );
        }
    }

    fn on_response(&mut self, ctx: &mut Ctx<'_, Self>, r: &CmdResponse) {
        let Some(i) = self
            .pending
            .iter()
            .position(|&(op, seq, _)| op == r.opcode && seq == r.seq)
        else {
            return;
        };
        let (_, _, port) = self.pending.remove(i);
        if r.status == CmdStatus::Ok {
            ctx.event(DispatcherEvent::OpCodeCompleted { opcode: r.opcode });
        } else {
            self.errors = self.errors.saturating_add(1);
            ctx.event(DispatcherEvent::OpCodeError {
                opcode: r.opcode,
                status: r.status as u8,
            });
        }
        ctx.send(DispatcherOut::Status(port, *r));
    }
}
