//! LCM event log files (what lcm-logger writes and lcm-logplayer plays), and replay.
//!
//! A log is a sequence of records, all integers big-endian:
//! sync word `0xEDA1DA01` (u32), event number (i64), timestamp in microseconds (i64),
//! channel length (i32), data length (i32), channel bytes (no NUL), data bytes.
//!
//! The reader never trusts a length: the channel must be 1..=[`MAX_LOG_CHANNEL`] bytes
//! (LCM's reader refuses 1000 or more) and the data at most the reader's
//! `max_data_len`, so a corrupt or hostile log cannot make it allocate without bound. A
//! corrupt record is an error that carries its byte offset; the events before it were
//! already returned.

use std::io::{self, Read, Write};
use std::time::{Duration, Instant};

/// The sync word that starts every record.
pub const SYNC: u32 = 0xEDA1_DA01;
/// The record header size: sync, event number, timestamp, channel length, data length.
pub const HEADER: usize = 28;
/// Longest channel the reader accepts (LCM's reader refuses 1000 or more).
pub const MAX_LOG_CHANNEL: usize = 999;
/// Default cap on one event's data (LCM messages are at most 4 GiB; logs rarely hold more
/// than a few MiB per event).
pub const DEFAULT_MAX_DATA: usize = 64 << 20;

/// One event of a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Event {
    /// Event number (lcm-logger counts from 0).
    pub eventnum: i64,
    /// Timestamp, microseconds since the Unix epoch (receive time for lcm-logger).
    pub utime: i64,
    /// Channel.
    pub channel: String,
    /// Payload.
    pub data: Vec<u8>,
}

/// What is wrong with a log.
#[derive(Debug, thiserror::Error)]
pub enum LogErrorKind {
    /// The record does not start with the sync word.
    #[error("bad sync word {0:#010x}")]
    BadSync(u32),
    /// The channel length is out of range.
    #[error("bad channel length {0}")]
    BadChannelLength(i32),
    /// The data length is negative or over the reader's cap.
    #[error("bad data length {0}")]
    BadDataLength(i32),
    /// The channel is not UTF-8.
    #[error("channel is not UTF-8")]
    BadChannel,
    /// The file ends inside a record.
    #[error("truncated record")]
    Truncated,
    /// Reading failed.
    #[error("read error: {0}")]
    Io(#[from] io::Error),
}

/// A log error and the byte offset of the record where it was found.
#[derive(Debug, thiserror::Error)]
#[error("at byte offset {offset} (after {events} events): {kind}")]
pub struct LogError {
    /// Byte offset of the bad record's start.
    pub offset: u64,
    /// Events read successfully before it.
    pub events: u64,
    /// What is wrong.
    pub kind: LogErrorKind,
}

/// Writes an LCM log.
#[derive(Debug)]
pub struct LogWriter<W: Write> {
    w: W,
    next_eventnum: i64,
}

impl<W: Write> LogWriter<W> {
    /// A writer on `w` (wrap files in a `BufWriter`). Event numbers start at 0.
    pub fn new(w: W) -> Self {
        LogWriter {
            w,
            next_eventnum: 0,
        }
    }

    /// Appends one event with the next event number. Fails with `InvalidInput` if the
    /// channel is empty or too long or the data over 2 GiB.
    pub fn write_event(&mut self, utime: i64, channel: &str, data: &[u8]) -> io::Result<()> {
        if channel.is_empty() || channel.len() > MAX_LOG_CHANNEL {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "bad channel length",
            ));
        }
        let dlen = i32::try_from(data.len())
            .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "data too large"))?;
        let mut h = [0u8; HEADER];
        h[0..4].copy_from_slice(&SYNC.to_be_bytes());
        h[4..12].copy_from_slice(&self.next_eventnum.to_be_bytes());
        h[12..20].copy_from_slice(&utime.to_be_bytes());
        h[20..24].copy_from_slice(&(channel.len() as i32).to_be_bytes());
        h[24..28].copy_from_slice(&dlen.to_be_bytes());
        self.w.write_all(&h)?;
        self.w.write_all(channel.as_bytes())?;
        self.w.write_all(data)?;
        self.next_eventnum += 1;
        Ok(())
    }

    /// Flushes the underlying writer.
    pub fn flush(&mut self) -> io::Result<()> {
        self.w.flush()
    }

    /// Flushes and returns the underlying writer.
    pub fn into_inner(mut self) -> io::Result<W> {
        self.w.flush()?;
        Ok(self.w)
    }
}

/// Reads an LCM log, event by event.
#[derive(Debug)]
pub struct LogReader<R: Read> {
    r: R,
    offset: u64,
    events: u64,
    max_data: usize,
    failed: bool,
}

/// Reads until `buf` is full; returns how many bytes were read (less at end of file).
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

impl<R: Read> LogReader<R> {
    /// A reader on `r` (wrap files in a `BufReader`) with the default data cap.
    pub fn new(r: R) -> Self {
        Self::with_max_data(r, DEFAULT_MAX_DATA)
    }

    /// A reader that refuses events with more than `max_data` bytes of data.
    pub fn with_max_data(r: R, max_data: usize) -> Self {
        LogReader {
            r,
            offset: 0,
            events: 0,
            max_data,
            failed: false,
        }
    }

    /// Byte offset of the next record.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    /// The next event, `Ok(None)` at a clean end of file, or the first error (after which
    /// the reader returns `Ok(None)`).
    pub fn next_event(&mut self) -> Result<Option<Event>, LogError> {
        if self.failed {
            return Ok(None);
        }
        let r = self.read_one();
        if r.is_err() {
            self.failed = true;
        }
        r
    }

    fn read_one(&mut self) -> Result<Option<Event>, LogError> {
        let at = self.offset;
        let events = self.events;
        let fail = |kind| LogError {
            offset: at,
            events,
            kind,
        };
        let mut h = [0u8; HEADER];
        let n = read_full(&mut self.r, &mut h).map_err(|e| fail(LogErrorKind::Io(e)))?;
        if n == 0 {
            return Ok(None);
        }
        if n >= 4 {
            let sync = u32::from_be_bytes([h[0], h[1], h[2], h[3]]);
            if sync != SYNC {
                return Err(fail(LogErrorKind::BadSync(sync)));
            }
        }
        if n < HEADER {
            return Err(fail(LogErrorKind::Truncated));
        }
        let be64 = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&h[i..i + 8]);
            i64::from_be_bytes(a)
        };
        let eventnum = be64(4);
        let utime = be64(12);
        let clen = i32::from_be_bytes([h[20], h[21], h[22], h[23]]);
        let dlen = i32::from_be_bytes([h[24], h[25], h[26], h[27]]);
        if clen <= 0 || clen as usize > MAX_LOG_CHANNEL {
            return Err(fail(LogErrorKind::BadChannelLength(clen)));
        }
        if dlen < 0 || dlen as usize > self.max_data {
            return Err(fail(LogErrorKind::BadDataLength(dlen)));
        }
        let mut ch = vec![0u8; clen as usize];
        if read_full(&mut self.r, &mut ch).map_err(|e| fail(LogErrorKind::Io(e)))? < ch.len() {
            return Err(fail(LogErrorKind::Truncated));
        }
        // Read the data in bounded steps so a lying length on a short file does not
        // allocate the whole claimed size up front.
        let want = dlen as usize;
        let mut data = Vec::with_capacity(want.min(1 << 20));
        let mut chunk = [0u8; 8192];
        while data.len() < want {
            let k = (want - data.len()).min(chunk.len());
            let got =
                read_full(&mut self.r, &mut chunk[..k]).map_err(|e| fail(LogErrorKind::Io(e)))?;
            data.extend_from_slice(&chunk[..got]);
            if got < k {
                return Err(fail(LogErrorKind::Truncated));
            }
        }
        let channel = String::from_utf8(ch).map_err(|_| fail(LogErrorKind::BadChannel))?;
        self.offset += (HEADER + clen as usize + want) as u64;
        self.events += 1;
        Ok(Some(Event {
            eventnum,
            utime,
            channel,
            data,
        }))
    }
}

impl<R: Read> Iterator for LogReader<R> {
    type Item = Result<Event, LogError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_event().transpose()
    }
}

/// Replay pacing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// As fast as possible.
    Max,
    /// Recorded timing scaled by this factor (1.0: as recorded; 2.0: twice as fast).
    Scaled(f64),
}

/// A clock for replay pacing (the real one is [`WallClock`]; tests use a fake).
pub trait Clock {
    /// Time since an arbitrary start.
    fn now(&mut self) -> Duration;
    /// Sleeps for `d`.
    fn sleep(&mut self, d: Duration);
}

/// The real clock.
#[derive(Debug)]
pub struct WallClock(Instant);

impl Default for WallClock {
    fn default() -> Self {
        WallClock(Instant::now())
    }
}

impl Clock for WallClock {
    fn now(&mut self) -> Duration {
        self.0.elapsed()
    }
    fn sleep(&mut self, d: Duration) {
        std::thread::sleep(d);
    }
}

/// Errors of replay.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The log is corrupt.
    #[error(transparent)]
    Log(#[from] LogError),
    /// Publishing failed.
    #[error(transparent)]
    Lcm(#[from] crate::Error),
    /// The speed is not a positive finite number.
    #[error("bad replay speed {0}")]
    BadSpeed(f64),
}

/// Replays `log`, calling `emit` for each event at its time: event `k` is emitted
/// `(utime_k - utime_0) / speed` after the first. Returns the number of events.
pub fn replay_with<R: Read>(
    log: &mut LogReader<R>,
    speed: Speed,
    clock: &mut dyn Clock,
    emit: &mut dyn FnMut(&Event) -> Result<(), crate::Error>,
) -> Result<u64, ReplayError> {
    if let Speed::Scaled(s) = speed {
        if !(s.is_finite() && s > 0.0) {
            return Err(ReplayError::BadSpeed(s));
        }
    }
    let start = clock.now();
    let mut first: Option<i64> = None;
    let mut n = 0;
    while let Some(ev) = log.next_event()? {
        let t0 = *first.get_or_insert(ev.utime);
        if let Speed::Scaled(s) = speed {
            let dt_us = ev.utime.saturating_sub(t0).max(0) as f64 / s;
            let due = start + Duration::from_secs_f64((dt_us / 1e6).min(1e9));
            let now = clock.now();
            if due > now {
                clock.sleep(due - now);
            }
        }
        emit(&ev)?;
        n += 1;
    }
    Ok(n)
}

/// Replays `log` into `publisher` (udpm network or memq queue) with the wall clock.
pub fn replay<R: Read>(
    log: &mut LogReader<R>,
    speed: Speed,
    publisher: &mut crate::Publisher,
) -> Result<u64, ReplayError> {
    replay_with(log, speed, &mut WallClock::default(), &mut |ev| {
        publisher.publish(&ev.channel, &ev.data)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_log() -> Vec<u8> {
        let mut w = LogWriter::new(Vec::new());
        w.write_event(1_000_000, "A", b"one").unwrap();
        w.write_event(1_500_000, "BB", &[]).unwrap();
        w.write_event(3_000_000, "A", &[7; 100]).unwrap();
        w.into_inner().unwrap()
    }

    #[test]
    fn layout_is_lcm_s() {
        let b = sample_log();
        assert_eq!(&b[0..4], &[0xED, 0xA1, 0xDA, 0x01]);
        assert_eq!(&b[4..12], &0i64.to_be_bytes());
        assert_eq!(&b[12..20], &1_000_000i64.to_be_bytes());
        assert_eq!(&b[20..28], &[0, 0, 0, 1, 0, 0, 0, 3]);
        assert_eq!(&b[28..32], b"Aone");
        assert_eq!(&b[36..44], &1i64.to_be_bytes());
    }

    #[test]
    fn round_trip() {
        let evs: Vec<Event> = LogReader::new(sample_log().as_slice())
            .map(|e| e.unwrap())
            .collect();
        assert_eq!(evs.len(), 3);
        assert_eq!(
            evs[1],
            Event {
                eventnum: 1,
                utime: 1_500_000,
                channel: "BB".into(),
                data: vec![]
            }
        );
        assert_eq!(evs[2].data, vec![7; 100]);
    }

    #[test]
    fn corruption_reports_offset_after_good_events() {
        let mut b = sample_log();
        let second = 28 + 1 + 3;
        b[second] ^= 0xff;
        let mut r = LogReader::new(b.as_slice());
        assert_eq!(r.next_event().unwrap().unwrap().channel, "A");
        let e = r.next_event().unwrap_err();
        assert_eq!(e.offset, second as u64);
        assert_eq!(e.events, 1);
        assert!(matches!(e.kind, LogErrorKind::BadSync(_)));
        assert!(r.next_event().unwrap().is_none());

        let good = sample_log();
        let e = LogReader::new(&good[..good.len() - 1])
            .nth(2)
            .unwrap()
            .unwrap_err();
        assert!(matches!(e.kind, LogErrorKind::Truncated));
        assert_eq!(e.offset, (28 + 4 + 28 + 2) as u64);

        let mut huge = sample_log();
        huge[24..28].copy_from_slice(&i32::MAX.to_be_bytes());
        let e = LogReader::with_max_data(huge.as_slice(), 1 << 20)
            .next()
            .unwrap()
            .unwrap_err();
        assert!(matches!(e.kind, LogErrorKind::BadDataLength(_)));
        // Under the cap but past the end of the file: truncated, without a huge allocation.
        let e = LogReader::new(huge.as_slice()).next().unwrap();
        assert!(e.is_err());
    }

    struct FakeClock {
        t: Duration,
        sleeps: Vec<Duration>,
    }
    impl Clock for FakeClock {
        fn now(&mut self) -> Duration {
            self.t
        }
        fn sleep(&mut self, d: Duration) {
            self.sleeps.push(d);
            self.t += d;
        }
    }

    #[test]
    fn replay_paces_at_recorded_and_scaled_speed() {
        for (speed, want) in [
            (Speed::Scaled(1.0), vec![500_000u64, 1_500_000]),
            (Speed::Scaled(2.0), vec![250_000, 750_000]),
            (Speed::Max, vec![]),
        ] {
            let log = sample_log();
            let mut r = LogReader::new(log.as_slice());
            let mut clock = FakeClock {
                t: Duration::from_secs(5),
                sleeps: vec![],
            };
            let mut chans = Vec::new();
            let n = replay_with(&mut r, speed, &mut clock, &mut |e| {
                chans.push(e.channel.clone());
                Ok(())
            })
            .unwrap();
            assert_eq!(n, 3);
            assert_eq!(chans, ["A", "BB", "A"]);
            let us: Vec<u64> = clock.sleeps.iter().map(|d| d.as_micros() as u64).collect();
            assert_eq!(us, want, "{speed:?}");
        }
        let log = sample_log();
        let mut r = LogReader::new(log.as_slice());
        let mut clock = FakeClock {
            t: Duration::ZERO,
            sleeps: vec![],
        };
        assert!(matches!(
            replay_with(&mut r, Speed::Scaled(0.0), &mut clock, &mut |_| Ok(())),
            Err(ReplayError::BadSpeed(_))
        ));
    }

    #[test]
    fn replay_into_memq_subscribers() {
        let mut lcm = crate::Lcm::new("memq://").unwrap();
        lcm.subscribe("A").unwrap();
        let mut p = lcm.publisher().unwrap();
        let log = sample_log();
        let n = replay(&mut LogReader::new(log.as_slice()), Speed::Max, &mut p).unwrap();
        assert_eq!(n, 3);
        let a = lcm.recv_timeout(Some(Duration::ZERO)).unwrap().unwrap();
        assert_eq!(a.data, b"one");
        let a2 = lcm.recv_timeout(Some(Duration::ZERO)).unwrap().unwrap();
        assert_eq!(a2.data, vec![7; 100]);
        assert_eq!(lcm.stats().unmatched, 1);
    }
}
