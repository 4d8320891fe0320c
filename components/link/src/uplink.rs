//! The secure uplink: every frame from the transport is opened (layout, key id, MAC,
//! freshness, anti-replay window) before its payload goes on to the deframer; a refused
//! frame goes nowhere, is counted by reason in telemetry and reported by a throttled
//! WARNING_HI event. An empty payload is a heartbeat (it keeps the link up, nothing is
//! passed on). No authenticated frame for `LOS_TIMEOUT_S` (once the link was up) is a loss
//! of signal: a WARNING_HI event and the configured hold commands (e.g. `ctrl.STOP`,
//! `teleop.CLEAR`) sent to the dispatcher; the next good frame brings the link back up.
//!
//! The highest sequence number accepted is [`SecureUplink::highest`]: the runner persists
//! it and gives it back at start ([`UplinkConfig::floor`]) so a restart refuses old frames.

use crate::frame::{self, Direction, LinkKey, Reject};
use kernel::component::{Ctx, PortNum};
use kernel::packet::CommandPacket;
use kernel::svc::link::Frame;
use kernel::{CmdStatus, Component, ComponentKind, NoCommands};

/// The most hold commands sent on loss of signal.
pub const MAX_HOLD_COMMANDS: usize = 4;

kernel::events! {
    /// Events of the secure uplink.
    pub enum UplinkEvent {
        /// A frame was refused (reason: 1 malformed, 2 unknown key, 3 bad MAC, 4 replay,
        /// 5 stale, 6 future).
        FrameRejected = 0x00 { reason: u8, len: u32, total: u32 } WarningHi "uplink frame refused (reason {}, {} bytes, {} refused so far)" throttle 10,
        /// No authenticated uplink for longer than the timeout: safe hold.
        LossOfSignal = 0x01 { age_s: f64 } WarningHi "loss of signal: no uplink for {} s, holding",
        /// An authenticated frame arrived after a loss of signal.
        SignalAcquired = 0x02 { gap_s: f64 } ActivityHi "uplink back after {} s",
    }
}

kernel::telemetry! {
    /// Channels of the secure uplink.
    pub enum UplinkTlm {
        /// Frames accepted.
        Accepted = 0x00: u32 [on_change],
        /// Frames refused as malformed.
        RejMalformed = 0x01: u32 [on_change],
        /// Frames refused for an unknown key id.
        RejUnknownKey = 0x02: u32 [on_change],
        /// Frames refused for a bad MAC.
        RejBadMac = 0x03: u32 [on_change],
        /// Frames refused as replays.
        RejReplay = 0x04: u32 [on_change],
        /// Frames refused as stale.
        RejStale = 0x05: u32 [on_change],
        /// Frames refused as from the future.
        RejFuture = 0x06: u32 [on_change],
        /// The highest sequence number accepted.
        HighestSeq = 0x07: u64 [on_change],
        /// Seconds since the last authenticated frame (-1: none yet).
        LastFrameAge = 0x08: f64 in "s",
        /// 1 while the link is up.
        LinkUp = 0x09: u8 [on_change],
    }
}

kernel::params! {
    /// Parameters of the secure uplink.
    pub enum UplinkParam {
        /// Refuse frames whose time tag is further than this from the flight clock.
        FreshnessS = 0x00: f64 = 30.0, range(0.05, 86400.0) in "s",
        /// Loss of signal after this long without an authenticated frame.
        LosTimeoutS = 0x01: f64 = 10.0, range(0.1, 86400.0) in "s",
    }
}

kernel::ports! {
    impl SecureUplink {
        sched [schedule],
        inputs {
            /// One frame's bytes from the transport.
            sync on_frame: [u8] [1] optional,
        }
        /// Output ports of the secure uplink.
        #[derive(Clone, Debug, PartialEq)]
        outputs UplinkOut {
            /// An authenticated packet for the deframer.
            Packet: Frame [1],
            /// A hold command for the dispatcher (loss of signal).
            Command: CommandPacket [1],
        }
    }
}

/// How the uplink is set up.
#[derive(Clone, Debug)]
pub struct UplinkConfig {
    /// The key.
    pub key: LinkKey,
    /// The highest sequence number accepted before (persisted): it and everything below
    /// are refused.
    pub floor: u64,
    /// The Unix time (microseconds) of flight time zero: the flight clock in Unix time is
    /// `now + utc_offset_us`.
    pub utc_offset_us: u64,
    /// The commands sent on loss of signal (opcodes, no arguments).
    pub hold_opcodes: heapless::Vec<u32, MAX_HOLD_COMMANDS>,
}

/// The secure uplink.
#[derive(Debug)]
pub struct SecureUplink {
    cfg: UplinkConfig,
    window: frame::ReplayWindow,
    accepted: u32,
    rejected: [u32; 6],
    last_rx_us: Option<u64>,
    up: bool,
    fresh_us: u64,
    los_us: u64,
}

impl SecureUplink {
    /// An uplink with its configuration and the default parameters.
    pub fn new(cfg: UplinkConfig) -> Self {
        Self {
            window: frame::ReplayWindow::new(cfg.floor),
            cfg,
            accepted: 0,
            rejected: [0; 6],
            last_rx_us: None,
            up: false,
            fresh_us: 30_000_000,
            los_us: 10_000_000,
        }
    }

    /// The highest sequence number accepted (to persist).
    pub fn highest(&self) -> u64 {
        self.window.highest()
    }

    /// Frames accepted.
    pub fn accepted(&self) -> u32 {
        self.accepted
    }

    /// Frames refused for `r`.
    pub fn rejected(&self, r: Reject) -> u32 {
        self.rejected.get(r.index()).copied().unwrap_or(0)
    }

    /// True while the link is up.
    pub fn link_up(&self) -> bool {
        self.up
    }

    fn utc_now(&self, ctx: &Ctx<'_, Self>) -> u64 {
        ctx.now().as_micros().saturating_add(self.cfg.utc_offset_us)
    }

    fn refuse(&mut self, ctx: &mut Ctx<'_, Self>, r: Reject, len: usize) {
        if let Some(n) = self.rejected.get_mut(r.index()) {
            *n = n.saturating_add(1);
        }
        let total = self.rejected.iter().fold(0u32, |a, &n| a.saturating_add(n));
        ctx.event(UplinkEvent::FrameRejected {
            reason: r as u8,
            len: len as u32,
            total,
        });
    }

    /// Input: one frame's bytes from the transport.
    pub fn on_frame(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, bytes: &[u8]) {
        let now = self.utc_now(ctx);
        let (h, payload) =
            match frame::open(&self.cfg.key, Direction::Up, bytes, now, self.fresh_us) {
                Ok(x) => x,
                Err(r) => return self.refuse(ctx, r, bytes.len()),
            };
        if !self.window.accept(h.seq) {
            return self.refuse(ctx, Reject::Replay, bytes.len());
        }
        self.accepted = self.accepted.saturating_add(1);
        let flight_now = ctx.now().as_micros();
        if !self.up {
            if let Some(last) = self.last_rx_us {
                let gap = flight_now.saturating_sub(last) as f64 * 1e-6;
                ctx.event(UplinkEvent::SignalAcquired { gap_s: gap });
            }
            self.up = true;
        }
        self.last_rx_us = Some(flight_now);
        if payload.is_empty() {
            return; // heartbeat
        }
        if let Ok(p) = Frame::from_slice(payload) {
            ctx.send(UplinkOut::Packet(0, p));
        }
    }
}

impl Component for SecureUplink {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = UplinkOut;
    type Cmd = NoCommands;
    type Event = UplinkEvent;
    type Tlm = UplinkTlm;
    type Param = UplinkParam;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        let now = ctx.now().as_micros();
        let age = self.last_rx_us.map(|t| now.saturating_sub(t));
        if let (true, Some(age)) = (self.up, age) {
            if age > self.los_us {
                self.up = false;
                ctx.event(UplinkEvent::LossOfSignal {
                    age_s: age as f64 * 1e-6,
                });
                for (i, &op) in self.cfg.hold_opcodes.iter().enumerate() {
                    let cmd = CommandPacket {
                        opcode: op,
                        seq: 0xFFFF_FF00 | i as u32,
                        args: heapless::Vec::new(),
                    };
                    ctx.send(UplinkOut::Command(0, cmd));
                }
            }
        }
        ctx.tlm(UplinkTlm::Accepted(self.accepted));
        let r = self.rejected;
        ctx.tlm(UplinkTlm::RejMalformed(r[0]));
        ctx.tlm(UplinkTlm::RejUnknownKey(r[1]));
        ctx.tlm(UplinkTlm::RejBadMac(r[2]));
        ctx.tlm(UplinkTlm::RejReplay(r[3]));
        ctx.tlm(UplinkTlm::RejStale(r[4]));
        ctx.tlm(UplinkTlm::RejFuture(r[5]));
        ctx.tlm(UplinkTlm::HighestSeq(self.window.highest()));
        ctx.tlm(UplinkTlm::LastFrameAge(
            age.map_or(-1.0, |a| a as f64 * 1e-6),
        ));
        ctx.tlm(UplinkTlm::LinkUp(u8::from(self.up)));
    }

    fn set_param(&mut self, _ctx: &mut Ctx<'_, Self>, p: UplinkParam) -> Result<(), CmdStatus> {
        match p {
            UplinkParam::FreshnessS(s) => self.fresh_us = (s * 1e6).round() as u64,
            UplinkParam::LosTimeoutS(s) => self.los_us = (s * 1e6).round() as u64,
        }
        Ok(())
    }
}
