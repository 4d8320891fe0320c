//! Native LCM (Lightweight Communications and Marshalling) for the ground link, wire
//! compatible with the reference implementation (lcm-proj/lcm).
//!
//! - [`Lcm`]: an LCM instance over a provider URL (`udpm://ADDR:PORT?ttl=N&recv_buf_size=N`
//!   or `memq://`), with subscriptions by exact channel or by regular expression (the whole
//!   channel name must match, as in LCM), typed publish and subscribe, and receiving from a
//!   dedicated thread (blocking) or poll-driven ([`Lcm::fd`], [`Lcm::handle_timeout`] with a
//!   zero timeout). `Lcm` is `Send`; [`Publisher`] handles publish from other threads.
//! - [`wire`]: the LC02/LC03 datagram formats and bounded reassembly.
//! - [`eventlog`]: the event log format of lcm-logger / lcm-logplayer, and replay.
//! - [`schema`], [`codec`], [`types`]: `.lcm` schemas, lcm-gen's fingerprints, marshalling, and
//!   the ground link's types.
//!
//! Architecture invariant: no datagram from the network can panic this crate; malformed,
//! truncated, oversized or hostile datagrams are dropped and counted in [`Stats`].

pub mod codec;
pub mod eventlog;
mod memq;
pub mod schema;
pub mod types;
mod udpm;
pub mod url;
pub mod wire;

use std::os::fd::RawFd;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

pub use codec::{DecodeError, EncodeError, LcmType};
pub use url::{Url, UrlError};
pub use wire::{Limits, Stats};

/// Errors of this crate's API.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The provider URL is bad.
    #[error(transparent)]
    Url(#[from] UrlError),
    /// A socket operation failed.
    #[error("{0}: {1}")]
    Io(&'static str, #[source] std::io::Error),
    /// The channel or message cannot be sent.
    #[error(transparent)]
    Publish(#[from] wire::PublishError),
    /// A subscription pattern is not a valid regular expression.
    #[error("bad subscription pattern: {0}")]
    Pattern(#[from] regex::Error),
    /// A typed message could not be encoded.
    #[error(transparent)]
    Encode(#[from] EncodeError),
    /// No subscription has this id.
    #[error("no subscription {0:?}")]
    NoSuchSubscription(SubscriptionId),
}

/// Microseconds since the Unix epoch, now (0 if the clock is before 1970).
pub fn utime_now() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_micros()).unwrap_or(i64::MAX))
}

/// A received message, borrowed from the instance's buffers.
#[derive(Debug, Clone, Copy)]
pub struct MessageRef<'a> {
    /// Channel name.
    pub channel: &'a str,
    /// Payload bytes.
    pub data: &'a [u8],
    /// Receive time, microseconds since the Unix epoch.
    pub recv_utime: i64,
}

impl MessageRef<'_> {
    /// An owned copy.
    pub fn to_owned(&self) -> Message {
        Message {
            channel: self.channel.to_string(),
            data: self.data.to_vec(),
            recv_utime: self.recv_utime,
        }
    }
    /// Decodes the payload as an LCM type.
    pub fn decode<T: LcmType>(&self) -> Result<T, DecodeError> {
        T::decode(self.data)
    }
}

/// A received message, owned.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    /// Channel name.
    pub channel: String,
    /// Payload bytes.
    pub data: Vec<u8>,
    /// Receive time, microseconds since the Unix epoch.
    pub recv_utime: i64,
}

impl Message {
    /// Decodes the payload as an LCM type.
    pub fn decode<T: LcmType>(&self) -> Result<T, DecodeError> {
        T::decode(&self.data)
    }
}

/// Identifies a subscription of one [`Lcm`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SubscriptionId(u32);

type Handler = Box<dyn FnMut(&MessageRef<'_>) + Send>;

struct Subscription {
    id: SubscriptionId,
    pattern: String,
    re: regex::Regex,
    handler: Option<Handler>,
}

enum Sender {
    Udpm(udpm::UdpmSender),
    Memq(Arc<memq::Memq>),
}

enum Receiver {
    Udpm(Box<udpm::UdpmReceiver>),
    Memq(Arc<memq::Memq>),
}

/// Publishes on the same network as the [`Lcm`] it came from; `Send`, for other threads.
pub struct Publisher {
    inner: Sender,
    scratch: codec::Encoder,
}

impl std::fmt::Debug for Publisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Publisher")
    }
}

impl Publisher {
    /// Publishes `data` on `channel` (fragmented if large, for udpm).
    pub fn publish(&mut self, channel: &str, data: &[u8]) -> Result<(), Error> {
        match &mut self.inner {
            Sender::Udpm(s) => s.publish(channel, data),
            Sender::Memq(q) => {
                // Same channel rules as udpm, so memq tests catch what udpm would refuse.
                wire::check_channel(channel)?;
                q.publish(channel, data);
                Ok(())
            }
        }
    }

    /// Encodes `msg` (fingerprint first) and publishes it.
    pub fn publish_typed<T: LcmType>(&mut self, channel: &str, msg: &T) -> Result<(), Error> {
        let mut e = std::mem::take(&mut self.scratch);
        e.buf.clear();
        let r = msg.encode_into(&mut e).map_err(Error::from);
        let r = r.and_then(|()| self.publish(channel, &e.buf));
        self.scratch = e;
        r
    }
}

/// An LCM instance: a provider, its subscriptions, and its counters.
pub struct Lcm {
    url: Url,
    publisher: Publisher,
    receiver: Receiver,
    subs: Vec<Subscription>,
    next_id: u32,
    unmatched_memq: u64,
}

impl std::fmt::Debug for Lcm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lcm")
            .field("url", &self.url)
            .field("subscriptions", &self.subs.len())
            .finish()
    }
}

impl Lcm {
    /// Opens an instance on `url`; an empty string means `LCM_DEFAULT_URL` or LCM's default.
    pub fn new(url: &str) -> Result<Lcm, Error> {
        Lcm::with_limits(url, Limits::default())
    }

    /// Opens an instance with explicit reassembly limits (udpm).
    pub fn with_limits(url: &str, limits: Limits) -> Result<Lcm, Error> {
        let parsed = Url::parse(url)?;
        let (sender, receiver) = match &parsed {
            Url::Udpm(p) => {
                let (s, r) = udpm::open(p, limits)?;
                (Sender::Udpm(s), Receiver::Udpm(Box::new(r)))
            }
            Url::Memq { capacity } => {
                let q = memq::Memq::new(*capacity);
                (Sender::Memq(Arc::clone(&q)), Receiver::Memq(q))
            }
        };
        Ok(Lcm {
            url: parsed,
            publisher: Publisher {
                inner: sender,
                scratch: codec::Encoder::default(),
            },
            receiver,
            subs: Vec::new(),
            next_id: 0,
            unmatched_memq: 0,
        })
    }

    /// The parsed URL.
    pub fn url(&self) -> &Url {
        &self.url
    }

    /// A publisher for another thread, on the same network (for udpm it shares this
    /// instance's socket and sequence numbers; for memq, its queue).
    pub fn publisher(&self) -> Result<Publisher, Error> {
        let inner = match &self.publisher.inner {
            Sender::Udpm(s) => Sender::Udpm(s.try_clone().map_err(|e| Error::Io("udpm dup", e))?),
            Sender::Memq(q) => Sender::Memq(Arc::clone(q)),
        };
        Ok(Publisher {
            inner,
            scratch: codec::Encoder::default(),
        })
    }

    /// Publishes `data` on `channel`.
    pub fn publish(&mut self, channel: &str, data: &[u8]) -> Result<(), Error> {
        self.publisher.publish(channel, data)
    }

    /// Encodes `msg` and publishes it on `channel`.
    pub fn publish_typed<T: LcmType>(&mut self, channel: &str, msg: &T) -> Result<(), Error> {
        self.publisher.publish_typed(channel, msg)
    }

    fn add(&mut self, pattern: &str, handler: Option<Handler>) -> Result<SubscriptionId, Error> {
        let re = regex::Regex::new(&format!("^(?:{pattern})$"))?;
        let id = SubscriptionId(self.next_id);
        self.next_id = self.next_id.wrapping_add(1);
        self.subs.push(Subscription {
            id,
            pattern: pattern.to_string(),
            re,
            handler,
        });
        Ok(id)
    }

    /// Subscribes to channels whose whole name matches the regular expression `pattern`
    /// (a plain channel name matches only itself). Messages are then returned by
    /// [`Lcm::recv_timeout`].
    pub fn subscribe(&mut self, pattern: &str) -> Result<SubscriptionId, Error> {
        self.add(pattern, None)
    }

    /// Subscribes with a handler, called by [`Lcm::handle_timeout`] for each message on a
    /// matching channel.
    pub fn subscribe_fn(
        &mut self,
        pattern: &str,
        handler: impl FnMut(&MessageRef<'_>) + Send + 'static,
    ) -> Result<SubscriptionId, Error> {
        self.add(pattern, Some(Box::new(handler)))
    }

    /// Subscribes with a typed handler: each message is decoded as `T` (a decoding error,
    /// e.g. a wrong fingerprint, is passed to the handler as a value).
    pub fn subscribe_typed<T: LcmType + 'static>(
        &mut self,
        pattern: &str,
        mut handler: impl FnMut(&str, Result<T, DecodeError>) + Send + 'static,
    ) -> Result<SubscriptionId, Error> {
        self.subscribe_fn(pattern, move |m| handler(m.channel, T::decode(m.data)))
    }

    /// Removes a subscription.
    pub fn unsubscribe(&mut self, id: SubscriptionId) -> Result<(), Error> {
        let i = self
            .subs
            .iter()
            .position(|s| s.id == id)
            .ok_or(Error::NoSuchSubscription(id))?;
        self.subs.remove(i);
        Ok(())
    }

    /// The pattern of a subscription.
    pub fn pattern(&self, id: SubscriptionId) -> Option<&str> {
        self.subs
            .iter()
            .find(|s| s.id == id)
            .map(|s| s.pattern.as_str())
    }

    /// True if the subscription `id` matches `channel`.
    pub fn matches(&self, id: SubscriptionId, channel: &str) -> bool {
        self.subs
            .iter()
            .any(|s| s.id == id && s.re.is_match(channel))
    }

    /// A file descriptor that becomes readable when udpm datagrams arrive, for poll-driven
    /// use (`None` for memq). After it polls readable, call [`Lcm::handle_timeout`] or
    /// [`Lcm::recv_timeout`] with a zero timeout.
    pub fn fd(&self) -> Option<RawFd> {
        match &self.receiver {
            Receiver::Udpm(r) => Some(r.fd()),
            Receiver::Memq(_) => None,
        }
    }

    /// The kernel receive buffer size actually granted (udpm), bytes.
    pub fn kernel_recv_buffer(&self) -> Option<usize> {
        match &self.receiver {
            Receiver::Udpm(r) => Some(r.kernel_recv_buffer()),
            Receiver::Memq(_) => None,
        }
    }

    /// Receive counters (drops by reason, messages, unmatched).
    pub fn stats(&self) -> Stats {
        match &self.receiver {
            Receiver::Udpm(r) => r.reasm.stats.clone(),
            Receiver::Memq(q) => Stats {
                unmatched: self.unmatched_memq,
                dropped_queue_full: q.dropped_full(),
                ..Stats::default()
            },
        }
    }

    /// Partial messages and bytes held by udpm reassembly now (0 for memq); never more
    /// than the [`Limits`] the instance was opened with.
    pub fn reassembly_usage(&self) -> (usize, usize) {
        match &self.receiver {
            Receiver::Udpm(r) => (r.reasm.buffers(), r.reasm.buffered_bytes()),
            Receiver::Memq(_) => (0, 0),
        }
    }

    /// Messages waiting in the memq queue (0 for udpm).
    pub fn queued(&self) -> usize {
        match &self.receiver {
            Receiver::Memq(q) => q.len(),
            Receiver::Udpm(_) => 0,
        }
    }

    /// Core receive: waits up to `timeout` (`None`: forever; zero: only what is already
    /// there) for a message on a channel that `want` accepts, and hands it to `f`.
    fn next(
        &mut self,
        timeout: Option<Duration>,
        f: &mut dyn FnMut(&MessageRef<'_>, &mut [Subscription]),
    ) -> Result<bool, Error> {
        let deadline = timeout.map(|t| Instant::now() + t);
        let subs = &mut self.subs;
        match &mut self.receiver {
            Receiver::Udpm(r) => r.recv(deadline, &mut |channel, data| {
                if !subs.iter().any(|s| s.re.is_match(channel)) {
                    return false;
                }
                let m = MessageRef {
                    channel,
                    data,
                    recv_utime: utime_now(),
                };
                f(&m, subs);
                true
            }),
            Receiver::Memq(q) => {
                // Past the deadline, at most a queue's worth more unmatched messages are
                // skipped, so a publisher flooding other channels cannot hold this here.
                let mut overdue = 0usize;
                while let Some(m) = q.pop(deadline) {
                    if subs.iter().any(|s| s.re.is_match(&m.channel)) {
                        let r = MessageRef {
                            channel: &m.channel,
                            data: &m.data,
                            recv_utime: m.utime,
                        };
                        f(&r, subs);
                        return Ok(true);
                    }
                    self.unmatched_memq += 1;
                    if deadline.is_some_and(|d| Instant::now() >= d) {
                        overdue += 1;
                        if overdue >= q.capacity() {
                            break;
                        }
                    }
                }
                Ok(false)
            }
        }
    }

    /// Waits up to `timeout` for one message on a subscribed channel and calls the handler
    /// of every subscription it matches. Returns whether a message was handled.
    /// `Some(Duration::ZERO)` never blocks; `None` waits forever.
    pub fn handle_timeout(&mut self, timeout: Option<Duration>) -> Result<bool, Error> {
        self.next(timeout, &mut |m, subs| {
            for s in subs.iter_mut() {
                if let Some(h) = s.handler.as_mut() {
                    if s.re.is_match(m.channel) {
                        h(m);
                    }
                }
            }
        })
    }

    /// Waits up to `timeout` for one message on a subscribed channel and returns it (owned).
    /// Handlers are not called.
    pub fn recv_timeout(&mut self, timeout: Option<Duration>) -> Result<Option<Message>, Error> {
        let mut out = None;
        self.next(timeout, &mut |m, _| out = Some(m.to_owned()))?;
        Ok(out)
    }

    /// Waits up to `timeout` for one message and passes it to `f`, borrowed (no copy).
    pub fn recv_with(
        &mut self,
        timeout: Option<Duration>,
        mut f: impl FnMut(&MessageRef<'_>),
    ) -> Result<bool, Error> {
        self.next(timeout, &mut |m, _| f(m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::{PacketT, TelemetryT, sample_telemetry};
    use std::sync::Mutex;

    const T0: Option<Duration> = Some(Duration::ZERO);

    #[test]
    fn lcm_is_send() {
        fn is_send<T: Send>() {}
        is_send::<Lcm>();
        is_send::<Publisher>();
    }

    #[test]
    fn memq_delivers_to_self_by_exact_and_regex_subscription() {
        let mut lcm = Lcm::new("memq://").unwrap();
        let exact = lcm.subscribe("TEL").unwrap();
        let re = lcm.subscribe("TEL.*").unwrap();
        lcm.publish("TEL", b"a").unwrap();
        lcm.publish("TELEMETRY", b"b").unwrap();
        lcm.publish("XTEL", b"c").unwrap(); // matches neither: whole-name match
        lcm.publish("TE", b"d").unwrap();
        let a = lcm.recv_timeout(T0).unwrap().unwrap();
        assert_eq!(
            (a.channel.as_str(), a.data.as_slice()),
            ("TEL", b"a".as_slice())
        );
        assert!(lcm.matches(exact, "TEL") && lcm.matches(re, "TEL"));
        let b = lcm.recv_timeout(T0).unwrap().unwrap();
        assert_eq!(b.channel, "TELEMETRY");
        assert!(!lcm.matches(exact, "TELEMETRY") && lcm.matches(re, "TELEMETRY"));
        assert!(lcm.recv_timeout(T0).unwrap().is_none());
        assert_eq!(lcm.stats().unmatched, 2);
        assert_eq!(lcm.pattern(re), Some("TEL.*"));
    }

    #[test]
    fn handlers_called_once_per_matching_subscription() {
        let mut lcm = Lcm::new("memq://").unwrap();
        let log = Arc::new(Mutex::new(Vec::new()));
        for (tag, pat) in [("exact", "A.B"), ("re", "A\\..*"), ("other", "C")] {
            let log = Arc::clone(&log);
            lcm.subscribe_fn(pat, move |m| {
                log.lock().unwrap().push((tag, m.channel.to_string()))
            })
            .unwrap();
        }
        lcm.publish("A.B", b"").unwrap();
        lcm.publish("AxB", b"").unwrap(); // "." in "A.B" is a regex dot, as in LCM
        assert!(lcm.handle_timeout(T0).unwrap());
        assert!(lcm.handle_timeout(T0).unwrap());
        assert!(!lcm.handle_timeout(T0).unwrap());
        let got = log.lock().unwrap().clone();
        assert_eq!(
            got,
            vec![
                ("exact", "A.B".to_string()),
                ("re", "A.B".to_string()),
                ("exact", "AxB".to_string())
            ]
        );
    }

    #[test]
    fn typed_publish_subscribe_and_wrong_type_is_an_error_value() {
        let mut lcm = Lcm::new("memq://").unwrap();
        let got = Arc::new(Mutex::new(Vec::new()));
        let g = Arc::clone(&got);
        lcm.subscribe_typed::<TelemetryT>("TEL", move |_, r| g.lock().unwrap().push(r))
            .unwrap();
        let t = sample_telemetry(5);
        lcm.publish_typed("TEL", &t).unwrap();
        lcm.publish_typed("TEL", &PacketT::default()).unwrap();
        while lcm.handle_timeout(T0).unwrap() {}
        let got = got.lock().unwrap();
        assert_eq!(got.len(), 2);
        assert_eq!(got[0].as_ref().unwrap(), &t);
        assert!(matches!(got[1], Err(DecodeError::Fingerprint { .. })));
    }

    #[test]
    fn memq_queue_is_bounded_and_overflow_counted() {
        let mut lcm = Lcm::new("memq://?capacity=3").unwrap();
        lcm.subscribe(".*").unwrap();
        for i in 0..5u8 {
            lcm.publish("X", &[i]).unwrap();
        }
        assert_eq!(lcm.queued(), 3);
        assert_eq!(lcm.stats().dropped_queue_full, 2);
        let mut seen = Vec::new();
        while let Some(m) = lcm.recv_timeout(T0).unwrap() {
            seen.push(m.data[0]);
        }
        assert_eq!(seen, vec![0, 1, 2]);
    }

    #[test]
    fn publisher_from_another_thread_wakes_a_blocking_receiver() {
        let mut lcm = Lcm::new("memq://").unwrap();
        lcm.subscribe("P").unwrap();
        let mut p = lcm.publisher().unwrap();
        let t = std::thread::spawn(move || {
            for i in 0..10u8 {
                p.publish("P", &[i]).unwrap();
            }
        });
        let mut seen = Vec::new();
        while seen.len() < 10 {
            let m = lcm
                .recv_timeout(Some(Duration::from_secs(10)))
                .unwrap()
                .unwrap();
            seen.push(m.data[0]);
        }
        t.join().unwrap();
        assert_eq!(seen, (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn errors_are_values() {
        assert!(matches!(Lcm::new("bogus://"), Err(Error::Url(_))));
        let mut lcm = Lcm::new("memq://").unwrap();
        assert!(matches!(lcm.subscribe("("), Err(Error::Pattern(_))));
        assert!(matches!(lcm.publish("", b""), Err(Error::Publish(_))));
        assert!(matches!(
            lcm.publish(&"c".repeat(64), b""),
            Err(Error::Publish(_))
        ));
        let id = lcm.subscribe("x").unwrap();
        lcm.unsubscribe(id).unwrap();
        assert!(matches!(
            lcm.unsubscribe(id),
            Err(Error::NoSuchSubscription(_))
        ));
        assert!(lcm.fd().is_none());
    }
}
