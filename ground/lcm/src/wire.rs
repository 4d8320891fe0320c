//! The udpm datagram formats (LC02 short messages, LC03 fragments) and bounded-memory
//! reassembly of fragmented messages.
//!
//! Architecture invariant: nothing here panics or allocates without bound on any input.
//! Every datagram is either accepted, or dropped with a reason counted in [`Stats`]. The
//! [`Reassembler`] holds at most [`Limits::max_buffers`] partial messages totalling at most
//! [`Limits::max_total_bytes`]; when a new message would exceed either, the least recently
//! updated partial messages are evicted (and counted).

use std::net::SocketAddr;

/// Magic of a short (single-datagram) message, "LC02".
pub const MAGIC_SHORT: u32 = 0x4c43_3032;
/// Magic of a fragment of a long message, "LC03".
pub const MAGIC_LONG: u32 = 0x4c43_3033;
/// Size of the LC02 header (magic, sequence number).
pub const SHORT_HEADER: usize = 8;
/// Size of the LC03 header (magic, seqno, size, offset, fragment number, fragment count).
pub const LONG_HEADER: usize = 20;
/// Largest channel name plus NUL plus payload sent as one LC02 datagram (LCM's value).
pub const SHORT_MESSAGE_MAX_SIZE: usize = 65499;
/// Largest payload of one LC03 fragment (LCM's value; the first one also carries the
/// channel name and its NUL within this budget).
pub const FRAGMENT_MAX_PAYLOAD: usize = 65487;
/// Longest channel name, in bytes (LCM's limit).
pub const MAX_CHANNEL_LEN: usize = 63;
/// Largest UDP datagram we read.
pub const MAX_DATAGRAM: usize = 65536;

/// Why a datagram or message was dropped, and other receive counters.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Stats {
    /// Datagrams read from the socket (or handed to [`Reassembler::accept`]).
    pub datagrams: u64,
    /// Complete messages produced.
    pub messages: u64,
    /// Datagrams too short for their header.
    pub dropped_short: u64,
    /// Datagrams with an unknown magic.
    pub dropped_bad_magic: u64,
    /// Channel name missing its NUL, too long, empty, or not UTF-8.
    pub dropped_bad_channel: u64,
    /// Fragments whose header is inconsistent (count 0, number out of range, offset or
    /// length outside the message, disagreeing with earlier fragments of the message).
    pub dropped_bad_fragment: u64,
    /// Fragments announcing a message larger than [`Limits::max_message_size`].
    pub dropped_oversize: u64,
    /// Duplicate fragments (ignored).
    pub dropped_duplicate: u64,
    /// Partial messages abandoned: replaced by a newer message from the same sender,
    /// evicted to respect the limits, or broken by a bad fragment.
    pub dropped_incomplete: u64,
    /// Messages received that no subscription matched.
    pub unmatched: u64,
    /// Messages dropped because a bounded queue was full (memq).
    pub dropped_queue_full: u64,
}

impl Stats {
    /// Every drop counter summed.
    pub fn dropped(&self) -> u64 {
        self.dropped_short
            + self.dropped_bad_magic
            + self.dropped_bad_channel
            + self.dropped_bad_fragment
            + self.dropped_oversize
            + self.dropped_duplicate
            + self.dropped_incomplete
            + self.dropped_queue_full
    }
}

/// Bounds on reassembly memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Largest message accepted, bytes.
    pub max_message_size: usize,
    /// Most partial messages held at once.
    pub max_buffers: usize,
    /// Most bytes held in partial messages at once.
    pub max_total_bytes: usize,
}

impl Default for Limits {
    /// 16 MiB messages, 16 partial messages, 32 MiB in all.
    fn default() -> Self {
        Limits {
            max_message_size: 16 << 20,
            max_buffers: 16,
            max_total_bytes: 32 << 20,
        }
    }
}

/// Errors when building datagrams.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PublishError {
    /// Channel empty, longer than [`MAX_CHANNEL_LEN`], or containing NUL.
    #[error("bad channel name {0:?} (1..=63 bytes, no NUL)")]
    BadChannel(String),
    /// More than 65535 fragments, or more than 4 GiB.
    #[error("message of {0} bytes is too large for LCM")]
    TooLarge(usize),
}

/// Checks a channel name against LCM's rules (1..=63 bytes, no NUL).
pub fn check_channel(channel: &str) -> Result<(), PublishError> {
    if channel.is_empty() || channel.len() > MAX_CHANNEL_LEN || channel.as_bytes().contains(&0) {
        return Err(PublishError::BadChannel(channel.to_string()));
    }
    Ok(())
}

/// Splits a message into the datagrams LCM sends for it, calling `send` on each in order.
/// `scratch` is reused for the datagram bytes. Stops at the first error from `send`.
pub fn for_each_datagram<E>(
    seqno: u32,
    channel: &str,
    data: &[u8],
    scratch: &mut Vec<u8>,
    mut send: impl FnMut(&[u8]) -> Result<(), E>,
) -> Result<Result<(), E>, PublishError> {
    check_channel(channel)?;
    let ch = channel.as_bytes();
    let payload = ch.len() + 1 + data.len();
    scratch.clear();
    if payload <= SHORT_MESSAGE_MAX_SIZE {
        scratch.extend_from_slice(&MAGIC_SHORT.to_be_bytes());
        scratch.extend_from_slice(&seqno.to_be_bytes());
        scratch.extend_from_slice(ch);
        scratch.push(0);
        scratch.extend_from_slice(data);
        return Ok(send(scratch));
    }
    let nfrag = payload.div_ceil(FRAGMENT_MAX_PAYLOAD);
    let (Ok(nfrag), Ok(size)) = (u16::try_from(nfrag), u32::try_from(data.len())) else {
        return Err(PublishError::TooLarge(data.len()));
    };
    let mut offset = 0usize;
    for frag_no in 0..nfrag {
        scratch.clear();
        scratch.extend_from_slice(&MAGIC_LONG.to_be_bytes());
        scratch.extend_from_slice(&seqno.to_be_bytes());
        scratch.extend_from_slice(&size.to_be_bytes());
        scratch.extend_from_slice(&(offset as u32).to_be_bytes());
        scratch.extend_from_slice(&frag_no.to_be_bytes());
        scratch.extend_from_slice(&nfrag.to_be_bytes());
        let room = if frag_no == 0 {
            scratch.extend_from_slice(ch);
            scratch.push(0);
            FRAGMENT_MAX_PAYLOAD - (ch.len() + 1)
        } else {
            FRAGMENT_MAX_PAYLOAD
        };
        let end = (offset + room).min(data.len());
        scratch.extend_from_slice(&data[offset..end]);
        offset = end;
        if let Err(e) = send(scratch) {
            return Ok(Err(e));
        }
    }
    Ok(Ok(()))
}

/// A complete message found by the [`Reassembler`].
#[derive(Debug, PartialEq, Eq)]
pub enum Complete<'a> {
    /// A short message, borrowed from the datagram.
    Short {
        /// Channel.
        channel: &'a str,
        /// Payload.
        data: &'a [u8],
    },
    /// A reassembled long message, borrowed from the reassembler's buffer.
    Long {
        /// Channel.
        channel: &'a str,
        /// Payload.
        data: &'a [u8],
    },
}

impl<'a> Complete<'a> {
    /// The channel.
    pub fn channel(&self) -> &'a str {
        match self {
            Complete::Short { channel, .. } | Complete::Long { channel, .. } => channel,
        }
    }
    /// The payload.
    pub fn data(&self) -> &'a [u8] {
        match self {
            Complete::Short { data, .. } | Complete::Long { data, .. } => data,
        }
    }
}

#[derive(Debug)]
struct Partial {
    from: SocketAddr,
    seqno: u32,
    size: u32,
    nfrag: u16,
    received: u32,
    bytes: usize,
    have: Vec<u64>,
    channel: [u8; MAX_CHANNEL_LEN],
    channel_len: u8,
    has_channel: bool,
    data: Vec<u8>,
    touched: u64,
}

/// Reassembles LC03 fragments into messages, within [`Limits`].
#[derive(Debug)]
pub struct Reassembler {
    limits: Limits,
    partials: Vec<Partial>,
    total_bytes: usize,
    clock: u64,
    /// The buffer of the last completed long message (kept for reuse).
    done: Vec<u8>,
    done_channel: [u8; MAX_CHANNEL_LEN],
    done_channel_len: usize,
    /// Counters.
    pub stats: Stats,
}

fn parse_channel(b: &[u8]) -> Option<(&str, usize)> {
    let n = b.iter().take(MAX_CHANNEL_LEN + 1).position(|&c| c == 0)?;
    if n == 0 {
        return None;
    }
    let s = std::str::from_utf8(&b[..n]).ok()?;
    Some((s, n + 1))
}

fn be32(b: &[u8], at: usize) -> u32 {
    u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn be16(b: &[u8], at: usize) -> u16 {
    u16::from_be_bytes([b[at], b[at + 1]])
}

impl Reassembler {
    /// A reassembler with these limits.
    pub fn new(limits: Limits) -> Self {
        Reassembler {
            limits,
            partials: Vec::with_capacity(limits.max_buffers),
            total_bytes: 0,
            clock: 0,
            done: Vec::new(),
            done_channel: [0; MAX_CHANNEL_LEN],
            done_channel_len: 0,
            stats: Stats::default(),
        }
    }

    /// The limits.
    pub fn limits(&self) -> Limits {
        self.limits
    }

    /// Partial messages held now.
    pub fn buffers(&self) -> usize {
        self.partials.len()
    }

    /// Bytes held in partial messages now.
    pub fn buffered_bytes(&self) -> usize {
        self.total_bytes
    }

    fn remove(&mut self, i: usize) -> Partial {
        let p = self.partials.swap_remove(i);
        self.total_bytes -= p.data.len();
        p
    }

    /// Handles one datagram from `from`. Returns the message it completes, if any.
    pub fn accept<'a>(&'a mut self, from: SocketAddr, dgram: &'a [u8]) -> Option<Complete<'a>> {
        self.stats.datagrams += 1;
        if dgram.len() < 4 {
            self.stats.dropped_short += 1;
            return None;
        }
        match be32(dgram, 0) {
            MAGIC_SHORT => {
                if dgram.len() < SHORT_HEADER + 1 {
                    self.stats.dropped_short += 1;
                    return None;
                }
                let Some((channel, n)) = parse_channel(&dgram[SHORT_HEADER..]) else {
                    self.stats.dropped_bad_channel += 1;
                    return None;
                };
                self.stats.messages += 1;
                Some(Complete::Short {
                    channel,
                    data: &dgram[SHORT_HEADER + n..],
                })
            }
            MAGIC_LONG => self.accept_fragment(from, dgram),
            _ => {
                self.stats.dropped_bad_magic += 1;
                None
            }
        }
    }

    fn accept_fragment<'a>(
        &'a mut self,
        from: SocketAddr,
        dgram: &'a [u8],
    ) -> Option<Complete<'a>> {
        if dgram.len() < LONG_HEADER {
            self.stats.dropped_short += 1;
            return None;
        }
        let seqno = be32(dgram, 4);
        let size = be32(dgram, 8);
        let offset = be32(dgram, 12) as usize;
        let frag_no = be16(dgram, 16);
        let nfrag = be16(dgram, 18);
        let mut body = &dgram[LONG_HEADER..];
        if nfrag == 0 || frag_no >= nfrag {
            self.stats.dropped_bad_fragment += 1;
            return None;
        }
        if size as usize > self.limits.max_message_size
            || size as usize > self.limits.max_total_bytes
        {
            self.stats.dropped_oversize += 1;
            return None;
        }
        let mut channel: Option<&str> = None;
        if frag_no == 0 {
            let Some((c, n)) = parse_channel(body) else {
                self.stats.dropped_bad_channel += 1;
                return None;
            };
            channel = Some(c);
            body = &body[n..];
        }
        // A message of `size` bytes in `nfrag` fragments: every fragment must lie inside it.
        if offset
            .checked_add(body.len())
            .is_none_or(|end| end > size as usize)
        {
            self.stats.dropped_bad_fragment += 1;
            if let Some(i) = self.find(from, seqno) {
                self.remove(i);
                self.stats.dropped_incomplete += 1;
            }
            return None;
        }
        self.clock += 1;
        let idx = match self.find(from, seqno) {
            Some(i) if self.partials[i].size == size && self.partials[i].nfrag == nfrag => i,
            found => {
                if let Some(i) = found {
                    // Same sender and seqno but a different shape: the old one is stale.
                    self.remove(i);
                    self.stats.dropped_incomplete += 1;
                }
                // As in LCM, partial messages are keyed by (sender, seqno): an older one from
                // the same sender stays until the limits evict it, so interleaved messages
                // from one sender still reassemble.
                self.make_room(size as usize);
                let words = usize::from(nfrag).div_ceil(64);
                self.partials.push(Partial {
                    from,
                    seqno,
                    size,
                    nfrag,
                    received: 0,
                    bytes: 0,
                    have: vec![0; words],
                    channel: [0; MAX_CHANNEL_LEN],
                    channel_len: 0,
                    has_channel: false,
                    data: vec![0; size as usize],
                    touched: self.clock,
                });
                self.total_bytes += size as usize;
                self.partials.len() - 1
            }
        };
        let p = &mut self.partials[idx];
        let (w, bit) = (usize::from(frag_no) / 64, 1u64 << (frag_no % 64));
        if p.have[w] & bit != 0 {
            self.stats.dropped_duplicate += 1;
            return None;
        }
        p.have[w] |= bit;
        p.received += 1;
        p.bytes += body.len();
        p.touched = self.clock;
        p.data[offset..offset + body.len()].copy_from_slice(body);
        if let Some(c) = channel {
            p.channel[..c.len()].copy_from_slice(c.as_bytes());
            p.channel_len = c.len() as u8;
            p.has_channel = true;
        }
        if p.received < u32::from(p.nfrag) {
            return None;
        }
        // All fragments in: the bytes must cover the message exactly.
        let p = self.remove(idx);
        if p.bytes != p.size as usize || !p.has_channel {
            self.stats.dropped_bad_fragment += 1;
            self.stats.dropped_incomplete += 1;
            return None;
        }
        self.done = p.data;
        self.done_channel = p.channel;
        self.done_channel_len = usize::from(p.channel_len);
        self.stats.messages += 1;
        let channel = std::str::from_utf8(&self.done_channel[..self.done_channel_len]).ok()?;
        Some(Complete::Long {
            channel,
            data: &self.done,
        })
    }

    fn find(&self, from: SocketAddr, seqno: u32) -> Option<usize> {
        self.partials
            .iter()
            .position(|p| p.from == from && p.seqno == seqno)
    }

    fn make_room(&mut self, size: usize) {
        // Bounded: each pass removes one partial message.
        while !self.partials.is_empty()
            && (self.partials.len() >= self.limits.max_buffers
                || self.total_bytes + size > self.limits.max_total_bytes)
        {
            let mut oldest = 0;
            for (i, p) in self.partials.iter().enumerate() {
                if p.touched < self.partials[oldest].touched {
                    oldest = i;
                }
            }
            self.remove(oldest);
            self.stats.dropped_incomplete += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(p: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], p))
    }

    fn datagrams(seq: u32, ch: &str, data: &[u8]) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        let mut scratch = Vec::new();
        for_each_datagram::<()>(seq, ch, data, &mut scratch, |d| {
            out.push(d.to_vec());
            Ok(())
        })
        .unwrap()
        .unwrap();
        out
    }

    fn pattern(n: usize) -> Vec<u8> {
        (0..n).map(|i| (i * 7 + i / 251) as u8).collect()
    }

    #[test]
    fn short_message_layout_is_lcm_s() {
        let d = datagrams(5, "TEL", b"xyz");
        assert_eq!(d.len(), 1);
        assert_eq!(
            d[0],
            [b"LC02".as_slice(), &[0, 0, 0, 5], b"TEL\0xyz"].concat()
        );
        let mut r = Reassembler::new(Limits::default());
        assert_eq!(
            r.accept(addr(1), &d[0]),
            Some(Complete::Short {
                channel: "TEL",
                data: b"xyz"
            })
        );
    }

    #[test]
    fn boundary_between_short_and_long_is_lcm_s() {
        let ch = "C";
        let max_short = SHORT_MESSAGE_MAX_SIZE - ch.len() - 1;
        assert_eq!(datagrams(0, ch, &pattern(max_short)).len(), 1);
        let d = datagrams(0, ch, &pattern(max_short + 1));
        assert_eq!(d.len(), 2);
        assert_eq!(&d[0][..4], b"LC03");
        assert_eq!(d[0].len(), LONG_HEADER + FRAGMENT_MAX_PAYLOAD);
    }

    #[test]
    fn long_message_reassembles_in_any_order() {
        let data = pattern(300_000);
        let mut d = datagrams(9, "BIG.CHAN", &data);
        assert_eq!(d.len(), 5);
        d.reverse();
        d.swap(1, 3);
        let mut r = Reassembler::new(Limits::default());
        let n = d.len();
        for (i, g) in d.iter().enumerate() {
            let got = r.accept(addr(1), g);
            if i + 1 < n {
                assert!(got.is_none());
            } else {
                assert_eq!(
                    got,
                    Some(Complete::Long {
                        channel: "BIG.CHAN",
                        data: &data
                    })
                );
            }
        }
        assert_eq!(r.buffers(), 0);
        assert_eq!(r.buffered_bytes(), 0);
    }

    #[test]
    fn interleaved_messages_from_two_senders_and_duplicates() {
        let a = pattern(150_000);
        let b: Vec<u8> = pattern(140_000).iter().map(|x| !x).collect();
        let da = datagrams(1, "A", &a);
        let db = datagrams(1, "B", &b);
        let mut r = Reassembler::new(Limits::default());
        for i in 0..da.len().max(db.len()) {
            for (src, d) in [(1, &da), (2, &db)] {
                if let Some(g) = d.get(i) {
                    assert!(r.accept(addr(src), g).is_none() || i + 1 >= d.len());
                    if i == 0 {
                        assert!(r.accept(addr(src), g).is_none()); // duplicate
                    }
                }
            }
        }
        assert_eq!(r.stats.messages, 2);
        assert_eq!(r.stats.dropped_duplicate, 2);
    }

    #[test]
    fn missing_fragment_is_dropped_and_memory_bounded() {
        let limits = Limits {
            max_message_size: 1 << 20,
            max_buffers: 3,
            max_total_bytes: 1 << 20,
        };
        let mut r = Reassembler::new(limits);
        for seq in 0..10u32 {
            let d = datagrams(seq, "X", &pattern(200_000));
            for g in &d[1..] {
                assert!(r.accept(addr(1), g).is_none());
            }
            assert!(r.buffers() <= 3);
            assert!(r.buffered_bytes() <= 1 << 20);
        }
        assert_eq!(r.stats.messages, 0);
        assert_eq!(r.stats.dropped_incomplete, 7);
    }

    #[test]
    fn hostile_fragments_are_counted() {
        let mut r = Reassembler::new(Limits::default());
        let hdr = |seq: u32, size: u32, off: u32, no: u16, n: u16| {
            let mut v = Vec::new();
            v.extend_from_slice(&MAGIC_LONG.to_be_bytes());
            v.extend_from_slice(&seq.to_be_bytes());
            v.extend_from_slice(&size.to_be_bytes());
            v.extend_from_slice(&off.to_be_bytes());
            v.extend_from_slice(&no.to_be_bytes());
            v.extend_from_slice(&n.to_be_bytes());
            v
        };
        let a = addr(9);
        assert!(r.accept(a, &hdr(1, 100, 0, 0, 0)).is_none()); // zero fragments
        assert!(r.accept(a, &hdr(1, 100, 0, 3, 2)).is_none()); // number out of range
        assert!(r.accept(a, &hdr(1, u32::MAX, 0, 1, 2)).is_none()); // oversize
        let mut g = hdr(1, 10, 8, 1, 2);
        g.extend_from_slice(&[1, 2, 3, 4]); // past the end
        assert!(r.accept(a, &g).is_none());
        let mut g = hdr(1, 10, u32::MAX - 1, 1, 2);
        g.extend_from_slice(&[1, 2, 3, 4]); // offset overflow
        assert!(r.accept(a, &g).is_none());
        // Two fragments that complete the count but leave a hole.
        let mut g0 = hdr(2, 10, 0, 0, 2);
        g0.extend_from_slice(b"C\0ab");
        let mut g1 = hdr(2, 10, 8, 1, 2);
        g1.extend_from_slice(b"yz");
        assert!(r.accept(a, &g0).is_none());
        assert!(r.accept(a, &g1).is_none());
        assert!(r.accept(a, b"LC0").is_none());
        assert!(r.accept(a, b"LC02\0\0\0\0").is_none());
        assert!(r.accept(a, b"LC02\0\0\0\0NOTERMINATED").is_none());
        assert!(r.accept(a, b"XXXX\0\0\0\0C\0").is_none());
        let s = &r.stats;
        assert_eq!(s.dropped_bad_fragment, 5);
        assert_eq!(s.dropped_oversize, 1);
        assert_eq!(s.dropped_short, 2);
        assert_eq!(s.dropped_bad_channel, 1);
        assert_eq!(s.dropped_bad_magic, 1);
        assert_eq!(s.messages, 0);
        assert_eq!(r.buffers(), 0);
    }

    #[test]
    fn bad_channels_are_refused_on_send() {
        let mut s = Vec::new();
        let ok = |_: &[u8]| Ok::<(), ()>(());
        assert!(for_each_datagram(0, "", b"", &mut s, ok).is_err());
        assert!(for_each_datagram(0, &"x".repeat(64), b"", &mut s, ok).is_err());
        assert!(for_each_datagram(0, "a\0b", b"", &mut s, ok).is_err());
        assert!(for_each_datagram(0, &"x".repeat(63), b"", &mut s, ok).is_ok());
    }
}
