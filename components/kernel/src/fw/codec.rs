//! The packet codec: [`Packet`]s written and read in straight-line code, byte for byte the
//! postcard encoding of the serde derives (varints for `u16`/`u32`/`u64` and lengths,
//! zig-zag varints for signed integers, little-endian floats, enum variant indices as
//! varints), with postcard's strictness when reading (over-long or overflowing varints,
//! unknown variant indices, a bool other than 0 or 1, a sequence longer than its capacity,
//! a truncated body are all errors). A test checks both directions against postcard on
//! arbitrary packets and arbitrary bytes.

use crate::bus::{CmdResponse, EventRecord};
use crate::defs::{CmdStatus, Severity};
use crate::packet::{
    Body, CommandPacket, DataPacket, Header, Packet, PacketKind, TlmEntry, TlmPacket,
};
use crate::time::{Time, TimeBase};
use crate::tlm::TlmValue;
use crate::value::{Value, ValueType};

/// The codec ran out of room (writing) or of bytes, or met bytes that are not a packet
/// (reading).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CodecError;

type R<T> = Result<T, CodecError>;

/// Writes into a byte slice.
struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl Writer<'_> {
    #[inline(always)]
    fn byte(&mut self, b: u8) -> R<()> {
        let slot = self.buf.get_mut(self.pos).ok_or(CodecError)?;
        *slot = b;
        self.pos += 1;
        Ok(())
    }

    #[inline(always)]
    fn bytes(&mut self, b: &[u8]) -> R<()> {
        let end = self.pos.checked_add(b.len()).ok_or(CodecError)?;
        self.buf
            .get_mut(self.pos..end)
            .ok_or(CodecError)?
            .copy_from_slice(b);
        self.pos = end;
        Ok(())
    }

    // The low seven bits of each group, on purpose.
    #[allow(clippy::cast_possible_truncation)]
    #[inline(always)]
    fn varint(&mut self, mut v: u64) -> R<()> {
        // At most ten bytes: the loop ends when v is below 0x80, after at most ten shifts.
        while v >= 0x80 {
            self.byte((v as u8) | 0x80)?;
            v >>= 7;
        }
        self.byte(v as u8)
    }

    #[inline(always)]
    fn zigzag(&mut self, v: i64) -> R<()> {
        self.varint(((v << 1) ^ (v >> 63)) as u64)
    }

    // A length fits in 64 bits.
    #[allow(clippy::cast_possible_truncation)]
    #[inline(always)]
    fn len(&mut self, n: usize) -> R<()> {
        self.varint(n as u64)
    }

    #[inline(always)]
    fn time(&mut self, t: &Time) -> R<()> {
        self.byte(t.base as u8)?;
        self.varint(u64::from(t.seconds))?;
        self.varint(u64::from(t.micros))
    }

    /// A scalar given as its type and bits ([`Value::to_bits`]): the same bytes as
    /// [`value`](Self::value) of [`Value::from_bits`].
    // The bits hold the scalar in their low bits (signed ones sign-extended).
    #[allow(clippy::cast_possible_truncation, clippy::cast_possible_wrap)]
    #[inline(always)]
    fn raw(&mut self, ty: ValueType, b: u64) -> R<()> {
        self.byte(ty as u8)?;
        match ty {
            ValueType::Bool => self.byte(u8::from(b & 1 != 0)),
            ValueType::U8 | ValueType::I8 => self.byte(b as u8),
            ValueType::U16 => self.varint(b & 0xffff),
            ValueType::U32 => self.varint(b & 0xffff_ffff),
            ValueType::U64 => self.varint(b),
            ValueType::I16 => self.zigzag(i64::from(b as i16)),
            ValueType::I32 => self.zigzag(i64::from(b as i32)),
            ValueType::I64 => self.zigzag(b as i64),
            ValueType::F32 => self.bytes(&(b as u32).to_le_bytes()),
            ValueType::F64 => self.bytes(&b.to_le_bytes()),
        }
    }

    // An i8 is written as its byte, as postcard does.
    #[allow(clippy::cast_possible_truncation)]
    fn value(&mut self, v: &Value) -> R<()> {
        match *v {
            Value::Bool(b) => {
                self.byte(0)?;
                self.byte(u8::from(b))
            }
            Value::U8(x) => {
                self.byte(1)?;
                self.byte(x)
            }
            Value::U16(x) => {
                self.byte(2)?;
                self.varint(u64::from(x))
            }
            Value::U32(x) => {
                self.byte(3)?;
                self.varint(u64::from(x))
            }
            Value::U64(x) => {
                self.byte(4)?;
                self.varint(x)
            }
            Value::I8(x) => {
                self.byte(5)?;
                self.byte(x as u8)
            }
            Value::I16(x) => {
                self.byte(6)?;
                self.zigzag(i64::from(x))
            }
            Value::I32(x) => {
                self.byte(7)?;
                self.zigzag(i64::from(x))
            }
            Value::I64(x) => {
                self.byte(8)?;
                self.zigzag(x)
            }
            Value::F32(x) => {
                self.byte(9)?;
                self.bytes(&x.to_le_bytes())
            }
            Value::F64(x) => {
                self.byte(10)?;
                self.bytes(&x.to_le_bytes())
            }
        }
    }
}

/// The length of `v`'s varint encoding (1 to 10 bytes).
// At most 64 significant bits: the count fits any integer type.
#[allow(clippy::cast_possible_truncation)]
#[inline(always)]
const fn varint_len(v: u64) -> usize {
    (64 - (v | 1).leading_zeros() as usize).div_ceil(7)
}

/// The length of a zig-zag varint.
#[inline(always)]
const fn zigzag_len(v: i64) -> usize {
    varint_len(((v << 1) ^ (v >> 63)) as u64)
}

/// The length of a time as [`Writer::time`] writes it.
#[inline(always)]
const fn time_len(t: &Time) -> usize {
    1 + varint_len(t.seconds as u64) + varint_len(t.micros as u64)
}

/// The length of a scalar as [`Writer::raw`] writes it (its tag included).
// As in `Writer::raw`: the bits hold the scalar in their low bits.
#[allow(clippy::cast_possible_truncation, clippy::cast_possible_wrap)]
#[inline(always)]
const fn raw_len(ty: ValueType, b: u64) -> usize {
    1 + match ty {
        ValueType::Bool | ValueType::U8 | ValueType::I8 => 1,
        ValueType::U16 => varint_len(b & 0xffff),
        ValueType::U32 => varint_len(b & 0xffff_ffff),
        ValueType::U64 => varint_len(b),
        ValueType::I16 => zigzag_len(b as i16 as i64),
        ValueType::I32 => zigzag_len(b as i32 as i64),
        ValueType::I64 => zigzag_len(b as i64),
        ValueType::F32 => 4,
        ValueType::F64 => 8,
    }
}

/// The length of one telemetry entry's encoding, computed without writing it (what the
/// telemetry service splits packets by): the same bytes [`encode`] writes for it, and
/// postcard.
pub fn tlm_entry_len(e: &TlmEntry) -> usize {
    let (tys, bits) = e.value.raw();
    let mut n = varint_len(u64::from(e.id)) + time_len(&e.time) + varint_len(tys.len() as u64);
    for (&ty, &b) in tys.iter().zip(bits) {
        n += raw_len(ty, b);
    }
    n
}

/// The variant index serde gives a packet kind (its position, not its header value).
const fn kind_index(k: PacketKind) -> u8 {
    match k {
        PacketKind::Command => 0,
        PacketKind::Response => 1,
        PacketKind::Event => 2,
        PacketKind::Telemetry => 3,
        PacketKind::Data => 4,
    }
}

/// Encodes `p` at the start of `buf` as postcard would; returns the length.
pub fn encode(p: &Packet, buf: &mut [u8]) -> Result<usize, CodecError> {
    let mut w = Writer { buf, pos: 0 };
    let h = &p.header;
    w.byte(h.version)?;
    w.byte(kind_index(h.kind))?;
    w.varint(u64::from(h.seq))?;
    w.time(&h.time)?;
    match &p.body {
        Body::Command(c) => {
            w.byte(0)?;
            w.varint(u64::from(c.opcode))?;
            w.varint(u64::from(c.seq))?;
            w.len(c.args.len())?;
            w.bytes(&c.args)?;
        }
        Body::Response(r) => {
            w.byte(1)?;
            w.varint(u64::from(r.opcode))?;
            w.varint(u64::from(r.seq))?;
            w.byte(r.status as u8)?;
        }
        Body::Event(e) => {
            w.byte(2)?;
            w.varint(u64::from(e.id))?;
            w.byte(e.severity as u8)?;
            w.time(&e.time)?;
            w.len(e.args.len())?;
            for v in &e.args {
                w.value(v)?;
            }
        }
        Body::Telemetry(t) => {
            w.byte(3)?;
            w.len(t.entries.len())?;
            for e in &t.entries {
                w.varint(u64::from(e.id))?;
                w.time(&e.time)?;
                let (tys, bits) = e.value.raw();
                w.len(tys.len())?;
                for (&ty, &b) in tys.iter().zip(bits) {
                    w.raw(ty, b)?;
                }
            }
        }
        Body::Data(d) => {
            w.byte(4)?;
            w.byte(d.port)?;
            w.len(d.bytes.len())?;
            w.bytes(&d.bytes)?;
        }
    }
    Ok(w.pos)
}

/// Reads from a byte slice.
struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    #[inline(always)]
    fn byte(&mut self) -> R<u8> {
        let (&b, rest) = self.rest.split_first().ok_or(CodecError)?;
        self.rest = rest;
        Ok(b)
    }

    #[inline(always)]
    fn take(&mut self, n: usize) -> R<&'a [u8]> {
        if n > self.rest.len() {
            return Err(CodecError);
        }
        let (a, b) = self.rest.split_at(n);
        self.rest = b;
        Ok(a)
    }

    /// A varint of at most `max` bytes whose last byte is at most `last` when it is the
    /// `max`th (postcard's rule: no overflow, no over-long form).
    #[inline(always)]
    fn varint(&mut self, max: u32, last: u8) -> R<u64> {
        // Most varints are one byte (ids below 128, variant indices, short lengths).
        if let Some((&b, rest)) = self.rest.split_first() {
            if b < 0x80 {
                self.rest = rest;
                return Ok(u64::from(b));
            }
        }
        let mut out = 0u64;
        for i in 0..max {
            let b = self.byte()?;
            out |= u64::from(b & 0x7f) << (7 * i);
            if b & 0x80 == 0 {
                if i == max - 1 && b > last {
                    return Err(CodecError);
                }
                return Ok(out);
            }
        }
        Err(CodecError)
    }

    #[inline(always)]
    fn u16(&mut self) -> R<u16> {
        u16::try_from(self.varint(3, 0x03)?).map_err(|_| CodecError)
    }

    #[inline(always)]
    fn u32(&mut self) -> R<u32> {
        u32::try_from(self.varint(5, 0x0f)?).map_err(|_| CodecError)
    }

    #[inline(always)]
    fn u64(&mut self) -> R<u64> {
        self.varint(10, 0x01)
    }

    #[inline(always)]
    fn len(&mut self) -> R<u64> {
        self.u64()
    }

    /// An enum's variant index, below `n`.
    #[inline(always)]
    fn variant(&mut self, n: u32) -> R<u32> {
        let v = self.u32()?;
        if v < n { Ok(v) } else { Err(CodecError) }
    }

    // Zig-zag decoding: the shifted value fits in 63 bits.
    #[allow(clippy::cast_possible_truncation, clippy::cast_possible_wrap)]
    fn unzig(n: u64) -> i64 {
        ((n >> 1) as i64) ^ (-((n & 1) as i64))
    }

    #[inline(always)]
    fn time(&mut self) -> R<Time> {
        let base = match self.variant(3)? {
            0 => TimeBase::None,
            1 => TimeBase::Sim,
            _ => TimeBase::Wall,
        };
        let seconds = self.u32()?;
        let micros = self.u32()?;
        Ok(Time {
            base,
            seconds,
            micros,
        })
    }

    /// A scalar as its type and bits ([`Value::to_bits`]): what a telemetry value stores,
    /// without making the [`Value`] in between.
    // An i8 is read as its byte, as postcard does; signed values are sign-extended to 64
    // bits, as `Value::to_bits` does.
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_possible_wrap,
        clippy::cast_sign_loss
    )]
    #[inline(always)]
    fn raw(&mut self) -> R<(ValueType, u64)> {
        Ok(match self.variant(11)? {
            0 => match self.byte()? {
                b @ (0 | 1) => (ValueType::Bool, u64::from(b)),
                _ => return Err(CodecError),
            },
            1 => (ValueType::U8, u64::from(self.byte()?)),
            2 => (ValueType::U16, u64::from(self.u16()?)),
            3 => (ValueType::U32, u64::from(self.u32()?)),
            4 => (ValueType::U64, self.u64()?),
            5 => (ValueType::I8, i64::from(self.byte()? as i8) as u64),
            6 => {
                let v =
                    i16::try_from(Self::unzig(u64::from(self.u16()?))).map_err(|_| CodecError)?;
                (ValueType::I16, i64::from(v) as u64)
            }
            7 => {
                let v =
                    i32::try_from(Self::unzig(u64::from(self.u32()?))).map_err(|_| CodecError)?;
                (ValueType::I32, i64::from(v) as u64)
            }
            8 => (ValueType::I64, Self::unzig(self.u64()?) as u64),
            9 => {
                let b = self.take(4)?;
                let b: [u8; 4] = b.try_into().map_err(|_| CodecError)?;
                (ValueType::F32, u64::from(u32::from_le_bytes(b)))
            }
            _ => {
                let b = self.take(8)?;
                let b: [u8; 8] = b.try_into().map_err(|_| CodecError)?;
                (ValueType::F64, u64::from_le_bytes(b))
            }
        })
    }

    #[inline(always)]
    fn value(&mut self) -> R<Value> {
        let (ty, bits) = self.raw()?;
        Ok(Value::from_bits(ty, bits))
    }

    /// A byte sequence of at most `N` bytes.
    fn byte_vec<const N: usize>(&mut self) -> R<heapless::Vec<u8, N>> {
        let n = self.len()?;
        let n = usize::try_from(n).map_err(|_| CodecError)?;
        if n > N {
            return Err(CodecError);
        }
        heapless::Vec::from_slice(self.take(n)?).map_err(|_| CodecError)
    }
}

const SEVERITIES: [Severity; 7] = [
    Severity::Fatal,
    Severity::WarningHi,
    Severity::WarningLo,
    Severity::Command,
    Severity::ActivityHi,
    Severity::ActivityLo,
    Severity::Diagnostic,
];

const STATUSES: [CmdStatus; 6] = [
    CmdStatus::Ok,
    CmdStatus::InvalidOpcode,
    CmdStatus::ValidationError,
    CmdStatus::FormatError,
    CmdStatus::ExecutionError,
    CmdStatus::Busy,
];

/// What a telemetry entry decoded into a packet starts from.
const EMPTY_ENTRY: TlmEntry = TlmEntry {
    id: 0,
    time: Time::zero(TimeBase::None),
    value: TlmValue::new(),
};

const KINDS: [PacketKind; 5] = [
    PacketKind::Command,
    PacketKind::Response,
    PacketKind::Event,
    PacketKind::Telemetry,
    PacketKind::Data,
];

/// Decodes a packet from exactly `bytes` as postcard would (bytes left over are an
/// error). See [`decode_into`], which [`Packet::decode_from`](crate::packet::Packet::decode_from) uses: no packet is moved.
pub fn decode(bytes: &[u8]) -> Result<Packet, CodecError> {
    let mut p = Packet {
        header: Header {
            version: 0,
            kind: PacketKind::Response,
            seq: 0,
            time: Time::default(),
        },
        body: Body::Response(CmdResponse {
            opcode: 0,
            seq: 0,
            status: CmdStatus::Ok,
        }),
    };
    decode_into(bytes, &mut p)?;
    Ok(p)
}

/// Decodes a packet from exactly `bytes` into `p`, in place: a telemetry packet is several
/// kilobytes, and a decode that returned it would copy it (twice, through a `Result`).
/// On an error `p` holds whatever was decoded so far.
pub fn decode_into(bytes: &[u8], p: &mut Packet) -> Result<(), CodecError> {
    let mut r = Reader { rest: bytes };
    let version = r.byte()?;
    let kind = *KINDS
        .get(usize::try_from(r.variant(5)?).map_err(|_| CodecError)?)
        .ok_or(CodecError)?;
    let seq = r.u32()?;
    let time = r.time()?;
    p.header = Header {
        version,
        kind,
        seq,
        time,
    };
    match r.variant(5)? {
        0 => {
            let opcode = r.u32()?;
            let seq = r.u32()?;
            let args = r.byte_vec()?;
            p.body = Body::Command(CommandPacket { opcode, seq, args });
        }
        1 => {
            let opcode = r.u32()?;
            let seq = r.u32()?;
            let i = usize::try_from(r.variant(6)?).map_err(|_| CodecError)?;
            let status = *STATUSES.get(i).ok_or(CodecError)?;
            p.body = Body::Response(CmdResponse {
                opcode,
                seq,
                status,
            });
        }
        2 => {
            let id = r.u32()?;
            let i = usize::try_from(r.variant(7)?).map_err(|_| CodecError)?;
            let severity = *SEVERITIES.get(i).ok_or(CodecError)?;
            let time = r.time()?;
            let n = r.len()?;
            let mut args = crate::defs::EventArgs::new();
            // Bounded by the capacity: one more than it is an error, as postcard's.
            for _ in 0..n.min(crate::defs::MAX_EVENT_ARGS as u64 + 1) {
                let v = r.value()?;
                args.push(v).map_err(|_| CodecError)?;
            }
            p.body = Body::Event(EventRecord {
                id,
                severity,
                time,
                args,
            });
        }
        3 => {
            let n = r.len()?;
            // Bounded by the capacity: one more than it is an error, as postcard's.
            let n = usize::try_from(n.min(crate::packet::MAX_TLM_ENTRIES as u64 + 1))
                .map_err(|_| CodecError)?;
            // Reuse a telemetry body in place; else make an empty one.
            if !matches!(p.body, Body::Telemetry(_)) {
                p.body = Body::Telemetry(TlmPacket::default());
            }
            let Body::Telemetry(t) = &mut p.body else {
                return Err(CodecError);
            };
            for i in 0..n {
                let id = r.u32()?;
                let time = r.time()?;
                let m = r.len()?;
                // The entries already there are overwritten in place; one more is appended
                // from a constant (a value built on the stack and moved in would be copied
                // twice, its 150 bytes each time).
                if i >= t.entries.len() {
                    t.entries.push(EMPTY_ENTRY).map_err(|_| CodecError)?;
                }
                let e = t.entries.get_mut(i).ok_or(CodecError)?;
                e.id = id;
                e.time = time;
                e.value.clear();
                for _ in 0..m.min(crate::tlm::MAX_TLM_SCALARS as u64 + 1) {
                    let (ty, bits) = r.raw()?;
                    if !e.value.push_raw(ty, bits) {
                        return Err(CodecError);
                    }
                }
            }
            t.entries.truncate(n);
        }
        _ => {
            let port = r.byte()?;
            let bytes = r.byte_vec()?;
            p.body = Body::Data(DataPacket { port, bytes });
        }
    }
    if r.rest.is_empty() {
        Ok(())
    } else {
        Err(CodecError)
    }
}
