//! The F Prime frame: `U32 0xDEADBEEF | U32 payload length | payload | U32 CRC`, all
//! big-endian; the CRC is CRC-32/ISO-HDLC (zlib's `crc32`) over header and payload.
//! [`encode`] makes one; [`FrameReader`] finds them in a byte stream, sliding one byte at a
//! time over anything that is not a valid frame (the GDS's unframed keepalive bytes, line
//! noise, a frame with a wrong CRC or a length over the limit), with a fixed buffer and
//! no panic on any input.

use super::{HEADER_LEN, MAX_FRAME, MAX_PAYLOAD, START_WORD, TRAILER_LEN};

/// The CRC of the F Prime frame (CRC-32/ISO-HDLC: check value 0xCBF43926).
static CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// The frame's CRC of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    CRC.checksum(bytes)
}

/// Frames `payload` into `out`; returns the frame's length, or `None` if the payload is
/// longer than [`MAX_PAYLOAD`] or `out` is too small.
pub fn encode(payload: &[u8], out: &mut [u8]) -> Option<usize> {
    if payload.len() > MAX_PAYLOAD {
        return None;
    }
    let end = HEADER_LEN + payload.len();
    let total = end + TRAILER_LEN;
    let len = u32::try_from(payload.len()).ok()?;
    out.get_mut(0..4)?
        .copy_from_slice(&START_WORD.to_be_bytes());
    out.get_mut(4..8)?.copy_from_slice(&len.to_be_bytes());
    out.get_mut(HEADER_LEN..end)?.copy_from_slice(payload);
    let crc = crc32(out.get(..end)?);
    out.get_mut(end..total)?.copy_from_slice(&crc.to_be_bytes());
    Some(total)
}

/// Why bytes in the stream were skipped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// A frame announced a payload longer than [`MAX_PAYLOAD`] (`len`): its start word is
    /// skipped and the search goes on from the next byte.
    Oversized {
        /// The announced payload length.
        len: u32,
    },
    /// A frame's CRC did not match: its start word is skipped.
    BadCrc {
        /// The payload length.
        len: u32,
    },
}

/// What the reader counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReaderStats {
    /// Valid frames found.
    pub frames: u32,
    /// Bytes skipped outside any frame (keepalives, noise, skipped start words).
    pub skipped: u32,
    /// Frames refused for a length over [`MAX_PAYLOAD`].
    pub oversized: u32,
    /// Frames refused for a wrong CRC.
    pub bad_crc: u32,
}

/// Finds frames in a byte stream. Holds at most one frame's worth of bytes.
#[derive(Clone, Debug)]
pub struct FrameReader {
    buf: heapless::Vec<u8, MAX_FRAME>,
    /// What it counted so far.
    pub stats: ReaderStats,
}

impl Default for FrameReader {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameReader {
    /// A reader that has seen nothing.
    pub const fn new() -> Self {
        Self {
            buf: heapless::Vec::new(),
            stats: ReaderStats {
                frames: 0,
                skipped: 0,
                oversized: 0,
                bad_crc: 0,
            },
        }
    }

    /// Bytes held, waiting for the rest of a frame.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Feeds `bytes`; calls `on` with each frame's payload (`Ok`) and each refused frame
    /// (`Err`), in stream order.
    pub fn feed(&mut self, bytes: &[u8], mut on: impl FnMut(Result<&[u8], FrameError>)) {
        for &b in bytes {
            // The buffer never holds a whole frame after `scan`, so there is room.
            if self.buf.push(b).is_err() {
                self.drop_front(1);
                let _ = self.buf.push(b);
            }
            self.scan(&mut on);
        }
    }

    fn drop_front(&mut self, n: usize) {
        let n = n.min(self.buf.len());
        let len = self.buf.len();
        self.buf.copy_within(n..len, 0);
        self.buf.truncate(len - n);
    }

    /// Skips one byte (the start of something that is not a frame).
    fn skip(&mut self) {
        self.drop_front(1);
        self.stats.skipped = self.stats.skipped.saturating_add(1);
    }

    fn word(&self, at: usize) -> Option<u32> {
        let b: [u8; 4] = self.buf.get(at..at + 4)?.try_into().ok()?;
        Some(u32::from_be_bytes(b))
    }

    fn scan(&mut self, on: &mut impl FnMut(Result<&[u8], FrameError>)) {
        // Each pass removes at least one byte or returns: bounded by the buffer's length.
        for _ in 0..=MAX_FRAME {
            // A prefix of the start word may still become one.
            let start = START_WORD.to_be_bytes();
            let k = self.buf.len().min(4);
            if self.buf.get(..k) != start.get(..k) {
                self.skip();
                continue;
            }
            let Some(len) = self.word(4) else { return };
            let n = len as usize;
            if n > MAX_PAYLOAD {
                self.stats.oversized = self.stats.oversized.saturating_add(1);
                on(Err(FrameError::Oversized { len }));
                self.skip();
                continue;
            }
            let end = HEADER_LEN + n;
            let Some(want) = self.word(end) else { return };
            let got = self.buf.get(..end).map(crc32);
            if got != Some(want) {
                self.stats.bad_crc = self.stats.bad_crc.saturating_add(1);
                on(Err(FrameError::BadCrc { len }));
                self.skip();
                continue;
            }
            self.stats.frames = self.stats.frames.saturating_add(1);
            on(Ok(self.buf.get(HEADER_LEN..end).unwrap_or_default()));
            self.drop_front(end + TRAILER_LEN);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(r: &mut FrameReader, bytes: &[u8]) -> (Vec<Vec<u8>>, Vec<FrameError>) {
        let (mut ok, mut err) = (Vec::new(), Vec::new());
        r.feed(bytes, |f| match f {
            Ok(p) => ok.push(p.to_vec()),
            Err(e) => err.push(e),
        });
        (ok, err)
    }

    #[test]
    fn the_documented_example_frame() {
        // Opcode 5, no arguments: FPRIME-GDS.md's example, as the GDS sends it.
        let payload = [0, 0, 0, 0, 0, 5];
        let mut out = [0u8; 32];
        let n = encode(&payload, &mut out).unwrap();
        assert_eq!(
            &out[..n],
            &[
                0xde, 0xad, 0xbe, 0xef, 0, 0, 0, 6, 0, 0, 0, 0, 0, 5, 0xd0, 0xc8, 0x1a, 0x8a
            ]
        );
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn resyncs_over_keepalives_bad_crc_and_oversized_frames() {
        let mut out = [0u8; 64];
        let n = encode(b"hello", &mut out).unwrap();
        let good = out[..n].to_vec();
        let mut bad = good.clone();
        bad[n - 1] ^= 1;
        let mut stream = b"sitting well".to_vec();
        stream.extend_from_slice(&bad);
        stream.extend_from_slice(&[0xde, 0xad, 0xbe, 0xef, 0xff, 0xff, 0xff, 0xff]);
        stream.extend_from_slice(&good);
        stream.extend_from_slice(b"sitting well");
        stream.extend_from_slice(&good);
        let mut r = FrameReader::new();
        // Byte by byte and all at once give the same frames.
        let mut one = FrameReader::new();
        let mut ok1 = Vec::new();
        for b in &stream {
            ok1.extend(frames(&mut one, &[*b]).0);
        }
        let (ok, err) = frames(&mut r, &stream);
        assert_eq!(ok, vec![b"hello".to_vec(), b"hello".to_vec()]);
        assert_eq!(ok1, ok);
        assert_eq!(
            err,
            vec![
                FrameError::BadCrc { len: 5 },
                FrameError::Oversized { len: u32::MAX }
            ]
        );
        assert_eq!(r.stats.frames, 2);
        assert_eq!(r.stats.bad_crc, 1);
        assert_eq!(r.stats.oversized, 1);
        assert_eq!(r.pending(), 0);
    }

    proptest::proptest! {
        #[test]
        fn random_bytes_never_panic_and_a_good_frame_after_them_is_found(
            noise in proptest::collection::vec(proptest::num::u8::ANY, 0..3000),
            payload in proptest::collection::vec(proptest::num::u8::ANY, 0..200),
        ) {
            let mut r = FrameReader::new();
            let _ = frames(&mut r, &noise);
            proptest::prop_assert!(r.pending() < MAX_FRAME);
            // Whatever the noise left pending, a good frame arrives once the partial
            // frame's bytes are exhausted: send one frame's worth of zeros, then it.
            let _ = frames(&mut r, &[0u8; MAX_FRAME]);
            let mut out = [0u8; MAX_FRAME];
            let n = encode(&payload, &mut out).unwrap();
            let (ok, _) = frames(&mut r, &out[..n]);
            proptest::prop_assert_eq!(ok, vec![payload]);
        }
    }
}
