//! LCM's marshalling: big-endian primitives, strings, arrays, and the [`LcmType`] trait a
//! message type implements (fingerprint, encode, decode).
//!
//! The wire form of a message is its 64-bit fingerprint followed by its members in order;
//! nested structs are encoded without their own fingerprint. Decoding checks the
//! fingerprint and every length and never reads out of bounds.

/// A decoding failure.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The buffer ended early.
    #[error("truncated: needed {needed} bytes at offset {offset}")]
    Truncated {
        /// Where the read started.
        offset: usize,
        /// How many bytes it needed.
        needed: usize,
    },
    /// The message does not start with this type's fingerprint.
    #[error("fingerprint mismatch: expected {expected:#018x}, found {found:#018x}")]
    Fingerprint {
        /// This type's fingerprint.
        expected: u64,
        /// The one found in the buffer.
        found: u64,
    },
    /// A length or count is negative or inconsistent.
    #[error("bad length {value} for {field}")]
    BadLength {
        /// Which field.
        field: &'static str,
        /// The value found.
        value: i64,
    },
    /// A string is not NUL-terminated UTF-8.
    #[error("bad string in {field}")]
    BadString {
        /// Which field.
        field: &'static str,
    },
    /// Bytes left over after the message.
    #[error("{0} trailing bytes")]
    Trailing(usize),
}

/// An encoding failure (a value the wire format cannot carry).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// A length member disagrees with the array it sizes, or does not fit its type.
    #[error("length {len} of {field} does not match its array or does not fit")]
    LengthMismatch {
        /// Which field.
        field: &'static str,
        /// The array's actual length.
        len: usize,
    },
    /// A string contains a NUL byte or is too long.
    #[error("string {field} contains NUL or is too long")]
    BadString {
        /// Which field.
        field: &'static str,
    },
}

/// Appends big-endian LCM primitives to a byte vector.
#[derive(Debug, Default)]
pub struct Encoder {
    /// The bytes written so far.
    pub buf: Vec<u8>,
}

impl Encoder {
    /// An encoder writing into `buf` (cleared first), to reuse an allocation.
    pub fn with_buffer(mut buf: Vec<u8>) -> Self {
        buf.clear();
        Encoder { buf }
    }
    /// Writes an `int8_t` (or `byte` with [`Encoder::u8`]).
    pub fn i8(&mut self, v: i8) {
        self.buf.push(v as u8);
    }
    /// Writes a `byte`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// Writes a `boolean` (one byte, 0 or 1).
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    /// Writes an `int16_t`.
    pub fn i16(&mut self, v: i16) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Writes an `int32_t`.
    pub fn i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Writes an `int64_t`.
    pub fn i64(&mut self, v: i64) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Writes a fingerprint.
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_be_bytes());
    }
    /// Writes a `float`.
    pub fn f32(&mut self, v: f32) {
        self.buf.extend_from_slice(&v.to_bits().to_be_bytes());
    }
    /// Writes a `double`.
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_bits().to_be_bytes());
    }
    /// Writes raw bytes (a `byte` array).
    pub fn bytes(&mut self, v: &[u8]) {
        self.buf.extend_from_slice(v);
    }
    /// Writes a `string`: int32 length including the NUL, the bytes, the NUL.
    pub fn string(&mut self, field: &'static str, v: &str) -> Result<(), EncodeError> {
        if v.as_bytes().contains(&0) || v.len() >= i32::MAX as usize {
            return Err(EncodeError::BadString { field });
        }
        self.i32(v.len() as i32 + 1);
        self.bytes(v.as_bytes());
        self.u8(0);
        Ok(())
    }
}

/// Reads big-endian LCM primitives from a byte slice, bounds-checked.
#[derive(Debug)]
pub struct Decoder<'a> {
    buf: &'a [u8],
    pos: usize,
}

macro_rules! read_be {
    ($name:ident, $t:ty, $n:expr) => {
        #[doc = concat!("Reads a big-endian `", stringify!($t), "`.")]
        pub fn $name(&mut self) -> Result<$t, DecodeError> {
            let b = self.take($n)?;
            let mut a = [0u8; $n];
            a.copy_from_slice(b);
            Ok(<$t>::from_be_bytes(a))
        }
    };
}

impl<'a> Decoder<'a> {
    /// A decoder over `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        Decoder { buf, pos: 0 }
    }
    /// Bytes consumed so far.
    pub fn position(&self) -> usize {
        self.pos
    }
    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }
    /// Takes the next `n` bytes.
    #[inline]
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(DecodeError::Truncated {
                offset: self.pos,
                needed: n,
            });
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    /// Takes the next `N` bytes as an array reference: one bounds check for a run of
    /// fixed-size members, which generated code then reads at constant offsets.
    #[inline]
    pub fn take_array<const N: usize>(&mut self) -> Result<&'a [u8; N], DecodeError> {
        let offset = self.pos;
        self.take(N)?
            .try_into()
            .map_err(|_| DecodeError::Truncated { offset, needed: N })
    }
    read_be!(i16, i16, 2);
    read_be!(i32, i32, 4);
    read_be!(i64, i64, 8);
    read_be!(u64, u64, 8);
    /// Reads an `int8_t`.
    pub fn i8(&mut self) -> Result<i8, DecodeError> {
        Ok(self.take(1)?[0] as i8)
    }
    /// Reads a `byte`.
    pub fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1)?[0])
    }
    /// Reads a `boolean` (any nonzero byte is true, as in LCM).
    pub fn bool(&mut self) -> Result<bool, DecodeError> {
        Ok(self.take(1)?[0] != 0)
    }
    /// Reads a `float`.
    pub fn f32(&mut self) -> Result<f32, DecodeError> {
        let b = self.take(4)?;
        Ok(f32::from_bits(u32::from_be_bytes([b[0], b[1], b[2], b[3]])))
    }
    /// Reads a `double`.
    pub fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// Reads a fixed-size `double` array (one bounds check for the whole array).
    pub fn f64_array<const N: usize>(&mut self) -> Result<[f64; N], DecodeError> {
        let b = self.take(N * 8)?;
        let mut out = [0.0; N];
        for (o, c) in out.iter_mut().zip(b.chunks_exact(8)) {
            let mut a = [0u8; 8];
            a.copy_from_slice(c);
            *o = f64::from_bits(u64::from_be_bytes(a));
        }
        Ok(out)
    }
    /// Reads a fixed-size `float` array (one bounds check for the whole array).
    pub fn f32_array<const N: usize>(&mut self) -> Result<[f32; N], DecodeError> {
        let b = self.take(N * 4)?;
        let mut out = [0.0; N];
        for (o, c) in out.iter_mut().zip(b.chunks_exact(4)) {
            *o = f32::from_bits(u32::from_be_bytes([c[0], c[1], c[2], c[3]]));
        }
        Ok(out)
    }
    /// Reads a `string`.
    pub fn string(&mut self, field: &'static str) -> Result<String, DecodeError> {
        let n = self.i32()?;
        if n < 1 {
            return Err(DecodeError::BadLength {
                field,
                value: i64::from(n),
            });
        }
        let b = self.take(n as usize)?;
        let (body, nul) = b.split_at(b.len() - 1);
        if nul != [0] || body.contains(&0) {
            return Err(DecodeError::BadString { field });
        }
        std::str::from_utf8(body)
            .map(str::to_owned)
            .map_err(|_| DecodeError::BadString { field })
    }
    /// Checks that a length member is non-negative and that `len * elem_size` bytes
    /// remain, so a hostile length cannot make the caller allocate more than the buffer.
    pub fn check_len(
        &self,
        field: &'static str,
        len: i64,
        elem_size: usize,
    ) -> Result<usize, DecodeError> {
        if len < 0 {
            return Err(DecodeError::BadLength { field, value: len });
        }
        let n = usize::try_from(len).map_err(|_| DecodeError::BadLength { field, value: len })?;
        let need = n.saturating_mul(elem_size.max(1));
        if need > self.remaining() {
            return Err(DecodeError::Truncated {
                offset: self.pos,
                needed: need,
            });
        }
        Ok(n)
    }
}

/// An LCM message type: a fingerprint and the encoding of its members.
pub trait LcmType: Sized {
    /// The type's fingerprint, as lcm-gen computes it.
    fn fingerprint() -> u64;
    /// Encodes the members (no fingerprint), as a nested member would be.
    fn encode_one(&self, e: &mut Encoder) -> Result<(), EncodeError>;
    /// Decodes the members (no fingerprint).
    fn decode_one(d: &mut Decoder<'_>) -> Result<Self, DecodeError>;
    /// The minimum encoded size of the members, used to bound array lengths on decode.
    const MIN_SIZE: usize;

    /// Encodes a whole message: the fingerprint, then the members.
    fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        let mut e = Encoder::default();
        self.encode_into(&mut e)?;
        Ok(e.buf)
    }
    /// Encodes a whole message into `e` (appending).
    fn encode_into(&self, e: &mut Encoder) -> Result<(), EncodeError> {
        e.u64(Self::fingerprint());
        self.encode_one(e)
    }
    /// Decodes a whole message, checking the fingerprint and that nothing trails.
    fn decode(buf: &[u8]) -> Result<Self, DecodeError> {
        let mut d = Decoder::new(buf);
        let found = d.u64()?;
        let expected = Self::fingerprint();
        if found != expected {
            return Err(DecodeError::Fingerprint { expected, found });
        }
        let v = Self::decode_one(&mut d)?;
        if d.remaining() != 0 {
            return Err(DecodeError::Trailing(d.remaining()));
        }
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_round_trip_big_endian() {
        let mut e = Encoder::default();
        e.i16(-2);
        e.i32(0x0102_0304);
        e.f64(1.5);
        e.string("s", "hi").unwrap();
        e.bool(true);
        assert_eq!(&e.buf[..6], &[0xff, 0xfe, 1, 2, 3, 4]);
        assert_eq!(&e.buf[14..21], &[0, 0, 0, 3, b'h', b'i', 0]);
        let mut d = Decoder::new(&e.buf);
        assert_eq!(d.i16().unwrap(), -2);
        assert_eq!(d.i32().unwrap(), 0x0102_0304);
        assert_eq!(d.f64().unwrap(), 1.5);
        assert_eq!(d.string("s").unwrap(), "hi");
        assert!(d.bool().unwrap());
        assert_eq!(d.remaining(), 0);
        let mut e = Encoder::default();
        for v in [1.0, -2.5, 1e300] {
            e.f64(v);
        }
        e.f32(0.25);
        e.f32(-3.0);
        let mut d = Decoder::new(&e.buf);
        assert_eq!(d.f64_array::<3>().unwrap(), [1.0, -2.5, 1e300]);
        assert_eq!(d.f32_array::<2>().unwrap(), [0.25, -3.0]);
        assert!(d.f32_array::<1>().is_err());
        assert!(matches!(d.u8(), Err(DecodeError::Truncated { .. })));
    }

    #[test]
    fn bad_strings_and_lengths_are_errors() {
        assert!(Encoder::default().string("s", "a\0b").is_err());
        let mut d = Decoder::new(&[0, 0, 0, 0]);
        assert!(matches!(d.string("s"), Err(DecodeError::BadLength { .. })));
        let mut d = Decoder::new(&[0, 0, 0, 2, b'a', b'b']);
        assert!(matches!(d.string("s"), Err(DecodeError::BadString { .. })));
        let d = Decoder::new(&[0; 8]);
        assert!(d.check_len("a", 9, 1).is_err());
        assert!(d.check_len("a", -1, 1).is_err());
        assert!(d.check_len("a", i64::MAX, 8).is_err());
        assert_eq!(d.check_len("a", 4, 2).unwrap(), 4);
    }
}
