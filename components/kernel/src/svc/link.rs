//! The two ends of the ground link inside the flight software: the framer turns command
//! responses, events and telemetry packets into encoded packets (header, postcard, CRC32)
//! for the transport; the deframer turns received bytes into commands for the dispatcher
//! and data products for the components wired to its data ports, refusing malformed ones
//! with an event (and losing nothing else).

use crate::bus::{CmdResponse, EventRecord};
use crate::component::{Component, ComponentKind, Ctx, PortNum};
use crate::defs::{NoCommands, NoParams};
use crate::packet::{Body, CommandPacket, DataPacket, MAX_PACKET, Packet, PacketError, TlmPacket};

/// One encoded packet.
pub type Frame = heapless::Vec<u8, MAX_PACKET>;

crate::events! {
    /// Events of the framer.
    pub enum FramerEvent {
        /// A packet could not be encoded.
        EncodeFailed = 0x00 { kind: u8 } WarningHi "could not encode a packet of kind {}" throttle 10,
    }
}

crate::telemetry! {
    /// Channels of the framer.
    pub enum FramerTlm {
        /// Packets framed.
        Frames = 0x00: u32,
        /// Bytes framed.
        Bytes = 0x01: u64,
    }
}

crate::ports! {
    impl Framer {
        sched [schedule],
        inputs {
            /// A command response for the ground.
            sync on_response: CmdResponse [1] optional,
            /// An event for the ground.
            sync on_event: EventRecord [1] optional,
            /// A telemetry packet for the ground.
            sync on_tlm: TlmPacket [1] optional,
        }
        /// Output ports of the framer.
        #[derive(Clone, Debug, PartialEq)]
        outputs FramerOut {
            /// An encoded packet for the transport.
            Frame: Frame [1],
        }
    }
}

/// The framer.
#[derive(Debug, Default)]
pub struct Framer {
    seq: u32,
    frames: u32,
    bytes: u64,
}

impl Framer {
    /// A framer whose first packet has sequence number 0.
    pub fn new() -> Self {
        Self::default()
    }

    fn frame(&mut self, ctx: &mut Ctx<'_, Self>, body: Body) {
        let kind = body.kind() as u8;
        let pkt = Packet::new(self.seq, ctx.now(), body);
        let mut frame = Frame::new();
        // The frame is a fixed-capacity buffer: fill it to capacity, encode, then trim.
        let _ = frame.resize_default(MAX_PACKET);
        match pkt.encode(&mut frame) {
            Ok(n) => {
                frame.truncate(n);
                self.seq = self.seq.wrapping_add(1);
                self.frames = self.frames.saturating_add(1);
                self.bytes = self.bytes.saturating_add(n as u64);
                ctx.send(FramerOut::Frame(0, frame));
            }
            Err(_) => ctx.event(FramerEvent::EncodeFailed { kind }),
        }
    }

    /// Input: a command response for the ground.
    pub fn on_response(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, r: &CmdResponse) {
        self.frame(ctx, Body::Response(*r));
    }

    /// Input: an event for the ground.
    pub fn on_event(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, e: &EventRecord) {
        self.frame(ctx, Body::Event(e.clone()));
    }

    /// Input: a telemetry packet for the ground.
    pub fn on_tlm(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, t: &TlmPacket) {
        self.frame(ctx, Body::Telemetry(t.clone()));
    }
}

impl Component for Framer {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = FramerOut;
    type Cmd = NoCommands;
    type Event = FramerEvent;
    type Tlm = FramerTlm;
    type Param = NoParams;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        ctx.tlm(FramerTlm::Frames(self.frames));
        ctx.tlm(FramerTlm::Bytes(self.bytes));
    }
}

crate::events! {
    /// Events of the deframer.
    pub enum DeframerEvent {
        /// Received bytes are not a valid packet.
        BadPacket = 0x00 { reason: u8, len: u32 } WarningLo "refused a malformed packet (reason {}, {} bytes)" throttle 20,
        /// A valid packet that is neither a command nor a data product arrived on the uplink.
        NotACommand = 0x01 { kind: u8 } WarningLo "uplink packet of kind {} is not a command" throttle 20,
        /// A data product named a data port the deframer does not have.
        BadDataPort = 0x02 { port: u8 } WarningLo "uplink data product for port {}: no such port" throttle 20,
    }
}

crate::telemetry! {
    /// Channels of the deframer.
    pub enum DeframerTlm {
        /// Commands received.
        Commands = 0x00: u32 [on_change],
        /// Packets refused.
        Refused = 0x01: u32 [on_change],
        /// Data products received.
        DataProducts = 0x02: u32 [on_change],
    }
}

crate::ports! {
    impl Deframer {
        sched [schedule],
        inputs {
            /// Bytes received from the transport (one packet).
            sync on_bytes: [u8] [1] optional,
            /// A frame received from the transport.
            sync on_frame: Frame [1] optional,
        }
        /// Output ports of the deframer.
        #[derive(Clone, Debug, PartialEq)]
        outputs DeframerOut {
            /// A command for the dispatcher.
            Command: CommandPacket [1],
            /// A data product, on the port it names (`0..DATA_PORTS`).
            Data: DataPacket [DATA_PORTS],
        }
    }
}

/// The number of the deframer's data output ports.
pub const DATA_PORTS: usize = 4;

/// The deframer.
#[derive(Debug, Default)]
pub struct Deframer {
    commands: u32,
    refused: u32,
    data: u32,
}

impl Deframer {
    /// A deframer that has seen nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// Input: bytes received from the transport (one packet).
    pub fn on_bytes(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, bytes: &[u8]) {
        match Packet::decode(bytes) {
            Ok(Packet {
                body: Body::Command(cmd),
                ..
            }) => {
                self.commands = self.commands.saturating_add(1);
                ctx.send(DeframerOut::Command(0, cmd));
            }
            Ok(Packet {
                body: Body::Data(d),
                ..
            }) => {
                let port = usize::from(d.port);
                if port < DATA_PORTS {
                    self.data = self.data.saturating_add(1);
                    ctx.send(DeframerOut::Data(port, d));
                } else {
                    self.refused = self.refused.saturating_add(1);
                    ctx.event(DeframerEvent::BadDataPort { port: d.port });
                }
            }
            Ok(p) => {
                self.refused = self.refused.saturating_add(1);
                ctx.event(DeframerEvent::NotACommand {
                    kind: p.body.kind() as u8,
                });
            }
            Err(e) => {
                self.refused = self.refused.saturating_add(1);
                let reason = match e {
                    PacketError::TooShort => 1,
                    PacketError::TooLong => 2,
                    PacketError::BadCrc => 3,
                    PacketError::BadVersion(_) => 4,
                    PacketError::Format => 5,
                    PacketError::KindMismatch => 6,
                    PacketError::BufferFull => 7,
                };
                ctx.event(DeframerEvent::BadPacket {
                    reason,
                    len: crate::value::sat_u32(bytes.len()),
                });
            }
        }
    }

    /// Input: a frame (as the framer makes them) received from the transport.
    pub fn on_frame(&mut self, ctx: &mut Ctx<'_, Self>, port: PortNum, frame: &Frame) {
        self.on_bytes(ctx, port, frame);
    }
}

impl Component for Deframer {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = DeframerOut;
    type Cmd = NoCommands;
    type Event = DeframerEvent;
    type Tlm = DeframerTlm;
    type Param = NoParams;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        ctx.tlm(DeframerTlm::Commands(self.commands));
        ctx.tlm(DeframerTlm::Refused(self.refused));
        ctx.tlm(DeframerTlm::DataProducts(self.data));
    }
}
