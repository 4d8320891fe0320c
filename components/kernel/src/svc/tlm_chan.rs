//! The telemetry channel service: at its rate group's rate, packs every channel written
//! since the last packing into telemetry packets for the downlink. Channels declared
//! `on_change` are only marked written when their value changed. A packet holds at most
//! [`MAX_TLM_ENTRIES`] values and at most as many bytes as fit [`MAX_PACKET`]: structured
//! values (arrays, structs) are larger, so fewer of them share a packet.

use crate::bus::TlmSlot;
use crate::component::{Component, ComponentKind, Ctx, Outbox};
use crate::defs::{NoCommands, NoParams};
use crate::packet::{MAX_PACKET, MAX_TLM_ENTRIES, TlmEntry, TlmPacket};
use crate::svc::TelemetryService;
use crate::time::Time;

crate::events! {
    /// Events of the telemetry service.
    pub enum TlmChanEvent {
        /// Packets were lost because the outbox was full.
        PacketsDropped = 0x00 { total: u32 } WarningHi "{} telemetry packets lost (outbox full)" throttle 10,
    }
}

crate::telemetry! {
    /// Channels of the telemetry service.
    pub enum TlmChanTlm {
        /// Packets sent.
        Packets = 0x00: u32,
        /// Channel values sent.
        Values = 0x01: u32,
        /// Packets lost.
        Dropped = 0x02: u32 [on_change],
    }
}

/// The longest encoding of one telemetry entry (id, time and a structured value).
const MAX_ENTRY_BYTES: usize = TlmEntry::MAX_ENCODED;
/// Bytes available for the entries of one packet: [`MAX_PACKET`] less the longest header
/// (version, kind, sequence number, time), the body's tag and length, and the CRC.
const ENTRY_BUDGET: usize = MAX_PACKET - 16 - 2 - 4;
const _: () = assert!(
    MAX_ENTRY_BYTES <= ENTRY_BUDGET,
    "the largest entry fits a packet"
);

crate::ports! {
    impl TlmChan {
        sched [schedule],
        inputs {}
        /// Output ports of the telemetry service.
        #[derive(Clone, Debug, PartialEq)]
        outputs TlmChanOut {
            /// A packet of channel values for the downlink.
            Packet: TlmPacket [1],
        }
    }
}

/// The telemetry channel service.
#[derive(Debug, Default)]
pub struct TlmChan {
    due: bool,
    packets: u32,
    values: u32,
    dropped: u32,
    reported_drops: u32,
}

impl TlmChan {
    /// A telemetry service with nothing sent.
    pub fn new() -> Self {
        Self::default()
    }

    /// Channel values packed so far.
    pub fn values_sent(&self) -> u32 {
        self.values
    }
}

impl Component for TlmChan {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = TlmChanOut;
    type Cmd = NoCommands;
    type Event = TlmChanEvent;
    type Tlm = TlmChanTlm;
    type Param = NoParams;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        ctx.tlm(TlmChanTlm::Packets(self.packets));
        ctx.tlm(TlmChanTlm::Values(self.values));
        ctx.tlm(TlmChanTlm::Dropped(self.dropped));
        if self.dropped != self.reported_drops {
            self.reported_drops = self.dropped;
            ctx.event(TlmChanEvent::PacketsDropped {
                total: self.dropped,
            });
        }
        self.due = true;
    }
}

impl TelemetryService for TlmChan {
    fn wants_pack(&self) -> bool {
        self.due
    }

    fn pack<'s>(
        &mut self,
        out: &mut Outbox<TlmChanOut>,
        _now: Time,
        slots: impl Iterator<Item = &'s mut TlmSlot>,
    ) {
        self.due = false;
        let mut pkt = TlmPacket::default();
        let mut bytes = 0usize;
        for s in slots.filter(|s| s.updated) {
            s.updated = false;
            let entry = TlmEntry {
                id: s.id,
                time: s.time,
                value: s.value,
            };
            // Large (structured) values can make 24 entries longer than a packet: split by
            // encoded size too (computed, not encoded).
            let size = entry.encoded_len().min(MAX_ENTRY_BYTES);
            if pkt.entries.len() == MAX_TLM_ENTRIES || bytes + size > ENTRY_BUDGET {
                self.flush(out, core::mem::take(&mut pkt));
                bytes = 0;
            }
            bytes += size;
            let _ = pkt.entries.push(entry);
        }
        if !pkt.entries.is_empty() {
            self.flush(out, pkt);
        }
    }
}

impl TlmChan {
    fn flush(&mut self, out: &mut Outbox<TlmChanOut>, pkt: TlmPacket) {
        let n = u32::try_from(pkt.entries.len()).unwrap_or(u32::MAX);
        if out.push(TlmChanOut::Packet(0, pkt)) {
            self.packets = self.packets.saturating_add(1);
            self.values = self.values.saturating_add(n);
        } else {
            self.dropped = self.dropped.saturating_add(1);
        }
    }
}
