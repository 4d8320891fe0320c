//! The F Prime framer: events and telemetry packets to F Prime frames, queued (bounded)
//! for the transport that carries them to the GDS. Idle until a transport attaches
//! ([`FprimeFramer::attach`]), so a deployment that has the F Prime link but runs without a
//! GDS does no work for it. Command responses are counted, not sent: the GDS learns them
//! from the dispatcher's events.
//!
//! It also passes every event and telemetry packet on (its `Event` and `Tlm` outputs, when
//! they are connected) to another link's framer, so that one event log and one telemetry
//! service feed both links: `evlog.Event[0] -> fp_framer.on_event[0]`,
//! `fp_framer.Event[0] -> framer.on_event[0]`.

use super::packet::{self, Writer};
use super::{FpFrame, MAX_FRAME, MAX_PAYLOAD, frame};
use crate::bus::{CmdResponse, EventRecord};
use crate::component::{Component, ComponentKind, Ctx, PortNum};
use crate::defs::{NoCommands, NoParams};
use crate::packet::TlmPacket;

/// Frames the framer holds for the transport; one more is dropped and counted. Sized for
/// one cycle of its rate group at its busiest: a telemetry packing (which reaches it from
/// the 10 Hz group all at once) and the events of the 1 kHz group's last 10 ms together.
pub const TX_DEPTH: usize = 64;

crate::events! {
    /// Events of the F Prime framer.
    pub enum FprimeFramerEvent {
        /// An event or a telemetry value did not fit a frame (it is dropped).
        EncodeFailed = 0x00 { descriptor: u16 } WarningHi "could not encode an F Prime packet (descriptor {})" throttle 10,
        /// The transmit queue was full: frames were dropped (the transport is slower than
        /// the downlink, or stalled).
        TxOverflow = 0x01 { dropped: u32 } WarningHi "F Prime downlink queue full ({} frames dropped so far)" throttle 10,
    }
}

crate::telemetry! {
    /// Channels of the F Prime framer.
    pub enum FprimeFramerTlm {
        /// Frames queued for the transport.
        Frames = 0x00: u32,
        /// Bytes framed.
        Bytes = 0x01: u64,
        /// Frames dropped because the transmit queue was full.
        Dropped = 0x02: u32 [on_change],
    }
}

crate::ports! {
    impl FprimeFramer {
        sched [schedule],
        inputs {
            /// An event for the GDS.
            sync on_event: EventRecord [1] optional,
            /// A telemetry packet for the GDS.
            sync on_tlm: TlmPacket [1] optional,
            /// A command response (counted; the GDS sees the dispatcher's events).
            sync on_response: CmdResponse [1] optional,
        }
        /// Output ports of the F Prime framer (its frames go to the transport through
        /// [`FprimeFramer::pop_frame`]). (Stored inline, not boxed: no allocation.)
        #[allow(clippy::large_enum_variant)]
        #[derive(Clone, Debug, PartialEq)]
        outputs FprimeFramerOut {
            /// Each event received, passed on to another link.
            Event: EventRecord [1],
            /// Each telemetry packet received, passed on to another link.
            Tlm: TlmPacket [1],
        }
    }
}

/// The F Prime framer.
#[derive(Debug, Default)]
pub struct FprimeFramer {
    attached: bool,
    pass_events: bool,
    pass_tlm: bool,
    tx: heapless::Deque<FpFrame, TX_DEPTH>,
    frames: u32,
    bytes: u64,
    dropped: u32,
    reported_dropped: u32,
    responses: u32,
}

impl FprimeFramer {
    /// A framer with no transport attached.
    pub fn new() -> Self {
        Self::default()
    }

    /// A transport is attached: frame from now on.
    pub fn attach(&mut self) {
        self.attached = true;
    }

    /// Whether a transport is attached.
    pub fn attached(&self) -> bool {
        self.attached
    }

    /// The oldest frame waiting for the transport.
    pub fn pop_frame(&mut self) -> Option<FpFrame> {
        self.tx.pop_front()
    }

    /// Frames waiting for the transport.
    pub fn queued(&self) -> usize {
        self.tx.len()
    }

    /// Command responses seen (not sent).
    pub fn responses(&self) -> u32 {
        self.responses
    }

    fn queue(&mut self, payload: &[u8]) -> bool {
        let mut f = FpFrame::new();
        let _ = f.resize_default(MAX_FRAME);
        let Some(n) = frame::encode(payload, &mut f) else {
            return false;
        };
        f.truncate(n);
        self.bytes = self.bytes.saturating_add(n as u64);
        if self.tx.push_back(f).is_err() {
            self.dropped = self.dropped.saturating_add(1);
        } else {
            self.frames = self.frames.saturating_add(1);
        }
        true
    }

    /// Input: an event for the GDS.
    pub fn on_event(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, e: &EventRecord) {
        if self.pass_events {
            ctx.send(FprimeFramerOut::Event(0, e.clone()));
        }
        if !self.attached {
            return;
        }
        let mut buf = [0u8; MAX_PAYLOAD];
        let ok = match packet::encode_event(e.id, &e.time, &e.args, &mut buf) {
            Ok(n) => self.queue(buf.get(..n).unwrap_or_default()),
            Err(_) => false,
        };
        if !ok {
            ctx.event(FprimeFramerEvent::EncodeFailed {
                descriptor: super::apid::LOG,
            });
        }
    }

    /// Input: a telemetry packet for the GDS, in as many frames as it needs.
    pub fn on_tlm(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, t: &TlmPacket) {
        if self.pass_tlm {
            ctx.send(FprimeFramerOut::Tlm(0, t.clone()));
        }
        if !self.attached {
            return;
        }
        let mut buf = [0u8; MAX_PAYLOAD];
        let mut failed = false;
        let mut entries = t.entries.iter().peekable();
        // Each pass sends one frame of at least one entry (or drops one that cannot fit).
        for _ in 0..=t.entries.len() {
            if entries.peek().is_none() {
                break;
            }
            let mut w = Writer::new(&mut buf);
            let _ = packet::begin_telemetry(&mut w);
            let mut any = false;
            while let Some(e) = entries.peek() {
                if w.len() + packet::tlm_entry_len(&e.value) > MAX_PAYLOAD {
                    break;
                }
                if packet::put_tlm_entry(&mut w, e.id, &e.time, &e.value).is_err() {
                    failed = true;
                }
                any = true;
                entries.next();
            }
            if !any {
                failed = true;
                entries.next();
                continue;
            }
            let n = w.len();
            if !self.queue(buf.get(..n).unwrap_or_default()) {
                failed = true;
            }
        }
        if failed {
            ctx.event(FprimeFramerEvent::EncodeFailed {
                descriptor: super::apid::TELEM,
            });
        }
    }

    /// Input: a command response (counted only).
    pub fn on_response(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, _r: &CmdResponse) {
        self.responses = self.responses.saturating_add(1);
    }
}

impl Component for FprimeFramer {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = FprimeFramerOut;
    type Cmd = NoCommands;
    type Event = FprimeFramerEvent;
    type Tlm = FprimeFramerTlm;
    type Param = NoParams;

    fn wired(&mut self, wiring: &crate::ports::Wiring) {
        self.pass_events = wiring.connected_outputs("Event").any(|p| p == 0);
        self.pass_tlm = wiring.connected_outputs("Tlm").any(|p| p == 0);
    }

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        if self.dropped != self.reported_dropped {
            ctx.event(FprimeFramerEvent::TxOverflow {
                dropped: self.dropped,
            });
            self.reported_dropped = self.dropped;
        }
        ctx.tlm(FprimeFramerTlm::Frames(self.frames));
        ctx.tlm(FprimeFramerTlm::Bytes(self.bytes));
        ctx.tlm(FprimeFramerTlm::Dropped(self.dropped));
    }
}
