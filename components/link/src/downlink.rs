//! The secure downlink and its scheduler: the framer's packets wait in two bounded queues
//! by priority (responses and events first, telemetry second); a token bucket filled at
//! `BUDGET_BPS` bytes per second lets out what the budget allows (at once when a packet
//! arrives, and at each scheduled cycle), highest
//! priority first, each packet sealed in an authenticated frame (its own sequence number
//! and time tag, [`Direction::Down`]) into a bounded transmit queue that the transport
//! drains ([`SecureDownlink::pop`]). Whatever does not fit is dropped and counted by reason.
//! It also notes every fault event (WARNING_HI or FATAL) that went down, for run summaries.

use crate::frame::{self, Direction, FrameBuf, LinkKey};
use kernel::component::{Ctx, PortNum};
use kernel::packet::{Body, Packet, PacketKind};
use kernel::svc::link::Frame;
use kernel::{CmdStatus, Component, ComponentKind, NoCommands, Severity};

/// Depth of the response and event queue.
pub const HI_DEPTH: usize = 32;
/// Depth of the telemetry queue.
pub const TLM_DEPTH: usize = 32;
/// Depth of the transmit queue.
pub const TX_DEPTH: usize = 32;
/// The most distinct fault events kept for the run summary.
pub const MAX_FAULT_KINDS: usize = 32;

kernel::events! {
    /// Events of the secure downlink.
    pub enum DownlinkEvent {
        /// A packet was dropped (reason: 1 response/event queue full, 2 telemetry queue
        /// full, 3 transmit queue full, 4 too long).
        Dropped = 0x00 { reason: u8, total: u32 } WarningLo "downlink dropped a packet (reason {}, {} so far)" throttle 10,
    }
}

kernel::telemetry! {
    /// Channels of the secure downlink.
    pub enum DownlinkTlm {
        /// Frames sent.
        Frames = 0x00: u32,
        /// Bytes sent (frames, headers and MACs included).
        Bytes = 0x01: u64,
        /// Dropped: response/event queue full.
        DropHiFull = 0x02: u32 [on_change],
        /// Dropped: telemetry queue full.
        DropTlmFull = 0x03: u32 [on_change],
        /// Dropped: transmit queue full (the transport is not draining).
        DropTxFull = 0x04: u32 [on_change],
        /// Dropped: too long for a frame.
        DropTooLong = 0x05: u32 [on_change],
        /// Packets waiting (both queues).
        Queued = 0x06: u32,
    }
}

kernel::params! {
    /// Parameters of the secure downlink.
    pub enum DownlinkParam {
        /// The downlink's byte budget per second (frames whole).
        BudgetBps = 0x00: u32 = 65536, range(1024, 100000000) in "B/s",
    }
}

kernel::ports! {
    impl SecureDownlink {
        sched [schedule],
        inputs {
            /// One packet from the framer.
            sync on_frame: Frame [1] optional,
        }
        /// Output ports of the secure downlink (none: the transport drains it).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs DownlinkOut {}
    }
}

/// How the downlink is set up.
#[derive(Clone, Debug)]
pub struct DownlinkConfig {
    /// The key.
    pub key: LinkKey,
    /// The first sequence number (above every number sent before: e.g. the Unix time in
    /// microseconds at start).
    pub first_seq: u64,
    /// The Unix time (microseconds) of flight time zero.
    pub utc_offset_us: u64,
}

/// The secure downlink.
#[derive(Debug)]
pub struct SecureDownlink {
    cfg: DownlinkConfig,
    seq: u64,
    hi: heapless::Deque<Frame, HI_DEPTH>,
    tlm: heapless::Deque<Frame, TLM_DEPTH>,
    tx: heapless::Deque<FrameBuf, TX_DEPTH>,
    tokens: u64,
    budget: u64,
    last_us: Option<u64>,
    /// Frames sent.
    pub frames: u64,
    /// Bytes sent.
    pub bytes: u64,
    drops: [u32; 4],
    /// Fault events seen: (global event id, count).
    pub faults: heapless::Vec<(u32, u32), MAX_FAULT_KINDS>,
    scratch: FrameBuf,
}

impl SecureDownlink {
    /// A downlink with its configuration and the default budget.
    pub fn new(cfg: DownlinkConfig) -> Self {
        Self {
            seq: cfg.first_seq,
            cfg,
            hi: heapless::Deque::new(),
            tlm: heapless::Deque::new(),
            tx: heapless::Deque::new(),
            tokens: 0,
            budget: 65536,
            last_us: None,
            frames: 0,
            bytes: 0,
            drops: [0; 4],
            faults: heapless::Vec::new(),
            scratch: FrameBuf::new(),
        }
    }

    /// The next sealed frame for the transport, oldest first.
    pub fn pop(&mut self) -> Option<FrameBuf> {
        self.tx.pop_front()
    }

    /// Packets dropped, by reason (1..=4 as in the `Dropped` event).
    pub fn drops(&self) -> [u32; 4] {
        self.drops
    }

    fn drop_one(&mut self, ctx: &mut Ctx<'_, Self>, reason: u8) {
        if let Some(n) = self.drops.get_mut(usize::from(reason).saturating_sub(1)) {
            *n = n.saturating_add(1);
        }
        let total = self.drops.iter().fold(0u32, |a, &n| a.saturating_add(n));
        ctx.event(DownlinkEvent::Dropped { reason, total });
    }

    /// Input: one packet from the framer.
    pub fn on_frame(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, f: &Frame) {
        let tlm = match Packet::decode(f) {
            Ok(Packet {
                body: Body::Event(e),
                ..
            }) => {
                if e.severity <= Severity::WarningHi {
                    match self.faults.iter_mut().find(|x| x.0 == e.id) {
                        Some(x) => x.1 = x.1.saturating_add(1),
                        None => {
                            let _ = self.faults.push((e.id, 1));
                        }
                    }
                }
                false
            }
            Ok(p) => p.header.kind == PacketKind::Telemetry,
            Err(_) => false,
        };
        let r = if tlm {
            self.tlm.push_back(f.clone()).map_err(|_| 2)
        } else {
            self.hi.push_back(f.clone()).map_err(|_| 1)
        };
        if let Err(reason) = r {
            self.drop_one(ctx, reason);
        }
        // Send now what the budget allows (a response goes down in the slot it was made).
        self.pump(ctx);
    }

    /// Refills the token bucket for the time since the last call and lets out what it
    /// allows, responses and events first.
    fn pump(&mut self, ctx: &mut Ctx<'_, Self>) {
        let now = ctx.now().as_micros();
        let dt = self.last_us.map_or(0, |t| now.saturating_sub(t));
        self.last_us = Some(now);
        // Burst: a tenth of a second's budget, at least one whole frame.
        let burst = (self.budget / 10).max(frame::MAX_FRAME as u64);
        self.tokens = self
            .tokens
            .saturating_add(self.budget.saturating_mul(dt) / 1_000_000)
            .min(burst);
        // Bounded: at most every queued packet once.
        for _ in 0..HI_DEPTH + TLM_DEPTH {
            let from_hi = !self.hi.is_empty();
            let next = if from_hi {
                self.hi.front()
            } else {
                self.tlm.front()
            };
            let Some(len) = next.map(|f| (f.len() + frame::HEADER + frame::MAC) as u64) else {
                break;
            };
            if len > self.tokens {
                break;
            }
            let f = if from_hi {
                self.hi.pop_front()
            } else {
                self.tlm.pop_front()
            };
            if let Some(f) = f {
                self.send(ctx, &f);
            }
        }
    }

    fn send(&mut self, ctx: &mut Ctx<'_, Self>, f: &Frame) {
        let now = ctx.now().as_micros().saturating_add(self.cfg.utc_offset_us);
        if frame::seal(
            &self.cfg.key,
            Direction::Down,
            self.seq,
            now,
            f,
            &mut self.scratch,
        )
        .is_none()
        {
            return self.drop_one(ctx, 4);
        }
        self.seq = self.seq.wrapping_add(1);
        let n = self.scratch.len() as u64;
        if self.tx.push_back(self.scratch.clone()).is_err() {
            return self.drop_one(ctx, 3);
        }
        self.tokens = self.tokens.saturating_sub(n);
        self.frames = self.frames.saturating_add(1);
        self.bytes = self.bytes.saturating_add(n);
    }
}

impl Component for SecureDownlink {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = DownlinkOut;
    type Cmd = NoCommands;
    type Event = DownlinkEvent;
    type Tlm = DownlinkTlm;
    type Param = DownlinkParam;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        self.pump(ctx);
        {
            ctx.tlm(DownlinkTlm::Frames(self.frames as u32));
            ctx.tlm(DownlinkTlm::Bytes(self.bytes));
            let d = self.drops;
            ctx.tlm(DownlinkTlm::DropHiFull(d[0]));
            ctx.tlm(DownlinkTlm::DropTlmFull(d[1]));
            ctx.tlm(DownlinkTlm::DropTxFull(d[2]));
            ctx.tlm(DownlinkTlm::DropTooLong(d[3]));
            ctx.tlm(DownlinkTlm::Queued((self.hi.len() + self.tlm.len()) as u32));
        }
    }

    fn set_param(&mut self, _ctx: &mut Ctx<'_, Self>, p: DownlinkParam) -> Result<(), CmdStatus> {
        match p {
            DownlinkParam::BudgetBps(b) => self.budget = u64::from(b),
        }
        Ok(())
    }
}
