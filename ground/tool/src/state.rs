//! The ground's model of the link ([`GroundState`]): what came down (telemetry, events,
//! command responses, decoded by [`client`](crate::client)) and what the ground sent
//! (commands, heartbeats), kept for the monitor, the plots and the tests.
//!
//! Two clocks appear here. **Ground time** (`ground_s`) is whatever monotonic seconds
//! the caller uses (Unix seconds on a real link, simulated seconds in the demo); every
//! `on_*` method takes it. **On-board time** (`obt_s`) is the flight's time tag on each
//! sample and event. The state estimates the on-board time *now* as the newest on-board
//! time received, plus the ground time elapsed since it arrived, plus the one-way delay
//! ([`GroundState::onboard_now`]); a sample's age is that minus its time tag.
//!
//! - latest values: one [`ChannelView`] per channel (structured channels whole, unit and
//!   update kind from the dictionary), stale when it lags the downlink by more than
//!   [`Config::stale_factor`] times its measured period;
//! - events ([`EventEntry`]), command history ([`CommandEntry`], stages
//!   queued → sent → expected on board → response → round trip), link statistics
//!   ([`LinkStats`]);
//! - time series per flattened column ([`Series`], bounded, against on-board time);
//! - the teleoperation view ([`TeleopView`]): plain data that the teleop model fills;
//!   the state itself keeps its confirmed pose (from `arm.TIP_POSE`) and when a stop
//!   would take effect.
//!
//! Everything is bounded: the event and command histories drop their oldest entry, each
//! series its oldest point, and count what they dropped.

use crate::client::{DownlinkReceiver, command_name, instances};
use kernel::packet::{Body, Packet};
use kernel::{CmdStatus, Severity};
use link::Reject;
use std::collections::{BTreeMap, VecDeque};

/// Tuning of the ground model: bounds and thresholds.
#[derive(Clone, Debug)]
pub struct Config {
    /// A channel is stale when it lags the downlink by more than this many times its
    /// measured period.
    pub stale_factor: f64,
    /// ... and by more than this (s): no flicker on fast channels.
    pub stale_floor_s: f64,
    /// The link is down after this long without an accepted frame (ground s).
    pub link_timeout_s: f64,
    /// Events kept.
    pub event_capacity: usize,
    /// Commands kept.
    pub command_capacity: usize,
    /// Points kept per series (oldest dropped).
    pub series_capacity: usize,
    /// Only these columns get a series (`None`: every column of every channel).
    pub series_filter: Option<Vec<String>>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            stale_factor: 5.0,
            stale_floor_s: 0.5,
            link_timeout_s: 5.0,
            event_capacity: 1000,
            command_capacity: 500,
            series_capacity: 12_000,
            series_filter: None,
        }
    }
}

/// The latest value of one telemetry channel.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelView {
    /// Dictionary name (`reg.ALPHA_E_DEG`).
    pub name: String,
    /// Unit from the dictionary ("" if none; of each scalar for structured channels).
    pub unit: &'static str,
    /// Names of the flattened scalars (`ctrl.MEAS_POS.x`, ...; the name itself for a
    /// scalar channel).
    pub columns: Vec<String>,
    /// The value, every scalar (one for a scalar channel).
    pub value: Vec<f64>,
    /// On-board time of the sample (s).
    pub obt_s: f64,
    /// Ground time it arrived (s).
    pub rx_ground_s: f64,
    /// Measured period between samples (on-board s), once two have arrived.
    pub period_s: Option<f64>,
    /// Sent only on change (never stale: silence means no change).
    pub on_change: bool,
    /// Samples received.
    pub samples: u64,
}

impl ChannelView {
    /// The value as text: a scalar alone, a structured value whole (`[a, b, c]`).
    pub fn value_text(&self) -> String {
        let f = |v: f64| {
            if v == v.trunc() && v.abs() < 1e9 {
                format!("{v}")
            } else if v.abs() >= 1e4 || (v != 0.0 && v.abs() < 1e-3) {
                format!("{v:.3e}")
            } else {
                format!("{v:.4}")
            }
        };
        match self.value.as_slice() {
            [v] => f(*v),
            vs => format!(
                "[{}]",
                vs.iter().map(|v| f(*v)).collect::<Vec<_>>().join(", ")
            ),
        }
    }
}

/// One downlinked event.
#[derive(Clone, Debug, PartialEq)]
pub struct EventEntry {
    /// On-board time (s).
    pub obt_s: f64,
    /// Ground time it arrived (s).
    pub rx_ground_s: f64,
    /// Severity.
    pub severity: Severity,
    /// Dictionary name (`ctrl.MODE_CHANGED`).
    pub name: String,
    /// Its text, arguments filled in.
    pub text: String,
}

/// Where a command is in its life.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandStage {
    /// Accepted by the ground, not sent yet.
    Queued,
    /// Sent; not yet expected on board.
    Sent,
    /// Past its expected arrival on board; no response yet.
    OnBoard,
    /// Its response came down.
    Responded(CmdStatus),
}

impl CommandStage {
    /// A short name (`QUEUED`, `SENT`, `ON BOARD`, or the response status).
    pub fn name(self) -> &'static str {
        match self {
            Self::Queued => "QUEUED",
            Self::Sent => "SENT",
            Self::OnBoard => "ON BOARD?",
            Self::Responded(s) => s.name(),
        }
    }
}

/// One command the ground sent, through its stages.
#[derive(Clone, Debug, PartialEq)]
pub struct CommandEntry {
    /// Its command sequence number (matches the response).
    pub seq: u32,
    /// Its global opcode.
    pub opcode: u32,
    /// Dictionary name.
    pub name: String,
    /// Its arguments as typed.
    pub args: Vec<String>,
    /// Ground time it was queued (s).
    pub queued_s: f64,
    /// Ground time it was sent (s).
    pub sent_s: Option<f64>,
    /// Ground time it is expected on board: sent plus the one-way delay known then.
    pub expected_on_board_s: Option<f64>,
    /// The response's status.
    pub status: Option<CmdStatus>,
    /// Ground time the response arrived (s).
    pub response_s: Option<f64>,
}

impl CommandEntry {
    /// Its stage at ground time `now_s`.
    pub fn stage(&self, now_s: f64) -> CommandStage {
        match (self.status, self.sent_s, self.expected_on_board_s) {
            (Some(s), _, _) => CommandStage::Responded(s),
            (None, None, _) => CommandStage::Queued,
            (None, Some(_), Some(e)) if now_s >= e => CommandStage::OnBoard,
            _ => CommandStage::Sent,
        }
    }

    /// Response time minus send time (s), once both are known.
    pub fn round_trip_s(&self) -> Option<f64> {
        Some(self.response_s? - self.sent_s?)
    }
}

/// The link as the ground sees it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinkStats {
    /// Frames the ground sent (commands, heartbeats).
    pub frames_sent: u64,
    /// Downlink frames accepted.
    pub frames_received: u64,
    /// Downlink frames refused, by [`Reject::index`] (names: [`Reject::ALL`]).
    pub rejected: [u64; 6],
    /// Ground time of the last accepted frame (s).
    pub last_rx_ground_s: Option<f64>,
    /// The last measured downlink one-way delay: arrival minus the frame's time tag (s).
    pub one_way_delay_s: Option<f64>,
    /// Smallest one-way delay measured (s).
    pub min_delay_s: Option<f64>,
    /// The uplink delay when the caller knows it (the demo's delay line); otherwise the
    /// downlink's measured delay stands for it.
    pub uplink_delay_s: Option<f64>,
    /// The newest on-board time received (s).
    pub last_obt_s: Option<f64>,
    /// Packets that did not decode (in accepted frames).
    pub malformed_packets: u64,
}

impl LinkStats {
    /// Frames refused, all reasons.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }
}

/// A time series of one flattened column, against on-board time; bounded (oldest
/// points dropped).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// (on-board time s, value), in arrival order.
    pub points: VecDeque<(f64, f64)>,
    /// Points dropped to stay within the capacity.
    pub dropped: u64,
}

impl Series {
    /// The points as a vector.
    pub fn to_vec(&self) -> Vec<(f64, f64)> {
        self.points.iter().copied().collect()
    }
}

/// A cutter pose: position and orientation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TeleopPose {
    /// Position in the base frame (m).
    pub position_m: [f64; 3],
    /// Orientation: unit quaternion `w, x, y, z`.
    pub quat_wxyz: [f64; 4],
}

impl From<&wam::kinematics::Pose> for TeleopPose {
    fn from(p: &wam::kinematics::Pose) -> Self {
        Self {
            position_m: [p.p.x, p.p.y, p.p.z],
            quat_wxyz: p.quaternion_wxyz(),
        }
    }
}

/// Where a teleoperation segment is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentState {
    /// Not sent yet.
    Queued,
    /// On its way up.
    Sent,
    /// Expected on board, waiting for its execution time.
    OnBoard,
    /// Executing now (per the model).
    Executing,
    /// Its execution time has passed (per the model).
    Executed,
    /// Cleared by a stop before it played.
    Cancelled,
    /// Telemetry confirmed it.
    Confirmed,
}

impl SegmentState {
    /// A short name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Queued => "queued",
            Self::Sent => "sent",
            Self::OnBoard => "on board",
            Self::Executing => "executing",
            Self::Executed => "executed",
            Self::Cancelled => "cancelled",
            Self::Confirmed => "confirmed",
        }
    }
}

/// One time-tagged teleoperation segment.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentView {
    /// Its id (the teleop model's).
    pub id: u32,
    /// What it does, for the operator (`+x 5 mm`).
    pub label: String,
    /// Its state.
    pub state: SegmentState,
    /// On-board time it starts executing (s).
    pub executes_obt_s: f64,
    /// Its duration (s).
    pub duration_s: f64,
    /// The pose it ends at (model).
    pub target: TeleopPose,
}

/// The teleoperation display's data. The teleop model fills `predicted`, `segments`
/// and `path_ahead`; [`GroundState`] keeps `confirmed` (from `arm.TIP_POSE`) and the
/// stop times.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TeleopView {
    /// The predicted cutter pose now (local model, driven by what was sent).
    pub predicted: Option<TeleopPose>,
    /// The last confirmed pose from telemetry.
    pub confirmed: Option<TeleopPose>,
    /// On-board time of the confirmed pose (s).
    pub confirmed_obt_s: Option<f64>,
    /// The segments in flight (queued, sent, on board, executing).
    pub segments: Vec<SegmentView>,
    /// The planned path ahead of the predicted pose (positions, m).
    pub path_ahead: Vec<[f64; 3]>,
    /// A stop sent now takes effect at this on-board time (s).
    pub stop_effect_obt_s: Option<f64>,
    /// ... which is this many ground seconds from now.
    pub stop_effect_in_s: Option<f64>,
}

/// The ground's model of the link.
#[derive(Clone, Debug, Default)]
pub struct GroundState {
    /// Its tuning.
    pub config: Config,
    /// Latest value per channel, by dictionary name.
    pub channels: BTreeMap<String, ChannelView>,
    /// Events, oldest first.
    pub events: VecDeque<EventEntry>,
    /// Events dropped from the bounded history.
    pub events_dropped: u64,
    /// Events received, by severity ([`Severity`] as index).
    pub events_by_severity: [u64; 7],
    /// Commands, oldest first.
    pub commands: VecDeque<CommandEntry>,
    /// Responses that matched no command of the history.
    pub unmatched_responses: u64,
    /// The link.
    pub link: LinkStats,
    /// Time series by column name.
    pub series: BTreeMap<String, Series>,
    /// The teleoperation view.
    pub teleop: TeleopView,
    /// The ground time of the last update (s).
    pub now_s: f64,
}

impl GroundState {
    /// An empty model with the default configuration.
    pub fn new() -> Self {
        Self::default()
    }

    /// An empty model with this configuration.
    pub fn with_config(config: Config) -> Self {
        Self {
            config,
            ..Self::default()
        }
    }

    /// Advances the ground clock (for ages, stages and link up/down).
    pub fn tick(&mut self, ground_s: f64) {
        if ground_s > self.now_s {
            self.now_s = ground_s;
        }
        self.update_stop_effect();
    }

    /// One downlink frame, as received at `ground_s` (`now_us`: the receiver's Unix
    /// clock, for its freshness check): authenticated by `rx`, its header's time tag
    /// measures the one-way delay, its packet goes to [`on_packet`](Self::on_packet),
    /// or its refusal to [`on_reject`](Self::on_reject).
    pub fn on_downlink_frame(
        &mut self,
        rx: &mut DownlinkReceiver,
        bytes: &[u8],
        now_us: u64,
        ground_s: f64,
    ) {
        let tag = link::frame::parse(bytes, link::Direction::Down)
            .ok()
            .map(|(h, _)| h.time_us);
        let before = rx.accepted;
        match rx.open(bytes, now_us) {
            Ok(p) => {
                self.on_frame(tag.map(|t| t as f64 * 1e-6), now_us as f64 * 1e-6, ground_s);
                if let Some(p) = p {
                    self.on_packet(&p, ground_s);
                }
            }
            Err(r) => {
                if rx.accepted > before {
                    // Authenticated, but its packet did not decode.
                    self.on_frame(tag.map(|t| t as f64 * 1e-6), now_us as f64 * 1e-6, ground_s);
                    self.link.malformed_packets += 1;
                } else {
                    self.on_reject(r, ground_s);
                }
            }
        }
    }

    /// A downlink frame that the caller authenticated already (its own receiver or
    /// session), with its decoded packet if any: the header's time tag measures the delay
    /// against `now_us` (the receiver's Unix clock); the packet goes to
    /// [`on_packet`](Self::on_packet).
    pub fn on_accepted_frame(
        &mut self,
        bytes: &[u8],
        packet: Option<&Packet>,
        now_us: u64,
        ground_s: f64,
    ) {
        let tag = link::frame::parse(bytes, link::Direction::Down)
            .ok()
            .map(|(h, _)| h.time_us as f64 * 1e-6);
        self.on_frame(tag, now_us as f64 * 1e-6, ground_s);
        if let Some(p) = packet {
            self.on_packet(p, ground_s);
        }
    }

    /// An accepted downlink frame: `tag_s` is its time tag and `rx_clock_s` the
    /// receiver's clock on the same scale (Unix s), whose difference is the one-way delay.
    pub fn on_frame(&mut self, tag_s: Option<f64>, rx_clock_s: f64, ground_s: f64) {
        self.tick(ground_s);
        self.link.frames_received += 1;
        self.link.last_rx_ground_s = Some(ground_s);
        if let Some(t) = tag_s {
            let d = (rx_clock_s - t).max(0.0);
            self.link.one_way_delay_s = Some(d);
            self.link.min_delay_s = Some(self.link.min_delay_s.map_or(d, |m| m.min(d)));
        }
    }

    /// A refused downlink frame.
    pub fn on_reject(&mut self, reason: Reject, ground_s: f64) {
        self.tick(ground_s);
        if let Some(n) = self.link.rejected.get_mut(reason.index()) {
            *n += 1;
        }
    }

    /// The ground sent a frame with no command in it (a heartbeat).
    pub fn on_frame_sent(&mut self, ground_s: f64) {
        self.tick(ground_s);
        self.link.frames_sent += 1;
    }

    /// A command accepted by the ground (validated, encoded) but not sent yet.
    pub fn on_command_queued(&mut self, seq: u32, opcode: u32, args: &[String], ground_s: f64) {
        self.tick(ground_s);
        if self.commands.len() >= self.config.command_capacity.max(1) {
            self.commands.pop_front();
        }
        self.commands.push_back(CommandEntry {
            seq,
            opcode,
            name: command_name(opcode),
            args: args.to_vec(),
            queued_s: ground_s,
            sent_s: None,
            expected_on_board_s: None,
            status: None,
            response_s: None,
        });
    }

    /// The command `seq` went up at `ground_s` (counts one frame sent).
    pub fn on_command_sent(&mut self, seq: u32, ground_s: f64) {
        self.on_frame_sent(ground_s);
        let up = self.uplink_delay_s();
        if let Some(c) = self.commands.iter_mut().rev().find(|c| c.seq == seq) {
            c.sent_s = Some(ground_s);
            c.expected_on_board_s = up.map(|d| ground_s + d);
        }
    }

    /// Queues and sends at once ([`on_command_queued`](Self::on_command_queued) then
    /// [`on_command_sent`](Self::on_command_sent)).
    pub fn on_command(&mut self, seq: u32, opcode: u32, args: &[String], ground_s: f64) {
        self.on_command_queued(seq, opcode, args, ground_s);
        self.on_command_sent(seq, ground_s);
    }

    /// Sets the uplink's one-way delay when the caller knows it.
    pub fn set_uplink_delay(&mut self, delay_s: Option<f64>) {
        self.link.uplink_delay_s = delay_s;
        self.update_stop_effect();
    }

    /// The uplink delay: the known one, else the downlink's measured one, else half the
    /// last round trip.
    pub fn uplink_delay_s(&self) -> Option<f64> {
        self.link
            .uplink_delay_s
            .or(self.link.one_way_delay_s)
            .or_else(|| {
                self.commands
                    .iter()
                    .rev()
                    .find_map(|c| c.round_trip_s())
                    .map(|r| r / 2.0)
            })
    }

    /// The downlink delay: measured, else the uplink's.
    pub fn downlink_delay_s(&self) -> Option<f64> {
        self.link.one_way_delay_s.or(self.link.uplink_delay_s)
    }

    /// One decoded downlink packet, arrived at ground time `ground_s`.
    pub fn on_packet(&mut self, p: &Packet, ground_s: f64) {
        self.tick(ground_s);
        match &p.body {
            Body::Telemetry(t) => {
                for e in &t.entries {
                    let v: Vec<f64> = (0..)
                        .map_while(|k| e.value.get(k))
                        .map(|v| v.as_f64())
                        .collect();
                    self.on_sample(e.id, e.time.as_secs_f64(), &v, ground_s);
                }
            }
            Body::Event(e) => {
                let def = instances().iter().find_map(|i| {
                    let l = e.id.checked_sub(i.base)?;
                    i.event(l).map(|d| (i.name, d))
                });
                let args: Vec<kernel::Value> = e.args.iter().copied().collect();
                let (name, text) = match def {
                    Some((inst, d)) => (
                        format!("{inst}.{}", kernel::dictionary::screaming(d.name)),
                        kernel::dictionary::format_event(d.format, &args),
                    ),
                    None => (format!("{:#x}", e.id), String::new()),
                };
                self.on_event(e.time.as_secs_f64(), e.severity, name, text, ground_s);
            }
            Body::Response(r) => self.on_response(r.seq, r.opcode, r.status, ground_s),
            Body::Command(_) | Body::Data(_) => {}
        }
    }

    /// One telemetry sample of channel `id` (global id) at on-board time `obt_s`.
    pub fn on_sample(&mut self, id: u32, obt_s: f64, value: &[f64], ground_s: f64) {
        let def = instances().iter().find_map(|i| {
            let l = id.checked_sub(i.base)?;
            i.channels
                .iter()
                .find(|c| c.local == l)
                .map(|c| (i.name, c))
        });
        let (name, unit, on_change, columns) = match def {
            Some((inst, c)) => {
                let name = format!("{inst}.{}", kernel::dictionary::screaming(c.name));
                let cols = c.ty.columns(&name);
                (name, c.unit, c.on_change, cols)
            }
            None => {
                let name = format!("{id:#x}");
                let cols = if value.len() == 1 {
                    vec![name.clone()]
                } else {
                    (0..value.len()).map(|k| format!("{name}[{k}]")).collect()
                };
                (name, "", false, cols)
            }
        };
        self.on_named_sample(&name, unit, on_change, &columns, obt_s, value, ground_s);
    }

    /// One sample of a channel known by name (a test-bed truth channel, or a channel from
    /// a CSV): `columns` names its flattened scalars.
    #[allow(clippy::too_many_arguments)]
    pub fn on_named_sample(
        &mut self,
        name: &str,
        unit: &'static str,
        on_change: bool,
        columns: &[String],
        obt_s: f64,
        value: &[f64],
        ground_s: f64,
    ) {
        if self.link.last_obt_s.is_none_or(|t| obt_s > t) {
            self.link.last_obt_s = Some(obt_s);
        }
        let ch = self
            .channels
            .entry(name.to_string())
            .or_insert_with(|| ChannelView {
                name: name.to_string(),
                unit,
                columns: columns.to_vec(),
                value: Vec::new(),
                obt_s,
                rx_ground_s: ground_s,
                period_s: None,
                on_change,
                samples: 0,
            });
        if ch.samples > 0 {
            let dt = obt_s - ch.obt_s;
            if dt > 0.0 {
                // Smoothed, but a long gap counts at once (so does a faster rate).
                ch.period_s = Some(match ch.period_s {
                    Some(p) if dt < 3.0 * p => 0.8 * p + 0.2 * dt,
                    _ => dt,
                });
            }
        }
        ch.value = value.to_vec();
        ch.obt_s = obt_s;
        ch.rx_ground_s = ground_s;
        ch.samples += 1;
        if name == "arm.TIP_POSE" && value.len() == 7 {
            self.teleop.confirmed = Some(TeleopPose {
                position_m: [value[0], value[1], value[2]],
                quat_wxyz: [value[3], value[4], value[5], value[6]],
            });
            self.teleop.confirmed_obt_s = Some(obt_s);
        }
        let cap = self.config.series_capacity.max(1);
        for (col, v) in columns.iter().zip(value) {
            if let Some(f) = &self.config.series_filter {
                if !f.iter().any(|c| c == col) {
                    continue;
                }
            }
            let s = self.series.entry(col.clone()).or_default();
            if s.points.len() >= cap {
                s.points.pop_front();
                s.dropped += 1;
            }
            s.points.push_back((obt_s, *v));
        }
    }

    /// One event.
    pub fn on_event(
        &mut self,
        obt_s: f64,
        severity: Severity,
        name: String,
        text: String,
        ground_s: f64,
    ) {
        self.tick(ground_s);
        if self.link.last_obt_s.is_none_or(|t| obt_s > t) {
            self.link.last_obt_s = Some(obt_s);
        }
        if let Some(n) = self.events_by_severity.get_mut(severity as usize) {
            *n += 1;
        }
        if self.events.len() >= self.config.event_capacity.max(1) {
            self.events.pop_front();
            self.events_dropped += 1;
        }
        self.events.push_back(EventEntry {
            obt_s,
            rx_ground_s: ground_s,
            severity,
            name,
            text,
        });
    }

    /// One command response.
    pub fn on_response(&mut self, seq: u32, opcode: u32, status: CmdStatus, ground_s: f64) {
        self.tick(ground_s);
        match self
            .commands
            .iter_mut()
            .rev()
            .find(|c| c.seq == seq && c.opcode == opcode && c.status.is_none())
        {
            Some(c) => {
                c.status = Some(status);
                c.response_s = Some(ground_s);
            }
            None => self.unmatched_responses += 1,
        }
    }

    /// The on-board time now, estimated: the newest on-board time received, plus the
    /// ground time since it arrived, plus the downlink delay.
    pub fn onboard_now(&self) -> Option<f64> {
        let t = self.link.last_obt_s?;
        let since = self
            .link
            .last_rx_ground_s
            .map_or(0.0, |r| (self.now_s - r).max(0.0));
        Some(t + since + self.downlink_delay_s().unwrap_or(0.0))
    }

    /// How old channel `c`'s value is now, in on-board time (s).
    pub fn age_s(&self, c: &ChannelView) -> Option<f64> {
        Some((self.onboard_now()? - c.obt_s).max(0.0))
    }

    /// True when channel `c` lags the downlink by more than the stale threshold (an
    /// on-change channel never does: silence means no change).
    pub fn is_stale(&self, c: &ChannelView) -> bool {
        if c.on_change {
            return false;
        }
        let Some(age) = self.age_s(c) else {
            return false;
        };
        let lag = age - self.downlink_delay_s().unwrap_or(0.0);
        let limit =
            (self.config.stale_factor * c.period_s.unwrap_or(0.0)).max(self.config.stale_floor_s);
        lag > limit
    }

    /// Ground seconds since the last accepted frame.
    pub fn since_last_frame_s(&self) -> Option<f64> {
        Some((self.now_s - self.link.last_rx_ground_s?).max(0.0))
    }

    /// True while frames arrive (one within [`Config::link_timeout_s`]).
    pub fn link_up(&self) -> bool {
        self.since_last_frame_s()
            .is_some_and(|s| s < self.config.link_timeout_s)
    }

    /// The newest command that has a round trip, and it.
    pub fn last_round_trip_s(&self) -> Option<f64> {
        self.commands.iter().rev().find_map(|c| c.round_trip_s())
    }

    /// The series of column `col` (`ctrl.NORMAL_FORCE`, `ctrl.MEAS_POS.z`).
    pub fn series(&self, col: &str) -> Option<&Series> {
        self.series.get(col)
    }

    /// The latest value of a channel, by name.
    pub fn channel(&self, name: &str) -> Option<&ChannelView> {
        self.channels.get(name)
    }

    fn update_stop_effect(&mut self) {
        let up = self.uplink_delay_s();
        self.teleop.stop_effect_in_s = up;
        self.teleop.stop_effect_obt_s = match (self.onboard_now(), up, self.downlink_delay_s()) {
            // On board now is `onboard_now`; the stop arrives one uplink delay later.
            (Some(now), Some(u), _) => Some(now + u),
            _ => None,
        };
    }

    /// One JSON line per packet, as `ground monitor --plain` prints (a telemetry packet
    /// gives one line per entry).
    pub fn packet_lines(p: &Packet) -> Vec<serde_json::Value> {
        let j = crate::client::packet_json(p);
        if j["type"] == "telemetry" {
            j["entries"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|e| {
                    serde_json::json!({"type": "telemetry", "name": e["name"], "time_s": e["time_s"], "value": e["value"]})
                })
                .collect()
        } else {
            vec![j]
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod tests {
    use super::*;
    use kernel::bus::{CmdResponse, EventRecord};
    use kernel::packet::{TlmEntry, TlmPacket};
    use kernel::{Time, TimeBase, TlmValue, Value};

    fn id_of(name: &str) -> u32 {
        static DICT: std::sync::OnceLock<crate::dict::Dictionary> = std::sync::OnceLock::new();
        DICT.get_or_init(crate::dict::Dictionary::builtin)
            .channel_id(name)
            .unwrap()
    }

    fn tlm(entries: &[(&str, f64, TlmValue)]) -> Packet {
        let mut t = TlmPacket::default();
        for (n, s, v) in entries {
            t.entries
                .push(TlmEntry {
                    id: id_of(n),
                    time: Time::from_micros(TimeBase::Sim, (*s * 1e6) as u64),
                    value: *v,
                })
                .unwrap();
        }
        Packet::new(0, Time::from_micros(TimeBase::Sim, 0), Body::Telemetry(t))
    }

    fn scalar(x: f64) -> TlmValue {
        TlmValue::scalar(Value::F64(x))
    }

    #[test]
    fn telemetry_keeps_latest_value_unit_time_and_series() {
        let mut g = GroundState::new();
        for k in 0..20 {
            let t = 1.0 + k as f64 * 0.01;
            g.on_packet(
                &tlm(&[("reg.ALPHA_E_DEG", t, scalar(k as f64 * 0.1))]),
                t + 2.0,
            );
        }
        let c = g.channel("reg.ALPHA_E_DEG").unwrap();
        assert_eq!(c.unit, "deg");
        assert!((c.value[0] - 1.9).abs() < 1e-9);
        assert!((c.obt_s - 1.19).abs() < 1e-6);
        assert!((c.period_s.unwrap() - 0.01).abs() < 1e-3);
        assert_eq!(g.series("reg.ALPHA_E_DEG").unwrap().points.len(), 20);
        assert_eq!(c.value_text(), "1.9000");
    }

    #[test]
    fn structured_channels_are_kept_whole_and_flattened_into_series() {
        let mut g = GroundState::new();
        let v = TlmValue::of(&kernel::Pose {
            p: kernel::Vec3::new(0.1, 0.2, 0.3),
            q: kernel::Quat::default(),
        });
        g.on_packet(&tlm(&[("arm.TIP_POSE", 3.0, v)]), 3.0);
        let c = g.channel("arm.TIP_POSE").unwrap();
        assert_eq!(c.value.len(), 7);
        assert!(c.value_text().starts_with("[0.1000, 0.2000, 0.3000, 1"));
        assert_eq!(c.columns[2], "arm.TIP_POSE.p.z");
        assert_eq!(g.series("arm.TIP_POSE.p.z").unwrap().points[0], (3.0, 0.3));
        let conf = g.teleop.confirmed.unwrap();
        assert_eq!(conf.position_m, [0.1, 0.2, 0.3]);
        assert_eq!(g.teleop.confirmed_obt_s, Some(3.0));
    }

    #[test]
    fn age_and_staleness_follow_the_downlink_clock() {
        let mut g = GroundState::new();
        g.set_uplink_delay(Some(2.0));
        g.on_frame(Some(100.0), 102.0, 10.0);
        for k in 0..10 {
            let t = 5.0 + k as f64 * 0.01;
            g.on_packet(
                &tlm(&[
                    ("reg.ALPHA_E_DEG", t, scalar(0.0)),
                    (
                        "ctrl.NORMAL_FORCE",
                        if k < 2 { t } else { 5.01 },
                        scalar(3.0),
                    ),
                ]),
                10.0,
            );
        }
        // Force stopped at 5.01 and alpha went on to 5.09: not yet stale (floor 0.5 s).
        let a = g.channel("reg.ALPHA_E_DEG").unwrap().clone();
        assert!(!g.is_stale(&a));
        // One second later with nothing new: both lag by > 0.5 s.
        g.tick(11.0);
        let age = g.age_s(&a).unwrap();
        assert!((age - (1.0 + 2.0)).abs() < 1e-6, "{age}");
        assert!(g.is_stale(&a));
        assert_eq!(g.onboard_now(), Some(5.09 + 1.0 + 2.0));
        // Link: up 1 s after the last frame, down after the timeout.
        assert!(g.link_up());
        g.tick(16.0);
        assert!(!g.link_up());
        assert_eq!(g.since_last_frame_s(), Some(6.0));
    }

    #[test]
    fn on_change_channels_are_never_stale() {
        let mut g = GroundState::new();
        g.on_packet(
            &tlm(&[("ctrl.MODE", 1.0, TlmValue::scalar(Value::U8(3)))]),
            1.0,
        );
        g.on_packet(&tlm(&[("reg.ALPHA_E_DEG", 100.0, scalar(0.0))]), 100.0);
        let m = g.channel("ctrl.MODE").unwrap().clone();
        assert!(m.on_change);
        assert!(g.age_s(&m).unwrap() > 90.0);
        assert!(!g.is_stale(&m));
    }

    #[test]
    fn commands_go_through_their_stages_and_responses_match_by_seq_and_opcode() {
        let mut g = GroundState::new();
        g.set_uplink_delay(Some(2.5));
        let op = crate::client::encode_command("ctrl.STOP", &[], 7)
            .unwrap()
            .opcode;
        g.on_command_queued(7, op, &[], 10.0);
        assert_eq!(g.commands[0].stage(10.0), CommandStage::Queued);
        assert_eq!(g.commands[0].name, "ctrl.STOP");
        g.on_command_sent(7, 10.5);
        assert_eq!(g.commands[0].expected_on_board_s, Some(13.0));
        assert_eq!(g.commands[0].stage(11.0), CommandStage::Sent);
        assert_eq!(g.commands[0].stage(13.5), CommandStage::OnBoard);
        // A response for another seq does not match.
        g.on_response(8, op, CmdStatus::Ok, 14.0);
        assert_eq!(g.unmatched_responses, 1);
        let r = Packet::new(
            0,
            Time::from_micros(TimeBase::Sim, 0),
            Body::Response(CmdResponse {
                opcode: op,
                seq: 7,
                status: CmdStatus::ValidationError,
            }),
        );
        g.on_packet(&r, 15.5);
        let c = &g.commands[0];
        assert_eq!(
            c.stage(16.0),
            CommandStage::Responded(CmdStatus::ValidationError)
        );
        assert_eq!(c.round_trip_s(), Some(5.0));
        assert_eq!(g.link.frames_sent, 1);
        assert_eq!(g.last_round_trip_s(), Some(5.0));
    }

    #[test]
    fn without_a_known_delay_the_uplink_uses_the_measured_downlink_then_half_the_round_trip() {
        let mut g = GroundState::new();
        g.on_command(1, 0x4000, &[], 0.0);
        assert_eq!(g.commands[0].expected_on_board_s, None);
        g.on_response(1, 0x4000, CmdStatus::Ok, 3.0);
        assert_eq!(g.uplink_delay_s(), Some(1.5));
        g.on_frame(Some(50.0), 50.75, 4.0);
        assert_eq!(g.uplink_delay_s(), Some(0.75));
        g.on_command(2, 0x4000, &[], 5.0);
        assert_eq!(g.commands[1].expected_on_board_s, Some(5.75));
        assert_eq!(g.teleop.stop_effect_in_s, Some(0.75));
    }

    #[test]
    fn events_are_bounded_and_counted_by_severity() {
        let mut g = GroundState::with_config(Config {
            event_capacity: 3,
            ..Config::default()
        });
        for k in 0..5 {
            let sev = if k % 2 == 0 {
                Severity::WarningHi
            } else {
                Severity::ActivityLo
            };
            g.on_event(k as f64, sev, format!("x.E{k}"), "t".into(), k as f64);
        }
        assert_eq!(g.events.len(), 3);
        assert_eq!(g.events_dropped, 2);
        assert_eq!(g.events[0].name, "x.E2");
        assert_eq!(g.events_by_severity[Severity::WarningHi as usize], 3);
        assert_eq!(g.events_by_severity[Severity::ActivityLo as usize], 2);
    }

    #[test]
    fn an_event_packet_is_named_from_the_dictionary() {
        let mut g = GroundState::new();
        let (inst, ev) = instances()
            .iter()
            .find_map(|i| i.events.iter().find(|e| e.args.is_empty()).map(|e| (i, e)))
            .unwrap();
        let e = Packet::new(
            0,
            Time::from_micros(TimeBase::Sim, 0),
            Body::Event(EventRecord {
                id: inst.base + ev.local,
                severity: ev.severity,
                time: Time::from_micros(TimeBase::Sim, 2_500_000),
                args: Default::default(),
            }),
        );
        g.on_packet(&e, 4.0);
        let got = &g.events[0];
        assert_eq!(
            got.name,
            format!("{}.{}", inst.name, kernel::dictionary::screaming(ev.name))
        );
        assert_eq!(got.obt_s, 2.5);
        assert_eq!(got.severity, ev.severity);
    }

    #[test]
    fn series_are_bounded_and_filtered() {
        let mut g = GroundState::with_config(Config {
            series_capacity: 4,
            series_filter: Some(vec!["reg.ALPHA_E_DEG".into()]),
            ..Config::default()
        });
        for k in 0..10 {
            let t = k as f64;
            g.on_packet(
                &tlm(&[
                    ("reg.ALPHA_E_DEG", t, scalar(t)),
                    ("ctrl.NORMAL_FORCE", t, scalar(t)),
                ]),
                t,
            );
        }
        let s = g.series("reg.ALPHA_E_DEG").unwrap();
        assert_eq!(
            s.to_vec(),
            vec![(6.0, 6.0), (7.0, 7.0), (8.0, 8.0), (9.0, 9.0)]
        );
        assert_eq!(s.dropped, 6);
        assert!(g.series("ctrl.NORMAL_FORCE").is_none());
        // The latest value is kept regardless of the filter.
        assert!(g.channel("ctrl.NORMAL_FORCE").is_some());
    }

    #[test]
    fn a_frame_authenticated_elsewhere_measures_the_delay_and_feeds_its_packet() {
        let key = link::LinkKey::new([5u8; 32]);
        let mut buf = [0u8; kernel::packet::MAX_PACKET];
        let p = tlm(&[("reg.ALPHA_E_DEG", 1.0, scalar(0.5))]);
        let n = p.encode(&mut buf).unwrap();
        let mut f = link::FrameBuf::new();
        link::frame::seal(&key, link::Direction::Down, 1, 2_000_000, &buf[..n], &mut f).unwrap();
        let mut g = GroundState::new();
        g.on_accepted_frame(&f, Some(&p), 2_750_000, 9.0);
        assert!((g.link.one_way_delay_s.unwrap() - 0.75).abs() < 1e-9);
        assert_eq!(g.link.frames_received, 1);
        assert_eq!(g.channel("reg.ALPHA_E_DEG").unwrap().value, vec![0.5]);
        let pose = wam::kinematics::Pose::identity();
        let tp = TeleopPose::from(&pose);
        assert_eq!(tp.position_m, [0.0; 3]);
        assert!((tp.quat_wxyz[0] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn frames_through_the_receiver_count_accepted_rejected_and_delay() {
        let key = link::LinkKey::new([7u8; 32]);
        let mut rx = DownlinkReceiver::new(key.clone(), 60.0);
        let mut g = GroundState::new();
        let mut buf = [0u8; kernel::packet::MAX_PACKET];
        let p = tlm(&[("reg.ALPHA_E_DEG", 1.0, scalar(0.25))]);
        let n = p.encode(&mut buf).unwrap();
        let mut f = link::FrameBuf::new();
        let t0 = 1_700_000_000_000_000u64;
        link::frame::seal(&key, link::Direction::Down, 1, t0, &buf[..n], &mut f).unwrap();
        g.on_downlink_frame(&mut rx, &f, t0 + 1_500_000, 0.0);
        assert_eq!(g.link.frames_received, 1);
        assert!((g.link.one_way_delay_s.unwrap() - 1.5).abs() < 1e-6);
        assert_eq!(g.channel("reg.ALPHA_E_DEG").unwrap().value, vec![0.25]);
        // The same frame again: a replay.
        g.on_downlink_frame(&mut rx, &f, t0 + 1_600_000, 0.1);
        assert_eq!(g.link.rejected[Reject::Replay.index()], 1);
        // A corrupted one: bad MAC.
        let mut bad = f.clone();
        let last = bad.len() - 1;
        bad[last] ^= 1;
        g.on_downlink_frame(&mut rx, &bad, t0 + 1_600_000, 0.1);
        assert_eq!(g.link.rejected_total(), 2);
        assert_eq!(g.link.frames_received, 1);
    }
}
