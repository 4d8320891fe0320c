//! A ground session on the link: what the tool sends (commands validated against its
//! [`Dictionary`], data products, heartbeats, each sealed in an authenticated frame) and
//! what comes down (frames authenticated, packets decoded: responses matched to the
//! commands sent, events, the latest value of each channel), the one-way delay measured
//! from the downlink's time tags against the local clock, the flight clock's offset
//! (on-board time from Unix time), the dictionary hash the flight software downlinks
//! compared with the tool's, and every frame both ways recorded in an LCM event log when
//! asked.
//!
//! The session does no I/O of its own: it works over a [`Wire`], which is an LCM bus in
//! real time ([`LcmWire`]) or, in the demo and the tests, the flight software on the
//! simulator behind delay lines, in simulated time (`crate::demo::SimWire`). The
//! operations of the tool (`cmd`, `seq`, `teleop`) are written once over a `Wire`.

use crate::dict::{CmdError, Dictionary, HASH_CHANNEL};
use crate::keyfile::{TxSeq, unix_us};
use crate::transport::{DOWNLINK, LcmEnd, UPLINK};
use kernel::packet::{Body, DataPacket, Packet};
use kernel::{CmdStatus, Value};
use link::{LinkKey, Reject};
use std::collections::{HashMap, VecDeque};
use std::io::BufWriter;
use std::path::Path;
use std::time::Duration;

/// The heartbeat period: an empty frame goes up when nothing else went for this long.
pub const HEARTBEAT_US: u64 = 1_000_000;

/// How many messages from beside the link ([`Wire::side`]) a session keeps untaken.
pub const SIDE_CAPACITY: usize = 4096;

/// What [`Session::pump`] calls at its end ([`Session::on_pump`]).
pub type PumpHook = Box<dyn FnMut(&mut Session, &mut dyn Wire)>;

/// How many happenings the journal keeps untaken ([`Session::take_journal`]).
pub const JOURNAL_CAPACITY: usize = 65_536;

/// Something that happened on the session, in order, for a model of the link beside it
/// (the monitor's [`GroundState`](crate::state::GroundState)): kept when the journal is
/// on ([`Session::set_journal`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Happening {
    /// A downlink frame the session authenticated, its packet if it carried one.
    Accepted {
        /// The frame as received.
        bytes: Vec<u8>,
        /// Its decoded packet.
        packet: Option<Box<Packet>>,
        /// Ground time (Unix µs).
        now_us: u64,
    },
    /// A downlink frame refused.
    Rejected {
        /// Why.
        reason: Reject,
        /// Ground time (Unix µs).
        now_us: u64,
    },
    /// A frame went up: a command (sequence number, opcode, arguments), or not (data,
    /// heartbeat).
    Sent {
        /// The command it carried.
        command: Option<(u32, u32, Vec<String>)>,
        /// Ground time (Unix µs).
        now_us: u64,
    },
    /// A data product went up (a motion segment, a sequence step); its frame is also a
    /// [`Happening::Sent`].
    Data {
        /// The data product.
        packet: Box<DataPacket>,
        /// Ground time (Unix µs).
        now_us: u64,
    },
    /// A message beside the link (the test bed's truth).
    Side {
        /// Its LCM channel.
        channel: String,
        /// Its bytes.
        bytes: Vec<u8>,
        /// Ground time (Unix µs).
        now_us: u64,
    },
    /// A warning the ground raised (`ground.DICTIONARY_MISMATCH`).
    Warning {
        /// The event's name.
        name: String,
        /// Its text.
        text: String,
        /// On-board time (s).
        time_s: f64,
    },
}

/// How many recent delay samples the estimate keeps.
const DELAY_SAMPLES: usize = 64;

/// How a session moves frames: one end of the link and its clock.
pub trait Wire {
    /// Sends one uplink frame.
    fn send(&mut self, frame: &[u8]);
    /// Waits up to `wait` (on the wire's clock) for downlink frames, passing each to `f`.
    fn recv(&mut self, wait: Duration, f: &mut dyn FnMut(&[u8]));
    /// The wire's clock: Unix time in microseconds (the ground's clock).
    fn now_us(&mut self) -> u64;
    /// Messages that came beside the link since the last call (the test bed's truth:
    /// channel and bytes, never through the flight software); none by default.
    fn side(&mut self, _f: &mut dyn FnMut(&str, &[u8])) {}
}

impl<T: Wire + ?Sized> Wire for &mut T {
    fn send(&mut self, frame: &[u8]) {
        (**self).send(frame);
    }
    fn recv(&mut self, wait: Duration, f: &mut dyn FnMut(&[u8])) {
        (**self).recv(wait, f);
    }
    fn now_us(&mut self) -> u64 {
        (**self).now_us()
    }
    fn side(&mut self, f: &mut dyn FnMut(&str, &[u8])) {
        (**self).side(f);
    }
}

/// A [`Wire`] on an LCM bus, in real time.
#[derive(Debug)]
pub struct LcmWire {
    /// The LCM end.
    pub end: LcmEnd,
}

impl LcmWire {
    /// A wire on bus `url` with the given channels (defaults: [`UPLINK`], [`DOWNLINK`]).
    pub fn new(url: &str, uplink: Option<&str>, downlink: Option<&str>) -> Result<Self, String> {
        Ok(Self {
            end: LcmEnd::new(url, downlink.unwrap_or(DOWNLINK), uplink.unwrap_or(UPLINK))?,
        })
    }
}

impl Wire for LcmWire {
    fn send(&mut self, frame: &[u8]) {
        self.end.send(frame);
    }
    fn recv(&mut self, wait: Duration, f: &mut dyn FnMut(&[u8])) {
        self.end.recv(wait, 256, f);
    }
    fn now_us(&mut self) -> u64 {
        unix_us()
    }
}

/// Where the uplink frames' sequence numbers come from.
#[derive(Debug)]
pub enum SeqSource {
    /// Persisted beside the key file (`KEY.ground-tx`): successive processes go forward.
    Persisted(TxSeq),
    /// Counting up from a number (in process).
    Counter(u64),
}

impl SeqSource {
    fn next(&mut self) -> Result<u64, String> {
        match self {
            Self::Persisted(t) => t.take(),
            Self::Counter(n) => {
                *n += 1;
                Ok(*n)
            }
        }
    }
}

/// A command the session sent, through its stages.
#[derive(Clone, Debug, PartialEq)]
pub struct SentCommand {
    /// Its name.
    pub name: String,
    /// Its arguments as given.
    pub args: Vec<String>,
    /// Its global opcode.
    pub opcode: u32,
    /// Its sequence number (the response carries it).
    pub seq: u32,
    /// When it was sent (Unix µs, ground clock).
    pub sent_us: u64,
    /// When it is expected on board (Unix µs): sent plus the one-way delay known then.
    pub expected_on_board_us: u64,
    /// Its response and when it came (Unix µs).
    pub response: Option<(CmdStatus, u64)>,
}

impl SentCommand {
    /// The round trip (s), once the response came.
    pub fn round_trip_s(&self) -> Option<f64> {
        self.response
            .map(|(_, t)| t.saturating_sub(self.sent_us) as f64 * 1e-6)
    }
}

/// An event that came down (or one the ground raised itself, `ground.*`).
#[derive(Clone, Debug, PartialEq)]
pub struct EventRec {
    /// Global id (0 for the ground's own).
    pub id: u32,
    /// Dictionary name (`seq.FAILED`).
    pub name: String,
    /// Severity name.
    pub severity: String,
    /// On-board time (s).
    pub time_s: f64,
    /// The text, from the dictionary's format.
    pub text: String,
    /// The arguments.
    pub args: Vec<Value>,
}

/// The link as the ground measured it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkStats {
    /// Frames sent up.
    pub frames_up: u64,
    /// Frames accepted from the downlink.
    pub frames_down: u64,
    /// Telemetry packets accepted.
    pub telemetry_packets: u64,
    /// Events received.
    pub events: u64,
    /// Downlink frames refused, by [`Reject::index`].
    pub rejected: [u64; 6],
    /// When the last frame was accepted (Unix µs).
    pub last_frame_us: Option<u64>,
}

impl LinkStats {
    /// Frames refused, all reasons.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }
}

/// A ground session (see the module's documentation).
pub struct Session {
    /// The dictionary in use.
    pub dict: Dictionary,
    key: LinkKey,
    seqs: SeqSource,
    rx: crate::client::DownlinkReceiver,
    /// Every command sent, oldest first.
    pub history: Vec<SentCommand>,
    /// Every event received (and raised by the ground), oldest first.
    pub events: Vec<EventRec>,
    /// Every response received: (ground time µs, seq, opcode, status), oldest first
    /// (the on-board sequencer's included).
    pub responses: Vec<(u64, u32, u32, CmdStatus)>,
    /// The latest value of each channel by id: (on-board time s, scalars).
    pub latest: HashMap<u32, (f64, Vec<f64>)>,
    /// The link's counters.
    pub stats: LinkStats,
    /// The dictionary hash the flight software downlinked, if it did.
    pub flight_hash: Option<u32>,
    /// Warnings not yet shown (taken by [`Session::take_warnings`]).
    warnings: Vec<String>,
    /// One-way delay configured (µs); `None`: measured.
    pub configured_delay_us: Option<u64>,
    delays: VecDeque<u64>,
    offset_us: Option<u64>,
    last_sent_us: u64,
    frame: link::FrameBuf,
    recorder: Option<lcm::eventlog::LogWriter<BufWriter<std::fs::File>>>,
    /// Print warnings to stderr as they come (the CLI); off: kept for the caller.
    pub print_warnings: bool,
    side: VecDeque<(String, u64, Vec<u8>)>,
    /// Called at the end of every [`Session::pump`] with the session and its wire (a
    /// live monitor beside the operations that pump: the demo's terminal UI).
    pub on_pump: Option<PumpHook>,
    journal: Option<VecDeque<Happening>>,
    /// Happenings dropped from a full journal.
    pub journal_dropped: u64,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("dictionary", &self.dict.source)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// Why a command did not go.
#[derive(Clone, Debug, PartialEq)]
pub enum SendError {
    /// Refused by the dictionary before anything was sent.
    Invalid(CmdError),
    /// The frame could not be made (sequence numbers, size).
    Link(String),
}

impl std::fmt::Display for SendError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Invalid(e) => e.fmt(f),
            Self::Link(e) => f.write_str(e),
        }
    }
}

impl Session {
    /// A session with key `key`, dictionary `dict`, frame numbers from `seqs`.
    pub fn new(key: LinkKey, dict: Dictionary, seqs: SeqSource) -> Self {
        Self {
            dict,
            rx: crate::client::DownlinkReceiver::new(key.clone(), 60.0),
            key,
            seqs,
            history: Vec::new(),
            events: Vec::new(),
            responses: Vec::new(),
            latest: HashMap::new(),
            stats: LinkStats::default(),
            flight_hash: None,
            warnings: Vec::new(),
            configured_delay_us: None,
            delays: VecDeque::new(),
            offset_us: None,
            last_sent_us: 0,
            frame: link::FrameBuf::new(),
            recorder: None,
            print_warnings: false,
            side: VecDeque::new(),
            on_pump: None,
            journal: None,
            journal_dropped: 0,
        }
    }

    /// Keeps a journal of what happens from now on (`true`) or not.
    pub fn set_journal(&mut self, on: bool) {
        self.journal = on.then(VecDeque::new);
    }

    /// What happened since the last call, oldest first (empty when the journal is off).
    pub fn take_journal(&mut self) -> Vec<Happening> {
        self.journal
            .as_mut()
            .map_or_else(Vec::new, |j| j.drain(..).collect())
    }

    fn note(&mut self, h: Happening) {
        if let Some(j) = &mut self.journal {
            if j.len() >= JOURNAL_CAPACITY {
                j.pop_front();
                self.journal_dropped += 1;
            }
            j.push_back(h);
        }
    }

    /// The link key.
    pub fn key(&self) -> &LinkKey {
        &self.key
    }

    /// Records every frame sent and received from now on in the LCM event log `path`
    /// (channels [`UPLINK`] and [`DOWNLINK`], times on the ground clock).
    pub fn record(&mut self, path: &Path) -> Result<(), String> {
        let f = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
        self.recorder = Some(lcm::eventlog::LogWriter::new(BufWriter::new(f)));
        Ok(())
    }

    /// Flushes the log being recorded.
    pub fn flush_log(&mut self) -> Result<(), String> {
        if let Some(r) = &mut self.recorder {
            r.flush().map_err(|e| e.to_string())?;
        }
        Ok(())
    }

    fn log(&mut self, channel: &str, now_us: u64, bytes: &[u8]) {
        if let Some(r) = &mut self.recorder {
            let _ = r.write_event(now_us as i64, channel, bytes);
        }
    }

    /// Warnings raised since the last call (dictionary mismatch, ...).
    pub fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }

    fn warn(&mut self, name: &str, text: String, time_s: f64) {
        if self.print_warnings {
            eprintln!("ground: warning: {text}");
        }
        self.events.push(EventRec {
            id: 0,
            name: format!("ground.{name}"),
            severity: "WARNING_HI".into(),
            time_s,
            text: text.clone(),
            args: Vec::new(),
        });
        self.note(Happening::Warning {
            name: format!("ground.{name}"),
            text: text.clone(),
            time_s,
        });
        self.warnings.push(text);
    }

    /// The one-way delay (µs): configured, else the smallest of the recent measurements
    /// (local clock minus the downlink frames' time tags), else `None`.
    pub fn one_way_delay_us(&self) -> Option<u64> {
        self.configured_delay_us
            .or_else(|| self.delays.iter().copied().min())
    }

    /// The one-way delay (s), 0 while unknown.
    pub fn one_way_delay_s(&self) -> f64 {
        self.one_way_delay_us().unwrap_or(0) as f64 * 1e-6
    }

    /// The Unix time (µs) of on-board time zero, once a frame came down.
    pub fn flight_epoch_us(&self) -> Option<u64> {
        self.offset_us
    }

    /// On-board time (µs) at ground time `now_us` (the clocks agree on Unix time).
    pub fn on_board_us(&self, now_us: u64) -> Option<u64> {
        self.offset_us.map(|o| now_us.saturating_sub(o))
    }

    /// The ground time (Unix µs) of on-board time `t_us`.
    pub fn ground_us(&self, t_us: u64) -> Option<u64> {
        self.offset_us.map(|o| o.saturating_add(t_us))
    }

    fn seal_as(&mut self, n: u64, now_us: u64, body: Option<Body>) -> Result<Vec<u8>, String> {
        let command = match &body {
            Some(Body::Command(c)) => Some((c.seq, c.opcode)),
            _ => None,
        };
        let frame = match body {
            Some(b) => crate::client::seal_packet(&self.key, n, now_us, b)?.to_vec(),
            None => {
                link::frame::seal(
                    &self.key,
                    link::Direction::Up,
                    n,
                    now_us,
                    &[],
                    &mut self.frame,
                )
                .ok_or("heartbeat frame")?;
                self.frame.to_vec()
            }
        };
        self.last_sent_us = now_us;
        self.stats.frames_up += 1;
        self.log(UPLINK, now_us, &frame);
        if command.is_none() {
            self.note(Happening::Sent {
                command: None,
                now_us,
            });
        }
        Ok(frame)
    }

    /// Validates, encodes and sends command `name` with `args`; its entry in the history.
    pub fn send_command(
        &mut self,
        wire: &mut dyn Wire,
        name: &str,
        args: &[String],
    ) -> Result<SentCommand, SendError> {
        // Validate before taking a sequence number: nothing is sent for a bad command.
        self.dict
            .encode(name, args, 0)
            .map_err(SendError::Invalid)?;
        // The number first (persisting it takes time), then the clock.
        let fseq = self.seqs.next().map_err(SendError::Link)?;
        let now = wire.now_us();
        // The command's number: the frame's, below the on-board sequencer's range.
        let n = (fseq & 0x7FFF_FFFF) as u32;
        let c = self
            .dict
            .encode(name, args, n)
            .map_err(SendError::Invalid)?;
        let opcode = c.opcode;
        let f = self
            .seal_as(fseq, now, Some(Body::Command(c)))
            .map_err(SendError::Link)?;
        wire.send(&f);
        self.note(Happening::Sent {
            command: Some((n, opcode, args.to_vec())),
            now_us: now,
        });
        let s = SentCommand {
            name: name.to_string(),
            args: args.to_vec(),
            opcode,
            seq: n,
            sent_us: now,
            expected_on_board_us: now + self.one_way_delay_us().unwrap_or(0),
            response: None,
        };
        self.history.push(s.clone());
        Ok(s)
    }

    /// Sends a data product (a motion segment, a sequence step).
    pub fn send_data(&mut self, wire: &mut dyn Wire, d: DataPacket) -> Result<(), String> {
        let n = self.seqs.next()?;
        let now = wire.now_us();
        let copy = self.journal.is_some().then(|| Box::new(d.clone()));
        let f = self.seal_as(n, now, Some(Body::Data(d)))?;
        wire.send(&f);
        if let Some(packet) = copy {
            self.note(Happening::Data {
                packet,
                now_us: now,
            });
        }
        Ok(())
    }

    /// Sends a heartbeat when nothing went up for [`HEARTBEAT_US`].
    pub fn heartbeat(&mut self, wire: &mut dyn Wire) {
        let now = wire.now_us();
        if now.saturating_sub(self.last_sent_us) >= HEARTBEAT_US {
            let Ok(n) = self.seqs.next() else { return };
            let now = wire.now_us();
            if let Ok(f) = self.seal_as(n, now, None) {
                wire.send(&f);
            }
        }
    }

    /// Waits up to `wait` for the downlink (sending heartbeats), handling what comes;
    /// returns the packets received.
    pub fn pump(&mut self, wire: &mut dyn Wire, wait: Duration) -> Vec<Packet> {
        self.heartbeat(wire);
        let mut frames = Vec::new();
        wire.recv(wait, &mut |b| frames.push(b.to_vec()));
        let now = wire.now_us();
        let mut side = Vec::new();
        wire.side(&mut |ch, b| side.push((ch.to_string(), b.to_vec())));
        for (ch, b) in side {
            self.log(&ch, now, &b);
            self.note(Happening::Side {
                channel: ch.clone(),
                bytes: b.clone(),
                now_us: now,
            });
            if self.side.len() >= SIDE_CAPACITY {
                self.side.pop_front();
            }
            self.side.push_back((ch, now, b));
        }
        let packets = frames.iter().filter_map(|f| self.receive(f, now)).collect();
        if let Some(mut hook) = self.on_pump.take() {
            hook(self, wire);
            if self.on_pump.is_none() {
                self.on_pump = Some(hook);
            }
        }
        packets
    }

    /// The messages that came beside the link (channel, ground time µs, bytes), oldest
    /// first, since the last call (at most [`SIDE_CAPACITY`] kept); each is in the log
    /// too.
    pub fn take_side(&mut self) -> Vec<(String, u64, Vec<u8>)> {
        self.side.drain(..).collect()
    }

    /// Handles one downlink frame received at ground time `now_us`: its packet, if it was
    /// accepted and carried one.
    pub fn receive(&mut self, bytes: &[u8], now_us: u64) -> Option<Packet> {
        self.log(DOWNLINK, now_us, bytes);
        let p = match self.rx.open(bytes, now_us) {
            Ok(p) => p,
            Err(e) => {
                if let Some(n) = self.stats.rejected.get_mut(Reject::index(e)) {
                    *n += 1;
                }
                self.note(Happening::Rejected { reason: e, now_us });
                return None;
            }
        };
        self.stats.frames_down += 1;
        self.stats.last_frame_us = Some(now_us);
        // The frame's time tag (bytes 12..20, big-endian; see LINK.md).
        let tag = bytes
            .get(12..20)
            .and_then(|b| <[u8; 8]>::try_from(b).ok())
            .map(u64::from_be_bytes);
        if let Some(tag) = tag {
            if self.delays.len() == DELAY_SAMPLES {
                self.delays.pop_front();
            }
            self.delays.push_back(now_us.saturating_sub(tag));
        }
        if self.journal.is_some() {
            self.note(Happening::Accepted {
                bytes: bytes.to_vec(),
                packet: p.clone().map(Box::new),
                now_us,
            });
        }
        let p = p?;
        if let Some(tag) = tag {
            // Packets are made no later than they are sealed: the smallest difference is
            // the flight clock's epoch.
            let o = tag.saturating_sub(p.header.time.as_micros());
            self.offset_us = Some(self.offset_us.map_or(o, |x| x.min(o)));
        }
        self.handle(&p, now_us);
        Some(p)
    }

    fn handle(&mut self, p: &Packet, now_us: u64) {
        match &p.body {
            Body::Response(r) => {
                self.responses.push((now_us, r.seq, r.opcode, r.status));
                if let Some(c) = self
                    .history
                    .iter_mut()
                    .rev()
                    .find(|c| c.seq == r.seq && c.opcode == r.opcode && c.response.is_none())
                {
                    c.response = Some((r.status, now_us));
                }
            }
            Body::Event(e) => {
                self.stats.events += 1;
                let args: Vec<Value> = e.args.iter().copied().collect();
                let (name, text) = self.dict.event_text(e.id, &args);
                self.events.push(EventRec {
                    id: e.id,
                    name,
                    severity: e.severity.name().to_string(),
                    time_s: e.time.as_secs_f64(),
                    text,
                    args,
                });
            }
            Body::Telemetry(t) => {
                self.stats.telemetry_packets += 1;
                for en in &t.entries {
                    let v: Vec<f64> = (0..)
                        .map_while(|k| en.value.get(k))
                        .map(|v| v.as_f64())
                        .collect();
                    let time_s = en.time.as_secs_f64();
                    if self.dict.channel_id(HASH_CHANNEL) == Some(en.id) {
                        let h = v.first().map_or(0, |x| *x as u32);
                        let first = self.flight_hash.is_none_or(|old| old != h);
                        self.flight_hash = Some(h);
                        if first && h != self.dict.hash {
                            self.warn(
                                "DICTIONARY_MISMATCH",
                                format!(
                                    "the flight software's dictionary (hash {h:08x}) differs from the one in use ({}, hash {:08x}): names and arguments may not match",
                                    self.dict.source, self.dict.hash
                                ),
                                time_s,
                            );
                        }
                    }
                    self.latest.insert(en.id, (time_s, v));
                }
            }
            Body::Command(_) | Body::Data(_) => {}
        }
    }

    /// The latest value of channel `name` (on-board time s, scalars).
    pub fn value(&self, name: &str) -> Option<&(f64, Vec<f64>)> {
        self.dict.channel_id(name).and_then(|i| self.latest.get(&i))
    }

    /// The median round trip of the commands answered so far (s).
    pub fn round_trip_median_s(&self) -> Option<f64> {
        let mut r: Vec<f64> = self
            .history
            .iter()
            .filter_map(SentCommand::round_trip_s)
            .collect();
        r.sort_by(f64::total_cmp);
        r.get(r.len() / 2).copied()
    }

    /// Events named `name` received so far.
    pub fn events_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a EventRec> + 'a {
        self.events.iter().filter(move |e| e.name == name)
    }

    /// Waits until the flight's clock is known (a frame came down), at most `timeout_s`
    /// (on the wire's clock).
    pub fn await_link(&mut self, wire: &mut dyn Wire, timeout_s: f64) -> bool {
        let t0 = wire.now_us();
        while self.offset_us.is_none() {
            if wire.now_us().saturating_sub(t0) as f64 * 1e-6 > timeout_s {
                return false;
            }
            self.pump(wire, Duration::from_millis(20));
        }
        true
    }

    /// Waits until the flight software's dictionary hash came down (it goes once a
    /// second), at most `timeout_s`: whether it matches the dictionary in use (`None`:
    /// it did not come).
    pub fn await_hash(&mut self, wire: &mut dyn Wire, timeout_s: f64) -> Option<bool> {
        let t0 = wire.now_us();
        while self.flight_hash.is_none() {
            if wire.now_us().saturating_sub(t0) as f64 * 1e-6 > timeout_s {
                return None;
            }
            self.pump(wire, Duration::from_millis(20));
        }
        self.dictionary_matches()
    }

    /// Whether the flight's downlinked dictionary hash matches the one in use (`None`:
    /// not received yet).
    pub fn dictionary_matches(&self) -> Option<bool> {
        self.flight_hash.map(|h| h == self.dict.hash)
    }

    /// A refusal when the flight's dictionary is known to differ from the one in use.
    pub fn check_dictionary(&self) -> Result<(), String> {
        match (self.flight_hash, self.dictionary_matches()) {
            (Some(h), Some(false)) => Err(format!(
                "the flight software's dictionary (hash {h:08x}) does not match {} (hash {:08x}): refusing to command with it (use the flight's dictionary: `flight dictionary > FILE`, `--dictionary FILE`; or --force)",
                self.dict.source, self.dict.hash
            )),
            _ => Ok(()),
        }
    }

    /// Waits for the response to `sent` (at most `timeout_s` on the wire's clock).
    pub fn await_response(
        &mut self,
        wire: &mut dyn Wire,
        sent: &SentCommand,
        timeout_s: f64,
    ) -> Option<SentCommand> {
        loop {
            if let Some(c) = self
                .history
                .iter()
                .rev()
                .find(|c| c.seq == sent.seq && c.opcode == sent.opcode && c.response.is_some())
            {
                return Some(c.clone());
            }
            if wire.now_us().saturating_sub(sent.sent_us) as f64 * 1e-6 > timeout_s {
                return None;
            }
            self.pump(wire, Duration::from_millis(10));
        }
    }
}

/// The exit code of a command's outcome: 0 OK; 3 INVALID_OPCODE; 4 VALIDATION_ERROR;
/// 5 FORMAT_ERROR; 6 EXECUTION_ERROR; 7 BUSY; 8 no response in time; 2 refused before
/// sending (usage, dictionary).
pub fn exit_code(status: Option<CmdStatus>) -> i32 {
    match status {
        Some(CmdStatus::Ok) => 0,
        Some(CmdStatus::InvalidOpcode) => 3,
        Some(CmdStatus::ValidationError) => 4,
        Some(CmdStatus::FormatError) => 5,
        Some(CmdStatus::ExecutionError) => 6,
        Some(CmdStatus::Busy) => 7,
        None => 8,
    }
}
