//! F Prime packets inside the frame, big-endian throughout:
//! - command (up): `U16 0 | U32 opcode | arguments`;
//! - telemetry (down): `U16 1`, then `U32 channel id | time | value` repeated;
//! - event (down): `U16 2 | U32 event id | time | arguments` (no length, no severity);
//! - time tag (11 bytes): `U16 time base | U8 context | U32 seconds | U32 microseconds`;
//! - a value: each scalar at its width (bool as 0xFF / 0x00), arrays element by element,
//!   structs member by member (a [`TlmValue`]'s flattening order); a string as a U16 byte
//!   length and its bytes.
//!
//! Commands arrive with big-endian arguments and are handed to the dispatcher with the
//! kernel's own (postcard) arguments: [`command_args`] converts them, argument by
//! argument, from the command's descriptor. Every decoder returns a typed error on any
//! input; nothing panics.

use super::apid;
use crate::defs::ArgDef;
use crate::packet::MAX_CMD_ARGS;
use crate::time::Time;
use crate::tlm::TlmValue;
use crate::value::{Value, ValueType};

/// Bytes of a time tag.
pub const TIME_LEN: usize = 11;

/// Why bytes are not an F Prime packet (or a packet does not fit).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FpPacketError {
    /// The bytes end before the packet does.
    TooShort,
    /// The descriptor is not the one expected (it is given).
    Descriptor(u16),
    /// Bytes left over after the last argument.
    TrailingBytes,
    /// A bool that is neither 0x00 nor 0xFF, or an argument of a type the link does not
    /// carry.
    BadValue,
    /// The output buffer is too small.
    BufferFull,
}

/// Writes into a byte buffer, refusing to overrun it.
#[derive(Debug)]
pub struct Writer<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl<'a> Writer<'a> {
    /// A writer at the start of `buf`.
    pub fn new(buf: &'a mut [u8]) -> Self {
        Self { buf, len: 0 }
    }

    /// Bytes written.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Nothing written yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends `b`.
    pub fn put(&mut self, b: &[u8]) -> Result<(), FpPacketError> {
        let end = self.len + b.len();
        self.buf
            .get_mut(self.len..end)
            .ok_or(FpPacketError::BufferFull)?
            .copy_from_slice(b);
        self.len = end;
        Ok(())
    }

    /// Appends a scalar at its width, big-endian (bool as 0xFF / 0x00).
    pub fn value(&mut self, v: &Value) -> Result<(), FpPacketError> {
        match *v {
            Value::Bool(b) => self.put(&[if b { 0xFF } else { 0x00 }]),
            Value::U8(x) => self.put(&x.to_be_bytes()),
            Value::U16(x) => self.put(&x.to_be_bytes()),
            Value::U32(x) => self.put(&x.to_be_bytes()),
            Value::U64(x) => self.put(&x.to_be_bytes()),
            Value::I8(x) => self.put(&x.to_be_bytes()),
            Value::I16(x) => self.put(&x.to_be_bytes()),
            Value::I32(x) => self.put(&x.to_be_bytes()),
            Value::I64(x) => self.put(&x.to_be_bytes()),
            Value::F32(x) => self.put(&x.to_be_bytes()),
            Value::F64(x) => self.put(&x.to_be_bytes()),
        }
    }

    /// Appends a time tag.
    pub fn time(&mut self, t: &Time) -> Result<(), FpPacketError> {
        // The kernel's time bases are F Prime's by number: 0 TB_NONE, 1 TB_PROC_TIME
        // (simulated time), 2 TB_WORKSTATION_TIME (the wall clock).
        self.put(&(t.base as u16).to_be_bytes())?;
        self.put(&[0])?;
        self.put(&t.seconds.to_be_bytes())?;
        self.put(&t.micros.to_be_bytes())
    }

    /// Appends a string: U16 byte length, then the bytes.
    pub fn string(&mut self, s: &str) -> Result<(), FpPacketError> {
        let n = u16::try_from(s.len()).map_err(|_| FpPacketError::BufferFull)?;
        self.put(&n.to_be_bytes())?;
        self.put(s.as_bytes())
    }
}

/// Reads from a byte slice.
#[derive(Debug)]
pub struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    /// A reader over `b`.
    pub fn new(b: &'a [u8]) -> Self {
        Self { rest: b }
    }

    /// The bytes not read yet.
    pub fn rest(&self) -> &'a [u8] {
        self.rest
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], FpPacketError> {
        if n > self.rest.len() {
            return Err(FpPacketError::TooShort);
        }
        let (a, b) = self.rest.split_at(n);
        self.rest = b;
        Ok(a)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], FpPacketError> {
        self.take(N)?
            .try_into()
            .map_err(|_| FpPacketError::TooShort)
    }

    /// A U16.
    pub fn u16(&mut self) -> Result<u16, FpPacketError> {
        Ok(u16::from_be_bytes(self.array()?))
    }

    /// A U32.
    pub fn u32(&mut self) -> Result<u32, FpPacketError> {
        Ok(u32::from_be_bytes(self.array()?))
    }

    /// A scalar of type `ty`.
    pub fn value(&mut self, ty: ValueType) -> Result<Value, FpPacketError> {
        Ok(match ty {
            ValueType::Bool => match self.array::<1>()? {
                [0x00] => Value::Bool(false),
                [0xFF] => Value::Bool(true),
                _ => return Err(FpPacketError::BadValue),
            },
            ValueType::U8 => Value::U8(u8::from_be_bytes(self.array()?)),
            ValueType::U16 => Value::U16(u16::from_be_bytes(self.array()?)),
            ValueType::U32 => Value::U32(u32::from_be_bytes(self.array()?)),
            ValueType::U64 => Value::U64(u64::from_be_bytes(self.array()?)),
            ValueType::I8 => Value::I8(i8::from_be_bytes(self.array()?)),
            ValueType::I16 => Value::I16(i16::from_be_bytes(self.array()?)),
            ValueType::I32 => Value::I32(i32::from_be_bytes(self.array()?)),
            ValueType::I64 => Value::I64(i64::from_be_bytes(self.array()?)),
            ValueType::F32 => Value::F32(f32::from_be_bytes(self.array()?)),
            ValueType::F64 => Value::F64(f64::from_be_bytes(self.array()?)),
        })
    }

    /// A string (U16 length, bytes) that is valid UTF-8.
    pub fn string(&mut self) -> Result<&'a str, FpPacketError> {
        let n = usize::from(self.u16()?);
        core::str::from_utf8(self.take(n)?).map_err(|_| FpPacketError::BadValue)
    }
}

/// A command as the GDS sends it: the opcode and its big-endian argument bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FpCommand<'a> {
    /// The global opcode.
    pub opcode: u32,
    /// The arguments, big-endian, as the GDS encoded them.
    pub args: &'a [u8],
}

/// Decodes a command packet (`U16 0 | U32 opcode | arguments`).
pub fn decode_command(payload: &[u8]) -> Result<FpCommand<'_>, FpPacketError> {
    let mut r = Reader::new(payload);
    let d = r.u16()?;
    if d != apid::COMMAND {
        return Err(FpPacketError::Descriptor(d));
    }
    let opcode = r.u32()?;
    Ok(FpCommand {
        opcode,
        args: r.rest(),
    })
}

/// Encodes a command packet (what the GDS sends; for tests and ground tools).
pub fn encode_command(opcode: u32, args: &[Value], out: &mut [u8]) -> Result<usize, FpPacketError> {
    let mut w = Writer::new(out);
    w.put(&apid::COMMAND.to_be_bytes())?;
    w.put(&opcode.to_be_bytes())?;
    for a in args {
        w.value(a)?;
    }
    Ok(w.len())
}

/// The kernel's (postcard) argument bytes of a command whose big-endian arguments are
/// `be` and whose arguments are declared as `defs` (each a scalar).
pub fn command_args(
    defs: &[ArgDef],
    be: &[u8],
) -> Result<heapless::Vec<u8, MAX_CMD_ARGS>, FpPacketError> {
    let types = defs.iter().map(|a| ValueType::from_name(a.ty));
    scalar_args(types, be)
}

/// [`command_args`] for arguments given by their scalar types (`None`: a type the link
/// does not carry).
pub fn scalar_args(
    types: impl Iterator<Item = Option<ValueType>>,
    be: &[u8],
) -> Result<heapless::Vec<u8, MAX_CMD_ARGS>, FpPacketError> {
    let mut r = Reader::new(be);
    let mut out = [0u8; MAX_CMD_ARGS];
    let mut n = 0;
    for ty in types {
        let v = r.value(ty.ok_or(FpPacketError::BadValue)?)?;
        let dst = out.get_mut(n..).ok_or(FpPacketError::BufferFull)?;
        n += crate::defs::encode_scalar(&v, dst).map_err(|_| FpPacketError::BufferFull)?;
    }
    if !r.rest().is_empty() {
        return Err(FpPacketError::TrailingBytes);
    }
    heapless::Vec::from_slice(out.get(..n).unwrap_or_default())
        .map_err(|_| FpPacketError::BufferFull)
}

/// Encodes an event packet (`U16 2 | U32 id | time | arguments`).
pub fn encode_event(
    id: u32,
    time: &Time,
    args: &[Value],
    out: &mut [u8],
) -> Result<usize, FpPacketError> {
    let mut w = Writer::new(out);
    w.put(&apid::LOG.to_be_bytes())?;
    w.put(&id.to_be_bytes())?;
    w.time(time)?;
    for a in args {
        w.value(a)?;
    }
    Ok(w.len())
}

/// Bytes of one channel's entry in a telemetry packet.
pub fn tlm_entry_len(v: &TlmValue) -> usize {
    4 + TIME_LEN + v.iter().map(|x| scalar_len(x.ty())).sum::<usize>()
}

/// The width of a scalar on the wire.
pub const fn scalar_len(ty: ValueType) -> usize {
    match ty {
        ValueType::Bool | ValueType::U8 | ValueType::I8 => 1,
        ValueType::U16 | ValueType::I16 => 2,
        ValueType::U32 | ValueType::I32 | ValueType::F32 => 4,
        ValueType::U64 | ValueType::I64 | ValueType::F64 => 8,
    }
}

/// Starts a telemetry packet (its descriptor) in `w`.
pub fn begin_telemetry(w: &mut Writer<'_>) -> Result<(), FpPacketError> {
    w.put(&apid::TELEM.to_be_bytes())
}

/// Appends one channel's entry (`U32 id | time | value`) to a telemetry packet.
pub fn put_tlm_entry(
    w: &mut Writer<'_>,
    id: u32,
    time: &Time,
    v: &TlmValue,
) -> Result<(), FpPacketError> {
    w.put(&id.to_be_bytes())?;
    w.time(time)?;
    for x in v.iter() {
        w.value(&x)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::TimeBase;

    #[test]
    fn command_from_the_gds_becomes_kernel_arguments() {
        // FPRIME-GDS.md: `--arguments 0.4` of an F64 argument arrives as 8 big-endian bytes.
        let payload = [
            0, 0, 0, 0, 0x50, 0, 0x3f, 0xd9, 0x99, 0x99, 0x99, 0x99, 0x99, 0x9a,
        ];
        let c = decode_command(&payload).unwrap();
        assert_eq!(c.opcode, 0x5000);
        let defs = [ArgDef::new("x", "f64")];
        let args = command_args(&defs, c.args).unwrap();
        assert_eq!(
            crate::defs::decode_scalar(ValueType::F64, &args),
            Some(Value::F64(0.4))
        );
        // Too short, too long, a bad bool, a wrong descriptor.
        assert_eq!(
            command_args(&defs, &c.args[..7]),
            Err(FpPacketError::TooShort)
        );
        assert_eq!(command_args(&[], c.args), Err(FpPacketError::TrailingBytes));
        assert_eq!(
            command_args(&[ArgDef::new("b", "bool")], &[1]),
            Err(FpPacketError::BadValue)
        );
        assert_eq!(
            command_args(&[ArgDef::new("s", "[f64; 3]")], &[0; 24]),
            Err(FpPacketError::BadValue)
        );
        assert_eq!(
            decode_command(&[0, 2, 0, 0, 0, 1]),
            Err(FpPacketError::Descriptor(2))
        );
        assert_eq!(decode_command(&[0, 0, 0]), Err(FpPacketError::TooShort));
        let mut out = [0u8; 32];
        let n = encode_command(0x5000, &[Value::F64(0.4)], &mut out).unwrap();
        assert_eq!(&out[..n], &payload);
    }

    #[test]
    fn event_and_telemetry_layouts() {
        let t = Time {
            base: TimeBase::Wall,
            seconds: 3,
            micros: 250_000,
        };
        let mut out = [0u8; 64];
        let n = encode_event(
            0x0100_0001,
            &t,
            &[Value::U32(7), Value::Bool(true), Value::I8(-2)],
            &mut out,
        )
        .unwrap();
        assert_eq!(
            &out[..n],
            &[
                0, 2, 1, 0, 0, 1, 0, 2, 0, 0, 0, 0, 3, 0, 3, 0xd0, 0x90, 0, 0, 0, 7, 0xff, 0xfe
            ]
        );
        let mut v = TlmValue::new();
        v.push(Value::F64(1.5));
        v.push(Value::U16(9));
        let mut buf = [0u8; 64];
        let mut w = Writer::new(&mut buf);
        begin_telemetry(&mut w).unwrap();
        put_tlm_entry(&mut w, 0x2000, &t, &v).unwrap();
        let n = w.len();
        assert_eq!(n, 2 + tlm_entry_len(&v));
        assert_eq!(&buf[..2], &[0, 1]);
        assert_eq!(&buf[2..6], &[0, 0, 0x20, 0]);
        assert_eq!(&buf[17..25], &1.5f64.to_be_bytes());
        assert_eq!(&buf[25..27], &[0, 9]);
        // A buffer too small is an error, never a panic.
        assert_eq!(
            encode_event(1, &t, &[Value::U64(1)], &mut [0u8; 10]),
            Err(FpPacketError::BufferFull)
        );
    }

    #[test]
    fn strings_have_a_u16_length() {
        let mut buf = [0u8; 16];
        let mut w = Writer::new(&mut buf);
        w.string("abc").unwrap();
        let n = w.len();
        assert_eq!(&buf[..n], &[0, 3, b'a', b'b', b'c']);
        let mut r = Reader::new(&buf[..n]);
        assert_eq!(r.string(), Ok("abc"));
        assert_eq!(
            Reader::new(&[0, 9, b'a']).string(),
            Err(FpPacketError::TooShort)
        );
    }

    proptest::proptest! {
        #[test]
        fn random_commands_never_panic(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..100)) {
            if let Ok(c) = decode_command(&bytes) {
                for defs in [&[][..], &[ArgDef::new("a", "f64"), ArgDef::new("b", "bool")][..], &[ArgDef::new("a", "u8"); 40][..]] {
                    let _ = command_args(defs, c.args);
                }
            }
        }
    }
}
