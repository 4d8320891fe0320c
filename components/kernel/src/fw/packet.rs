//! The packets that cross the ground link: commands up; responses, events and telemetry
//! down. Each is postcard-encoded behind a header (version, packet type, sequence number,
//! time) and followed by a CRC32 (written and read by [`crate::codec`]'s straight-line
//! code, byte for byte postcard's encoding of the serde derives). Decoding any byte string yields a packet or a typed
//! [`PacketError`]; it never panics.

use crate::bus::{CmdResponse, EventRecord};
use crate::time::Time;
use crate::tlm::TlmValue;
use serde::{Deserialize, Serialize};

/// The packet format's version.
pub const VERSION: u8 = 1;
/// The largest encoded packet, CRC included.
pub const MAX_PACKET: usize = 512;
/// The most argument bytes a command carries.
pub const MAX_CMD_ARGS: usize = 64;
/// The most channel values in one telemetry packet.
pub const MAX_TLM_ENTRIES: usize = 24;

/// The packet CRC: CRC-32/ISO-HDLC (the zlib and Ethernet CRC-32), computed with the
/// carry-less multiply instructions where the processor has them (checked at run time with
/// `std`), else with tables.
#[inline]
fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

/// The type of a packet, in its header.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum PacketKind {
    /// A command (uplink).
    Command = 1,
    /// A command response (downlink).
    Response = 2,
    /// An event (downlink).
    Event = 3,
    /// Telemetry values (downlink).
    Telemetry = 4,
    /// A data product (uplink): bytes for one of the deframer's data output ports.
    Data = 5,
}

/// The header in front of every packet.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Format version ([`VERSION`]).
    pub version: u8,
    /// What the body is.
    pub kind: PacketKind,
    /// The sender's packet sequence number.
    pub seq: u32,
    /// When the packet was made.
    pub time: Time,
}

/// A command on its way to the dispatcher.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CommandPacket {
    /// Global opcode (instance base id + local opcode).
    pub opcode: u32,
    /// The sender's command sequence number, echoed in the response.
    pub seq: u32,
    /// The postcard-encoded arguments.
    pub args: heapless::Vec<u8, MAX_CMD_ARGS>,
}

impl CommandPacket {
    /// A command with raw argument bytes; `None` if they are too long.
    pub fn new(opcode: u32, seq: u32, args: &[u8]) -> Option<Self> {
        Some(Self {
            opcode,
            seq,
            args: heapless::Vec::from_slice(args).ok()?,
        })
    }
}

/// One channel's value in a telemetry packet.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TlmEntry {
    /// Global channel id.
    pub id: u32,
    /// When the value was written.
    pub time: Time,
    /// The value: its scalars in flattening order (the dictionary gives the channel's
    /// shape and the scalars' names).
    pub value: TlmValue,
}

impl TlmEntry {
    /// The longest postcard encoding of one entry: id and time as varints, then the
    /// value's length and each scalar's tag and bytes (a `u64` varint is the longest).
    pub const MAX_ENCODED: usize = 5 + (1 + 5 + 5) + 1 + crate::tlm::MAX_TLM_SCALARS * (1 + 10);

    /// The length of this entry's encoding in a packet (at most [`Self::MAX_ENCODED`]),
    /// computed without encoding it.
    pub fn encoded_len(&self) -> usize {
        crate::codec::tlm_entry_len(self)
    }
}

/// A packet of telemetry values.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct TlmPacket {
    /// The values.
    pub entries: heapless::Vec<TlmEntry, MAX_TLM_ENTRIES>,
}

/// The most payload bytes a data product carries.
pub const MAX_DATA: usize = 64;

/// A data product on the uplink: bytes for flight code that are not a command (operator
/// motion segments, say), routed by the deframer to its data output port `port`. The
/// receiver decodes `bytes` (postcard) and refuses what does not decode. A data product
/// gets no command response: a stream of them costs no downlink.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DataPacket {
    /// The deframer's data output port it goes to.
    pub port: u8,
    /// The postcard-encoded payload.
    pub bytes: heapless::Vec<u8, MAX_DATA>,
}

impl DataPacket {
    /// A data product for port `port`; `None` if `bytes` is longer than [`MAX_DATA`].
    pub fn new(port: u8, bytes: &[u8]) -> Option<Self> {
        Some(Self {
            port,
            bytes: heapless::Vec::from_slice(bytes).ok()?,
        })
    }
}

/// A packet's body. (Variants are stored inline, not boxed: no allocation.)
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Body {
    /// A command.
    Command(CommandPacket),
    /// A command response.
    Response(CmdResponse),
    /// An event.
    Event(EventRecord),
    /// Telemetry values.
    Telemetry(TlmPacket),
    /// A data product.
    Data(DataPacket),
}

impl Body {
    /// The header kind of this body.
    pub fn kind(&self) -> PacketKind {
        match self {
            Self::Command(_) => PacketKind::Command,
            Self::Response(_) => PacketKind::Response,
            Self::Event(_) => PacketKind::Event,
            Self::Telemetry(_) => PacketKind::Telemetry,
            Self::Data(_) => PacketKind::Data,
        }
    }
}

/// A whole packet.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Packet {
    /// The header.
    pub header: Header,
    /// The body.
    pub body: Body,
}

/// Why bytes are not a packet.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PacketError {
    /// Fewer bytes than a CRC.
    TooShort,
    /// More bytes than [`MAX_PACKET`].
    TooLong,
    /// The CRC does not match the bytes.
    BadCrc,
    /// The header names another format version.
    BadVersion(u8),
    /// The bytes do not decode as a packet.
    Format,
    /// The header's kind disagrees with the body.
    KindMismatch,
    /// The output buffer is too small.
    BufferFull,
}

impl core::fmt::Display for PacketError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::TooShort => write!(f, "packet shorter than its CRC"),
            Self::TooLong => write!(f, "packet longer than {MAX_PACKET} bytes"),
            Self::BadCrc => write!(f, "CRC mismatch"),
            Self::BadVersion(v) => write!(f, "unknown packet version {v}"),
            Self::Format => write!(f, "malformed packet body"),
            Self::KindMismatch => write!(f, "header kind disagrees with body"),
            Self::BufferFull => write!(f, "output buffer too small"),
        }
    }
}

impl Packet {
    /// A packet with a header made for `body`.
    pub fn new(seq: u32, time: Time, body: Body) -> Self {
        Self {
            header: Header {
                version: VERSION,
                kind: body.kind(),
                seq,
                time,
            },
            body,
        }
    }

    /// Encodes into `buf`; returns the number of bytes written (CRC included).
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, PacketError> {
        let n = crate::codec::encode(self, buf).map_err(|_| PacketError::BufferFull)?;
        let crc = crc32(buf.get(..n).ok_or(PacketError::BufferFull)?).to_le_bytes();
        let end = n + 4;
        if end > MAX_PACKET {
            return Err(PacketError::TooLong);
        }
        buf.get_mut(n..end)
            .ok_or(PacketError::BufferFull)?
            .copy_from_slice(&crc);
        Ok(end)
    }

    /// Decodes one packet from exactly `bytes`.
    pub fn decode(bytes: &[u8]) -> Result<Self, PacketError> {
        let mut p = Self::new(
            0,
            Time::default(),
            Body::Response(CmdResponse {
                opcode: 0,
                seq: 0,
                status: crate::defs::CmdStatus::Ok,
            }),
        );
        p.decode_from(bytes)?;
        Ok(p)
    }

    /// Decodes one packet from exactly `bytes` into `self`, in place (no copy of the
    /// packet: what the deframer and the ground do with a packet they keep). On an error
    /// `self` holds whatever was decoded so far.
    pub fn decode_from(&mut self, bytes: &[u8]) -> Result<(), PacketError> {
        if bytes.len() > MAX_PACKET {
            return Err(PacketError::TooLong);
        }
        let split = bytes.len().checked_sub(4).ok_or(PacketError::TooShort)?;
        let (data, crc) = bytes.split_at(split);
        let want = u32::from_le_bytes(crc.try_into().map_err(|_| PacketError::TooShort)?);
        if crc32(data) != want {
            return Err(PacketError::BadCrc);
        }
        // The version is the first byte (postcard encodes a u8 as itself).
        match data.first() {
            Some(&VERSION) => {}
            Some(&v) => return Err(PacketError::BadVersion(v)),
            None => return Err(PacketError::Format),
        }
        crate::codec::decode_into(data, self).map_err(|_| PacketError::Format)?;
        if self.header.kind != self.body.kind() {
            return Err(PacketError::KindMismatch);
        }
        Ok(())
    }
}
