//! The monitor over a ground [`Session`]: what the session authenticated feeds the
//! [`GroundState`] (its journal: frames accepted and refused, commands and frames sent,
//! the ground's own warnings such as a dictionary mismatch, the test bed's truth beside
//! the link), and the operator's actions go up through the session: a jog as a teleop
//! segment driven through the predictive [`TeleopModel`] (the teleoperation view shows
//! the predicted pose and the segments in flight with their execution times), the stop
//! as `teleop.CLEAR` and `ctrl.STOP`, announced with when it takes effect on board.
//!
//! [`SessionMonitor`] holds the part that does not own the session (the demo drives its
//! session itself and calls it); [`SessionLink`] owns a session and its wire (`ground
//! monitor`, over [`LcmWire`](crate::session::LcmWire)).

use super::{JogAxis, MonitorLink, OperatorAction};
use crate::session::{Happening, Session, Wire};
use crate::state::{GroundState, SegmentState, SegmentView, TeleopPose};
use crate::teleop::{LEAD_S, TeleopModel};
use kernel::Severity;
use std::time::Duration;

/// How fast a jog moves the cutter (m/s).
pub const JOG_SPEED_M_S: f64 = 0.01;

/// The monitor's side of a session it does not own: feeds a state from the session's
/// journal and carries out the operator's actions.
#[derive(Debug, Default)]
pub struct SessionMonitor {
    /// The predictive model (jogs sent from the monitor).
    pub model: TeleopModel,
    labels: Vec<String>,
    checked_dictionary: bool,
    teleop_at_us: u64,
}

fn ground_s(us: u64) -> f64 {
    us as f64 * 1e-6
}

impl SessionMonitor {
    /// A monitor for session `s` (turns its journal on).
    pub fn new(s: &mut Session) -> Self {
        s.set_journal(true);
        Self::default()
    }

    /// Feeds `state` with what happened on `s` since the last call, and updates the
    /// teleoperation view for ground time `now_us`.
    pub fn feed(&mut self, s: &mut Session, state: &mut GroundState, now_us: u64) {
        if let Some(d) = s.configured_delay_us {
            state.set_uplink_delay(Some(d as f64 * 1e-6));
        }
        for h in s.take_journal() {
            match h {
                Happening::Accepted {
                    bytes,
                    packet,
                    now_us,
                } => state.on_accepted_frame(&bytes, packet.as_deref(), now_us, ground_s(now_us)),
                Happening::Rejected { reason, now_us } => state.on_reject(reason, ground_s(now_us)),
                Happening::Sent {
                    command: Some((seq, opcode, args)),
                    now_us,
                } => {
                    state.on_command(seq, opcode, &args, ground_s(now_us));
                    // Named by the session's dictionary (parameter commands included).
                    if let Some(c) = state.commands.back_mut().filter(|c| c.seq == seq) {
                        c.name = s.dict.command_name(opcode);
                    }
                }
                Happening::Sent {
                    command: None,
                    now_us,
                } => state.on_frame_sent(ground_s(now_us)),
                Happening::Data { packet, now_us } => {
                    // Segments sent by anyone on the session (the demo's operator, a
                    // script) drive the model too; the monitor's own jogs are in it.
                    if packet.port == topology::flight::MOTION_DATA_PORT {
                        if let (Some(seg), Some(sent)) =
                            (teleop::decode_segment(&packet), s.on_board_us(now_us))
                        {
                            if !self.model.segments().iter().any(|p| p.seg == seg) {
                                let d = s.one_way_delay_us().unwrap_or(0);
                                self.model.sent(seg, sent, sent + d);
                                self.labels.push(format!(
                                    "op {:+.1} {:+.1} mm/s",
                                    seg.vx * 1e3,
                                    seg.vy * 1e3
                                ));
                            }
                        }
                    }
                }
                Happening::Side {
                    channel,
                    bytes,
                    now_us,
                } => {
                    if channel == crate::plot::TRUTH_CHANNEL {
                        crate::plot::feed_truth(state, &bytes, ground_s(now_us));
                    }
                }
                Happening::Warning { name, text, time_s } => {
                    state.on_event(time_s, Severity::WarningHi, name, text, state.now_s)
                }
            }
        }
        if !self.checked_dictionary && s.dictionary_matches() == Some(true) {
            self.checked_dictionary = true;
            state.on_event(
                state.onboard_now().unwrap_or(0.0),
                Severity::ActivityLo,
                "ground.DICTIONARY_MATCHES".into(),
                format!(
                    "the flight software's dictionary matches {} (hash {:08x})",
                    s.dict.source, s.dict.hash
                ),
                state.now_s,
            );
        }
        state.tick(ground_s(now_us));
        // When a stop sent now takes effect: the session knows the flight clock's
        // offset and the delay better than the state's estimate of on-board time.
        if let (Some(now), Some(d)) = (s.on_board_us(now_us), s.one_way_delay_us()) {
            state.teleop.stop_effect_obt_s = Some((now + d) as f64 * 1e-6);
            state.teleop.stop_effect_in_s = Some(d as f64 * 1e-6);
        }
        // The teleoperation view: ten times a second is enough for the eye.
        if now_us >= self.teleop_at_us {
            self.teleop_at_us = now_us + 100_000;
            self.update_teleop(s, state, now_us);
        }
    }

    fn update_teleop(&mut self, s: &Session, state: &mut GroundState, now_us: u64) {
        self.model.update(s);
        let Some(now) = s.on_board_us(now_us) else {
            return;
        };
        let tv = &mut state.teleop;
        tv.predicted = self
            .model
            .predicted_pose(now)
            .as_ref()
            .map(TeleopPose::from);
        tv.segments = self
            .model
            .segments()
            .iter()
            .enumerate()
            .filter(|(_, p)| {
                p.seg.end_us() + 2_000_000 > now
                    && self
                        .model
                        .confirmed_pose()
                        .is_none_or(|(c, _)| p.seg.end_us() > c)
            })
            .map(|(i, p)| SegmentView {
                id: i as u32 + 1,
                label: self.labels.get(i).cloned().unwrap_or_default(),
                state: match self.model.state(p, now) {
                    crate::teleop::SegmentState::InFlight => SegmentState::Sent,
                    crate::teleop::SegmentState::OnBoard => SegmentState::OnBoard,
                    crate::teleop::SegmentState::Executing => SegmentState::Executing,
                    crate::teleop::SegmentState::Executed => SegmentState::Executed,
                    crate::teleop::SegmentState::Cancelled => SegmentState::Cancelled,
                },
                executes_obt_s: p.seg.t_start_us as f64 * 1e-6,
                duration_s: p.seg.duration_us as f64 * 1e-6,
                target: self
                    .model
                    .predicted_pose(p.seg.end_us())
                    .as_ref()
                    .map(TeleopPose::from)
                    .unwrap_or_default(),
            })
            .collect();
        // What is still to come first (soonest at the top), then what has played.
        tv.segments.sort_by(|a, b| {
            let done = |v: &SegmentView| {
                matches!(v.state, SegmentState::Executed | SegmentState::Cancelled)
            };
            (done(a), a.executes_obt_s)
                .partial_cmp(&(done(b), b.executes_obt_s))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let end = self
            .model
            .segments()
            .iter()
            .map(|p| p.seg.end_us())
            .max()
            .unwrap_or(0);
        tv.path_ahead = (0..)
            .map(|k| now + k * 250_000)
            .take_while(|t| *t <= end)
            .take(40)
            .filter_map(|t| self.model.predicted_pose(t))
            .map(|p| [p.p.x, p.p.y, p.p.z])
            .collect();
    }

    /// Carries out one action on `s` over `wire`; a message for the operator.
    pub fn act(
        &mut self,
        s: &mut Session,
        wire: &mut dyn Wire,
        state: &mut GroundState,
        action: OperatorAction,
    ) -> String {
        let msg = match action {
            OperatorAction::Quit => String::new(),
            OperatorAction::Stop => self.stop(s, wire),
            OperatorAction::Jog { axis, step_m } => self.jog(s, wire, axis, step_m),
        };
        let now = wire.now_us();
        self.feed(s, state, now);
        self.update_teleop(s, state, now);
        msg
    }

    fn stop(&mut self, s: &mut Session, wire: &mut dyn Wire) -> String {
        let mut out = Vec::new();
        let mut eff = None;
        for name in ["teleop.CLEAR", "ctrl.STOP"] {
            match s.send_command(wire, name, &[]) {
                Ok(c) => {
                    eff = s.on_board_us(c.expected_on_board_us);
                    out.push(name.to_string());
                }
                Err(e) => out.push(format!("{name} not sent: {e}")),
            }
        }
        if let Some(e) = eff {
            self.model.stop(e);
        }
        format!(
            "STOP ({}): takes effect on board at {} (in {:.1} s)",
            out.join(", "),
            eff.map_or("-".into(), |e| format!("{:.1} s", e as f64 * 1e-6)),
            s.one_way_delay_s()
        )
    }

    fn jog(&mut self, s: &mut Session, wire: &mut dyn Wire, axis: JogAxis, step_m: f64) -> String {
        let (vx, vy) = match axis {
            JogAxis::X => (1.0, 0.0),
            JogAxis::Y => (0.0, 1.0),
            JogAxis::Z => {
                return "z is the plate normal, held by the force controller: set the force (ctrl.SET_FORCE) instead".into();
            }
        };
        let Some(now) = s.on_board_us(wire.now_us()) else {
            return "jog: no downlink yet (the flight clock is unknown)".into();
        };
        let delay = s.one_way_delay_us().unwrap_or(0);
        let duration_us = ((step_m.abs() / JOG_SPEED_M_S).max(0.1) * 1e3).round() as u64 * 1000;
        let speed = step_m.signum() * step_m.abs() / (duration_us as f64 * 1e-6);
        // After what is queued (a stop ends the queue), one lead after it can arrive.
        let earliest = now + delay + (LEAD_S * 1e6) as u64;
        let after = self
            .model
            .segments()
            .iter()
            .filter(|p| {
                self.model
                    .stop_effective_at()
                    .is_none_or(|st| p.seg.t_start_us < st)
            })
            .map(|p| p.seg.end_us())
            .max()
            .unwrap_or(0);
        let t0 = earliest.max(after).div_ceil(1000) * 1000;
        let seg = teleop::Segment {
            t_start_us: t0,
            duration_us,
            vx: vx * speed,
            vy: vy * speed,
            yaw_rate: 0.0,
            last: true,
        };
        let Some(d) = teleop::encode_segment(topology::flight::MOTION_DATA_PORT, &seg) else {
            return "jog: the segment does not encode".into();
        };
        if let Err(e) = s.send_data(wire, d) {
            return format!("jog not sent: {e}");
        }
        let sent = s.on_board_us(wire.now_us()).unwrap_or(now);
        // A new jog after a stop: the stop is behind it.
        if self.model.stop_effective_at().is_some_and(|st| st <= t0) {
            self.model = {
                let mut m = TeleopModel::new();
                m.update(s);
                m
            };
            self.labels.clear();
        }
        self.model.sent(seg, sent, sent + delay);
        let label = format!(
            "{}{} {:.1} mm",
            if step_m >= 0.0 { "+" } else { "-" },
            if axis == JogAxis::X { "x" } else { "y" },
            step_m.abs() * 1e3
        );
        self.labels.push(label.clone());
        format!(
            "jog {label}: on board at {:.1} s, executes {:.1} .. {:.1} s (in {:.1} s)",
            (sent + delay) as f64 * 1e-6,
            t0 as f64 * 1e-6,
            seg.end_us() as f64 * 1e-6,
            t0.saturating_sub(now) as f64 * 1e-6
        )
    }
}

/// A [`MonitorLink`] that owns a session and its wire (`ground monitor`).
pub struct SessionLink<W: Wire> {
    /// The session.
    pub session: Session,
    /// Its wire.
    pub wire: W,
    /// The monitor's side of it.
    pub monitor: SessionMonitor,
}

impl<W: Wire> std::fmt::Debug for SessionLink<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SessionLink")
            .field("session", &self.session)
            .finish_non_exhaustive()
    }
}

impl<W: Wire> SessionLink<W> {
    /// The monitor's link over `session` on `wire`.
    pub fn new(mut session: Session, wire: W) -> Self {
        let monitor = SessionMonitor::new(&mut session);
        Self {
            session,
            wire,
            monitor,
        }
    }
}

impl<W: Wire> MonitorLink for SessionLink<W> {
    fn poll(&mut self, state: &mut GroundState, wait: Duration) {
        self.session.pump(&mut self.wire, wait);
        let now = self.wire.now_us();
        self.monitor.feed(&mut self.session, state, now);
    }

    fn act(&mut self, action: OperatorAction, state: &mut GroundState) -> String {
        self.monitor
            .act(&mut self.session, &mut self.wire, state, action)
    }
}
