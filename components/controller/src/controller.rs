//! The hybrid controller component: its inputs (stored as they arrive), the mode machine, the
//! safety checks, the commanded-pose integration and the damped least-squares step to joint
//! targets, run once per 1 kHz cycle in [`Component::schedule`].

use crate::defs::{
    Cause, ControllerCmd, ControllerEvent, ControllerParam, ControllerParams, ControllerTlm,
    DigInSource, Mode,
};
use crate::law::{ForceGains, ForceLaw, ForceProfile, fixture, limit_rates, null_space};
use crate::model::{Pose, WamModel, pose_error, rate_solve};
use kernel::component::{CmdReply, CmdToken, Ctx, PortNum};
use kernel::{CmdStatus, Component, ComponentKind};
use nalgebra::{Matrix3, UnitQuaternion, Vector3, Vector6};
use wam::{
    ArmState, Correction, JointTarget, Joints, MotionSetpoint, N_JOINTS, Wrench, all_finite,
};

/// The control period (s): the controller runs in the 1 kHz rate group and integrates with it.
pub const PERIOD_S: f64 = 1e-3;

kernel::ports! {
    impl HybridController {
        sched [schedule],
        inputs {
            /// The arm state (measured joints, poses, tip velocity).
            sync on_arm_state: ArmState [1],
            /// The contact wrench in the cutter frame.
            sync on_wrench: Wrench [1],
            /// The operator's motion to follow now.
            sync on_motion: MotionSetpoint [1],
            /// The registration's correction.
            sync on_correction: Correction [1] optional,
        }
        /// Output ports of the controller.
        #[derive(Clone, Copy, Debug, PartialEq)]
        outputs ControllerOut {
            /// The joint targets, every cycle once a valid arm state arrived.
            Target: JointTarget [1],
        }
    }
}

/// The force law's gains, from the parameters, with the speed limit along `z_c` for a cut
/// at `vx` (m/s along `x_c`): the force loop's own authority plus what the steepest slope it
/// must follow needs at that speed.
/// `slope` is [`max_slope`] of `p` (kept by the controller: a tangent per cycle fewer).
fn gains(p: &ControllerParams, vx: f64, slope: f64) -> ForceGains {
    ForceGains {
        kp: p.force_kp,
        ki: p.force_ki,
        integral_limit: p.integral_limit,
        max_speed: p.max_normal_speed + vx.abs() * slope,
        ff_stiffness: p.ff_stiffness,
    }
}

/// The speed limit of the force loop along `z_c` (m/s) while cutting at `vx`:
/// `MAX_NORMAL_SPEED + |vx| tan(MAX_SURFACE_SLOPE_DEG)`.
pub fn normal_speed_limit(p: &ControllerParams, vx: f64) -> f64 {
    p.max_normal_speed + vx.abs() * max_slope(p)
}

/// tan of the steepest slope to follow.
fn max_slope(p: &ControllerParams) -> f64 {
    p.max_surface_slope_deg.clamp(0.0, 60.0).to_radians().tan()
}

/// The slope of the contact path along `x_c` as the controller itself measured it: the
/// commanded motion along `z_c` against the motion along `x_c` while in contact, averaged
/// over a distance (an exponential window of `length` metres of travel). Positive when the
/// surface falls away along `+x_c` (`v_z = -slope * v_x` follows it). Bounded work, no
/// allocation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PathSlope {
    /// Sum of `-dz sign(dx)` over the window (m).
    sz: f64,
    /// Sum of `|dx|` over the window (m).
    sx: f64,
}

impl PathSlope {
    /// Forgets everything.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Adds one cycle's motion (`dx` along `x_c`, `dz` along `z_c`, m).
    pub fn add(&mut self, dx: f64, dz: f64, length: f64) {
        if !(dx.is_finite() && dz.is_finite()) || length <= 0.0 {
            return;
        }
        let keep = (1.0 - dx.abs() / length).clamp(0.0, 1.0);
        self.sz = self.sz * keep - dz * dx.signum();
        self.sx = self.sx * keep + dx.abs();
    }

    /// The slope, once half a window of travel was seen.
    pub fn slope(&self, length: f64) -> Option<f64> {
        (self.sx >= 0.5 * length && self.sx > 0.0).then(|| self.sz / self.sx)
    }
}

/// The contact as the force loop feels it while cutting: every [`StiffnessProbe::EVERY`]
/// cycles, the increments of the commanded depth (along `-z_c`) and of the measured normal
/// force give the apparent stiffness (their covariance over the depth's variance over the
/// last [`StiffnessProbe::N`] increments), and the force errors their rms (the ringing). A
/// fixed ring: no allocation, bounded work. On the blanket the stiffness reads about its
/// 12 kN/m and the force is held; pressed through onto the plate, the contact is stiffer
/// and the loop, tuned for the blanket, rings.
#[derive(Clone, Copy, Debug)]
struct StiffnessProbe {
    ring: [(f64, f64); StiffnessProbe::N],
    errors: [f64; StiffnessProbe::N],
    next: usize,
    filled: usize,
    cycle: u32,
    last: Option<(f64, f64)>,
}

impl StiffnessProbe {
    /// Cycles between samples (10 ms at 1 kHz).
    const EVERY: u32 = 10;
    /// Increments regressed (200 ms).
    const N: usize = 20;
    /// The least rms depth increment that makes an estimate (m): below it the contact is
    /// too still to say.
    const MIN_RMS_DZ: f64 = 1e-6;
    /// Consecutive samples that must agree before a dig-in is declared (30 ms).
    const CONFIRM: u32 = 3;

    const fn new() -> Self {
        Self {
            ring: [(0.0, 0.0); Self::N],
            errors: [0.0; Self::N],
            next: 0,
            filled: 0,
            cycle: 0,
            last: None,
        }
    }

    fn reset(&mut self) {
        *self = Self::new();
    }

    /// Counts a cycle; true on the cycles that take a sample (one in [`Self::EVERY`]).
    fn due(&mut self) -> bool {
        self.cycle += 1;
        if self.cycle < Self::EVERY {
            return false;
        }
        self.cycle = 0;
        true
    }

    /// Takes a sample of the commanded depth, normal force and desired force (on a cycle
    /// [`Self::due`] said); returns the stiffness estimate (N/m) and the rms force error (N)
    /// once the window is full and the depth moved enough.
    fn sample(&mut self, depth_m: f64, force_n: f64, desired_n: f64) -> Option<(f64, f64)> {
        if !(depth_m.is_finite() && force_n.is_finite() && desired_n.is_finite()) {
            self.reset();
            return None;
        }
        if let Some((d0, f0)) = self.last {
            if let Some(slot) = self.ring.get_mut(self.next) {
                *slot = (depth_m - d0, force_n - f0);
            }
            if let Some(e) = self.errors.get_mut(self.next) {
                *e = force_n - desired_n;
            }
            self.next = (self.next + 1) % Self::N;
            self.filled = (self.filled + 1).min(Self::N);
        }
        self.last = Some((depth_m, force_n));
        if self.filled < Self::N {
            return None;
        }
        // Covariance over variance of the increments: a steady drift of the depth (a tilted
        // surface followed along x_c) is removed with the means.
        let n = Self::N as f64;
        let (sx, sy) = self
            .ring
            .iter()
            .fold((0.0, 0.0), |(a, b), (dz, df)| (a + dz, b + df));
        let (mx, my) = (sx / n, sy / n);
        let (sxy, sxx) = self.ring.iter().fold((0.0, 0.0), |(a, b), (dz, df)| {
            (a + (dz - mx) * (df - my), b + (dz - mx) * (dz - mx))
        });
        if sxx < n * Self::MIN_RMS_DZ * Self::MIN_RMS_DZ {
            return None;
        }
        let rms = (self.errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        Some((sxy / sxx, rms))
    }
}

/// A jog in progress.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Jog {
    goal: Vector3<f64>,
    d: [f64; 3],
    token: CmdToken,
}

/// What the twist computation of one cycle produced (cutter frame), for telemetry.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct CycleTlm {
    v: [f64; 3],
    w: [f64; 3],
    corr: [f64; 2],
    slope: f64,
    slope_source: u8,
    fd: f64,
    integral_term: f64,
    lateral: f64,
    ik_err: f64,
}

/// The hybrid position/force controller (see the crate docs).
#[derive(Clone, Debug)]
pub struct HybridController {
    model: WamModel,
    limits: [(f64, f64); N_JOINTS],
    p: ControllerParams,
    // Latest inputs.
    arm: ArmState,
    arm_seen: bool,
    wrench: Wrench,
    motion: MotionSetpoint,
    corr: Correction,
    // State.
    mode: Mode,
    initialised: bool,
    q_target: Joints,
    qd_target: Joints,
    comfort: Joints,
    p_cmd: Vector3<f64>,
    r_cmd: UnitQuaternion<f64>,
    force: ForceLaw,
    profile: ForceProfile,
    correction_enabled: bool,
    half_width: f64,
    cut_speed: f64,
    cut_length: f64,
    cut_distance: f64,
    line_p0: Vector3<f64>,
    approach_dist: f64,
    retract_goal: f64,
    retract_dist: f64,
    jog: Option<Jog>,
    low_force_s: f64,
    reacquiring: bool,
    contact_losses: u32,
    path_slope: PathSlope,
    stiffness: StiffnessProbe,
    stiff_samples: u32,
    friction_s: f64,
    stall_s: f64,
    arm_bad: bool,
    wrench_bad: bool,
    wrench_seen_ok: bool,
    clamps: u32,
    last_clamp: Option<(u8, f64)>,
    pose_limited: Option<(f64, f64)>,
    tlm: CycleTlm,
    /// [`max_slope`] of `p`, kept up to date by `set_param`.
    max_slope: f64,
    /// The force profile now (desired force, its rate), from the start of the cycle.
    fd_now: (f64, f64),
}

/// The arm state's joints are finite. Its tip pose and Jacobian are the arm driver's
/// forward kinematics of these joints (finite when they are): not checked again here, 60
/// comparisons a cycle fewer.
fn arm_finite(a: &ArmState) -> bool {
    all_finite(&a.q) && all_finite(&a.qd)
}

/// The unit quaternion of a rotation matrix (FK output: orthonormal to rounding) in closed form;
/// nalgebra's `Rotation3::from_matrix` iterates without a bound, so it is not used here.
fn quat_of(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
    let mut q = UnitQuaternion::from_rotation_matrix(&rot);
    q.renormalize();
    q
}

fn wrench_ok(w: &Wrench) -> bool {
    w.valid && all_finite(w.f.as_slice()) && all_finite(w.m.as_slice())
}

impl HybridController {
    /// A controller using `model` (the nominal kinematic model) with every parameter at its
    /// default, in IDLE, desired force 5 N, correction enabled.
    pub fn new(model: WamModel) -> Self {
        let p = ControllerParams::DEFAULTS;
        let mut limits = [(0.0, 0.0); N_JOINTS];
        for (l, m) in limits.iter_mut().zip(model.limits.iter()) {
            *l = (m.min, m.max);
        }
        Self {
            model,
            limits,
            p,
            arm: ArmState::default(),
            arm_seen: false,
            wrench: Wrench::default(),
            motion: MotionSetpoint::default(),
            corr: Correction::default(),
            mode: Mode::Idle,
            initialised: false,
            q_target: [0.0; N_JOINTS],
            qd_target: [0.0; N_JOINTS],
            comfort: [0.0; N_JOINTS],
            p_cmd: Vector3::zeros(),
            r_cmd: UnitQuaternion::identity(),
            force: ForceLaw::default(),
            profile: ForceProfile::constant(5.0),
            correction_enabled: true,
            half_width: p.fixture_half_width,
            cut_speed: 0.0,
            cut_length: 0.0,
            cut_distance: 0.0,
            line_p0: Vector3::zeros(),
            approach_dist: 0.0,
            retract_goal: 0.0,
            retract_dist: 0.0,
            jog: None,
            low_force_s: 0.0,
            reacquiring: false,
            contact_losses: 0,
            path_slope: PathSlope::default(),
            stiffness: StiffnessProbe::new(),
            stiff_samples: 0,
            friction_s: 0.0,
            stall_s: 0.0,
            arm_bad: false,
            wrench_bad: false,
            wrench_seen_ok: false,
            clamps: 0,
            last_clamp: None,
            pose_limited: None,
            tlm: CycleTlm::default(),
            max_slope: max_slope(&p),
            fd_now: (0.0, 0.0),
        }
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The latest joint targets (valid once a valid arm state arrived).
    pub fn q_target(&self) -> &Joints {
        &self.q_target
    }

    /// The commanded cutter pose (base frame).
    pub fn commanded_pose(&self) -> Pose {
        Pose {
            r: self.r_cmd.to_rotation_matrix().into_inner(),
            p: self.p_cmd,
        }
    }

    /// The model the controller uses.
    pub fn model(&self) -> &WamModel {
        &self.model
    }

    /// The integral of the force error (N s).
    pub fn force_integral(&self) -> f64 {
        self.force.integral
    }

    /// The distance cut so far (m).
    pub fn cut_distance(&self) -> f64 {
        self.cut_distance
    }

    /// Contact losses while cutting so far (each re-acquired by approaching again).
    pub fn contact_losses(&self) -> u32 {
        self.contact_losses
    }

    /// The desired normal force now (N).
    pub fn desired_force(&self, t_s: f64) -> f64 {
        self.profile.at(t_s).0
    }

    /// Input port: the arm state (stored; used by the next cycle).
    pub fn on_arm_state(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, v: &ArmState) {
        self.arm = *v;
        self.arm_seen = true;
    }

    /// Input port: the contact wrench at the tip, cutter frame (stored).
    pub fn on_wrench(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, v: &Wrench) {
        self.wrench = *v;
    }

    /// Input port: the operator's motion in the cutter frame (stored; a non-finite one is
    /// replaced by "no motion" with an event).
    pub fn on_motion(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, v: &MotionSetpoint) {
        if all_finite(&[v.vx, v.vy, v.yaw_rate]) {
            self.motion = *v;
        } else {
            self.motion = MotionSetpoint::default();
            ctx.event(ControllerEvent::InputInvalid { port: 0 });
        }
    }

    /// Input port: the registration's correction (stored; a non-finite one is replaced by
    /// "no correction" with an event).
    pub fn on_correction(&mut self, ctx: &mut Ctx<'_, Self>, _port: PortNum, v: &Correction) {
        if all_finite(v.omega.as_slice())
            && v.alpha_e.is_finite()
            && all_finite(v.normal_base.as_slice())
        {
            self.corr = *v;
        } else {
            self.corr = Correction::default();
            ctx.event(ControllerEvent::InputInvalid { port: 1 });
        }
    }

    fn r_mat(&self) -> Matrix3<f64> {
        self.r_cmd.to_rotation_matrix().into_inner()
    }

    fn pose_from_measured(&mut self) {
        self.p_cmd = self.arm.tip_p;
        self.r_cmd = quat_of(&self.arm.tip_r);
    }

    fn set_mode(&mut self, ctx: &mut Ctx<'_, Self>, to: Mode, cause: Cause) {
        if to == self.mode {
            return;
        }
        ctx.event(ControllerEvent::ModeChanged {
            from: self.mode as u8,
            to: to as u8,
            cause: cause as u8,
        });
        if let Some(j) = self.jog.take() {
            ctx.respond(j.token, CmdStatus::ExecutionError);
        }
        self.mode = to;
        match to {
            Mode::Idle => {
                self.q_target = self.arm.q;
                self.pose_from_measured();
            }
            // HOLD keeps the commanded pose (no jump after a retract, a stop or a jog);
            // it is initialised from IDLE, which tracks the measured pose.
            Mode::Hold => {}
            Mode::Approach => {
                self.pose_from_measured();
                self.approach_dist = 0.0;
            }
            Mode::Cutting => {
                self.force.reset();
                // Re-acquired after a loss: the same cut goes on (its distance and line).
                if !self.reacquiring {
                    self.cut_distance = 0.0;
                    self.line_p0 = self.p_cmd;
                    self.path_slope.reset();
                }
                self.reacquiring = false;
                self.low_force_s = 0.0;
                self.friction_s = 0.0;
                self.stall_s = 0.0;
            }
            Mode::Retract => {
                self.pose_from_measured();
                self.retract_dist = 0.0;
            }
            Mode::Fault => self.qd_target = [0.0; N_JOINTS],
        }
        if !matches!(to, Mode::Approach | Mode::Cutting) {
            self.reacquiring = false;
        }
        ctx.tlm(ControllerTlm::Mode(to as u8));
    }

    fn start_retract(&mut self, ctx: &mut Ctx<'_, Self>, distance: f64, cause: Cause) {
        self.retract_goal = distance;
        if self.mode == Mode::Retract {
            self.retract_dist = 0.0;
        } else {
            self.set_mode(ctx, Mode::Retract, cause);
        }
    }

    fn send_target(&self, ctx: &mut Ctx<'_, Self>) {
        ctx.send(ControllerOut::Target(
            0,
            JointTarget {
                q: self.q_target,
                qd: self.qd_target,
            },
        ));
    }

    /// Safety checks on the force and motion; may change the mode.
    fn safety(&mut self, ctx: &mut Ctx<'_, Self>, fn_: f64, ft: f64, fd: f64) {
        let p = self.p;
        if !matches!(self.mode, Mode::Hold | Mode::Approach | Mode::Cutting) {
            return;
        }
        if fn_ > p.force_limit {
            ctx.event(ControllerEvent::ForceLimit {
                force_n: fn_,
                limit_n: p.force_limit,
            });
            self.start_retract(ctx, p.retract_distance, Cause::ForceLimit);
            return;
        }
        // Dig-in is seen in the measurements only (nothing reports it: real hardware has no
        // such sensor): the tangential force against the friction model, and a stall.
        let mut dig = None;
        if self.mode == Mode::Cutting {
            if ft > p.friction_mu * fn_.max(0.0) + p.friction_fc + p.dig_in_margin {
                self.friction_s += PERIOD_S;
            } else {
                self.friction_s = 0.0;
            }
            if dig.is_none() && self.friction_s >= p.dig_in_time - 1e-12 {
                dig = Some(DigInSource::Friction);
            }
            let vx_cmd = self.commanded_vx();
            let vx_meas = self.arm.tip_r.column(0).dot(&self.arm.tip_v);
            let stalled = vx_cmd.abs() >= p.stall_min_speed
                && vx_meas * vx_cmd.signum() < p.stall_ratio * vx_cmd.abs()
                && fn_ > fd + p.stall_force_rise;
            if stalled {
                self.stall_s += PERIOD_S;
            } else {
                self.stall_s = 0.0;
            }
            if dig.is_none() && self.stall_s >= p.stall_time - 1e-12 {
                dig = Some(DigInSource::Stall);
            }
            // Pressed through: the commanded depth (the controller's own, unquantized)
            // against the measured force, sampled every 10 ms (the depth computed only then).
            if self.stiffness.due() {
                let depth = -self.p_cmd.dot(&self.r_mat().column(2));
                if let Some((k, ring)) = self.stiffness.sample(depth, fn_, fd) {
                    // Stiff and ringing: the force loop, tuned for the blanket, bounces on
                    // the plate.
                    let hit = k > p.dig_in_stiffness && ring > p.dig_in_ring;
                    self.stiff_samples = if hit { self.stiff_samples + 1 } else { 0 };
                    if dig.is_none() && self.stiff_samples >= StiffnessProbe::CONFIRM {
                        dig = Some(DigInSource::Stiffness);
                    }
                }
            }
        } else {
            self.stiffness.reset();
            self.stiff_samples = 0;
        }
        if let Some(source) = dig {
            ctx.event(ControllerEvent::DigIn {
                source: source as u8,
                tangential_n: ft,
                normal_n: fn_,
            });
            self.friction_s = 0.0;
            self.stall_s = 0.0;
            self.stiffness.reset();
            self.stiff_samples = 0;
            self.start_retract(ctx, p.retract_distance, Cause::DigIn);
            return;
        }
        if self.mode == Mode::Cutting {
            if fn_ < p.contact_lost_force {
                self.low_force_s += PERIOD_S;
            } else {
                self.low_force_s = 0.0;
            }
            if self.low_force_s >= p.contact_lost_time - 1e-12 {
                ctx.event(ControllerEvent::ContactLost {
                    force_n: fn_,
                    duration_s: self.low_force_s,
                });
                self.contact_losses = self.contact_losses.saturating_add(1);
                // Approach again (bounded speed, ending at the contact threshold; the force
                // limit holds throughout), then cut on.
                self.set_mode(ctx, Mode::Approach, Cause::ContactLost);
                self.reacquiring = true;
            }
        }
    }

    /// The commanded speed along `x_c` while cutting.
    fn commanded_vx(&self) -> f64 {
        let v = if self.cut_speed > 0.0 {
            self.cut_speed
        } else if self.motion.active {
            self.motion.vx
        } else {
            0.0
        };
        v.clamp(-self.p.max_cut_speed, self.p.max_cut_speed)
    }

    /// The surface slope along `x_c` (tan, positive falling away along `+x_c`) and its source
    /// (0 none, 1 the measured contact path, 2 registration's plate normal), clamped to
    /// MAX_SURFACE_SLOPE_DEG.
    fn surface_slope(&self) -> (f64, u8) {
        let m = self.max_slope;
        if self.corr.normal_valid {
            let r = self.r_mat();
            let n = &self.corr.normal_base;
            let (nx, nz) = (n.dot(&r.column(0)), n.dot(&r.column(2)));
            if nz > 0.1 {
                return ((nx / nz).clamp(-m, m), 2);
            }
        }
        match self.path_slope.slope(self.p.slope_length) {
            Some(s) => (s.clamp(-m, m), 1),
            None => (0.0, 0),
        }
    }

    /// The twist of this cycle in the cutter frame `(v, w)` for the current mode.
    fn twist(
        &mut self,
        ctx: &mut Ctx<'_, Self>,
        fn_: f64,
        w_ok: bool,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let p = self.p;
        let mut v = Vector3::zeros();
        let mut w = Vector3::zeros();
        match self.mode {
            Mode::Hold => {
                if let Some(j) = self.jog {
                    let delta = j.goal - self.p_cmd;
                    let dist = delta.norm();
                    let step = p.jog_speed * PERIOD_S;
                    let vb = if dist <= step {
                        self.jog = None;
                        ctx.respond(j.token, CmdStatus::Ok);
                        ctx.event(ControllerEvent::JogDone {
                            dx_m: j.d[0],
                            dy_m: j.d[1],
                            dz_m: j.d[2],
                        });
                        delta / PERIOD_S
                    } else {
                        delta * (p.jog_speed / dist)
                    };
                    v = self.r_mat().transpose() * vb;
                }
            }
            Mode::Approach => {
                if w_ok && fn_ > p.contact_threshold {
                    ctx.event(ControllerEvent::ContactMade {
                        force_n: fn_,
                        distance_m: self.approach_dist,
                    });
                    self.set_mode(ctx, Mode::Cutting, Cause::Contact);
                    return self.twist(ctx, fn_, w_ok);
                }
                if self.approach_dist >= p.approach_max_distance {
                    ctx.event(ControllerEvent::ApproachFailed {
                        distance_m: self.approach_dist,
                    });
                    self.set_mode(ctx, Mode::Hold, Cause::ApproachFailed);
                    return (v, w);
                }
                let speed = if self.reacquiring {
                    p.reacquire_speed
                } else {
                    p.approach_speed
                };
                v.z = -speed;
                self.approach_dist += speed * PERIOD_S;
            }
            Mode::Retract => {
                if self.retract_dist >= self.retract_goal - 1e-12 {
                    ctx.event(ControllerEvent::RetractDone {
                        distance_m: self.retract_dist,
                    });
                    self.set_mode(ctx, Mode::Hold, Cause::RetractDone);
                    return (v, w);
                }
                let step = (p.retract_speed * PERIOD_S).min(self.retract_goal - self.retract_dist);
                v.z = step / PERIOD_S;
                self.retract_dist += step;
            }
            Mode::Cutting => {
                if self.cut_length > 0.0 && self.cut_distance >= self.cut_length - 1e-12 {
                    ctx.event(ControllerEvent::CutComplete {
                        distance_m: self.cut_distance,
                    });
                    self.set_mode(ctx, Mode::Hold, Cause::CutComplete);
                    return (v, w);
                }
                let (fd, fd_rate) = self.fd_now;
                v.x = self.commanded_vx();
                let st =
                    self.force
                        .step(&gains(&p, v.x, self.max_slope), fd - fn_, fd_rate, PERIOD_S);
                self.tlm.integral_term = st.integral_term;
                // The surface's slope fed forward: the force loop corrects what is left.
                let (slope, source) = self.surface_slope();
                let ff = if p.slope_feed_forward {
                    -slope * v.x
                } else {
                    0.0
                };
                self.tlm.slope = slope;
                self.tlm.slope_source = source;
                v.z = st.vz + ff;
                if w_ok && fn_ > p.contact_threshold {
                    self.path_slope
                        .add(v.x * PERIOD_S, v.z * PERIOD_S, p.slope_length);
                }
                let vy_op = if self.motion.active {
                    self.motion.vy.clamp(-p.max_cut_speed, p.max_cut_speed)
                } else {
                    0.0
                };
                let yc = self.r_mat().column(1).into_owned();
                let lateral = (self.p_cmd - self.line_p0).dot(&yc);
                self.tlm.lateral = lateral;
                v.y = fixture(lateral, vy_op, self.half_width, p.fixture_stiffness)
                    .clamp(-p.max_cut_speed, p.max_cut_speed);
                if self.motion.active {
                    w.z = self.motion.yaw_rate.clamp(-p.max_yaw_rate, p.max_yaw_rate);
                }
                if self.correction_enabled && self.corr.valid {
                    let m = p.max_correction_rate;
                    w.x = self.corr.omega.x.clamp(-m, m);
                    w.y = self.corr.omega.y.clamp(-m, m);
                    self.tlm.corr = [w.x, w.y];
                }
                self.cut_distance += v.x.abs() * PERIOD_S;
            }
            Mode::Idle | Mode::Fault => {}
        }
        (v, w)
    }

    /// Integrates the commanded pose by the twist and takes one damped least-squares step of
    /// the joint targets. Returns false if the solver failed.
    fn step_ik(&mut self, v: &Vector3<f64>, w: &Vector3<f64>) -> bool {
        let p = self.p;
        let r = self.r_mat();
        let vb = r * v;
        let wb = r * w;
        self.p_cmd += vb * PERIOD_S;
        self.r_cmd = UnitQuaternion::from_scaled_axis(wb * PERIOD_S) * self.r_cmd;
        self.r_cmd.renormalize_fast();
        if self.mode == Mode::Cutting && w.z != 0.0 {
            // Turning a corner: the cut line starts again from here along the new heading.
            self.line_p0 = self.p_cmd;
        }
        let fr = self.model.fk_frames(&self.q_target);
        let mut e = pose_error(&self.commanded_pose(), &fr.tip);
        // No windup of the commanded pose when the joints cannot follow (limits, speed).
        let (ep, er) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        if ep > p.max_pose_error || er > p.max_orientation_error {
            self.pose_limited = Some((ep, er));
            if ep > p.max_pose_error {
                let dp = e.fixed_rows::<3>(0) * (p.max_pose_error / ep);
                self.p_cmd = fr.tip.p + dp;
            }
            if er > p.max_orientation_error {
                let dr = e.fixed_rows::<3>(3) * (p.max_orientation_error / er);
                self.r_cmd = UnitQuaternion::from_scaled_axis(dr) * quat_of(&fr.tip.r);
            }
            e = pose_error(&self.commanded_pose(), &fr.tip);
        }
        self.tlm.ik_err = e.fixed_rows::<3>(0).norm();
        let tw = Vector6::new(vb.x, vb.y, vb.z, wb.x, wb.y, wb.z) + e * p.pose_gain;
        let j = WamModel::jacobian_from(&fr);
        let null = null_space(
            &self.q_target,
            &self.comfort,
            &self.limits,
            p.comfort_gain,
            p.limit_gain,
            p.limit_zone,
            p.limit_margin,
        );
        let Some(mut qd) = rate_solve(&j, &tw, &null, p.dls_damping) else {
            return false;
        };
        limit_rates(&mut qd, p.max_joint_speed);
        let mut q = self.q_target;
        let mut clamped = None;
        // The joint numbers as the event carries them (seven joints: no overflow of `0u8..`).
        for (((q, qd), l), i) in q.iter_mut().zip(qd.iter_mut()).zip(&self.limits).zip(0u8..) {
            let (lo, hi) = (l.0 + p.limit_margin, l.1 - p.limit_margin);
            let nq = *q + *qd * PERIOD_S;
            let c = nq.clamp(lo, hi);
            if c != nq {
                clamped = Some((i, nq));
                *qd = 0.0;
            }
            *q = c;
        }
        if !all_finite(&q) || !all_finite(&qd) {
            return false;
        }
        self.q_target = q;
        self.qd_target = qd;
        if clamped.is_some() {
            self.clamps = self.clamps.saturating_add(1);
        }
        self.last_clamp = clamped;
        true
    }

    fn write_tlm(&self, ctx: &mut Ctx<'_, Self>, fn_: Option<f64>, ft: f64) {
        let t = &self.tlm;
        ctx.tlm(ControllerTlm::Mode(self.mode as u8));
        if let Some(f) = fn_ {
            ctx.tlm(ControllerTlm::NormalForce(f));
            ctx.tlm(ControllerTlm::ForceError(t.fd - f));
            ctx.tlm(ControllerTlm::TangentialForce(ft));
        }
        ctx.tlm(ControllerTlm::DesiredForce(t.fd));
        ctx.tlm(ControllerTlm::IntegralTerm(t.integral_term));
        let v3 = |v: &nalgebra::Vector3<f64>| kernel::Vec3::new(v.x, v.y, v.z);
        ctx.tlm(ControllerTlm::CmdPos(v3(&self.p_cmd)));
        ctx.tlm(ControllerTlm::MeasPos(v3(&self.arm.tip_p)));
        ctx.tlm(ControllerTlm::Twist(crate::defs::Twist {
            v: kernel::Vec3::new(t.v[0], t.v[1], t.v[2]),
            w: kernel::Vec3::new(t.w[0], t.w[1], t.w[2]),
        }));
        ctx.tlm(ControllerTlm::CorrWx(t.corr[0]));
        ctx.tlm(ControllerTlm::CorrWy(t.corr[1]));
        ctx.tlm(ControllerTlm::CutDistance(self.cut_distance));
        ctx.tlm(ControllerTlm::LateralError(t.lateral));
        ctx.tlm(ControllerTlm::IkError(t.ik_err));
        ctx.tlm(ControllerTlm::CorrectionEnabled(self.correction_enabled));
        ctx.tlm(ControllerTlm::Clamps(self.clamps));
        ctx.tlm(ControllerTlm::ContactLosses(self.contact_losses));
        ctx.tlm(ControllerTlm::SurfaceSlope(t.slope));
        ctx.tlm(ControllerTlm::SlopeSource(t.slope_source));
    }

    fn ready(&self) -> bool {
        self.initialised && self.arm_seen && self.arm.valid && arm_finite(&self.arm)
    }
}

impl Component for HybridController {
    const KIND: ComponentKind = ComponentKind::Passive;
    type Out = ControllerOut;
    type Cmd = ControllerCmd;
    type Event = ControllerEvent;
    type Tlm = ControllerTlm;
    type Param = ControllerParam;

    fn schedule(&mut self, ctx: &mut Ctx<'_, Self>) {
        self.tlm = CycleTlm {
            integral_term: self.tlm.integral_term,
            ..CycleTlm::default()
        };
        // The arm state: nothing can be computed without it.
        let arm_ok = self.arm_seen && self.arm.valid && arm_finite(&self.arm);
        if !arm_ok {
            if self.arm_seen && !self.arm_bad {
                self.arm_bad = true;
                ctx.event(ControllerEvent::ArmStateInvalid {
                    mode: self.mode as u8,
                });
            }
            if self.initialised {
                self.set_mode(ctx, Mode::Fault, Cause::ArmInvalid);
                self.qd_target = [0.0; N_JOINTS];
                self.send_target(ctx);
            }
            ctx.tlm(ControllerTlm::Mode(self.mode as u8));
            return;
        }
        self.arm_bad = false;
        if !self.initialised {
            self.initialised = true;
            self.q_target = self.arm.q;
            self.comfort = self.arm.q;
            self.pose_from_measured();
        }
        // The wrench.
        let w_ok = wrench_ok(&self.wrench);
        // Before the first good wrench (the sensor's tare) an invalid one is news only when
        // a task needs it.
        let w_needed = self.wrench_seen_ok || matches!(self.mode, Mode::Approach | Mode::Cutting);
        self.wrench_seen_ok |= w_ok;
        if !w_ok && !self.wrench_bad && w_needed {
            self.wrench_bad = true;
            ctx.event(ControllerEvent::WrenchInvalid {
                mode: self.mode as u8,
            });
        } else if w_ok {
            self.wrench_bad = false;
        }
        let fn_ = self.wrench.f.z;
        let ft = (self.wrench.f.x * self.wrench.f.x + self.wrench.f.y * self.wrench.f.y).sqrt();
        // The desired force and its rate, once a cycle (the twist uses them too).
        self.fd_now = self.profile.at(ctx.now().as_secs_f64());
        let fd = self.fd_now.0;
        self.tlm.fd = fd;
        if !w_ok && matches!(self.mode, Mode::Approach | Mode::Cutting) {
            self.set_mode(ctx, Mode::Hold, Cause::WrenchInvalid);
        }
        if !self.arm.enabled && !matches!(self.mode, Mode::Idle | Mode::Fault) {
            ctx.event(ControllerEvent::DriveDisabled {
                mode: self.mode as u8,
            });
            self.set_mode(ctx, Mode::Idle, Cause::DriveDisabled);
        }
        if w_ok {
            self.safety(ctx, fn_, ft, fd);
        }
        match self.mode {
            Mode::Idle => {
                self.q_target = self.arm.q;
                self.qd_target = [0.0; N_JOINTS];
                self.pose_from_measured();
            }
            Mode::Fault => self.qd_target = [0.0; N_JOINTS],
            _ => {
                let (v, w) = self.twist(ctx, fn_, w_ok);
                self.tlm.v = [v.x, v.y, v.z];
                self.tlm.w = [w.x, w.y, w.z];
                if self.mode != Mode::Idle && !self.step_ik(&v, &w) {
                    ctx.event(ControllerEvent::SolverFailure {
                        mode: self.mode as u8,
                    });
                    self.set_mode(ctx, Mode::Fault, Cause::SolverFailure);
                }
                if let Some((error_m, error_rad)) = self.pose_limited.take() {
                    ctx.event(ControllerEvent::PoseLimited { error_m, error_rad });
                }
                if let Some((joint, value)) = self.last_clamp.take() {
                    ctx.event(ControllerEvent::TargetClamped { joint, value });
                }
            }
        }
        self.send_target(ctx);
        self.write_tlm(ctx, w_ok.then_some(fn_), ft);
    }

    fn command(
        &mut self,
        ctx: &mut Ctx<'_, Self>,
        cmd: ControllerCmd,
        token: CmdToken,
    ) -> CmdReply {
        use CmdStatus::{Busy, ExecutionError, Ok as Done, ValidationError};
        let p = self.p;
        let status = match cmd {
            ControllerCmd::StartCut {
                speed_m_s,
                length_m,
            } => {
                if !(speed_m_s.is_finite()
                    && length_m.is_finite()
                    && (0.0..=p.max_cut_speed).contains(&speed_m_s)
                    && (0.0..=10.0).contains(&length_m))
                {
                    ValidationError
                } else if matches!(self.mode, Mode::Approach | Mode::Cutting | Mode::Retract) {
                    Busy
                } else if self.mode == Mode::Fault
                    || !self.ready()
                    || !self.arm.enabled
                    || !wrench_ok(&self.wrench)
                {
                    ExecutionError
                } else {
                    self.cut_speed = speed_m_s;
                    self.cut_length = length_m;
                    self.reacquiring = false;
                    self.comfort = self.arm.q;
                    self.set_mode(ctx, Mode::Approach, Cause::Command);
                    Done
                }
            }
            ControllerCmd::Stop {} => match self.mode {
                Mode::Fault if self.ready() => {
                    self.set_mode(ctx, Mode::Idle, Cause::Command);
                    Done
                }
                Mode::Fault => ExecutionError,
                Mode::Idle => Done,
                Mode::Hold => {
                    if let Some(j) = self.jog.take() {
                        ctx.respond(j.token, ExecutionError);
                    }
                    Done
                }
                _ => {
                    self.set_mode(ctx, Mode::Hold, Cause::Command);
                    Done
                }
            },
            ControllerCmd::SetForce { force_n } => {
                if force_n.is_finite() && force_n > 0.0 && force_n < p.force_limit {
                    self.profile = ForceProfile::constant(force_n);
                    ctx.event(ControllerEvent::ForceSet {
                        mean_n: force_n,
                        amplitude_n: 0.0,
                        period_s: 0.0,
                    });
                    Done
                } else {
                    ValidationError
                }
            }
            ControllerCmd::SetForceProfile {
                mean_n,
                amplitude_n,
                period_s,
            } => {
                if all_finite(&[mean_n, amplitude_n, period_s])
                    && mean_n > 0.0
                    && amplitude_n >= 0.0
                    && mean_n - amplitude_n >= 0.0
                    && mean_n + amplitude_n < p.force_limit
                    && (0.1..=1000.0).contains(&period_s)
                {
                    self.profile = ForceProfile {
                        mean_n,
                        amplitude_n,
                        period_s,
                        t0_s: ctx.now().as_secs_f64(),
                    };
                    ctx.event(ControllerEvent::ForceSet {
                        mean_n,
                        amplitude_n,
                        period_s,
                    });
                    Done
                } else {
                    ValidationError
                }
            }
            ControllerCmd::Jog { dx_m, dy_m, dz_m } => {
                let d = [dx_m, dy_m, dz_m];
                if !all_finite(&d) || d.iter().any(|x| x.abs() > p.jog_max) {
                    ValidationError
                } else if self.jog.is_some() || !matches!(self.mode, Mode::Idle | Mode::Hold) {
                    Busy
                } else if !self.ready() {
                    ExecutionError
                } else {
                    if self.mode == Mode::Idle {
                        self.set_mode(ctx, Mode::Hold, Cause::Command);
                    }
                    let goal = self.p_cmd + self.r_mat() * Vector3::new(dx_m, dy_m, dz_m);
                    self.jog = Some(Jog { goal, d, token });
                    return CmdReply::Pending;
                }
            }
            ControllerCmd::Retract { distance_m } => {
                if !(distance_m.is_finite() && distance_m > 0.0 && distance_m <= 0.1) {
                    ValidationError
                } else if self.mode == Mode::Fault || !self.ready() {
                    ExecutionError
                } else {
                    self.start_retract(ctx, distance_m, Cause::Command);
                    Done
                }
            }
            ControllerCmd::SetCorrection { enabled } => {
                self.correction_enabled = enabled;
                ctx.event(ControllerEvent::CorrectionSet { enabled });
                Done
            }
        };
        CmdReply::Done(status)
    }

    fn set_param(&mut self, ctx: &mut Ctx<'_, Self>, p: ControllerParam) -> Result<(), CmdStatus> {
        self.p.apply(p);
        self.max_slope = max_slope(&self.p);
        if let ControllerParam::FixtureHalfWidth(w) = p {
            if w.to_bits() != self.half_width.to_bits() {
                ctx.event(ControllerEvent::FixtureSet { half_width_m: w });
            }
            self.half_width = w;
        }
        Ok(())
    }
}
