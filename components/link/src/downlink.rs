//! The secure downlink and its scheduler: the framer's packets wait in bounded queues by
//! priority: responses and events first, then telemetry by channel group. Each telemetry
//! packet is split by [`TlmGroups`] (channel id ranges, fixed at construction) into one
//! packet per group present; each group has its own queue, rate limit (`Gn_RATE_HZ`: at
//! most that many packing cycles a second are admitted, the others decimated) and priority
//! (`Gn_PRIORITY`: lower goes first). A token bucket filled at `BUDGET_BPS` bytes per
//! second lets out what the budget allows (at once when a packet arrives, and at each
//! scheduled cycle), highest priority first, each packet sealed in an authenticated frame
//! (its own sequence number and time tag, [`Direction::Down`]) into a bounded transmit
//! queue that the transport drains ([`SecureDownlink::pop`]). Under a budget too small for
//! everything the lowest-priority group waits, its queue fills and its oldest packets are
//! dropped first. Whatever is dropped is counted by reason (and by group for telemetry).
//! It also notes every fault event (WARNING_HI or FATAL) that went down, for run summaries.

use crate::frame::{self, Direction, FrameBuf, LinkKey};
use kernel::component::{Ctx, PortNum};
use kernel::packet::{Body, MAX_PACKET, Packet, PacketKind, TlmPacket};
use kernel::svc::link::Frame;
use kernel::{CmdStatus, Component, ComponentKind, NoCommands, Severity};

/// Depth of the response and event queue.
pub const HI_DEPTH: usize = 32;
/// Depth of each telemetry group's queue.
pub const TLM_DEPTH: usize = 32;
/// Telemetry channel groups.
pub const GROUPS: usize = 3;
/// The most channel id ranges a [`TlmGroups`] map holds.
pub const MAX_GROUP_RULES: usize = 16;
/// Depth of the transmit queue.
pub const TX_DEPTH: usize = 32;
/// The most distinct fault events kept for the run summary.
pub const MAX_FAULT_KINDS: usize = 32;

kernel::events! {
    /// Events of the secure downlink.
    pub enum DownlinkEvent {
        /// A packet was dropped (reason: 1 response/event queue full, 2 telemetry queue
        /// full (its group's oldest packet dropped), 3 transmit queue full, 4 too long).
        /// Decimation by a group's rate limit is counted (`GROUP_DROP_RATE`), not reported.
        Dropped = 0x00 { reason: u8, total: u32 } WarningLo "downlink dropped a packet (reason {}, {} so far)" throttle 10,
    }
}

kernel::telemetry! {
    /// Channels of the secure downlink.
    pub enum DownlinkTlm {
        /// Frames sent.
        Frames = 0x00: u32,
        /// Bytes sent (frames, headers and MACs included).
        Bytes = 0x01: u64,
        /// Dropped: response/event queue full.
        DropHiFull = 0x02: u32 [on_change],
        /// Dropped: telemetry queue full.
        DropTlmFull = 0x03: u32 [on_change],
        /// Dropped: transmit queue full (the transport is not draining).
        DropTxFull = 0x04: u32 [on_change],
        /// Dropped: too long for a frame.
        DropTooLong = 0x05: u32 [on_change],
        /// Packets waiting (all queues).
        Queued = 0x06: u32,
        /// Telemetry packets sent, by group.
        GroupSent = 0x07: [u32; 3],
        /// Telemetry packets dropped because their group's queue was full (oldest first),
        /// by group.
        GroupDropFull = 0x08: [u32; 3] [on_change],
        /// Telemetry packets decimated by their group's rate limit, by group.
        GroupDropRate = 0x09: [u32; 3] [on_change],
        /// Telemetry packets dropped because the transmit queue was full, by group.
        GroupDropTx = 0x0A: [u32; 3] [on_change],
        /// Telemetry packets waiting, by group.
        GroupQueued = 0x0B: [u32; 3],
        /// The hash of the deployment's dictionary (CRC-32 of its compact JSON, see
        /// `kernel::dictionary::hash`), once a second: the ground warns when it differs
        /// from the dictionary it uses.
        DictionaryHash = 0x0C: u32,
    }
}

kernel::params! {
    /// Parameters of the secure downlink.
    pub enum DownlinkParam {
        /// The downlink's byte budget per second (frames whole).
        BudgetBps = 0x00: u32 = 65536, range(1024, 100000000) in "B/s",
        /// Telemetry group 0's rate limit: packing cycles admitted per second (0: all).
        G0RateHz = 0x01: f64 = 0.0, range(0.0, 1000.0) in "Hz",
        /// Telemetry group 0's priority (lower goes first; ties by group number).
        G0Priority = 0x02: u8 = 0, range(0, 255),
        /// Telemetry group 1's rate limit: packing cycles admitted per second (0: all).
        G1RateHz = 0x03: f64 = 0.0, range(0.0, 1000.0) in "Hz",
        /// Telemetry group 1's priority (lower goes first; ties by group number).
        G1Priority = 0x04: u8 = 1, range(0, 255),
        /// Telemetry group 2's rate limit: packing cycles admitted per second (0: all).
        G2RateHz = 0x05: f64 = 0.0, range(0.0, 1000.0) in "Hz",
        /// Telemetry group 2's priority (lower goes first; ties by group number).
        G2Priority = 0x06: u8 = 2, range(0, 255),
    }
}

kernel::ports! {
    impl SecureDownlink {
        sched [schedule],
        inputs {
            /// One packet from the framer.
            sync on_frame: Frame [1] optional,
        }
        /// Output ports of the secure downlink (none: the transport drains it).
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs DownlinkOut {}
    }
}

/// One range of global channel ids (`first..=last`) and the telemetry group it goes to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GroupRule {
    /// The first channel id of the range.
    pub first: u32,
    /// The last channel id of the range (inclusive).
    pub last: u32,
    /// The group (below [`GROUPS`]).
    pub group: u8,
}

/// Which telemetry group each channel belongs to: the first [`GroupRule`] whose range holds
/// the channel's global id (instance base id plus local id), else the default group. A
/// whole instance is the range `base..=base + 0xfff` (components) or `base..=base + 0xffff`
/// (services); one channel is `id..=id`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlmGroups {
    rules: heapless::Vec<GroupRule, MAX_GROUP_RULES>,
    default_group: u8,
}

impl Default for TlmGroups {
    /// Every channel in group 1.
    fn default() -> Self {
        Self {
            rules: heapless::Vec::new(),
            default_group: 1,
        }
    }
}

impl TlmGroups {
    /// A map from rules (first match wins) and a default group; `None` if there are more
    /// than [`MAX_GROUP_RULES`] rules, a group is not below [`GROUPS`] or a range is empty.
    pub fn new(rules: &[GroupRule], default_group: u8) -> Option<Self> {
        if usize::from(default_group) >= GROUPS {
            return None;
        }
        let mut v = heapless::Vec::new();
        for r in rules {
            if usize::from(r.group) >= GROUPS || r.first > r.last {
                return None;
            }
            v.push(*r).ok()?;
        }
        Some(Self {
            rules: v,
            default_group,
        })
    }

    /// The group of global channel id `id`.
    pub fn group_of(&self, id: u32) -> usize {
        let g = self
            .rules
            .iter()
            .find(|r| (r.first..=r.last).contains(&id))
            .map_or(self.default_group, |r| r.group);
        usize::from(g).min(GROUPS - 1)
    }
}

/// How the downlink is set up.
#[derive(Clone, Debug)]
pub struct DownlinkConfig {
    /// The key.
    pub key: LinkKey,
    /// The first sequence number (above every number sent before: e.g. the Unix time in
    /// microseconds at start).
    pub first_seq: u64,
    /// The Unix time (microseconds) of flight time zero.
    pub utc_offset_us: u64,
    /// The telemetry channel groups.
    pub groups: TlmGroups,
}

/// One telemetry group's queue, limits and counters.
#[derive(Debug)]
struct Group {
    q: heapless::Deque<Frame, TLM_DEPTH>,
    /// Minimum time between admitted packing cycles (µs; 0: every cycle).
    period_us: u64,
    priority: u8,
    /// When the last admitted packing cycle arrived.
    last_cycle_us: Option<u64>,
    sent: u32,
    drop_full: u32,
    drop_rate: u32,
    drop_tx: u32,
}

impl Group {
    fn new(priority: u8) -> Self {
        Self {
            q: heapless::Deque::new(),
            period_us: 0,
            priority,
            last_cycle_us: None,
            sent: 0,
            drop_full: 0,
            drop_rate: 0,
            drop_tx: 0,
        }
    }

    /// Whether a packet of the packing cycle arriving at `now` is admitted by the rate
    /// limit (every packet of an admitted cycle is: they arrive at the same time).
    fn admit(&mut self, now: u64) -> bool {
        let ok = match self.last_cycle_us {
            None => true,
            Some(t) if t == now => true,
            // A 1 % slack so that cycles at exactly the period are not decimated by jitter.
            Some(t) => now.saturating_sub(t) >= self.period_us - self.period_us / 100,
        };
        if ok {
            self.last_cycle_us = Some(now);
        } else {
            self.drop_rate = self.drop_rate.saturating_add(1);
        }
        ok
    }
}

/// Where a packet comes from, for counting.
#[derive(Clone, Copy)]
enum Source {
    Hi,
    Group(usize),
}

/// The secure downlink.
#[derive(Debug)]
pub struct SecureDownlink {
    cfg: DownlinkConfig,
    seq: u64,
    hi: heapless::Deque<Frame, HI_DEPTH>,
    groups: [Group; GROUPS],
    tx: heapless::Deque<FrameBuf, TX_DEPTH>,
    tokens: u64,
    budget: u64,
    last_us: Option<u64>,
    /// Frames sent.
    pub frames: u64,
    /// Bytes sent.
    pub bytes: u64,
    drops: [u32; 4],
    /// Fault events seen: (global event id, count).
    pub faults: heapless::Vec<(u32, u32), MAX_FAULT_KINDS>,
    scratch: FrameBuf,
    /// The packet each frame from the framer is decoded into, in place (made at start-up,
    /// taken and put back around each use: a pointer moves, not a 4 KB packet).
    rx: Option<Box<Packet>>,
    dictionary_hash: u32,
    /// When the dictionary hash was last written (µs).
    hash_sent_us: Option<u64>,
}

/// A group's counters, as [`SecureDownlink::group_stats`] reports them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GroupStats {
    /// Packets sent.
    pub sent: u32,
    /// Packets dropped because the group's queue was full.
    pub drop_full: u32,
    /// Packets decimated by the rate limit.
    pub drop_rate: u32,
    /// Packets dropped because the transmit queue was full.
    pub drop_tx: u32,
    /// Packets waiting.
    pub queued: u32,
}

impl SecureDownlink {
    /// The same downlink, sending `hash` (the deployment dictionary's, computed at
    /// start-up) on `DICTIONARY_HASH` once a second.
    pub fn with_dictionary_hash(mut self, hash: u32) -> Self {
        self.dictionary_hash = hash;
        self
    }

    /// A downlink with its configuration and the default budget.
    pub fn new(cfg: DownlinkConfig) -> Self {
        Self {
            seq: cfg.first_seq,
            cfg,
            hi: heapless::Deque::new(),
            groups: [Group::new(0), Group::new(1), Group::new(2)],
            tx: heapless::Deque::new(),
            tokens: 0,
            budget: 65536,
            last_us: None,
            frames: 0,
            bytes: 0,
            drops: [0; 4],
            faults: heapless::Vec::new(),
            scratch: FrameBuf::new(),
            rx: Some(Box::new(Packet::new(
                0,
                kernel::Time::default(),
                Body::Response(kernel::bus::CmdResponse {
                    opcode: 0,
                    seq: 0,
                    status: kernel::CmdStatus::Ok,
                }),
            ))),
            dictionary_hash: 0,
            hash_sent_us: None,
        }
    }

    /// The next sealed frame for the transport, oldest first.
    pub fn pop(&mut self) -> Option<FrameBuf> {
        self.tx.pop_front()
    }

    /// Packets dropped, by reason (1..=4 as in the `Dropped` event).
    pub fn drops(&self) -> [u32; 4] {
        self.drops
    }

    /// Telemetry group `g`'s counters (all zero for a group that does not exist).
    pub fn group_stats(&self, g: usize) -> GroupStats {
        self.groups
            .get(g)
            .map_or(GroupStats::default(), |x| GroupStats {
                sent: x.sent,
                drop_full: x.drop_full,
                drop_rate: x.drop_rate,
                drop_tx: x.drop_tx,
                queued: x.q.len() as u32,
            })
    }

    fn group_counts(&self, f: impl Fn(&Group) -> u32) -> [u32; GROUPS] {
        let mut out = [0; GROUPS];
        for (o, g) in out.iter_mut().zip(self.groups.iter()) {
            *o = f(g);
        }
        out
    }

    fn drop_one(&mut self, ctx: &mut Ctx<'_, Self>, reason: u8) {
        if let Some(n) = self.drops.get_mut(usize::from(reason).saturating_sub(1)) {
            *n = n.saturating_add(1);
        }
        let total = self.drops.iter().fold(0u32, |a, &n| a.saturating_add(n));
        ctx.event(DownlinkEvent::Dropped { reason, total });
    }

    /// Queues one telemetry packet in group `g`, dropping the group's oldest if full.
    fn push_tlm(&mut self, ctx: &mut Ctx<'_, Self>, g: usize, f: &Frame) {
        let Some(grp) = self.groups.get_mut(g) else {
            return;
        };
        let full = grp.q.is_full();
        if full {
            let _ = grp.q.pop_front();
            grp.drop_full = grp.drop_full.saturating_add(1);
        }
        let _ = grp.q.push_back(f.clone());
        if full {
            self.drop_one(ctx, 2);
        }
    }

    /// Splits a telemetry packet by group (one packet per group present, with the
    /// original header) and queues each part whose group's rate limit admits it.
    fn on_tlm(&mut self, ctx: &mut Ctx<'_, Self>, f: &Frame, p: &Packet) {
        let Body::Telemetry(t) = &p.body else {
            return;
        };
        let now = ctx.now().as_micros();
        let mut present = [false; GROUPS];
        for e in &t.entries {
            if let Some(x) = present.get_mut(self.cfg.groups.group_of(e.id)) {
                *x = true;
            }
        }
        let single = present.iter().filter(|&&x| x).count() <= 1;
        for (g, _) in present.iter().enumerate().filter(|(_, x)| **x) {
            let admitted = self.groups.get_mut(g).is_some_and(|grp| grp.admit(now));
            if !admitted {
                continue;
            }
            if single {
                // The whole packet is one group's: queue it as it came.
                self.push_tlm(ctx, g, f);
                continue;
            }
            let mut part = TlmPacket::default();
            for e in t
                .entries
                .iter()
                .filter(|e| self.cfg.groups.group_of(e.id) == g)
            {
                let _ = part.entries.push(*e);
            }
            let sub = Packet {
                header: p.header,
                body: Body::Telemetry(part),
            };
            let mut buf = Frame::new();
            // A part is never longer than the packet it came from.
            if buf.resize_default(MAX_PACKET).is_err() {
                continue;
            }
            match sub.encode(&mut buf) {
                Ok(n) => {
                    buf.truncate(n);
                    self.push_tlm(ctx, g, &buf);
                }
                Err(_) => self.drop_one(ctx, 4),
            }
        }
    }

    /// Input: one packet from the framer.
    pub fn on_frame(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, f: &Frame) {
        // Always there (put back below); without it the frame goes as a response would.
        let Some(mut rx) = self.rx.take() else {
            self.push_hi(ctx, f);
            self.pump(ctx);
            return;
        };
        match rx.decode_from(f).map(|()| &*rx) {
            Ok(Packet {
                body: Body::Event(e),
                ..
            }) => {
                if e.severity <= Severity::WarningHi {
                    match self.faults.iter_mut().find(|x| x.0 == e.id) {
                        Some(x) => x.1 = x.1.saturating_add(1),
                        None => {
                            let _ = self.faults.push((e.id, 1));
                        }
                    }
                }
                self.push_hi(ctx, f);
            }
            Ok(p) if p.header.kind == PacketKind::Telemetry => self.on_tlm(ctx, f, p),
            _ => self.push_hi(ctx, f),
        }
        self.rx = Some(rx);
        // Send now what the budget allows (a response goes down in the slot it was made).
        self.pump(ctx);
    }

    fn push_hi(&mut self, ctx: &mut Ctx<'_, Self>, f: &Frame) {
        if self.hi.push_back(f.clone()).is_err() {
            self.drop_one(ctx, 1);
        }
    }

    /// The queue to serve next: responses and events, else the non-empty telemetry group
    /// of the lowest priority value (ties: the lower group number).
    fn next_source(&self) -> Option<Source> {
        if !self.hi.is_empty() {
            return Some(Source::Hi);
        }
        self.groups
            .iter()
            .enumerate()
            .filter(|(_, g)| !g.q.is_empty())
            .min_by_key(|(i, g)| (g.priority, *i))
            .map(|(i, _)| Source::Group(i))
    }

    /// Refills the token bucket for the time since the last call and lets out what it
    /// allows, responses and events first, then telemetry by group priority. Strict: a
    /// packet that does not fit the bucket holds back everything of lower priority.
    fn pump(&mut self, ctx: &mut Ctx<'_, Self>) {
        let now = ctx.now().as_micros();
        let dt = self.last_us.map_or(0, |t| now.saturating_sub(t));
        self.last_us = Some(now);
        // Burst: a tenth of a second's budget, at least one whole frame.
        let burst = (self.budget / 10).max(frame::MAX_FRAME as u64);
        self.tokens = self
            .tokens
            .saturating_add(self.budget.saturating_mul(dt) / 1_000_000)
            .min(burst);
        // Bounded: at most every queued packet once.
        for _ in 0..HI_DEPTH + GROUPS * TLM_DEPTH {
            let Some(src) = self.next_source() else {
                break;
            };
            let next = match src {
                Source::Hi => self.hi.front(),
                Source::Group(g) => self.groups.get(g).and_then(|x| x.q.front()),
            };
            let Some(len) = next.map(|f| (f.len() + frame::HEADER + frame::MAC) as u64) else {
                break;
            };
            if len > self.tokens {
                break;
            }
            let f = match src {
                Source::Hi => self.hi.pop_front(),
                Source::Group(g) => self.groups.get_mut(g).and_then(|x| x.q.pop_front()),
            };
            if let Some(f) = f {
                self.send(ctx, &f, src);
            }
        }
    }

    fn send(&mut self, ctx: &mut Ctx<'_, Self>, f: &Frame, src: Source) {
        let now = ctx.now().as_micros().saturating_add(self.cfg.utc_offset_us);
        if frame::seal(
            &self.cfg.key,
            Direction::Down,
            self.seq,
            now,
            f,
            &mut self.scratch,
        )
        .is_none()
        {
            return self.drop_one(ctx, 4);
        }
        self.seq = self.seq.wrapping_add(1);
        let n = self.scratch.len() as u64;
        let grp = match src {
            Source::Hi => None,
            Source::Group(g) => self.groups.get_mut(g),
        };
        if self.tx.push_back(self.scratch.clone()).is_err() {
            if let Some(grp) = grp {
                grp.drop_tx = grp.drop_tx.saturating_add(1);
            }
            return self.drop_one(ctx, 3);
        }
        if let Some(grp) = grp {
            grp.sent = grp.sent.saturating_add(1);
        }
        self.tokens = self.tokens.saturating_sub(n);
        self.frames = self.frames.saturating_add(1);
        self.bytes = self.bytes.saturating_add(n);
    }
}

/// A rate in hertz as a period in microseconds (0 Hz: no limit).
fn period_us(hz: f64) -> u64 {
    if hz > 0.0 {
        // The parameter's range keeps this within u64.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let p = (1e6 / hz).round() as u64;
        p
    } else {
        0
    }
}

impl Component for SecureDownlink {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = DownlinkOut;
    type Cmd = NoCommands;
    type Event = DownlinkEvent;
    type Tlm = DownlinkTlm;
    type Param = DownlinkParam;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        self.pump(ctx);
        {
            ctx.tlm(DownlinkTlm::Frames(self.frames as u32));
            ctx.tlm(DownlinkTlm::Bytes(self.bytes));
            let d = self.drops;
            ctx.tlm(DownlinkTlm::DropHiFull(d[0]));
            ctx.tlm(DownlinkTlm::DropTlmFull(d[1]));
            ctx.tlm(DownlinkTlm::DropTxFull(d[2]));
            ctx.tlm(DownlinkTlm::DropTooLong(d[3]));
            let queued = self.group_counts(|g| g.q.len() as u32);
            let tlm_queued = queued.iter().fold(0u32, |a, &n| a.saturating_add(n));
            ctx.tlm(DownlinkTlm::Queued(
                (self.hi.len() as u32).saturating_add(tlm_queued),
            ));
            ctx.tlm(DownlinkTlm::GroupSent(self.group_counts(|g| g.sent)));
            ctx.tlm(DownlinkTlm::GroupDropFull(
                self.group_counts(|g| g.drop_full),
            ));
            ctx.tlm(DownlinkTlm::GroupDropRate(
                self.group_counts(|g| g.drop_rate),
            ));
            ctx.tlm(DownlinkTlm::GroupDropTx(self.group_counts(|g| g.drop_tx)));
            ctx.tlm(DownlinkTlm::GroupQueued(queued));
            let now = ctx.now().as_micros();
            if self
                .hash_sent_us
                .is_none_or(|t| now.saturating_sub(t) >= 1_000_000)
            {
                self.hash_sent_us = Some(now);
                ctx.tlm(DownlinkTlm::DictionaryHash(self.dictionary_hash));
            }
        }
    }

    fn set_param(&mut self, _ctx: &mut Ctx<'_, Self>, p: DownlinkParam) -> Result<(), CmdStatus> {
        let [g0, g1, g2] = &mut self.groups;
        match p {
            DownlinkParam::BudgetBps(b) => self.budget = u64::from(b),
            DownlinkParam::G0RateHz(r) => g0.period_us = period_us(r),
            DownlinkParam::G0Priority(v) => g0.priority = v,
            DownlinkParam::G1RateHz(r) => g1.period_us = period_us(r),
            DownlinkParam::G1Priority(v) => g1.priority = v,
            DownlinkParam::G2RateHz(r) => g2.period_us = period_us(r),
            DownlinkParam::G2Priority(v) => g2.priority = v,
        }
        Ok(())
    }
}
