//! Health: pings the components it watches at its rate, raises a warning when one does not
//! answer in time, and reports the deployment's drop counters (queues and outboxes that
//! overflowed, unconnected ports) as telemetry with an event whenever one grows.

use crate::bus::DropCounters;
use crate::component::{CmdReply, CmdToken, Component, ComponentKind, Ctx, PortNum};
use crate::defs::{CmdStatus, NoParams};

/// The most components one health instance watches.
pub const MAX_WATCHED: usize = 8;

crate::commands! {
    /// Commands of the health service.
    pub enum HealthCmd {
        /// Turns ping checking on or off.
        Enable = 0x00 { enabled: bool },
    }
}

crate::events! {
    /// Events of the health service.
    pub enum HealthEvent {
        /// A watched component did not answer its ping in time.
        PingLate = 0x00 { port: u8, cycles: u32 } WarningHi "component on ping port {} has not answered for {} cycles" throttle 10,
        /// A late component answered again.
        PingRecovered = 0x01 { port: u8 } ActivityHi "component on ping port {} answers again",
        /// Something was dropped somewhere in the deployment.
        Drops = 0x02 { outbox: u32, unconnected: u32, async_queue: u32, routing: u32 } WarningHi "drops: outbox {} unconnected {} async queue {} routing bound {}" throttle 20,
    }
}

crate::telemetry! {
    /// Channels of the health service.
    pub enum HealthTlm {
        /// Pings that went unanswered past the warning limit.
        LatePings = 0x00: u32 [on_change],
        /// Outbox overflows.
        OutboxDrops = 0x01: u32 [on_change],
        /// Messages on unconnected ports.
        UnconnectedDrops = 0x02: u32 [on_change],
        /// Async queue overflows.
        QueueDrops = 0x03: u32 [on_change],
        /// Events suppressed by throttles.
        Throttled = 0x04: u32 [on_change],
    }
}

crate::ports! {
    impl Health {
        sched [schedule],
        inputs {
            /// A watched component's answer to its ping (port n: the n-th watched one).
            sync on_pong: u32 [8] optional,
        }
        /// Output ports of the health service.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs HealthOut {
            /// A ping with its key, to the component on that port.
            Ping: u32 [8],
        }
    }
}

/// The health service.
#[derive(Debug)]
pub struct Health {
    watched: [bool; MAX_WATCHED],
    warn_cycles: u32,
    enabled: bool,
    outstanding: [Option<(u32, u32)>; MAX_WATCHED],
    late: [bool; MAX_WATCHED],
    late_pings: u32,
    next_key: u32,
    last_drops: DropCounters,
}

impl Health {
    /// A health service that warns (`PingLate`) when a watched component has not answered
    /// after `warn_cycles` of its cycles. It watches the components its `Ping` ports are
    /// connected to in the topology (see [`Component::wired`]); alone (in a harness), the
    /// ports given to [`Health::watching`].
    pub fn new(warn_cycles: u32) -> Self {
        Self {
            watched: [false; MAX_WATCHED],
            warn_cycles: warn_cycles.max(1),
            enabled: true,
            outstanding: [None; MAX_WATCHED],
            late: [false; MAX_WATCHED],
            late_pings: 0,
            next_key: 1,
            last_drops: DropCounters::default(),
        }
    }

    /// Watches ping ports `0..n` (for use without a topology, which sets them itself).
    pub fn watching(mut self, n: usize) -> Self {
        for (i, w) in self.watched.iter_mut().enumerate() {
            *w = i < n;
        }
        self
    }

    /// The input port on which components answer: `key` is the ping's.
    pub fn on_pong(&mut self, ctx: &mut Ctx<'_, Self>, port: PortNum, key: &u32) {
        let Some(slot) = self.outstanding.get_mut(port) else {
            return;
        };
        if matches!(*slot, Some((k, _)) if k == *key) {
            *slot = None;
            if let Some(late) = self.late.get_mut(port) {
                if *late {
                    *late = false;
                    ctx.event(HealthEvent::PingRecovered {
                        port: u8::try_from(port).unwrap_or(u8::MAX),
                    });
                }
            }
        }
    }
}

impl Component for Health {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = HealthOut;
    type Cmd = HealthCmd;
    type Event = HealthEvent;
    type Tlm = HealthTlm;
    type Param = NoParams;

    /// Watches exactly the ping ports the topology connected.
    fn wired(&mut self, wiring: &crate::ports::Wiring) {
        self.watched = [false; MAX_WATCHED];
        for port in wiring.connected_outputs("Ping") {
            if let Some(w) = self.watched.get_mut(port) {
                *w = true;
            }
        }
    }

    fn command(&mut self, _ctx: &mut Ctx<'_, Self>, cmd: HealthCmd, _t: CmdToken) -> CmdReply {
        match cmd {
            HealthCmd::Enable { enabled } => {
                self.enabled = enabled;
                if !enabled {
                    self.outstanding = [None; MAX_WATCHED];
                }
                CmdReply::Done(CmdStatus::Ok)
            }
        }
    }

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        if self.enabled {
            for port in (0..MAX_WATCHED).filter(|&p| self.watched.get(p).copied().unwrap_or(false))
            {
                let (Some(slot), Some(late)) =
                    (self.outstanding.get_mut(port), self.late.get_mut(port))
                else {
                    continue;
                };
                match *slot {
                    None => {
                        let key = self.next_key;
                        self.next_key = self.next_key.wrapping_add(1);
                        *slot = Some((key, 0));
                        ctx.send(HealthOut::Ping(port, key));
                    }
                    Some((key, cycles)) => {
                        let cycles = cycles.saturating_add(1);
                        *slot = Some((key, cycles));
                        if cycles >= self.warn_cycles {
                            if !*late {
                                *late = true;
                                self.late_pings = self.late_pings.saturating_add(1);
                            }
                            ctx.event(HealthEvent::PingLate {
                                port: u8::try_from(port).unwrap_or(u8::MAX),
                                cycles,
                            });
                        }
                    }
                }
            }
        }
        let d = ctx.bus().all_drops();
        let queues = d.async_queue;
        if d != self.last_drops {
            let grew = d.outbox > self.last_drops.outbox
                || d.unconnected > self.last_drops.unconnected
                || d.async_queue > self.last_drops.async_queue
                || d.routing_bound > self.last_drops.routing_bound;
            if grew {
                ctx.event(HealthEvent::Drops {
                    outbox: d.outbox,
                    unconnected: d.unconnected,
                    async_queue: d.async_queue,
                    routing: d.routing_bound,
                });
            }
            self.last_drops = d;
        }
        ctx.tlm(HealthTlm::LatePings(self.late_pings));
        ctx.tlm(HealthTlm::OutboxDrops(d.outbox));
        ctx.tlm(HealthTlm::UnconnectedDrops(d.unconnected));
        ctx.tlm(HealthTlm::QueueDrops(queues));
        ctx.tlm(HealthTlm::Throttled(d.throttled));
    }
}
