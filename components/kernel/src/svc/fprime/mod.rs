//! F Prime's ground link, beside the native one ([`crate::svc::link`]): the F Prime frame
//! (`0xDEADBEEF | U32 length | payload | U32 CRC-32`, [`frame`]) and F Prime packets
//! ([`packet`]: U16 descriptors, U32 opcodes and ids, 11-byte time tags, big-endian
//! arguments), as the F Prime GDS (fprime-gds 4.x with `--framing-selection fprime`) speaks
//! them; the framer ([`FprimeFramer`]: events and telemetry down) and the deframer
//! ([`FprimeDeframer`]: a byte stream up, resynchronized byte by byte, commands for the
//! dispatcher) as components. Command responses are not packets in F Prime: the GDS learns
//! them from the dispatcher's `OpCodeCompleted` / `OpCodeError` events.
//!
//! The widths here are the ones the F Prime dictionary declares
//! ([`crate::fprime_dict`]): they are written from these constants.

pub mod deframer;
pub mod frame;
pub mod framer;
pub mod packet;

pub use deframer::{FprimeDeframer, FprimeDeframerEvent, FprimeDeframerOut, FprimeDeframerTlm};
pub use framer::{FprimeFramer, FprimeFramerEvent, FprimeFramerOut, FprimeFramerTlm};

/// The start word of an F Prime frame.
pub const START_WORD: u32 = 0xDEAD_BEEF;
/// Bytes of a frame's header (start word and length).
pub const HEADER_LEN: usize = 8;
/// Bytes of a frame's trailer (CRC-32).
pub const TRAILER_LEN: usize = 4;
/// The longest payload the framer sends and the deframer accepts (the GDS itself drops
/// frames of 4096 bytes or more).
pub const MAX_PAYLOAD: usize = 512;
/// The longest frame.
pub const MAX_FRAME: usize = HEADER_LEN + MAX_PAYLOAD + TRAILER_LEN;

/// One encoded frame.
pub type FpFrame = heapless::Vec<u8, MAX_FRAME>;

/// The packet descriptors (`ComCfg.Apid`, U16 on the wire).
pub mod apid {
    /// A command (uplink).
    pub const COMMAND: u16 = 0;
    /// Telemetry channels.
    pub const TELEM: u16 = 1;
    /// An event ("log").
    pub const LOG: u16 = 2;
    /// A file packet.
    pub const FILE: u16 = 3;
    /// Packetized telemetry.
    pub const PACKETIZED_TLM: u16 = 4;
    /// A data product.
    pub const DP: u16 = 5;
    /// Idle.
    pub const IDLE: u16 = 6;
    /// A parameter.
    pub const PARAM: u16 = 7;
    /// Handshake.
    pub const HAND: u16 = 0xFE;
    /// Unknown.
    pub const UNKNOWN: u16 = 0xFF;
    /// Every descriptor by its F Prime name, as the dictionary's `ComCfg.Apid` lists them.
    pub const ALL: [(&str, u16); 10] = [
        ("FW_PACKET_COMMAND", COMMAND),
        ("FW_PACKET_TELEM", TELEM),
        ("FW_PACKET_LOG", LOG),
        ("FW_PACKET_FILE", FILE),
        ("FW_PACKET_PACKETIZED_TLM", PACKETIZED_TLM),
        ("FW_PACKET_DP", DP),
        ("FW_PACKET_IDLE", IDLE),
        ("FW_PACKET_PRM", PARAM),
        ("FW_PACKET_HAND", HAND),
        ("FW_PACKET_UNKNOWN", UNKNOWN),
    ];
}
