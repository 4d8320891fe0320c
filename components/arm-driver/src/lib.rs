//! The arm driver: the Barrett WAM at joint level, as a passive flight component.
//!
//! Its hardware side is a port pair: [`JointFeedback`] in (`on_feedback`, from the WAM's
//! driver or the simulator) and [`JointCmd`] out ([`ArmDriverOut::Command`](variant@ArmDriverOut::Command)). Its flight side
//! takes the controller's [`JointTarget`] (`on_target`) and sends the [`ArmState`] (the
//! measured joints, the cutter and sensor poses by forward kinematics of the nominal model,
//! the tip Jacobian) on ports 0, 1 and 2 every cycle.
//!
//! Each cycle (1 kHz) has two halves, two members of the rate group, so that a reading
//! becomes a command in the same cycle (libbarrett's read, compute, write): between them
//! run the F/T sensor and the controller.
//!
//! [`Component::schedule`], the reading half, right after the hardware:
//! 1. the feedback is checked: NaN or infinite values, or a sample counter that has not
//!    advanced for `STALE_CYCLES` cycles (the watchdog), are a fault;
//! 2. the arm state is sent on ports 0, 1, 2, `valid` only when the feedback is good and the
//!    driver is not faulted (its `q_cmd`: the command the hardware applied this cycle).
//!
//! [`ArmDriver::actuate`], the command half, after the controller (`arm.actuate` in the
//! topology's rate group):
//! 3. the goal is chosen by mode: *disabled* or *faulted* -> hold (the measured position when
//!    the hold began); *homing* -> the home pose; *enabled* -> the latest target, clamped into
//!    the soft joint limits (the model's limits minus `MARGIN_RAD`), with a `JointLimit` event
//!    when a joint starts being clamped. A NaN or infinite target is a fault;
//! 4. the command steps from the last command towards the goal by at most
//!    `MAX_SPEED_RAD_S * 1 ms` per joint (the joint speed limit) and is sent to the hardware
//!    (which applies it at its next cycle); homing ends when the pose is reached.
//!
//! A fault latches: the driver holds until `ENABLE` clears it (refused while the feedback is
//! still bad). Nothing here allocates, panics or loops without bound.

// An index out of bounds or a truncating cast is a latent panic or a silent wrong value on
// the run path: each one left is allowed where it is, with the reason it cannot fail.
#![warn(clippy::indexing_slicing, clippy::cast_possible_truncation)]

use kernel::component::{CmdReply, CmdToken, Ctx, PortNum};
use kernel::{CmdStatus, Component, ComponentKind, Pose, Quat, Vec3};
use wam::{ArmState, JointCmd, JointFeedback, JointTarget, Joints, N_JOINTS, all_finite};

pub mod model {
    //! The nominal kinematic model (from `wam`, shared with the controller), imported in this one place.
    pub use wam::kinematics::{HOME, JointLimit, WamModel};
}

use model::{HOME, WamModel};

/// The driver's cycle (s): it runs in the 1 kHz rate group.
pub const CYCLE_S: f64 = 1e-3;

kernel::commands! {
    /// Commands of the arm driver.
    pub enum ArmDriverCmd {
        /// Enables the drive: clears a latched fault and accepts targets again (targets sent
        /// before are dropped; the arm holds where it is commanded until a new one arrives).
        /// EXECUTION_ERROR while the feedback is still NaN or stale.
        Enable = 0x00 {},
        /// Disables the drive: holds the measured position and ignores targets.
        Disable = 0x01 {},
        /// Moves every joint at `speed_rad_s` (at most the speed limit) to the home pose
        /// (clamped into the soft limits). Answers OK when there, EXECUTION_ERROR if a fault,
        /// a DISABLE or the time-out ends it first. Needs the drive enabled and not faulted.
        Home = 0x02 { speed_rad_s: f64 [0.0, 4.0, "rad/s"] },
    }
}

kernel::events! {
    /// Events of the arm driver.
    pub enum ArmDriverEvent {
        /// The drive was enabled (a latched fault, if any, is cleared).
        Enabled = 0x00 {} ActivityHi "arm enabled",
        /// The drive was disabled: it holds the measured position.
        Disabled = 0x01 {} ActivityHi "arm disabled: holding position",
        /// A fault latched (reason: 1 NaN/inf feedback, 2 stale feedback, 3 NaN/inf target):
        /// the driver holds the last good position until ENABLE.
        Fault = 0x02 { reason: u8 } WarningHi "arm fault (reason {}): holding position",
        /// The target of a joint (1..7) went beyond its soft limit and is clamped.
        JointLimit = 0x03 { joint: u8, q: f64 } WarningLo "joint {} target {} rad clamped at its soft limit" throttle 20,
        /// Homing started.
        HomeStarted = 0x04 { speed_rad_s: f64 } ActivityHi "homing at {} rad/s",
        /// The home pose was reached.
        HomeDone = 0x05 {} ActivityHi "home pose reached",
        /// Homing ended early (reason: 1 disabled, 2 fault, 3 time-out).
        HomeAborted = 0x06 { reason: u8 } WarningLo "homing aborted (reason {})",
        /// The soft-limit margin or the joint speed limit changed (by their parameters).
        LimitsSet = 0x07 { margin_rad: f64, max_speed_rad_s: f64 } ActivityHi "limits set: margin {} rad, speed {} rad/s",
    }
}

kernel::telemetry! {
    /// Telemetry of the arm driver.
    pub enum ArmDriverTlm {
        /// Measured joint positions, joints 1..7.
        Q = 0x00: [f64; 7] in "rad",
        /// Cutter tip pose in the base frame (nominal FK): position (m) and orientation
        /// (unit quaternion, w >= 0).
        TipPose = 0x07: Pose in "m",
        /// The drive is enabled and accepting targets.
        Enabled = 0x0A: bool [on_change],
        /// A fault is latched.
        Faulted = 0x0B: bool [on_change],
        /// Faults latched since start.
        FaultCount = 0x0C: u32 [on_change],
        /// Times a joint's target started being clamped at a soft limit.
        LimitHits = 0x0D: u32 [on_change],
        /// Cycles whose feedback repeated the previous sample counter.
        StaleCount = 0x0E: u32 [on_change],
        /// Mode: 0 disabled, 1 enabled, 2 homing.
        Mode = 0x0F: u8 [on_change],
    }
}

kernel::params! {
    /// Parameters of the arm driver.
    pub enum ArmDriverParam {
        /// Soft joint limits: the model's limits moved inwards by this margin.
        MarginRad = 0x00: f64 = 0.05, range(0.0, 1.0) in "rad",
        /// Joint speed limit: the largest step of the command per cycle is this times 1 ms.
        MaxSpeedRadS = 0x01: f64 = 1.0, range(0.01, 4.0) in "rad/s",
        /// The watchdog trips when the feedback's counter has not advanced for this many cycles.
        StaleCycles = 0x02: u32 = 5, range(1, 1000),
        /// Homing is done when every measured joint is this close to the home pose.
        HomeToleranceRad = 0x03: f64 = 0.01, range(0.0005, 0.2) in "rad",
        /// Time allowed for homing beyond the move's duration before it is aborted.
        HomeSettleS = 0x04: f64 = 5.0, range(0.1, 60.0) in "s",
    }
}

kernel::ports! {
    impl ArmDriver {
        sched [schedule, actuate],
        inputs {
            /// The latest encoder reading (hardware side).
            sync on_feedback: JointFeedback [1],
            /// Where the joints should go (controller side).
            sync on_target: JointTarget [1],
        }
        /// Output ports of the arm driver.
        // Port values travel by copy through the outbox; boxing the state would allocate each cycle.
        #[allow(clippy::large_enum_variant)]
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs ArmDriverOut {
            /// To the hardware: the servo set-points, every cycle once a good feedback came.
            Command: JointCmd [1],
            /// The arm state, every cycle (sent once; the topology fans it out to the F/T
            /// sensor, the controller and the registration by reference).
            State: ArmState [1],
        }
    }
}

/// Number of `State` output ports.
pub const N_STATE_PORTS: usize = 1;

/// The driver's mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Holding the position measured when disabled; targets ignored.
    Disabled = 0,
    /// Following targets (unless faulted).
    Enabled = 1,
    /// Moving to the home pose; targets ignored.
    Homing = 2,
}

/// Why the driver faulted (the `Fault` event's `reason`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultReason {
    /// The feedback holds a NaN or an infinity.
    FeedbackNotFinite = 1,
    /// The feedback's sample counter stopped advancing.
    FeedbackStale = 2,
    /// A target holds a NaN or an infinity.
    TargetNotFinite = 3,
}

/// Why homing ended early (the `HomeAborted` event's `reason`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HomeAbort {
    /// A DISABLE came.
    Disabled = 1,
    /// A fault latched.
    Fault = 2,
    /// The home pose was not reached in time.
    Timeout = 3,
}

/// An ongoing `HOME` command.
#[derive(Clone, Copy, Debug)]
struct Homing {
    token: CmdToken,
    speed: f64,
    goal: Joints,
    cycles_left: u64,
}

/// The arm driver component.
#[derive(Clone, Debug)]
pub struct ArmDriver {
    model: WamModel,
    // Limits and parameters.
    margin: f64,
    max_speed: f64,
    stale_limit: u32,
    home_tol: f64,
    home_settle_s: f64,
    auto_enable: bool,
    // Latest inputs.
    fb: JointFeedback,
    have_fb: bool,
    target: JointTarget,
    have_target: bool,
    // Feedback health.
    last_seq: u64,
    seq_seen: bool,
    stale_cycles: u32,
    fb_ok: bool,
    q_good: Joints,
    qd_good: Joints,
    // Command state.
    mode: Mode,
    faulted: bool,
    fault_reason: Option<FaultReason>,
    commanding: bool,
    q_cmd: Joints,
    q_hold: Joints,
    clamped: [bool; N_JOINTS],
    homing: Option<Homing>,
    // Counters.
    fault_count: u32,
    limit_hits: u32,
    stale_count: u32,
}

/// `x` limited to `[lo, hi]` (no panic for any input; `lo <= hi` is kept by construction).
fn limit(x: f64, lo: f64, hi: f64) -> f64 {
    x.max(lo).min(hi)
}

/// The soft limits `(lo, hi)` of a joint: its limits narrowed by `margin` on each side.
fn soft(l: &model::JointLimit, margin: f64) -> (f64, f64) {
    (l.min + margin, l.max - margin)
}

impl ArmDriver {
    /// A driver for an arm described by `model` (limits and kinematics), disabled, with the
    /// parameters' defaults.
    pub fn new(model: WamModel) -> Self {
        Self {
            model,
            margin: ArmDriverParams::DEFAULTS.margin_rad,
            max_speed: ArmDriverParams::DEFAULTS.max_speed_rad_s,
            stale_limit: ArmDriverParams::DEFAULTS.stale_cycles,
            home_tol: ArmDriverParams::DEFAULTS.home_tolerance_rad,
            home_settle_s: ArmDriverParams::DEFAULTS.home_settle_s,
            auto_enable: false,
            fb: JointFeedback {
                q: [0.0; N_JOINTS],
                qd: [0.0; N_JOINTS],
                seq: 0,
            },
            have_fb: false,
            target: JointTarget {
                q: [0.0; N_JOINTS],
                qd: [0.0; N_JOINTS],
            },
            have_target: false,
            last_seq: 0,
            seq_seen: false,
            stale_cycles: 0,
            fb_ok: false,
            q_good: [0.0; N_JOINTS],
            qd_good: [0.0; N_JOINTS],
            mode: Mode::Disabled,
            faulted: false,
            fault_reason: None,
            commanding: false,
            q_cmd: [0.0; N_JOINTS],
            q_hold: [0.0; N_JOINTS],
            clamped: [false; N_JOINTS],
            homing: None,
            fault_count: 0,
            limit_hits: 0,
            stale_count: 0,
        }
    }

    /// With `on`, the driver enables itself when the first good feedback arrives (as if
    /// `ENABLE` came then), for deployments whose controller starts at once.
    pub fn with_auto_enable(mut self, on: bool) -> Self {
        self.auto_enable = on;
        self
    }

    /// The model.
    pub fn model(&self) -> &WamModel {
        &self.model
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The latched fault, if any.
    pub fn fault(&self) -> Option<FaultReason> {
        if self.faulted {
            self.fault_reason
        } else {
            None
        }
    }

    /// The last command sent to the hardware (meaningful once one was sent).
    pub fn q_cmd(&self) -> &Joints {
        &self.q_cmd
    }

    /// The current soft limits `(lower, upper)` of joint `i` (0-based).
    pub fn soft_limits(&self, i: usize) -> (f64, f64) {
        match self.model.limits.get(i) {
            Some(l) => soft(l, self.margin),
            None => (0.0, 0.0),
        }
    }

    /// The current soft-limit margin (rad) and joint speed limit (rad/s).
    pub fn limits(&self) -> (f64, f64) {
        (self.margin, self.max_speed)
    }

    /// The home pose the driver moves to: libbarrett's home clamped into the soft limits.
    pub fn home_pose(&self) -> Joints {
        let mut g = HOME;
        for (i, x) in g.iter_mut().enumerate() {
            let (lo, hi) = self.soft_limits(i);
            *x = limit(*x, lo, hi);
        }
        g
    }

    /// Input port (hardware side): the latest encoder reading. Only stored; checked in
    /// [`Component::schedule`].
    pub fn on_feedback(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, fb: &JointFeedback) {
        self.fb = *fb;
        self.have_fb = true;
    }

    /// Input port (controller side): where the joints should go. Only stored; checked and
    /// used by the next [`ArmDriver::actuate`] (in the same cycle when the controller runs
    /// between the two halves).
    pub fn on_target(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, t: &JointTarget) {
        self.target = *t;
        self.have_target = true;
    }

    fn enter_fault(&mut self, ctx: &mut Ctx<'_, Self>, reason: FaultReason) {
        if self.faulted {
            return;
        }
        self.faulted = true;
        self.fault_reason = Some(reason);
        self.fault_count = self.fault_count.saturating_add(1);
        ctx.event(ArmDriverEvent::Fault {
            reason: reason as u8,
        });
        // Hold the last good measured position.
        self.q_hold = self.q_good;
        if self.mode == Mode::Homing {
            self.mode = Mode::Enabled;
        }
        self.end_homing(ctx, Some(HomeAbort::Fault));
    }

    /// Ends an ongoing `HOME`: `None` -> done (OK), `Some(why)` -> aborted (EXECUTION_ERROR).
    fn end_homing(&mut self, ctx: &mut Ctx<'_, Self>, abort: Option<HomeAbort>) {
        let Some(h) = self.homing.take() else {
            return;
        };
        match abort {
            None => {
                ctx.event(ArmDriverEvent::HomeDone {});
                ctx.respond(h.token, CmdStatus::Ok);
            }
            Some(why) => {
                ctx.event(ArmDriverEvent::HomeAborted { reason: why as u8 });
                ctx.respond(h.token, CmdStatus::ExecutionError);
            }
        }
    }

    /// Checks the feedback: NaN/inf and the watchdog. Sets `fb_ok` and the last good joints.
    fn check_feedback(&mut self, ctx: &mut Ctx<'_, Self>) {
        self.fb_ok = false;
        if !self.have_fb {
            return;
        }
        if self.seq_seen && self.fb.seq == self.last_seq {
            self.stale_cycles = self.stale_cycles.saturating_add(1);
            self.stale_count = self.stale_count.saturating_add(1);
        } else {
            self.stale_cycles = 0;
        }
        self.last_seq = self.fb.seq;
        self.seq_seen = true;
        if !(all_finite(&self.fb.q) && all_finite(&self.fb.qd)) {
            self.enter_fault(ctx, FaultReason::FeedbackNotFinite);
        } else if self.stale_cycles >= self.stale_limit {
            self.enter_fault(ctx, FaultReason::FeedbackStale);
        } else {
            self.fb_ok = true;
            self.q_good = self.fb.q;
            self.qd_good = self.fb.qd;
            if !self.commanding {
                // The first good reading: start commanding from where the arm is.
                self.commanding = true;
                self.q_cmd = self.fb.q;
                self.q_hold = self.fb.q;
                if self.auto_enable && !self.faulted && self.mode == Mode::Disabled {
                    self.mode = Mode::Enabled;
                    self.have_target = false;
                    ctx.event(ArmDriverEvent::Enabled {});
                }
            }
        }
    }

    /// The target clamped into the soft limits; a `JointLimit` event when a joint starts
    /// being clamped.
    fn clamp_target(&mut self, ctx: &mut Ctx<'_, Self>) -> Joints {
        let mut g = self.target.q;
        // Joints are numbered 1..7 in the event (seven joints: no overflow of `1u8..`).
        for (((gi, l), clamped), joint) in g
            .iter_mut()
            .zip(&self.model.limits)
            .zip(self.clamped.iter_mut())
            .zip(1u8..)
        {
            let (lo, hi) = soft(l, self.margin);
            let want = *gi;
            let c = limit(want, lo, hi);
            let hit = c != want;
            if hit && !*clamped {
                self.limit_hits = self.limit_hits.saturating_add(1);
                ctx.event(ArmDriverEvent::JointLimit { joint, q: want });
            }
            *clamped = hit;
            *gi = c;
        }
        g
    }

    /// The goal of this cycle, its speed, and whether the target's feed-forward applies.
    fn goal(&mut self, ctx: &mut Ctx<'_, Self>) -> (Joints, f64, bool) {
        if self.faulted || self.mode == Mode::Disabled {
            return (self.clamp_hold(), self.max_speed, false);
        }
        if let Some(h) = self.homing {
            return (h.goal, h.speed.min(self.max_speed), false);
        }
        if !self.have_target {
            return (self.clamp_hold(), self.max_speed, false);
        }
        (self.clamp_target(ctx), self.max_speed, true)
    }

    fn clamp_hold(&self) -> Joints {
        let mut g = self.q_hold;
        for (x, l) in g.iter_mut().zip(&self.model.limits) {
            let (lo, hi) = soft(l, self.margin);
            *x = limit(*x, lo, hi);
        }
        g
    }

    /// Steps the command towards the goal (speed-limited) and sends it.
    fn command_step(&mut self, ctx: &mut Ctx<'_, Self>, goal: &Joints, speed: f64, ff: bool) {
        let step = speed * CYCLE_S;
        let mut qd = [0.0; N_JOINTS];
        for ((((q_cmd, qd), goal), clamped), target_qd) in self
            .q_cmd
            .iter_mut()
            .zip(qd.iter_mut())
            .zip(goal)
            .zip(&self.clamped)
            .zip(&self.target.qd)
        {
            let want = goal - *q_cmd;
            let reached = want.abs() <= step;
            let d = limit(want, -step, step);
            // Within one step the command lands exactly on the goal (no rounding residue).
            *q_cmd = if reached { *goal } else { *q_cmd + d };
            *qd = if ff && reached && !clamped {
                limit(*target_qd, -self.max_speed, self.max_speed)
            } else {
                d / CYCLE_S
            };
        }
        ctx.send(ArmDriverOut::Command(0, JointCmd { q: self.q_cmd, qd }));
    }

    /// Ends homing when the home pose is reached, or aborts it when time runs out.
    fn check_homing(&mut self, ctx: &mut Ctx<'_, Self>) {
        let Some(h) = self.homing.as_mut() else {
            return;
        };
        h.cycles_left = h.cycles_left.saturating_sub(1);
        let goal = h.goal;
        let out_of_time = h.cycles_left == 0;
        let commanded = self.q_cmd == goal;
        let measured = self.fb_ok
            && self
                .q_good
                .iter()
                .zip(goal.iter())
                .all(|(q, g)| (q - g).abs() <= self.home_tol);
        if commanded && measured {
            self.mode = Mode::Enabled;
            self.q_hold = goal;
            self.have_target = false;
            self.end_homing(ctx, None);
        } else if out_of_time {
            self.mode = Mode::Enabled;
            self.q_hold = self.q_cmd;
            self.have_target = false;
            self.end_homing(ctx, Some(HomeAbort::Timeout));
        }
    }

    fn state(&self) -> ArmState {
        ArmState::from_frames(
            self.q_good,
            self.qd_good,
            self.q_cmd,
            &self.model.fk_frames(&self.q_good),
            self.fb_ok && !self.faulted,
            self.mode == Mode::Enabled && !self.faulted,
        )
    }

    fn telemetry(&self, ctx: &mut Ctx<'_, Self>, s: &ArmState) {
        ctx.tlm(ArmDriverTlm::Q(s.q));
        ctx.tlm(ArmDriverTlm::TipPose(tip_pose(s)));
        ctx.tlm(ArmDriverTlm::Enabled(s.enabled));
        ctx.tlm(ArmDriverTlm::Faulted(self.faulted));
        ctx.tlm(ArmDriverTlm::FaultCount(self.fault_count));
        ctx.tlm(ArmDriverTlm::LimitHits(self.limit_hits));
        ctx.tlm(ArmDriverTlm::StaleCount(self.stale_count));
        ctx.tlm(ArmDriverTlm::Mode(self.mode as u8));
    }

    /// The command half of the cycle (a rate-group member of its own, after the
    /// controller): checks the target, chooses the goal, steps the command towards it and
    /// sends it to the hardware, and ends homing when the pose is reached. Nothing is sent
    /// before the first good feedback.
    pub fn actuate(&mut self, ctx: &mut Ctx<'_, Self>) {
        let target_used = !self.faulted && self.mode == Mode::Enabled && self.have_target;
        if target_used && !(all_finite(&self.target.q) && all_finite(&self.target.qd)) {
            self.enter_fault(ctx, FaultReason::TargetNotFinite);
        }
        if self.commanding {
            let (goal, speed, ff) = self.goal(ctx);
            self.command_step(ctx, &goal, speed, ff);
            self.check_homing(ctx);
        }
    }

    fn cmd_enable(&mut self, ctx: &mut Ctx<'_, Self>) -> CmdStatus {
        let bad_now = self.have_fb
            && (!(all_finite(&self.fb.q) && all_finite(&self.fb.qd))
                || self.stale_cycles >= self.stale_limit);
        if bad_now {
            return CmdStatus::ExecutionError;
        }
        let was_enabled = self.mode != Mode::Disabled && !self.faulted;
        self.faulted = false;
        self.fault_reason = None;
        if self.mode == Mode::Homing {
            return CmdStatus::Ok;
        }
        self.mode = Mode::Enabled;
        self.have_target = false;
        self.clamped = [false; N_JOINTS];
        if self.commanding {
            self.q_hold = self.q_cmd;
        }
        if !was_enabled {
            ctx.event(ArmDriverEvent::Enabled {});
        }
        CmdStatus::Ok
    }

    fn cmd_disable(&mut self, ctx: &mut Ctx<'_, Self>) -> CmdStatus {
        self.end_homing(ctx, Some(HomeAbort::Disabled));
        let was = self.mode;
        self.mode = Mode::Disabled;
        self.q_hold = self.q_good;
        if was != Mode::Disabled {
            ctx.event(ArmDriverEvent::Disabled {});
        }
        CmdStatus::Ok
    }

    fn cmd_home(&mut self, ctx: &mut Ctx<'_, Self>, speed: f64, token: CmdToken) -> CmdReply {
        if !(speed.is_finite() && speed > 0.0 && speed <= self.max_speed) {
            return CmdReply::Done(CmdStatus::ValidationError);
        }
        if self.homing.is_some() {
            return CmdReply::Done(CmdStatus::Busy);
        }
        if self.faulted || self.mode != Mode::Enabled || !self.commanding {
            return CmdReply::Done(CmdStatus::ExecutionError);
        }
        let goal = self.home_pose();
        let dist = goal
            .iter()
            .zip(self.q_cmd.iter())
            .fold(0.0_f64, |m, (g, q)| m.max((g - q).abs()));
        let seconds = dist / speed + self.home_settle_s;
        // Bounded for any sane speed (dist < 10 rad, settle <= 60 s); a tiny speed (the command
        // only refuses 0) gives a huge count, which saturates: `as` from f64 saturates (NaN
        // to 0, never here) and so does the `+ 1`.
        #[allow(clippy::cast_possible_truncation)]
        let cycles = (seconds / CYCLE_S).ceil() as u64;
        let cycles_left = cycles.saturating_add(1);
        self.homing = Some(Homing {
            token,
            speed,
            goal,
            cycles_left,
        });
        self.mode = Mode::Homing;
        self.clamped = [false; N_JOINTS];
        ctx.event(ArmDriverEvent::HomeStarted { speed_rad_s: speed });
        CmdReply::Pending
    }
}

impl Component for ArmDriver {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = ArmDriverOut;
    type Cmd = ArmDriverCmd;
    type Event = ArmDriverEvent;
    type Tlm = ArmDriverTlm;
    type Param = ArmDriverParam;

    /// The reading half of the cycle: checks the feedback and sends the arm state (the
    /// command half is [`ArmDriver::actuate`]).
    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        self.check_feedback(ctx);
        let s = self.state();
        ctx.send(ArmDriverOut::State(0, s));
        self.telemetry(ctx, &s);
    }

    fn command(&mut self, ctx: &mut Ctx<'_, Self>, cmd: ArmDriverCmd, token: CmdToken) -> CmdReply {
        match cmd {
            ArmDriverCmd::Enable {} => CmdReply::Done(self.cmd_enable(ctx)),
            ArmDriverCmd::Disable {} => CmdReply::Done(self.cmd_disable(ctx)),
            ArmDriverCmd::Home { speed_rad_s } => self.cmd_home(ctx, speed_rad_s, token),
        }
    }

    fn set_param(&mut self, ctx: &mut Ctx<'_, Self>, p: ArmDriverParam) -> Result<(), CmdStatus> {
        let limits = (self.margin, self.max_speed);
        match p {
            ArmDriverParam::MarginRad(x) => self.margin = x,
            ArmDriverParam::MaxSpeedRadS(x) => self.max_speed = x,
            ArmDriverParam::StaleCycles(n) => self.stale_limit = n,
            ArmDriverParam::HomeToleranceRad(x) => self.home_tol = x,
            ArmDriverParam::HomeSettleS(x) => self.home_settle_s = x,
        }
        if (self.margin, self.max_speed) != limits {
            ctx.event(ArmDriverEvent::LimitsSet {
                margin_rad: self.margin,
                max_speed_rad_s: self.max_speed,
            });
        }
        Ok(())
    }
}

/// The cutter tip's pose in the base frame as telemetry: the state's FK position and
/// orientation (unit quaternion, scalar first, `w >= 0`).
pub fn tip_pose(s: &ArmState) -> Pose {
    let [w, x, y, z] = wam::Pose {
        r: s.tip_r,
        p: s.tip_p,
    }
    .quaternion_wxyz();
    Pose::new(
        Vec3::new(s.tip_p.x, s.tip_p.y, s.tip_p.z),
        Quat::new(w, x, y, z),
    )
}
