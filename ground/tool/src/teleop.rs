//! Model-based teleoperation from the ground: operator motion as time-tagged segments
//! (the teleop player's [`teleop::Segment`], uplink data products on
//! [`topology::flight::MOTION_DATA_PORT`]) and a local predictive model of the cutter.
//!
//! [`TeleopModel`] is the predictive display's model (the monitor's teleoperation view
//! renders it): the last confirmed cutter pose from telemetry (`arm.TIP_POSE`, or the
//! WAM's nominal kinematics applied to `arm.Q`) at its on-board time, driven forward by
//! the segments sent (in the cutter frame, projected on the plate as registration
//! currently estimates it: `reg.NORMAL`), so that it moves at once while the robot follows
//! a one-way delay later. It knows each segment's state (sent, expected on board,
//! executing, executed) and when a stop takes effect.
//!
//! A script (`ground teleop --script FILE`), one line each:
//!
//! ```text
//! # comment
//! move DX DY DURATION [YAW_DEG]    # displacement (m) in the cutter frame over DURATION s
//! segment VX VY YAW_RATE DURATION  # the player's own terms: m/s, m/s, rad/s, s
//! wait DURATION                    # no motion for DURATION s (the player holds after its timeout)
//! stop                             # teleop.CLEAR when the script reaches it
//! ```

use crate::session::{Session, Wire};
use kernel::packet::DataPacket;
use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use serde_json::{Value as Json, json};
use std::time::Duration;
use teleop::Segment;
use wam::kinematics::{Pose, WamModel};

/// How far ahead of its on-board start a segment reaches the robot (s): the margin over
/// the one-way delay.
pub const LEAD_S: f64 = 0.5;

/// One line of a teleop script.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ScriptLine {
    /// Move at (vx, vy) m/s turning at yaw_rate rad/s for duration s.
    Segment {
        /// m/s along x_c.
        vx: f64,
        /// m/s along y_c.
        vy: f64,
        /// rad/s about z_c.
        yaw_rate: f64,
        /// s.
        duration_s: f64,
    },
    /// No motion for this long (s).
    Wait(f64),
    /// Stop: `teleop.CLEAR` now.
    Stop,
}

/// Parses a teleop script; errors name the line.
pub fn parse_script(text: &str) -> Result<Vec<ScriptLine>, String> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let body = raw.split('#').next().unwrap_or("").trim();
        if body.is_empty() {
            continue;
        }
        let t: Vec<&str> = body.split_whitespace().collect();
        let nums = |n: std::ops::RangeInclusive<usize>| -> Result<Vec<f64>, String> {
            let args = t.get(1..).unwrap_or_default();
            if !n.contains(&args.len()) {
                return Err(format!(
                    "line {line}: {} takes {} numbers",
                    t[0],
                    if n.start() == n.end() {
                        n.start().to_string()
                    } else {
                        format!("{} to {}", n.start(), n.end())
                    }
                ));
            }
            args.iter()
                .map(|a| {
                    a.parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| format!("line {line}: {a:?} is not a number"))
                })
                .collect()
        };
        let positive = |d: f64| {
            if d > 0.0 {
                Ok(d)
            } else {
                Err(format!("line {line}: the duration must be positive"))
            }
        };
        match t[0] {
            "move" => {
                let v = nums(3..=4)?;
                let d = positive(v[2])?;
                out.push(ScriptLine::Segment {
                    vx: v[0] / d,
                    vy: v[1] / d,
                    yaw_rate: v.get(3).copied().unwrap_or(0.0).to_radians() / d,
                    duration_s: d,
                });
            }
            "segment" => {
                let v = nums(4..=4)?;
                out.push(ScriptLine::Segment {
                    vx: v[0],
                    vy: v[1],
                    yaw_rate: v[2],
                    duration_s: positive(v[3])?,
                });
            }
            "wait" => out.push(ScriptLine::Wait(positive(nums(1..=1)?[0])?)),
            "stop" => {
                nums(0..=0)?;
                out.push(ScriptLine::Stop);
            }
            other => {
                return Err(format!(
                    "line {line}: unknown {other:?} (move, segment, wait, stop)"
                ));
            }
        }
    }
    Ok(out)
}

/// Where a segment is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentState {
    /// Sent, on its way (not yet on board).
    InFlight,
    /// On board, waiting for its time.
    OnBoard,
    /// Playing now.
    Executing,
    /// Its time is over (on board).
    Executed,
    /// Cleared by a stop before it played.
    Cancelled,
}

/// A segment the ground sent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannedSegment {
    /// The segment (on-board times).
    pub seg: Segment,
    /// When it was sent (on-board time, µs).
    pub sent_us: u64,
    /// When it reaches the robot (on-board time, µs): sent plus the one-way delay.
    pub arrives_us: u64,
}

/// The local predictive model of the cutter (see the module's documentation).
#[derive(Clone, Debug)]
pub struct TeleopModel {
    model: WamModel,
    segments: Vec<PlannedSegment>,
    confirmed: Option<(u64, Pose)>,
    /// The plate normal in the cutter frame, as registration estimates it.
    normal_c: Option<Vector3<f64>>,
    stop_us: Option<u64>,
}

impl Default for TeleopModel {
    fn default() -> Self {
        Self::new()
    }
}

impl TeleopModel {
    /// A model with the WAM's nominal kinematics and nothing confirmed yet.
    pub fn new() -> Self {
        Self {
            model: WamModel::nominal(),
            segments: Vec::new(),
            confirmed: None,
            normal_c: None,
            stop_us: None,
        }
    }

    /// Takes the latest confirmed state from the session's telemetry: the cutter pose
    /// (`arm.TIP_POSE`, else the nominal kinematics of `arm.Q`) and the plate normal
    /// (`reg.NORMAL`).
    pub fn update(&mut self, s: &Session) {
        if let Some((t, v)) = s.value("arm.TIP_POSE").filter(|(_, v)| v.len() == 7) {
            let q =
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[3], v[4], v[5], v[6]));
            self.confirm(
                (t * 1e6).round() as u64,
                Pose {
                    r: *q.to_rotation_matrix().matrix(),
                    p: Vector3::new(v[0], v[1], v[2]),
                },
            );
        } else if let Some((t, v)) = s.value("arm.Q").filter(|(_, v)| v.len() == 7) {
            let mut q: wam::kinematics::JointVector = [0.0; 7];
            q.copy_from_slice(v);
            let pose = self.model.fk(&q);
            self.confirm((t * 1e6).round() as u64, pose);
        }
        if let Some((_, n)) = s.value("reg.NORMAL").filter(|(_, v)| v.len() == 3) {
            let n = Vector3::new(n[0], n[1], n[2]);
            if n.norm() > 0.5 {
                self.normal_c = Some(n.normalize());
            }
        }
    }

    /// The robot's pose at on-board time `t_us`, as telemetry confirmed it.
    pub fn confirm(&mut self, t_us: u64, pose: Pose) {
        if self.confirmed.is_none_or(|(t, _)| t_us >= t) {
            self.confirmed = Some((t_us, pose));
        }
    }

    /// The plate normal in the cutter frame (unit), as registration estimates it.
    pub fn set_plate_normal(&mut self, n: Vector3<f64>) {
        self.normal_c = Some(n);
    }

    /// The last confirmed pose and its on-board time (µs).
    pub fn confirmed_pose(&self) -> Option<(u64, Pose)> {
        self.confirmed
    }

    /// Notes a segment sent at on-board time `sent_us`, reaching the robot at `arrives_us`.
    pub fn sent(&mut self, seg: Segment, sent_us: u64, arrives_us: u64) {
        self.segments.push(PlannedSegment {
            seg,
            sent_us,
            arrives_us,
        });
    }

    /// Notes a stop taking effect at on-board time `effective_us`: what would play after
    /// it does not.
    pub fn stop(&mut self, effective_us: u64) {
        self.stop_us = Some(effective_us);
    }

    /// When the stop sent takes effect (on-board time, µs), if one was sent.
    pub fn stop_effective_at(&self) -> Option<u64> {
        self.stop_us
    }

    /// Every segment sent, oldest first.
    pub fn segments(&self) -> &[PlannedSegment] {
        &self.segments
    }

    /// The segments not yet confirmed executed: those ending after the last confirmed
    /// telemetry (all of them before any), and not cancelled by a stop.
    pub fn segments_in_flight(&self) -> Vec<PlannedSegment> {
        let t = self.confirmed.map_or(0, |(t, _)| t);
        self.segments
            .iter()
            .filter(|p| p.seg.end_us() > t && self.stop_us.is_none_or(|s| p.seg.t_start_us < s))
            .copied()
            .collect()
    }

    /// A segment's state at on-board time `now_us`.
    pub fn state(&self, p: &PlannedSegment, now_us: u64) -> SegmentState {
        if self.stop_us.is_some_and(|s| p.seg.t_start_us >= s) {
            SegmentState::Cancelled
        } else if now_us < p.arrives_us {
            SegmentState::InFlight
        } else if now_us < p.seg.t_start_us {
            SegmentState::OnBoard
        } else if now_us < p.seg.end_us() {
            SegmentState::Executing
        } else {
            SegmentState::Executed
        }
    }

    /// The commanded motion at on-board time `t_us`: (vx, vy, yaw_rate).
    fn motion_at(&self, t_us: u64) -> (f64, f64, f64) {
        if self.stop_us.is_some_and(|s| t_us >= s) {
            return (0.0, 0.0, 0.0);
        }
        self.segments
            .iter()
            .rev()
            .find(|p| p.seg.t_start_us <= t_us && t_us < p.seg.end_us())
            .map_or((0.0, 0.0, 0.0), |p| (p.seg.vx, p.seg.vy, p.seg.yaw_rate))
    }

    /// The predicted cutter pose at on-board time `now_us`: the last confirmed pose driven
    /// by the segments from its time to `now_us` (10 ms steps), the motion kept in the
    /// plate's plane as registration estimates it. `None` before anything is confirmed.
    pub fn predicted_pose(&self, now_us: u64) -> Option<Pose> {
        let (t0, mut pose) = self.confirmed?;
        let step = 10_000u64;
        let mut t = t0;
        while t < now_us {
            let dt_us = step.min(now_us - t);
            let dt = dt_us as f64 * 1e-6;
            let (vx, vy, yaw) = self.motion_at(t);
            let mut v = Vector3::new(vx, vy, 0.0);
            if let Some(n) = self.normal_c {
                v -= n * v.dot(&n);
            }
            pose.p += pose.r * v * dt;
            if yaw != 0.0 {
                let z: Unit<Vector3<f64>> = Unit::new_normalize(pose.r.column(2).into_owned());
                let rot: Matrix3<f64> = *Rotation3::from_axis_angle(&z, yaw * dt).matrix();
                pose.r = rot * pose.r;
            }
            t += dt_us;
        }
        Some(pose)
    }
}

/// What became of one script segment.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentReport {
    /// Its index in the script's segments.
    pub index: usize,
    /// The segment.
    pub seg: Segment,
    /// When it went up (on-board time, s).
    pub sent_s: f64,
    /// When it reaches the robot (on-board time, s).
    pub arrives_s: f64,
}

/// What a script run did.
#[derive(Clone, Debug, PartialEq)]
pub struct ScriptReport {
    /// Every segment sent.
    pub segments: Vec<SegmentReport>,
    /// When the stop took effect (on-board time, s), if the script stopped.
    pub stop_effective_s: Option<f64>,
    /// The one-way delay used (s).
    pub delay_s: f64,
    /// When the player started the stream, on board (`teleop.STREAM_STARTED`), s.
    pub stream_started_s: Option<f64>,
    /// Predicted minus confirmed cutter position at the end (m), when both are known.
    pub prediction_error_m: Option<f64>,
}

impl ScriptReport {
    /// The report as JSON.
    pub fn json(&self) -> Json {
        json!({
            "segments": self.segments.len(),
            "first_sent_s": self.segments.first().map(|s| s.sent_s),
            "first_arrives_s": self.segments.first().map(|s| s.arrives_s),
            "first_executes_s": self.segments.first().map(|s| s.seg.t_start_us as f64 * 1e-6),
            "last_ends_s": self.segments.last().map(|s| s.seg.end_us() as f64 * 1e-6),
            "stop_effective_s": self.stop_effective_s,
            "one_way_delay_s": self.delay_s,
            "stream_started_s": self.stream_started_s,
            "prediction_error_m": self.prediction_error_m,
        })
    }
}

fn data(seg: &Segment) -> Option<DataPacket> {
    teleop::encode_segment(topology::flight::MOTION_DATA_PORT, seg)
}

/// One item of a motion plan: a segment (on-board times) or a stop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlanItem {
    /// A segment to send ahead of its time.
    Segment(Segment),
    /// `teleop.CLEAR`, sent once every segment before it went.
    Stop,
}

/// The plan of a script whose first segment starts at on-board time `t0_us`: segments
/// back to back (a `wait` leaves a gap), the last one marked `last`.
pub fn plan_script(script: &[ScriptLine], t0_us: u64) -> Vec<PlanItem> {
    let n = script
        .iter()
        .filter(|l| matches!(l, ScriptLine::Segment { .. }))
        .count();
    let mut t = t0_us;
    let mut k = 0;
    let mut out = Vec::new();
    for line in script {
        match *line {
            ScriptLine::Segment {
                vx,
                vy,
                yaw_rate,
                duration_s,
            } => {
                let seg = Segment {
                    t_start_us: t,
                    duration_us: (duration_s * 1e6).round() as u64,
                    vx,
                    vy,
                    yaw_rate,
                    last: k + 1 == n,
                };
                t = seg.end_us();
                k += 1;
                out.push(PlanItem::Segment(seg));
            }
            ScriptLine::Wait(d) => t += (d * 1e6).round() as u64,
            ScriptLine::Stop => {
                out.push(PlanItem::Stop);
                break;
            }
        }
    }
    out
}

/// Plays a script: the first segment one [`LEAD_S`] plus the one-way delay after now on
/// board, then [`run_plan`].
pub fn run_script(
    s: &mut Session,
    wire: &mut dyn Wire,
    script: &[ScriptLine],
    model: &mut TeleopModel,
    timeout_s: f64,
    progress: &mut dyn FnMut(&str),
) -> Result<ScriptReport, String> {
    if !s.await_link(wire, 10.0) {
        return Err("no downlink: the flight clock is unknown".into());
    }
    let delay_us = s.one_way_delay_us().unwrap_or(0);
    let now = s.on_board_us(wire.now_us()).unwrap_or(0);
    let t0 = (now + delay_us + (LEAD_S * 1e6) as u64).div_ceil(1000) * 1000;
    run_plan(
        s,
        wire,
        &plan_script(script, t0),
        model,
        timeout_s,
        progress,
    )
}

/// Plays a plan: each segment sent when it would reach the robot [`LEAD_S`] before its
/// on-board time (at once if that is past), the model told of each, `progress` told when
/// each will execute; a stop sent when reached, with when it takes effect. Ends when
/// telemetry confirms the last segment's end (or the stop), or `timeout_s` after that
/// should have happened.
pub fn run_plan(
    s: &mut Session,
    wire: &mut dyn Wire,
    plan: &[PlanItem],
    model: &mut TeleopModel,
    timeout_s: f64,
    progress: &mut dyn FnMut(&str),
) -> Result<ScriptReport, String> {
    if !s.await_link(wire, 10.0) {
        return Err("no downlink: the flight clock is unknown".into());
    }
    let delay_us = s.one_way_delay_us().unwrap_or(0);
    let lead_us = (LEAD_S * 1e6) as u64;
    let on_board_now = |s: &Session, w: &mut dyn Wire| s.on_board_us(w.now_us()).unwrap_or(0);
    let first_event = s.events.len();
    model.update(s);
    // The model as it stood before the motion: predicted forward at the end and compared
    // with what telemetry confirms (model against sensor).
    let before = model.clone();
    let mut reports = Vec::new();
    let mut stop_effective_s = None;
    let mut end_us = 0;
    for item in plan {
        match *item {
            PlanItem::Segment(seg) => {
                let send_at = seg.t_start_us.saturating_sub(delay_us + lead_us);
                while on_board_now(s, wire) < send_at {
                    s.pump(wire, Duration::from_millis(5));
                    model.update(s);
                }
                let d = data(&seg).ok_or("segment does not encode")?;
                s.send_data(wire, d)?;
                let now = on_board_now(s, wire);
                model.sent(seg, now, now + delay_us);
                progress(&format!(
                    "segment {}: sent at on-board {:.3} s, on board at {:.3} s, executes {:.3} .. {:.3} s",
                    reports.len() + 1,
                    now as f64 * 1e-6,
                    (now + delay_us) as f64 * 1e-6,
                    seg.t_start_us as f64 * 1e-6,
                    seg.end_us() as f64 * 1e-6
                ));
                reports.push(SegmentReport {
                    index: reports.len(),
                    seg,
                    sent_s: now as f64 * 1e-6,
                    arrives_s: (now + delay_us) as f64 * 1e-6,
                });
                end_us = seg.end_us();
            }
            PlanItem::Stop => {
                let sent = s
                    .send_command(wire, "teleop.CLEAR", &[])
                    .map_err(|e| e.to_string())?;
                let eff = s.on_board_us(sent.expected_on_board_us).unwrap_or(0);
                model.stop(eff);
                end_us = eff;
                stop_effective_s = Some(eff as f64 * 1e-6);
                progress(&format!(
                    "stop: sent; takes effect on board at {:.3} s (in {:.3} s)",
                    eff as f64 * 1e-6,
                    delay_us as f64 * 1e-6
                ));
                let got = s.await_response(wire, &sent, timeout_s);
                let st = got.as_ref().and_then(|c| c.response).map(|r| r.0);
                progress(&format!(
                    "stop: {} (round trip {:.3} s)",
                    st.map_or("NO_RESPONSE", kernel::CmdStatus::name),
                    got.and_then(|c| c.round_trip_s()).unwrap_or(f64::NAN)
                ));
                break;
            }
        }
    }
    // Until telemetry confirms the end (or the stop).
    let give_up = wire.now_us()
        + (timeout_s * 1e6) as u64
        + end_us.saturating_sub(on_board_now(s, wire))
        + 2 * delay_us;
    while model
        .confirmed_pose()
        .is_none_or(|(c, _)| c < end_us + 200_000)
        && wire.now_us() < give_up
    {
        s.pump(wire, Duration::from_millis(10));
        model.update(s);
    }
    let stream_started_s = s.events[first_event..]
        .iter()
        .find(|e| e.name == "teleop.STREAM_STARTED")
        .map(|e| e.time_s);
    let mut ahead = before;
    for r in &reports {
        ahead.sent(r.seg, 0, 0);
    }
    if let Some(t) = model.stop_effective_at() {
        ahead.stop(t);
    }
    let prediction_error_m = model.confirmed_pose().and_then(|(c, pose)| {
        let p = ahead.predicted_pose(c)?;
        Some((p.p - pose.p).norm())
    });
    Ok(ScriptReport {
        segments: reports,
        stop_effective_s,
        delay_s: delay_us as f64 * 1e-6,
        stream_started_s,
        prediction_error_m,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn scripts_parse_and_bad_lines_are_named() {
        let s =
            parse_script("# x\nmove 0.01 0 1\nsegment 0 0.01 0 2 # y\nwait 0.5\nstop\n").unwrap();
        assert_eq!(s.len(), 4);
        assert_eq!(
            s[0],
            ScriptLine::Segment {
                vx: 0.01,
                vy: 0.0,
                yaw_rate: 0.0,
                duration_s: 1.0
            }
        );
        assert!(parse_script("move 1 2\n").unwrap_err().contains("line 1"));
        assert!(parse_script("\njump 1\n").unwrap_err().contains("line 2"));
        assert!(
            parse_script("move 1 0 0\n")
                .unwrap_err()
                .contains("positive")
        );
    }

    #[test]
    fn the_model_moves_the_confirmed_pose_by_the_segments_and_stops_at_the_stop() {
        let mut m = TeleopModel::new();
        assert!(m.predicted_pose(0).is_none());
        m.confirm(1_000_000, Pose::identity());
        let seg = |t: u64, vx: f64| Segment {
            t_start_us: t,
            duration_us: 1_000_000,
            vx,
            vy: 0.0,
            yaw_rate: 0.0,
            last: false,
        };
        m.sent(seg(2_000_000, 0.01), 0, 1_500_000);
        m.sent(seg(3_000_000, 0.02), 0, 2_500_000);
        let x = |m: &TeleopModel, t| m.predicted_pose(t).unwrap().p.x;
        assert!((x(&m, 2_000_000) - 0.0).abs() < 1e-12);
        assert!((x(&m, 3_000_000) - 0.01).abs() < 1e-9);
        assert!((x(&m, 4_000_000) - 0.03).abs() < 1e-9);
        assert_eq!(m.segments_in_flight().len(), 2);
        assert_eq!(m.state(&m.segments()[0], 1_000_000), SegmentState::InFlight);
        assert_eq!(
            m.state(&m.segments()[0], 2_500_000),
            SegmentState::Executing
        );
        // A stop at 3.5 s: half the second segment.
        m.stop(3_500_000);
        assert_eq!(m.stop_effective_at(), Some(3_500_000));
        assert!((x(&m, 4_000_000) - 0.02).abs() < 1e-9);
        // Telemetry confirms a later pose: the first segment is no longer in flight.
        m.confirm(3_100_000, Pose::identity());
        assert_eq!(m.segments_in_flight().len(), 1);
        // The plate normal along x_c: motion along x_c is kept in the plate (none).
        m.set_plate_normal(Vector3::new(1.0, 0.0, 0.0));
        assert!(m.predicted_pose(3_400_000).unwrap().p.x.abs() < 1e-12);
    }
}
