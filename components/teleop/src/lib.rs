//! The teleop player. Over a link with seconds of delay the operator's motion reaches the
//! robot as time-tagged segments ("from t, for d seconds, move at (vx, vy), turning at
//! yaw_rate"), sent ahead of time. The player keeps them in a bounded buffer sorted by
//! time (absorbing the link's jitter), plays each out when its time comes, and when the
//! stream stops for longer than a timeout it stops the motion (a safe hold, with an event).
//! Segments come on the async port `seg_in` (the ground link: uplink data products that
//! the deframer routes here, each a postcard-encoded [`Segment`], see [`encode_segment`])
//! or by command (`QUEUE_SEGMENT`, answered by a response each: for the odd segment, not
//! for a 50-per-second stream); late, malformed or too-fast ones are refused with an event
//! and lose nothing else.

// An index out of bounds or a truncating cast is a latent panic or a silent wrong value on
// the run path: each one left is allowed where it is, with the reason it cannot fail.
#![warn(clippy::indexing_slicing, clippy::cast_possible_truncation)]

use kernel::component::{AsyncPort, CmdReply, CmdToken, Ctx};
use kernel::packet::DataPacket;
use kernel::{CmdStatus, Component, ComponentKind, Time};
use serde::{Deserialize, Serialize};
use wam::MotionSetpoint;

/// How many segments the buffer holds.
pub const BUFFER: usize = 64;

/// One segment of operator motion, in flight time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// When it starts (flight time, microseconds).
    pub t_start_us: u64,
    /// How long it lasts (microseconds).
    pub duration_us: u64,
    /// Speed along `x_c` (m/s).
    pub vx: f64,
    /// Speed along `y_c` (m/s).
    pub vy: f64,
    /// Turn rate about `z_c` (rad/s).
    pub yaw_rate: f64,
    /// The operator's last segment: when it ends the stream ends normally (no timeout).
    pub last: bool,
}

impl Segment {
    /// When it ends (microseconds).
    pub fn end_us(&self) -> u64 {
        self.t_start_us.saturating_add(self.duration_us)
    }
}

kernel::commands! {
    /// Commands of the teleop player.
    pub enum TeleopCmd {
        /// Queues a motion segment (times in flight seconds, speeds in the cutter frame).
        /// `last` marks the operator's final segment: the stream then ends normally.
        QueueSegment = 0x00 { t_start_s: f64, duration_s: f64, vx_m_s: f64, vy_m_s: f64, yaw_rate_deg_s: f64, last: bool },
        /// Drops every queued segment and holds.
        Clear = 0x01 {},
    }
}

kernel::events! {
    /// Events of the teleop player.
    pub enum TeleopEvent {
        /// Motion started playing.
        StreamStarted = 0x00 { t_s: f64 } ActivityHi "motion stream started at {} s",
        /// No motion for longer than the timeout: safe hold.
        StreamTimeout = 0x01 { idle_s: f64 } WarningHi "motion stream stopped for {} s: holding",
        /// A segment arrived after its end and was dropped.
        SegmentLate = 0x02 { t_start_s: f64, now_s: f64 } WarningLo "segment for {} s arrived late at {} s: dropped" throttle 20,
        /// A segment was refused (non-finite, too fast, too long).
        SegmentRefused = 0x03 { vx: f64, vy: f64 } WarningLo "segment refused (vx {}, vy {})" throttle 20,
        /// The buffer was full and a segment was dropped.
        BufferFull = 0x04 { dropped: u32 } WarningHi "segment buffer full ({} dropped)" throttle 20,
        /// The buffer was cleared by command.
        Cleared = 0x05 { dropped: u32 } ActivityHi "cleared {} segments",
        /// The operator's last segment was played: the stream ended normally.
        StreamEnded = 0x06 { t_s: f64 } ActivityHi "motion stream ended at {} s",
        /// An uplink data product on `seg_in` did not decode as a segment: dropped.
        SegmentMalformed = 0x07 { len: u32 } WarningLo "uplink segment of {} bytes does not decode: dropped" throttle 20,
    }
}

kernel::telemetry! {
    /// Channels of the teleop player.
    pub enum TeleopTlm {
        /// 1 while a stream is playing (paused or moving), 0 when holding.
        Playing = 0x00: u8 [on_change],
        /// Commanded speed along x_c.
        Vx = 0x01: f64 in "m/s",
        /// Commanded speed along y_c.
        Vy = 0x02: f64 in "m/s",
        /// Commanded yaw rate.
        YawRate = 0x03: f64 in "rad/s",
        /// Segments waiting.
        Buffered = 0x04: u32 [on_change],
        /// Segments dropped (late, refused, overflow).
        Dropped = 0x05: u32 [on_change],
    }
}

kernel::params! {
    /// Parameters of the teleop player.
    pub enum TeleopParam {
        /// Hold after this long without motion.
        TimeoutS = 0x00: f64 = 1.0, range(0.05, 30.0) in "s",
        /// The fastest speed accepted in a segment.
        MaxSpeed = 0x01: f64 = 0.05, range(0.001, 0.2) in "m/s",
        /// The fastest turn accepted in a segment.
        MaxYawRate = 0x02: f64 = 0.5, range(0.0, 2.0) in "rad/s",
    }
}

kernel::ports! {
    impl TeleopPlayer {
        sched [schedule],
        inputs {
            /// Motion segments from the ground link (uplink data products).
            async seg_in: DataPacket [1] depth(16) optional,
            /// Health pings.
            async ping_in: u32 [1] depth(2) optional,
        }
        /// Output ports of the teleop player.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs TeleopOut {
            /// The motion to follow now, every cycle.
            Motion: MotionSetpoint [1],
            /// The answer to a health ping (its key), on the ping's port.
            Pong: u32 [1],
        }
    }
}

/// A segment as the ground sends it: a data product for the deframer's data port `port`
/// (the one wired to `seg_in`), its payload the postcard encoding of `s`.
pub fn encode_segment(port: u8, s: &Segment) -> Option<DataPacket> {
    let mut buf = [0u8; kernel::packet::MAX_DATA];
    let bytes = postcard::to_slice(s, &mut buf).ok()?;
    DataPacket::new(port, bytes)
}

/// The segment a data product carries (the inverse of [`encode_segment`]), if it is one.
pub fn decode_segment(d: &DataPacket) -> Option<Segment> {
    postcard::from_bytes::<Segment>(&d.bytes).ok()
}

/// A duration in seconds (a parameter, checked against its range: 0.05 ..= 30 s) as
/// microseconds.
fn seconds_to_us(s: f64) -> u64 {
    // In range by the parameter's declaration; a negative or NaN value reads as 0.
    #[allow(clippy::cast_possible_truncation)]
    let us = (s * 1e6).round().max(0.0) as u64;
    us
}

/// The teleop player.
#[derive(Debug)]
pub struct TeleopPlayer {
    /// Async input: segments from the ground link (data products from the deframer, each
    /// a postcard-encoded [`Segment`]).
    pub seg_in: AsyncPort<DataPacket, 16>,
    /// Async input: health pings (answered when the queue is dispatched: proof of life).
    pub ping_in: AsyncPort<u32, 2>,
    buffer: heapless::Vec<Segment, BUFFER>,
    playing: bool,
    last_motion_us: u64,
    dropped: u32,
    timeout_us: u64,
    max_speed: f64,
    max_yaw: f64,
}

impl Default for TeleopPlayer {
    fn default() -> Self {
        Self::new()
    }
}

impl TeleopPlayer {
    /// A player with an empty buffer, holding, with the default parameters.
    pub fn new() -> Self {
        let d = TeleopParams::DEFAULTS;
        Self {
            seg_in: AsyncPort::new(),
            ping_in: AsyncPort::new(),
            buffer: heapless::Vec::new(),
            playing: false,
            last_motion_us: 0,
            dropped: 0,
            timeout_us: seconds_to_us(d.timeout_s),
            max_speed: d.max_speed,
            max_yaw: d.max_yaw_rate,
        }
    }

    /// Segments waiting (the one playing included).
    pub fn buffered(&self) -> usize {
        self.buffer.len()
    }

    fn accept(&mut self, ctx: &mut Ctx<'_, Self>, s: Segment) -> CmdStatus {
        let speed = s.vx.hypot(s.vy);
        let finite = s.vx.is_finite() && s.vy.is_finite() && s.yaw_rate.is_finite();
        if !finite
            || speed > self.max_speed
            || s.yaw_rate.abs() > self.max_yaw
            || s.duration_us == 0
        {
            self.dropped = self.dropped.saturating_add(1);
            ctx.event(TeleopEvent::SegmentRefused { vx: s.vx, vy: s.vy });
            return CmdStatus::ValidationError;
        }
        let now = ctx.now().as_micros();
        if s.end_us() <= now {
            self.dropped = self.dropped.saturating_add(1);
            ctx.event(TeleopEvent::SegmentLate {
                t_start_s: s.t_start_us as f64 * 1e-6,
                now_s: secs(ctx.now()),
            });
            return CmdStatus::ExecutionError;
        }
        let at = self
            .buffer
            .iter()
            .position(|b| b.t_start_us > s.t_start_us)
            .unwrap_or(self.buffer.len());
        if self.buffer.insert(at, s).is_err() {
            self.dropped = self.dropped.saturating_add(1);
            ctx.event(TeleopEvent::BufferFull {
                dropped: self.dropped,
            });
            return CmdStatus::Busy;
        }
        CmdStatus::Ok
    }
}

fn secs(t: Time) -> f64 {
    t.as_secs_f64()
}

impl Component for TeleopPlayer {
    const KIND: ComponentKind = ComponentKind::Queued;
    type Out = TeleopOut;
    type Cmd = TeleopCmd;
    type Event = TeleopEvent;
    type Tlm = TeleopTlm;
    type Param = TeleopParam;

    fn dispatch(&mut self, ctx: &mut Ctx<'_, Self>) {
        while let Some((_, d)) = self.seg_in.pop() {
            match postcard::from_bytes::<Segment>(&d.bytes) {
                Ok(s) => {
                    let _ = self.accept(ctx, s);
                }
                Err(_) => {
                    self.dropped = self.dropped.saturating_add(1);
                    ctx.event(TeleopEvent::SegmentMalformed {
                        len: u32::try_from(d.bytes.len()).unwrap_or(u32::MAX),
                    });
                }
            }
        }
        while let Some((port, key)) = self.ping_in.pop() {
            ctx.send(TeleopOut::Pong(port, key));
        }
    }

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        let now = ctx.now().as_micros();
        // Segments that are over leave the buffer.
        while self.buffer.first().is_some_and(|s| s.end_us() <= now) {
            let done = self.buffer.remove(0);
            if done.last && self.playing {
                self.playing = false;
                ctx.event(TeleopEvent::StreamEnded {
                    t_s: secs(ctx.now()),
                });
            }
        }
        let current = self.buffer.first().copied().filter(|s| s.t_start_us <= now);
        let mut sp = MotionSetpoint::default();
        match current {
            Some(s) => {
                if !self.playing {
                    self.playing = true;
                    ctx.event(TeleopEvent::StreamStarted {
                        t_s: secs(ctx.now()),
                    });
                }
                self.last_motion_us = now;
                sp = MotionSetpoint {
                    vx: s.vx,
                    vy: s.vy,
                    yaw_rate: s.yaw_rate,
                    active: true,
                };
            }
            None if self.playing => {
                let idle = now.saturating_sub(self.last_motion_us);
                if idle > self.timeout_us {
                    self.playing = false;
                    ctx.event(TeleopEvent::StreamTimeout {
                        idle_s: idle as f64 * 1e-6,
                    });
                } else {
                    // A pause inside the stream: stand still, still playing.
                    sp.active = true;
                }
            }
            None => {}
        }
        ctx.send(TeleopOut::Motion(0, sp));
        ctx.tlm(TeleopTlm::Playing(u8::from(self.playing)));
        ctx.tlm(TeleopTlm::Vx(sp.vx));
        ctx.tlm(TeleopTlm::Vy(sp.vy));
        ctx.tlm(TeleopTlm::YawRate(sp.yaw_rate));
        ctx.tlm(TeleopTlm::Buffered(
            u32::try_from(self.buffer.len()).unwrap_or(u32::MAX),
        ));
        ctx.tlm(TeleopTlm::Dropped(self.dropped));
    }

    fn command(&mut self, ctx: &mut Ctx<'_, Self>, cmd: TeleopCmd, _t: CmdToken) -> CmdReply {
        match cmd {
            TeleopCmd::QueueSegment {
                t_start_s,
                duration_s,
                vx_m_s,
                vy_m_s,
                yaw_rate_deg_s,
                last,
            } => {
                let times_ok = t_start_s.is_finite()
                    && duration_s.is_finite()
                    && (0.0..=1.0e6).contains(&t_start_s)
                    && duration_s > 0.0
                    && duration_s <= 3600.0;
                if !times_ok {
                    return CmdReply::Done(CmdStatus::ValidationError);
                }
                // Both checked above: at most 1e12 us, exact in an f64 and far inside a u64.
                #[allow(clippy::cast_possible_truncation)]
                let (t_start_us, duration_us) = (
                    (t_start_s * 1e6).round() as u64,
                    (duration_s * 1e6).round() as u64,
                );
                let s = Segment {
                    t_start_us,
                    duration_us,
                    vx: vx_m_s,
                    vy: vy_m_s,
                    yaw_rate: yaw_rate_deg_s.to_radians(),
                    last,
                };
                CmdReply::Done(self.accept(ctx, s))
            }
            TeleopCmd::Clear {} => {
                let n = u32::try_from(self.buffer.len()).unwrap_or(u32::MAX);
                self.buffer.clear();
                ctx.event(TeleopEvent::Cleared { dropped: n });
                CmdReply::Done(CmdStatus::Ok)
            }
        }
    }

    fn set_param(&mut self, _ctx: &mut Ctx<'_, Self>, p: TeleopParam) -> Result<(), CmdStatus> {
        match p {
            TeleopParam::TimeoutS(s) => self.timeout_us = seconds_to_us(s),
            TeleopParam::MaxSpeed(v) => self.max_speed = v,
            TeleopParam::MaxYawRate(w) => self.max_yaw = w,
        }
        Ok(())
    }
}
