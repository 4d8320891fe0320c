//! The controller's declarations: its modes and the causes of mode changes, and its commands,
//! events, telemetry channels and parameters (the dictionary entries).

/// The controller's mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Mode {
    /// No task: the target follows the measured joints (the arm stays where it is).
    Idle = 0,
    /// Holds the commanded pose (jogs run here).
    Hold = 1,
    /// Moves along `-z_c` slowly until the normal force passes the contact threshold (at the
    /// start of a cut, and again to re-acquire contact lost while cutting).
    Approach = 2,
    /// Hybrid control: force along `z_c`, motion along `x_c`, fixture on `y_c`.
    Cutting = 3,
    /// Moves along `+z_c` by a distance, then holds.
    Retract = 4,
    /// The arm state is unusable or the solver failed: the last target is frozen.
    Fault = 5,
}

impl Mode {
    /// The mode's name.
    pub const fn name(self) -> &'static str {
        match self {
            Mode::Idle => "IDLE",
            Mode::Hold => "HOLD",
            Mode::Approach => "APPROACH",
            Mode::Cutting => "CUTTING",
            Mode::Retract => "RETRACT",
            Mode::Fault => "FAULT",
        }
    }

    /// The mode with this code, if any.
    pub const fn from_u8(v: u8) -> Option<Mode> {
        match v {
            0 => Some(Mode::Idle),
            1 => Some(Mode::Hold),
            2 => Some(Mode::Approach),
            3 => Some(Mode::Cutting),
            4 => Some(Mode::Retract),
            5 => Some(Mode::Fault),
            _ => None,
        }
    }
}

/// Why the mode changed (the `cause` argument of `MODE_CHANGED`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Cause {
    /// A command (START_CUT, STOP, JOG, RETRACT).
    Command = 0,
    /// The normal force passed the contact threshold during the approach.
    Contact = 1,
    /// The cut reached its length.
    CutComplete = 2,
    /// The retract distance was covered.
    RetractDone = 3,
    /// The normal force passed its limit.
    ForceLimit = 4,
    /// The normal force stayed below the contact-loss threshold too long.
    ContactLost = 5,
    /// A dig-in (detected by the controller from the measurements).
    DigIn = 6,
    /// The arm state was invalid or not finite.
    ArmInvalid = 7,
    /// The wrench was invalid or not finite.
    WrenchInvalid = 8,
    /// The drive is not enabled.
    DriveDisabled = 9,
    /// The IK solver failed or produced a non-finite target.
    SolverFailure = 10,
    /// The approach covered its maximum distance without contact.
    ApproachFailed = 11,
}

/// How a dig-in was seen (the `source` argument of `DIG_IN`), from the measurements only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum DigInSource {
    /// The tangential force far above the friction model `mu f_n + F_c`.
    Friction = 1,
    /// The tip stalled along `x_c` while motion was commanded and the normal force rose.
    Stall = 2,
    /// The contact turned far stiffer than a blanket: the normal force against the
    /// commanded depth says the cutter is on the plate.
    Stiffness = 3,
}

kernel::commands! {
    /// Commands of the hybrid controller.
    pub enum ControllerCmd {
        /// Approach the surface, then cut along x_c at speed_m_s (0: follow the operator's
        /// motion; at most MAX_CUT_SPEED) for length_m (0: unlimited). From IDLE or HOLD.
        StartCut = 0x00 { speed_m_s: f64 [0.0, 0.2, "m/s"], length_m: f64 [0.0, 10.0, "m"] },
        /// Stop: go to HOLD (from FAULT: back to IDLE once the arm state is valid).
        Stop = 0x01 {},
        /// Set a constant desired normal force (above 0, below FORCE_LIMIT).
        SetForce = 0x02 { force_n: f64 [0.0, 150.0, "N"] },
        /// Set a sinusoidal desired normal force mean_n + amplitude_n sin(2 pi t / period_s),
        /// t from the command's time (never below 0, peak below FORCE_LIMIT).
        SetForceProfile = 0x03 {
            mean_n: f64 [0.0, 150.0, "N"],
            amplitude_n: f64 [0.0, 150.0, "N"],
            period_s: f64 [0.1, 1000.0, "s"],
        },
        /// Move the commanded tip by (dx_m, dy_m, dz_m) in the cutter frame at the jog speed,
        /// from IDLE or HOLD; answers when the move is done.
        /// Each component at most JOG_MAX.
        Jog = 0x04 {
            dx_m: f64 [-0.1, 0.1, "m"],
            dy_m: f64 [-0.1, 0.1, "m"],
            dz_m: f64 [-0.1, 0.1, "m"],
        },
        /// Move along +z_c by distance_m (above 0), then hold.
        Retract = 0x05 { distance_m: f64 [0.0, 0.1, "m"] },
        /// Apply (or ignore) the registration's correction rate.
        SetCorrection = 0x06 { enabled: bool },
    }
}

kernel::events! {
    /// Events of the hybrid controller.
    pub enum ControllerEvent {
        /// The mode changed (codes: 0 IDLE, 1 HOLD, 2 APPROACH, 3 CUTTING, 4 RETRACT, 5 FAULT;
        /// causes: see the README).
        ModeChanged = 0x00 { from: u8, to: u8, cause: u8 } ActivityHi "mode {} -> {} (cause {})",
        /// The normal force passed its limit: stop and retract.
        ForceLimit = 0x01 { force_n: f64, limit_n: f64 } WarningHi "normal force {} N over the limit {} N: retracting",
        /// Contact was lost while cutting: approach again (at REACQUIRE_SPEED, ending at the
        /// contact threshold), then cut on from where the cut was.
        ContactLost = 0x02 { force_n: f64, duration_s: f64 } WarningHi "contact lost (normal force {} N for {} s): re-acquiring",
        /// Dig-in seen in the measurements (source 1: friction model, 2: stall): retract.
        DigIn = 0x03 { source: u8, tangential_n: f64, normal_n: f64 } WarningHi "dig-in (source {}, tangential {} N, normal {} N): retracting",
        /// The arm state is invalid or not finite.
        ArmStateInvalid = 0x04 { mode: u8 } WarningHi "arm state invalid in mode {}",
        /// The wrench is invalid or not finite.
        WrenchInvalid = 0x05 { mode: u8 } WarningHi "wrench invalid in mode {}",
        /// A motion or correction input was not finite and was ignored (port 0 motion, 1 correction).
        InputInvalid = 0x06 { port: u8 } WarningLo "non-finite input on port {} ignored" throttle 10,
        /// The IK solver failed or its target was not finite.
        SolverFailure = 0x07 { mode: u8 } WarningHi "IK failure in mode {}: target frozen",
        /// The approach made contact.
        ContactMade = 0x08 { force_n: f64, distance_m: f64 } ActivityHi "contact at {} N after {} m",
        /// The approach went its whole distance without contact.
        ApproachFailed = 0x09 { distance_m: f64 } WarningLo "no contact after {} m of approach",
        /// The cut reached its length.
        CutComplete = 0x0A { distance_m: f64 } ActivityHi "cut complete after {} m",
        /// The retract finished.
        RetractDone = 0x0B { distance_m: f64 } ActivityLo "retracted {} m",
        /// A jog finished.
        JogDone = 0x0C { dx_m: f64, dy_m: f64, dz_m: f64 } ActivityLo "jog ({}, {}, {}) m done",
        /// The drive is not enabled: back to IDLE.
        DriveDisabled = 0x0D { mode: u8 } WarningLo "drive disabled in mode {}",
        /// A joint target was clamped inside its limit margin.
        TargetClamped = 0x0E { joint: u8, value: f64 } WarningLo "joint {} target {} rad clamped to its limit margin" throttle 10,
        /// The desired force changed.
        ForceSet = 0x0F { mean_n: f64, amplitude_n: f64, period_s: f64 } ActivityLo "desired force {} N + {} N sin(2 pi t / {} s)",
        /// The correction was enabled or disabled.
        CorrectionSet = 0x10 { enabled: bool } ActivityLo "correction enabled: {}",
        /// The fixture's half-width changed.
        FixtureSet = 0x11 { half_width_m: f64 } ActivityLo "fixture half-width {} m",
        /// The commanded pose ran too far ahead of what the joints reach and was pulled back.
        PoseLimited = 0x12 { error_m: f64, error_rad: f64 } WarningLo "commanded pose {} m / {} rad ahead of the joints: limited" throttle 10,
    }
}

kernel::tlm_struct! {
    /// A twist as telemetry: linear and angular velocity.
    #[derive(Default)]
    pub struct Twist {
        /// Linear velocity (m/s).
        pub v: Vec3,
        /// Angular velocity (rad/s).
        pub w: Vec3,
    }
}

use Twist as TwistTlm;
use kernel::Vec3;

kernel::telemetry! {
    /// Channels of the hybrid controller (positions in the base frame, twists in the cutter frame).
    pub enum ControllerTlm {
        /// The mode (0 IDLE, 1 HOLD, 2 APPROACH, 3 CUTTING, 4 RETRACT, 5 FAULT).
        Mode = 0x00: u8 [on_change],
        /// The measured normal force.
        NormalForce = 0x01: f64 in "N",
        /// The desired normal force.
        DesiredForce = 0x02: f64 in "N",
        /// Desired minus measured normal force.
        ForceError = 0x03: f64 in "N",
        /// The integral term of the force law (its share of v_z).
        IntegralTerm = 0x04: f64 in "m/s",
        /// Commanded tip position.
        CmdPos = 0x05: Vec3 in "m",
        /// Measured tip position.
        MeasPos = 0x08: Vec3 in "m",
        /// Commanded twist in the cutter frame: linear `v` (m/s) and angular `w` (rad/s).
        Twist = 0x0B: TwistTlm in "m/s, rad/s",
        /// Correction rate applied about x_c.
        CorrWx = 0x11: f64 in "rad/s",
        /// Correction rate applied about y_c.
        CorrWy = 0x12: f64 in "rad/s",
        /// Distance cut along x_c since the cut started.
        CutDistance = 0x13: f64 in "m",
        /// Lateral offset of the commanded tip from the cut line (along y_c).
        LateralError = 0x14: f64 in "m",
        /// Tangential force magnitude (x_c, y_c).
        TangentialForce = 0x15: f64 in "N",
        /// Position error between the commanded pose and FK of the commanded joints.
        IkError = 0x16: f64 in "m",
        /// Correction applied.
        CorrectionEnabled = 0x17: bool [on_change],
        /// Targets clamped inside the joint-limit margin (count).
        Clamps = 0x18: u32 [on_change],
        /// Contact losses while cutting (each re-acquired by approaching again).
        ContactLosses = 0x19: u32 [on_change],
        /// The surface slope along x_c fed forward into the motion along z_c (tan of the
        /// angle; positive: the surface falls away along +x_c).
        SurfaceSlope = 0x1A: f64,
        /// Where the slope came from: 0 none, 1 the measured contact path, 2 registration.
        SlopeSource = 0x1B: u8 [on_change],
    }
}

kernel::params! {
    /// Parameters of the hybrid controller.
    pub enum ControllerParam {
        /// Proportional gain of the force law (v_z per newton of error).
        ForceKp = 0x00: f64 = 0.003, range(0.0, 0.05) in "m/s/N",
        /// Integral gain of the force law.
        ForceKi = 0x01: f64 = 0.04, range(0.0, 1.0) in "m/s/(N s)",
        /// Largest share of v_z the integral term may hold (anti-windup clamp).
        IntegralLimit = 0x02: f64 = 0.008, range(0.0, 0.05) in "m/s",
        /// Speed limit along z_c under force control.
        MaxNormalSpeed = 0x03: f64 = 0.01, range(0.0005, 0.05) in "m/s",
        /// Blanket stiffness for the desired-force-rate feed-forward (0: none).
        FfStiffness = 0x04: f64 = 12400.0, range(0.0, 1000000.0) in "N/m",
        /// Normal force that stops the task and retracts.
        ForceLimit = 0x05: f64 = 20.0, range(1.0, 150.0) in "N",
        /// Normal force that ends the approach (contact made).
        ContactThreshold = 0x06: f64 = 1.0, range(0.05, 50.0) in "N",
        /// Normal force below which contact counts as lost while cutting.
        ContactLostForce = 0x07: f64 = 0.5, range(0.0, 50.0) in "N",
        /// How long the force must stay low before contact counts as lost.
        ContactLostTime = 0x08: f64 = 0.2, range(0.001, 10.0) in "s",
        /// Approach speed along -z_c. 5 mm/s closes the test bed's 3.5 mm start gap in 0.7 s,
        /// before the operator starts; on a 12.4 kN/m blanket the force then rises 62 N/s, so
        /// a 1 ms cycle overshoots CONTACT_THRESHOLD by 0.06 N.
        ApproachSpeed = 0x09: f64 = 0.005, range(0.0001, 0.02) in "m/s",
        /// Longest approach before giving up.
        ApproachMaxDistance = 0x0A: f64 = 0.02, range(0.0001, 0.2) in "m",
        /// Retract speed along +z_c.
        RetractSpeed = 0x0B: f64 = 0.01, range(0.0001, 0.05) in "m/s",
        /// Retract distance of the safety retracts (force limit, dig-in).
        RetractDistance = 0x0C: f64 = 0.01, range(0.0001, 0.1) in "m",
        /// Stiffness of the virtual fixture's spring outside the band.
        FixtureStiffness = 0x0D: f64 = 5.0, range(0.0, 100.0) in "1/s",
        /// Half-width of the virtual fixture's band around the cut line.
        FixtureHalfWidth = 0x0E: f64 = 0.002, range(0.0, 0.1) in "m",
        /// Speed limit along x_c and y_c.
        MaxCutSpeed = 0x0F: f64 = 0.05, range(0.0, 0.2) in "m/s",
        /// Limit of the operator's yaw rate.
        MaxYawRate = 0x10: f64 = 0.3, range(0.0, 2.0) in "rad/s",
        /// Limit of the correction rate (each axis).
        MaxCorrectionRate = 0x11: f64 = 0.0175, range(0.0, 0.5) in "rad/s",
        /// Gain of the pose-error feedback against FK of the commanded joints.
        PoseGain = 0x12: f64 = 30.0, range(0.0, 200.0) in "1/s",
        /// Damping of the least-squares solve.
        DlsDamping = 0x13: f64 = 0.01, range(0.0001, 1.0),
        /// Null-space pull towards the comfortable posture.
        ComfortGain = 0x14: f64 = 0.5, range(0.0, 20.0) in "1/s",
        /// Null-space push away from the joint limits at the limit margin.
        LimitGain = 0x15: f64 = 0.5, range(0.0, 10.0) in "rad/s",
        /// Width of the zone inside the limits where the push acts.
        LimitZone = 0x16: f64 = 0.2, range(0.0, 1.0) in "rad",
        /// Targets stay this far inside the joint limits.
        LimitMargin = 0x17: f64 = 0.03, range(0.0, 0.5) in "rad",
        /// Joint speed limit of the targets (the whole rate vector is scaled).
        MaxJointSpeed = 0x18: f64 = 1.0, range(0.01, 5.0) in "rad/s",
        /// Friction coefficient of the dig-in friction model.
        FrictionMu = 0x19: f64 = 0.5, range(0.0, 5.0),
        /// Friction offset of the dig-in friction model.
        FrictionFc = 0x1A: f64 = 1.0, range(0.0, 50.0) in "N",
        /// Tangential excess over mu f_n + F_c that counts as a dig-in.
        DigInMargin = 0x1B: f64 = 10.0, range(0.1, 100.0) in "N",
        /// How long the excess must last.
        DigInTime = 0x1C: f64 = 0.05, range(0.001, 5.0) in "s",
        /// Measured over commanded x_c speed below which the tip counts as stalled.
        StallRatio = 0x1D: f64 = 0.2, range(0.0, 1.0),
        /// Smallest commanded x_c speed the stall check looks at.
        StallMinSpeed = 0x1E: f64 = 0.002, range(0.0, 0.1) in "m/s",
        /// Normal force above the desired one that makes a stall a dig-in.
        StallForceRise = 0x1F: f64 = 3.0, range(0.0, 100.0) in "N",
        /// How long the stall must last.
        StallTime = 0x20: f64 = 0.3, range(0.001, 10.0) in "s",
        /// Jog speed.
        JogSpeed = 0x21: f64 = 0.005, range(0.0001, 0.05) in "m/s",
        /// Largest jog per axis.
        JogMax = 0x22: f64 = 0.02, range(0.0, 0.1) in "m",
        /// Largest distance the commanded tip may run ahead of FK of the commanded joints
        /// (the commanded pose is pulled back to it: no windup when the arm cannot follow).
        MaxPoseError = 0x23: f64 = 0.005, range(0.0001, 0.1) in "m",
        /// Largest angle the commanded orientation may run ahead of FK of the commanded joints.
        MaxOrientationError = 0x24: f64 = 0.05, range(0.0001, 1.0) in "rad",
        /// Apparent contact stiffness (normal force against the commanded depth, over the
        /// last 200 ms) above which, with the force ringing (DIG_IN_RING), the cutter has
        /// pressed through the blanket onto the plate: a dig-in. The blanket is about
        /// 12 kN/m, the plate hundreds of kN/m (felt through the arm's compliance).
        DigInStiffness = 0x25: f64 = 20000.0, range(1000.0, 10000000.0) in "N/m",
        /// Rms force error over the last 200 ms above which, with the contact stiff
        /// (DIG_IN_STIFFNESS), the force loop is bouncing on the plate.
        DigInRing = 0x26: f64 = 1.2, range(0.05, 50.0) in "N",
        /// The steepest surface slope along x_c the force loop must follow (deg). The force
        /// loop's speed limit along z_c is MAX_NORMAL_SPEED + |v_x| tan(this): at the
        /// operator's 4.2 cm/s on a plate tilted by the paper's largest 20 deg the surface
        /// moves 1.5 cm/s along z_c; 25 deg leaves 5 deg for the tilt the correction and the
        /// operator add (2 cm/s at 4.2 cm/s).
        MaxSurfaceSlopeDeg = 0x27: f64 = 25.0, range(0.0, 60.0) in "deg",
        /// Approach speed along -z_c when contact was lost while cutting (re-acquiring). The
        /// force stays bounded: the approach ends at CONTACT_THRESHOLD and the force limit
        /// holds throughout; 5 mm/s closes a gap of a few millimetres in about a second.
        ReacquireSpeed = 0x28: f64 = 0.005, range(0.0001, 0.05) in "m/s",
        /// Distance constant of the measured slope of the contact path (the slope used
        /// until registration knows it): long enough to average the force loop's ripple, short
        /// against a cut of 10 cm.
        SlopeLength = 0x29: f64 = 0.01, range(0.0005, 1.0) in "m",
        /// Feed the surface slope forward into the motion along z_c.
        SlopeFeedForward = 0x2A: bool = true, range(false, true),
    }
}
