//! The link's secure frame (see `ground/LINK.md`): a 22-byte header (version, direction,
//! key id, 64-bit sequence number, time tag, payload length), the payload (one kernel
//! packet, or nothing for a heartbeat) and a 32-byte HMAC-SHA256 over header and payload.
//! Opening a frame checks, in order: the layout (`Malformed`), the key id (`UnknownKey`),
//! the MAC in constant time (`BadMac`), the time tag against the receiver's clock
//! (`Stale`, `Future`); the anti-replay window ([`ReplayWindow`]) comes last, after the
//! MAC, so forged frames cannot move it. No allocation; any byte string gives a frame or
//! a [`Reject`], never a panic.

use hmac::{Hmac, KeyInit, Mac};
use sha2::{Digest, Sha256};

/// The frame format's version.
pub const VERSION: u8 = 1;
/// Bytes of the header.
pub const HEADER: usize = 22;
/// Bytes of the MAC trailer (the whole HMAC-SHA256).
pub const MAC: usize = 32;
/// The longest payload: one kernel packet.
pub const MAX_PAYLOAD: usize = kernel::packet::MAX_PACKET;
/// The longest frame.
pub const MAX_FRAME: usize = HEADER + MAX_PAYLOAD + MAC;
/// Bytes of a key.
pub const KEY_LEN: usize = 32;

/// One secure frame's bytes.
pub type FrameBuf = heapless::Vec<u8, MAX_FRAME>;

type HmacSha256 = Hmac<Sha256>;

/// Which way a frame travels (part of the authenticated header: a downlink frame cannot be
/// played back as an uplink one).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Direction {
    /// Ground to flight (`'U'`).
    Up = 0x55,
    /// Flight to ground (`'D'`).
    Down = 0x44,
}

/// A link key: 32 secret bytes (kept only as the keyed HMAC state) and the key id derived
/// from them.
#[derive(Clone)]
pub struct LinkKey {
    id: u16,
    /// HMAC keyed once (its inner and outer pads already hashed): each frame's MAC starts
    /// from a copy of it, two SHA-256 blocks fewer per frame.
    keyed: HmacSha256,
}

impl core::fmt::Debug for LinkKey {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "LinkKey {{ id: {:#06x} }}", self.id)
    }
}

impl LinkKey {
    /// The key of these 32 bytes. Its id is the first two bytes (big-endian) of
    /// SHA-256("fsw-link-key-id" ‖ key): both ends derive it, no id is stored.
    pub fn new(bytes: [u8; KEY_LEN]) -> Self {
        let mut h = Sha256::new();
        h.update(b"fsw-link-key-id");
        h.update(bytes);
        let d = h.finalize();
        let id = u16::from_be_bytes([d[0], d[1]]);
        // HMAC accepts keys of any length: this cannot fail.
        let keyed = match <HmacSha256 as KeyInit>::new_from_slice(&bytes) {
            Ok(m) => m,
            Err(_) => <HmacSha256 as KeyInit>::new(&Default::default()),
        };
        Self { id, keyed }
    }

    /// The key of a byte string: `None` unless it is exactly 32 bytes.
    pub fn from_slice(b: &[u8]) -> Option<Self> {
        <[u8; KEY_LEN]>::try_from(b).ok().map(Self::new)
    }

    /// The key id.
    pub fn id(&self) -> u16 {
        self.id
    }

    fn mac(&self) -> HmacSha256 {
        self.keyed.clone()
    }
}

/// The header of a secure frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameHeader {
    /// Which way it travels.
    pub dir: Direction,
    /// The key that authenticates it.
    pub key_id: u16,
    /// The sender's sequence number (strictly increasing per key and direction).
    pub seq: u64,
    /// When it was sent: microseconds since the Unix epoch, the sender's clock.
    pub time_us: u64,
}

/// Why a received frame was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Reject {
    /// Not a frame: too short or long, unknown version or direction, length mismatch.
    Malformed = 1,
    /// No key with its key id.
    UnknownKey = 2,
    /// The MAC does not match.
    BadMac = 3,
    /// Its sequence number was seen already, or is older than the window.
    Replay = 4,
    /// Its time tag is older than the freshness limit.
    Stale = 5,
    /// Its time tag is further ahead than the freshness limit.
    Future = 6,
}

impl Reject {
    /// Every reason, in code order.
    pub const ALL: [Reject; 6] = [
        Reject::Malformed,
        Reject::UnknownKey,
        Reject::BadMac,
        Reject::Replay,
        Reject::Stale,
        Reject::Future,
    ];

    /// Its name (snake case).
    pub fn name(self) -> &'static str {
        match self {
            Reject::Malformed => "malformed",
            Reject::UnknownKey => "unknown_key",
            Reject::BadMac => "bad_mac",
            Reject::Replay => "replay",
            Reject::Stale => "stale",
            Reject::Future => "future",
        }
    }

    /// Its index in [`Reject::ALL`].
    pub fn index(self) -> usize {
        (self as usize).saturating_sub(1)
    }
}

/// Seals `payload` into a frame in `out` (cleared first); `None` if the payload is longer
/// than [`MAX_PAYLOAD`].
pub fn seal(
    key: &LinkKey,
    dir: Direction,
    seq: u64,
    time_us: u64,
    payload: &[u8],
    out: &mut FrameBuf,
) -> Option<()> {
    if payload.len() > MAX_PAYLOAD {
        return None;
    }
    out.clear();
    let len = payload.len() as u16;
    out.push(VERSION).ok()?;
    out.push(dir as u8).ok()?;
    out.extend_from_slice(&key.id.to_be_bytes()).ok()?;
    out.extend_from_slice(&seq.to_be_bytes()).ok()?;
    out.extend_from_slice(&time_us.to_be_bytes()).ok()?;
    out.extend_from_slice(&len.to_be_bytes()).ok()?;
    out.extend_from_slice(payload).ok()?;
    let mut m = key.mac();
    m.update(out);
    let tag = m.finalize().into_bytes();
    out.extend_from_slice(&tag).ok()?;
    Some(())
}

fn be16(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_be_bytes(b.get(at..at + 2)?.try_into().ok()?))
}

fn be64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_be_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

/// Reads a frame's header and checks its layout (no key needed); returns the header and
/// the payload's range in `bytes`.
pub fn parse(
    bytes: &[u8],
    dir: Direction,
) -> Result<(FrameHeader, core::ops::Range<usize>), Reject> {
    if bytes.len() < HEADER + MAC || bytes.len() > MAX_FRAME {
        return Err(Reject::Malformed);
    }
    if bytes.first() != Some(&VERSION) || bytes.get(1) != Some(&(dir as u8)) {
        return Err(Reject::Malformed);
    }
    let key_id = be16(bytes, 2).ok_or(Reject::Malformed)?;
    let seq = be64(bytes, 4).ok_or(Reject::Malformed)?;
    let time_us = be64(bytes, 12).ok_or(Reject::Malformed)?;
    let len = usize::from(be16(bytes, 20).ok_or(Reject::Malformed)?);
    if HEADER + len + MAC != bytes.len() {
        return Err(Reject::Malformed);
    }
    Ok((
        FrameHeader {
            dir,
            key_id,
            seq,
            time_us,
        },
        HEADER..HEADER + len,
    ))
}

/// Opens a frame travelling `dir`: layout, key id, MAC, then freshness (`now_us` on the
/// receiver's clock, `fresh_us` either way). The replay check is the caller's
/// ([`ReplayWindow::accept`]), after this succeeds.
pub fn open<'a>(
    key: &LinkKey,
    dir: Direction,
    bytes: &'a [u8],
    now_us: u64,
    fresh_us: u64,
) -> Result<(FrameHeader, &'a [u8]), Reject> {
    let (h, range) = parse(bytes, dir)?;
    if h.key_id != key.id {
        return Err(Reject::UnknownKey);
    }
    let end = range.end;
    let (signed, tag) = (
        bytes.get(..end).ok_or(Reject::Malformed)?,
        bytes.get(end..).ok_or(Reject::Malformed)?,
    );
    let mut m = key.mac();
    m.update(signed);
    m.verify_slice(tag).map_err(|_| Reject::BadMac)?;
    if h.time_us.saturating_add(fresh_us) < now_us {
        return Err(Reject::Stale);
    }
    if h.time_us > now_us.saturating_add(fresh_us) {
        return Err(Reject::Future);
    }
    Ok((h, bytes.get(range).ok_or(Reject::Malformed)?))
}

/// The anti-replay window of one key and direction: the highest sequence number accepted
/// and a 64-bit map of the 64 numbers below it (out-of-order arrival within 64 frames is
/// accepted once; anything older is a replay).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReplayWindow {
    highest: u64,
    /// Bit i set: `highest - i` was accepted (bit 0: `highest` itself).
    map: u64,
}

/// The width of the anti-replay window (sequence numbers).
pub const WINDOW: u64 = 64;

impl ReplayWindow {
    /// A window that refuses every number up to `floor` (the highest accepted before a
    /// restart, from persistent storage; 0: none).
    pub fn new(floor: u64) -> Self {
        Self {
            highest: floor,
            map: u64::MAX,
        }
    }

    /// The highest number accepted.
    pub fn highest(&self) -> u64 {
        self.highest
    }

    /// Would `seq` be accepted? (No change.)
    pub fn check(&self, seq: u64) -> bool {
        if seq > self.highest {
            return true;
        }
        let back = self.highest - seq;
        back < WINDOW && self.map & (1u64 << back) == 0
    }

    /// Accepts `seq` if it is new, marking it seen; false for a replay.
    pub fn accept(&mut self, seq: u64) -> bool {
        if !self.check(seq) {
            return false;
        }
        if seq > self.highest {
            let shift = seq - self.highest;
            self.map = if shift >= WINDOW {
                0
            } else {
                self.map << shift
            };
            self.map |= 1;
            self.highest = seq;
        } else {
            self.map |= 1u64 << (self.highest - seq);
        }
        true
    }
}
