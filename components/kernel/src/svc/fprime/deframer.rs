//! The F Prime deframer: the byte stream from the GDS to commands for the dispatcher.
//! Frames are found by [`FrameReader`] (byte-by-byte resync over
//! keepalives and garbage); each command's big-endian arguments are converted to the
//! kernel's from the deployment's command descriptors. An oversized frame, a wrong CRC, a
//! packet that is not a command, or arguments that do not decode are counted and reported
//! by an event, and dropped; a command with an opcode nobody owns goes to the dispatcher,
//! which answers `INVALID_OPCODE` (`INVALID_OPCODE` and `OpCodeError` events).

use super::frame::{FrameError, FrameReader};
use super::packet::{self, FpPacketError};
use crate::component::{Component, ComponentKind, Ctx, PortNum};
use crate::defs::{ArgDef, INSTANCE_SPAN, NoCommands, NoParams, PRM_SET_BASE, THROTTLE_CLEAR};
use crate::packet::CommandPacket;
use crate::topology::InstanceDef;
use crate::value::ValueType;

crate::events! {
    /// Events of the F Prime deframer.
    pub enum FprimeDeframerEvent {
        /// A frame was refused (reason 1: length over the limit, 2: wrong CRC).
        BadFrame = 0x00 { reason: u8, len: u32 } WarningLo "refused an F Prime frame (reason {}, length {})" throttle 20,
        /// A valid frame's packet is not a command (its descriptor).
        NotACommand = 0x01 { descriptor: u16 } WarningLo "uplink packet with descriptor {} is not a command" throttle 20,
        /// A command's arguments do not decode as its declared types (reason 1: too
        /// short, 3: trailing bytes, 4: bad value): dropped.
        BadArguments = 0x02 { opcode: u32, reason: u8 } WarningLo "command {} refused: its arguments do not decode (reason {})" throttle 20,
    }
}

crate::telemetry! {
    /// Channels of the F Prime deframer.
    pub enum FprimeDeframerTlm {
        /// Commands passed to the dispatcher.
        Commands = 0x00: u32 [on_change],
        /// Frames refused (oversized or wrong CRC).
        BadFrames = 0x01: u32 [on_change],
        /// Packets refused (not a command, arguments that do not decode).
        Refused = 0x02: u32 [on_change],
        /// Bytes skipped outside any valid frame (keepalives, noise).
        Skipped = 0x03: u32 [on_change],
    }
}

crate::ports! {
    impl FprimeDeframer {
        sched [schedule],
        inputs {
            /// Bytes received from the GDS (any chunk of the stream).
            sync on_bytes: [u8] [1] optional,
        }
        /// Output ports of the F Prime deframer.
        #[derive(Clone, Debug, PartialEq)]
        outputs FprimeDeframerOut {
            /// A command for the dispatcher.
            Command: CommandPacket [1],
        }
    }
}

/// The F Prime deframer.
#[derive(Debug)]
pub struct FprimeDeframer {
    instances: &'static [InstanceDef],
    reader: FrameReader,
    seq: u32,
    commands: u32,
    refused: u32,
}

/// What a command's arguments are, by opcode.
enum Args {
    Declared(&'static [ArgDef]),
    Param(ValueType),
    None,
}

impl FprimeDeframer {
    /// A deframer for the deployment with these instances (their command descriptors
    /// give each command's argument types).
    pub fn new(instances: &'static [InstanceDef]) -> Self {
        Self {
            instances,
            reader: FrameReader::new(),
            seq: 0,
            commands: 0,
            refused: 0,
        }
    }

    /// The stream's counters.
    pub fn stats(&self) -> super::frame::ReaderStats {
        self.reader.stats
    }

    fn args_of(&self, opcode: u32) -> Option<Args> {
        let inst = self
            .instances
            .iter()
            .find(|i| opcode >= i.base && opcode - i.base < INSTANCE_SPAN)?;
        let local = opcode - inst.base;
        if let Some(c) = inst.commands.iter().find(|c| c.local == local) {
            return Some(Args::Declared(c.args));
        }
        if local >= PRM_SET_BASE {
            let i = (local - PRM_SET_BASE) as usize;
            if let Some(p) = inst.params.get(i) {
                return Some(Args::Param(p.ty));
            }
        }
        (local == THROTTLE_CLEAR).then_some(Args::None)
    }

    /// Input: bytes from the GDS.
    pub fn on_bytes(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, bytes: &[u8]) {
        let mut reader = core::mem::take(&mut self.reader);
        reader.feed(bytes, |f| match f {
            Ok(payload) => self.on_payload(ctx, payload),
            Err(e) => {
                let (reason, len) = match e {
                    FrameError::Oversized { len } => (1, len),
                    FrameError::BadCrc { len } => (2, len),
                };
                ctx.event(FprimeDeframerEvent::BadFrame { reason, len });
            }
        });
        self.reader = reader;
    }

    fn on_payload(&mut self, ctx: &mut Ctx<'_, Self>, payload: &[u8]) {
        let cmd = match packet::decode_command(payload) {
            Ok(c) => c,
            Err(e) => {
                self.refused = self.refused.saturating_add(1);
                let descriptor = match e {
                    FpPacketError::Descriptor(d) => d,
                    _ => super::apid::UNKNOWN,
                };
                ctx.event(FprimeDeframerEvent::NotACommand { descriptor });
                return;
            }
        };
        let args = match self.args_of(cmd.opcode) {
            Some(Args::Declared(defs)) => packet::command_args(defs, cmd.args),
            Some(Args::Param(ty)) => packet::scalar_args(core::iter::once(Some(ty)), cmd.args),
            Some(Args::None) => packet::scalar_args(core::iter::empty(), cmd.args),
            // Nobody owns it: the dispatcher answers INVALID_OPCODE.
            None => Ok(heapless::Vec::new()),
        };
        match args {
            Ok(args) => {
                self.seq = self.seq.wrapping_add(1);
                self.commands = self.commands.saturating_add(1);
                ctx.send(FprimeDeframerOut::Command(
                    0,
                    CommandPacket {
                        opcode: cmd.opcode,
                        seq: self.seq,
                        args,
                    },
                ));
            }
            Err(e) => {
                self.refused = self.refused.saturating_add(1);
                let reason = match e {
                    FpPacketError::TooShort => 1,
                    FpPacketError::Descriptor(_) => 2,
                    FpPacketError::TrailingBytes => 3,
                    FpPacketError::BadValue => 4,
                    FpPacketError::BufferFull => 5,
                };
                ctx.event(FprimeDeframerEvent::BadArguments {
                    opcode: cmd.opcode,
                    reason,
                });
            }
        }
    }
}

impl Component for FprimeDeframer {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = FprimeDeframerOut;
    type Cmd = NoCommands;
    type Event = FprimeDeframerEvent;
    type Tlm = FprimeDeframerTlm;
    type Param = NoParams;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        let s = self.reader.stats;
        ctx.tlm(FprimeDeframerTlm::Commands(self.commands));
        ctx.tlm(FprimeDeframerTlm::BadFrames(
            s.oversized.saturating_add(s.bad_crc),
        ));
        ctx.tlm(FprimeDeframerTlm::Refused(self.refused));
        ctx.tlm(FprimeDeframerTlm::Skipped(s.skipped));
    }
}
