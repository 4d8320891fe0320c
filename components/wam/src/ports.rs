//! Port types, in the order data flows through one control cycle: hardware feedback, arm
//! state and wrench, operator motion and registration correction, joint targets, hardware
//! commands.

use nalgebra::{Matrix3, Vector3};

pub use crate::kinematics::{Jacobian, N_JOINTS};

/// A joint vector (rad, or rad/s).
pub type Joints = crate::kinematics::JointVector;

/// Hardware -> arm driver: one encoder reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointFeedback {
    /// Joint positions (rad).
    pub q: Joints,
    /// Joint velocities (rad/s).
    pub qd: Joints,
    /// The hardware's sample counter (a stale reading repeats it).
    pub seq: u64,
}

/// Hardware -> F/T sensor: one raw reading of the JR3.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FtCounts {
    /// Raw counts `[Fx, Fy, Fz, Mx, My, Mz]` in the sensor's raw frame, as the driver
    /// delivers them: integers within +-16384 from a healthy JR3; anything else (NaN, out of
    /// range) is a fault the F/T component must catch.
    pub counts: [f64; 6],
    /// Per-channel saturation flags.
    pub saturated: [bool; 6],
    /// The sensor's sample counter (a stale reading repeats it).
    pub seq: u64,
}

/// Arm driver -> hardware: servo setpoints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointCmd {
    /// Position setpoints (rad).
    pub q: Joints,
    /// Velocity feed-forward (rad/s).
    pub qd: Joints,
}

/// Arm driver -> controller, F/T sensor, registration: the arm's state through the nominal
/// kinematic model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState {
    /// Measured joint positions (rad).
    pub q: Joints,
    /// Measured joint velocities (rad/s).
    pub qd: Joints,
    /// Cutter orientation: maps cutter-frame vectors into the base frame.
    pub tip_r: Matrix3<f64>,
    /// Cutter tip position in the base frame (m).
    pub tip_p: Vector3<f64>,
    /// Sensor orientation in the base frame.
    pub sensor_r: Matrix3<f64>,
    /// Cutter tip linear velocity in the base frame (m/s): the linear rows of the tip's
    /// geometric Jacobian at `q` times `qd` (the whole Jacobian is not sent: 336 bytes that
    /// every receiver would copy, for the one product the controller uses).
    pub tip_v: Vector3<f64>,
    /// The last joint command sent to the hardware (rad).
    pub q_cmd: Joints,
    /// The data are fresh and finite.
    pub valid: bool,
    /// The drive is enabled and accepting targets.
    pub enabled: bool,
}

impl ArmState {
    /// The state at measured joints `q` (velocities `qd`, last command `q_cmd`), its poses
    /// and tip velocity from one forward-kinematics evaluation `fr` of the nominal model at
    /// `q`.
    pub fn from_frames(
        q: Joints,
        qd: Joints,
        q_cmd: Joints,
        fr: &crate::kinematics::FkFrames,
        valid: bool,
        enabled: bool,
    ) -> Self {
        Self {
            q,
            qd,
            tip_r: fr.tip.r,
            tip_p: fr.tip.p,
            sensor_r: fr.sensor.r,
            tip_v: crate::kinematics::WamModel::tip_velocity_from(fr, &qd),
            q_cmd,
            valid,
            enabled,
        }
    }

    /// A valid, enabled state of `model` at rest at `q`, commanded to `q` (tests and
    /// benches set the arm up with it).
    pub fn at_rest(model: &crate::kinematics::WamModel, q: &Joints) -> Self {
        Self::from_frames(*q, [0.0; N_JOINTS], *q, &model.fk_frames(q), true, true)
    }
}

impl Default for ArmState {
    fn default() -> Self {
        Self {
            q: [0.0; N_JOINTS],
            qd: [0.0; N_JOINTS],
            tip_r: Matrix3::identity(),
            tip_p: Vector3::zeros(),
            sensor_r: Matrix3::identity(),
            tip_v: Vector3::zeros(),
            q_cmd: [0.0; N_JOINTS],
            valid: false,
            enabled: false,
        }
    }
}

/// F/T sensor -> controller, registration: the contact load on the tool, bias and tool
/// weight removed, filtered, in the cutter frame at the tip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wrench {
    /// Force (N); `f.z` is the normal force, positive when pressing into the surface.
    pub f: Vector3<f64>,
    /// Moment about the tip (N m).
    pub m: Vector3<f64>,
    /// Fresh, finite and not saturated.
    pub valid: bool,
}

impl Default for Wrench {
    fn default() -> Self {
        Self {
            f: Vector3::zeros(),
            m: Vector3::zeros(),
            valid: false,
        }
    }
}

/// Teleop player -> controller: the operator's motion now, in the cutter frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotionSetpoint {
    /// Speed along `x_c` (m/s).
    pub vx: f64,
    /// Speed along `y_c` (m/s).
    pub vy: f64,
    /// Turn rate about `z_c` (rad/s), for the corners of a patch.
    pub yaw_rate: f64,
    /// A motion stream is playing (false: hold).
    pub active: bool,
}

/// Registration -> controller: the correction to apply to the cutter's orientation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Correction {
    /// Angular velocity in the cutter frame (rad/s): `y` from Algorithm 2, `x` once the
    /// full normal is observable.
    pub omega: Vector3<f64>,
    /// The estimated misalignment about `y_c` (rad).
    pub alpha_e: f64,
    /// An estimate exists.
    pub valid: bool,
    /// The estimated plate normal in the base frame (unit), for the controller's slope
    /// feed-forward along `x_c`; meaningful when `normal_valid`.
    pub normal_base: Vector3<f64>,
    /// The plate's slope along the cutting direction is known (`normal_base` holds it).
    pub normal_valid: bool,
}

impl Default for Correction {
    fn default() -> Self {
        Self {
            omega: Vector3::zeros(),
            alpha_e: 0.0,
            valid: false,
            normal_base: Vector3::z(),
            normal_valid: false,
        }
    }
}

/// Controller -> arm driver: where the joints should go this cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointTarget {
    /// Position targets (rad).
    pub q: Joints,
    /// Velocity feed-forward (rad/s).
    pub qd: Joints,
}

/// True when every element is finite. Branch-free: `v * 0.0` is `0.0` for a finite `v` and
/// NaN for an infinite or NaN one, so the sum is zero exactly when all are finite (one
/// multiply-add and no compare-and-branch per element: this runs on every input, every
/// cycle).
#[inline]
pub fn all_finite(x: &[f64]) -> bool {
    x.iter().fold(0.0, |acc, v| acc + v * 0.0) == 0.0
}
