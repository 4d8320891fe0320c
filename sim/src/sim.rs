//! The simulator proper: the servoed WAM in contact with the blanket, and the F/T sensor.
//!
//! [`Sim::step`] advances one flight tick (1 ms) in `sim.substeps` physics substeps and does not
//! allocate. Per tick it evaluates the truth forward kinematics and Jacobian once; within the
//! tick the tip moves with the linearisation `p = p0 + J_v (q - q0)`.
//!
//! Joint model (per joint, decoupled, gravity assumed compensated by the servo, as libbarrett
//! does): `I qdd = tau + (J^T F)_i - b qd` with the servo torque
//! `tau = sat(kp (q_cmd - q_enc) + kd (qd_cmd - qd), tau_max)` computed once per tick (a 1 kHz
//! digital servo, held over the substeps), and hard stops at the joint limits. The contact
//! force `F` couples the joints through the truth Jacobian. With `arm.transmission_stiffness`
//! set, the encoders sit on the motor side of a massless cable: they read `q - (J^T F)_i / k_t`
//! and the servo acts on that reading.

use crate::kinematics::{FkFrames, JointVector, N_JOINTS, Pose, WamModel};
use crate::noise::Noise;
use crate::plate::{ContactResult, Plate};
use crate::scenario::{Scenario, ScenarioError};
use crate::sensor::{FtRaw, Jr3Scaling, Sensor, SensorParams, ToolMass};
use nalgebra::{Matrix3, Vector3};

/// Largest accepted joint velocity set-point (rad/s).
pub const MAX_JOINT_SPEED: f64 = 5.0;

/// Flight tick (s).
pub const TICK_S: f64 = 1e-3;

/// Joint set-points for the per-joint servo.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointCommand {
    /// Position set-points (rad), inside the joint limits.
    pub q: JointVector,
    /// Velocity set-points (rad/s), at most [`MAX_JOINT_SPEED`] in magnitude.
    pub qd: JointVector,
}

/// What the joint encoders give.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// Reading counter (one per tick; for watchdogs).
    pub seq: u64,
    /// Time of the reading (s).
    pub t_s: f64,
    /// Encoder-quantized joint positions (rad).
    pub q: JointVector,
    /// Joint velocities from differenced encoder positions, low-pass filtered (rad/s).
    pub qd: JointVector,
}

/// Ground truth after the latest step (not available to the flight side).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Time (s).
    pub t_s: f64,
    /// True joint positions (rad).
    pub q: JointVector,
    /// True joint velocities (rad/s).
    pub qd: JointVector,
    /// True cutter frame in the base frame.
    pub tip: Pose,
    /// Contact force on the tool (base frame, N).
    pub contact_force: [f64; 3],
    /// Normal contact force (N, positive pressing).
    pub normal_force_n: f64,
    /// Friction force magnitude (N).
    pub friction_force_n: f64,
    /// Penetration into the blanket (m; negative: gap above the blanket).
    pub penetration_m: f64,
    /// Local blanket stiffness under the tip (N/m; 0 without contact).
    pub k_local_n_per_m: f64,
    /// In contact with the blanket.
    pub in_contact: bool,
    /// Through the blanket onto the plate (dig-in).
    pub dig_in: bool,
    /// Friction sliding.
    pub slipping: bool,
    /// True misalignment about y_c (deg), see [`Plate::alpha_deg`].
    pub alpha_deg: f64,
    /// True misalignment about x_c (deg), see [`Plate::beta_deg`].
    pub beta_deg: f64,
    /// True plate normal (base frame).
    pub plate_normal: [f64; 3],
    /// Noise-free load on the sensor, sensor frame (contact plus tool weight; N, N m).
    pub sensor_load: [f64; 6],
    /// Current sensor drift (N, N m).
    pub sensor_drift: [f64; 6],
    /// Joints whose servo torque saturated during the step.
    pub torque_saturated: [bool; N_JOINTS],
    /// Joints that sat on a hard stop during the step.
    pub at_limit: [bool; N_JOINTS],
}

/// Why a step was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimError {
    /// A set-point is NaN or infinite.
    NonFinite {
        /// Joint index (0-based).
        joint: usize,
    },
    /// A position set-point is outside the joint's limits.
    PositionOutOfRange {
        /// Joint index (0-based).
        joint: usize,
        /// The offending value (rad).
        value: f64,
    },
    /// A velocity set-point is above [`MAX_JOINT_SPEED`].
    VelocityOutOfRange {
        /// Joint index (0-based).
        joint: usize,
        /// The offending value (rad/s).
        value: f64,
    },
}

impl core::fmt::Display for SimError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SimError::NonFinite { joint } => {
                write!(f, "joint {} command is not finite", joint + 1)
            }
            SimError::PositionOutOfRange { joint, value } => {
                write!(
                    f,
                    "joint {} position command {value} rad is outside its limits",
                    joint + 1
                )
            }
            SimError::VelocityOutOfRange { joint, value } => write!(
                f,
                "joint {} velocity command {value} rad/s exceeds {MAX_JOINT_SPEED} rad/s",
                joint + 1
            ),
        }
    }
}

impl std::error::Error for SimError {}

/// Validate a joint command against a model's limits.
pub fn check_command(model: &WamModel, cmd: &JointCommand) -> Result<(), SimError> {
    for i in 0..N_JOINTS {
        if !cmd.q[i].is_finite() || !cmd.qd[i].is_finite() {
            return Err(SimError::NonFinite { joint: i });
        }
        if !model.limits[i].contains(cmd.q[i]) {
            return Err(SimError::PositionOutOfRange {
                joint: i,
                value: cmd.q[i],
            });
        }
        if cmd.qd[i].abs() > MAX_JOINT_SPEED {
            return Err(SimError::VelocityOutOfRange {
                joint: i,
                value: cmd.qd[i],
            });
        }
    }
    Ok(())
}

/// Joint servo parameters.
#[derive(Debug, Clone, Copy)]
struct Servo {
    kp: JointVector,
    kd: JointVector,
    inv_inertia: JointVector,
    viscous: JointVector,
    tau_max: JointVector,
    enc_step: JointVector,
    inv_enc_step: JointVector,
    /// 1 / transmission stiffness (0 = rigid).
    inv_trans: JointVector,
}

/// The simulator.
#[derive(Debug, Clone)]
pub struct Sim {
    nominal: WamModel,
    truth_model: WamModel,
    servo: Servo,
    q: JointVector,
    qd: JointVector,
    cmd: JointCommand,
    joint_state: JointState,
    q_enc_prev: JointVector,
    vel_alpha: f64,
    plate: Plate,
    sensor: Sensor,
    tool: ToolMass,
    r_tip_sensor: Vector3<f64>,
    noise: Noise,
    t_s: f64,
    steps: u64,
    substeps: u32,
    sensor_every: u32,
    dt: f64,
    start_q: JointVector,
    raw: RawTruth,
    tau_ext: JointVector,
    trig: [(f64, f64); N_JOINTS],
    trig_q: JointVector,
    trig_age: u32,
    seed: u64,
}

/// What the step stores for [`Sim::truth`], which derives the rest on demand.
#[derive(Debug, Clone, Copy)]
struct RawTruth {
    tip: Pose,
    contact: ContactResult,
    load: [f64; 6],
    sat: [bool; N_JOINTS],
    lim: [bool; N_JOINTS],
}

/// Quantize to encoder steps (round half to even by the 1.5 * 2^52 trick: exact and cheap for
/// counts below 2^51).
#[inline]
fn quant(x: f64, step: f64, inv: f64) -> f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    ((x * inv + MAGIC) - MAGIC) * step
}

impl Sim {
    /// Build the simulator for a scenario: truth model (with calibration error), plate,
    /// blanket, sensor; the arm starts at rest at the scenario's start pose above the blanket.
    pub fn new(sc: &Scenario) -> Result<Sim, ScenarioError> {
        let nominal = WamModel::nominal().with_tool(crate::ToolTransform {
            tip_m: sc.sensor.tip_m,
            ..crate::ToolTransform::nominal()
        });
        let mut cal = Noise::new(sc.run.seed, 1);
        let mut offsets = [[0.0; 4]; N_JOINTS];
        let sm = sc.arm.calibration_error_m;
        let sa = sc.arm.calibration_error_deg.to_radians();
        for o in offsets.iter_mut() {
            *o = [
                sm * cal.gauss(),
                sm * cal.gauss(),
                sa * cal.gauss(),
                sa * cal.gauss(),
            ];
        }
        let truth_model = nominal.perturbed(&offsets);
        let mut field_rng = Noise::new(sc.run.seed, 2);
        let mut plate = Plate::new(&sc.plate, &sc.blanket, &mut field_rng);
        plate.set_step(TICK_S / f64::from(sc.sim.substeps.max(1)));
        let a = &sc.arm;
        let mut servo = Servo {
            kp: a.kp,
            kd: a.kd,
            inv_inertia: [0.0; N_JOINTS],
            viscous: a.viscous,
            tau_max: a.torque_limit,
            enc_step: [0.0; N_JOINTS],
            inv_enc_step: [0.0; N_JOINTS],
            inv_trans: [0.0; N_JOINTS],
        };
        for i in 0..N_JOINTS {
            servo.inv_inertia[i] = 1.0 / a.inertia[i];
            servo.enc_step[i] = 2.0 * core::f64::consts::PI / a.encoder_counts_per_rev[i];
            servo.inv_enc_step[i] = 1.0 / servo.enc_step[i];
            let kt = a.transmission_stiffness[i];
            servo.inv_trans[i] = if kt > 0.0 { 1.0 / kt } else { 0.0 };
        }
        let s = &sc.sensor;
        let sensor_params = SensorParams {
            scaling: Jr3Scaling {
                full_scale: s.full_scale,
                ..Jr3Scaling::jr3_default()
            },
            tool: ToolMass {
                mass_kg: s.tool_mass_kg,
                com_m: s.tool_com_m,
            },
            bias: s.bias,
            noise: [s.noise_n, s.noise_nm],
            drift: [s.drift_n, s.drift_nm],
            drift_tau_s: s.drift_tau_s,
            lowpass_hz: s.lowpass_hz,
            rate_hz: sc.sim.sensor_rate_hz,
        };
        // Start pose: above the nominal blanket surface, cutter aligned with the nominal plate.
        let start = start_pose(sc, &plate);
        let start_q =
            crate::ik::solve(&nominal, &start, &sc.arm.comfort_q, 400).ok_or_else(|| {
                ScenarioError::Invalid {
                    field: "plate.origin_m".into(),
                    line: 0,
                    message: "start pose above the plate is not reachable by the arm".into(),
                }
            })?;
        let per_ms = (sc.sim.sensor_rate_hz / 1000.0).round() as u32;
        let substeps = sc.sim.substeps;
        let mut sim = Sim {
            nominal,
            truth_model,
            servo,
            q: start_q,
            qd: [0.0; N_JOINTS],
            cmd: JointCommand {
                q: start_q,
                qd: [0.0; N_JOINTS],
            },
            joint_state: JointState::default(),
            q_enc_prev: [0.0; N_JOINTS],
            vel_alpha: 1.0 - (-2.0 * core::f64::consts::PI * 100.0 * TICK_S).exp(),
            plate,
            sensor: Sensor::new(sensor_params),
            tool: sensor_params.tool,
            r_tip_sensor: Vector3::new(0.0, 0.0, s.tip_m),
            noise: Noise::new(sc.run.seed, 3),
            t_s: 0.0,
            steps: 0,
            substeps,
            sensor_every: substeps / per_ms.max(1),
            dt: TICK_S / f64::from(substeps),
            start_q,
            raw: RawTruth {
                tip: Pose::identity(),
                contact: ContactResult::default(),
                load: [0.0; 6],
                sat: [false; N_JOINTS],
                lim: [false; N_JOINTS],
            },
            tau_ext: [0.0; N_JOINTS],
            trig: [(0.0, 1.0); N_JOINTS],
            trig_q: start_q,
            trig_age: 0,
            seed: sc.run.seed,
        };
        sim.reset_joints(&start_q);
        Ok(sim)
    }

    /// Put the arm at rest at `q` (clamped into the limits), holding it there; the sensor takes
    /// a fresh sample. Meant for start-up and tests.
    pub fn reset_joints(&mut self, q: &JointVector) {
        for i in 0..N_JOINTS {
            let l = self.truth_model.limits[i];
            self.q[i] = q[i].clamp(l.min, l.max);
        }
        self.qd = [0.0; N_JOINTS];
        self.tau_ext = [0.0; N_JOINTS];
        self.cmd = JointCommand {
            q: self.q,
            qd: [0.0; N_JOINTS],
        };
        for i in 0..N_JOINTS {
            self.q_enc_prev[i] = quant(
                self.q[i],
                self.servo.enc_step[i],
                self.servo.inv_enc_step[i],
            );
        }
        self.joint_state = JointState {
            seq: self.steps,
            t_s: self.t_s,
            q: self.q_enc_prev,
            qd: [0.0; N_JOINTS],
        };
        // One zero-length evaluation for the truth and a first sensor sample.
        self.trig = self.truth_model.joint_trig(&self.q);
        self.trig_q = self.q;
        self.trig_age = 0;
        let frames = self.truth_model.fk_frames_trig(&self.trig);
        let c = self.plate.contact(&frames.tip.p, &Vector3::zeros());
        let load = self.sensor_load(&frames, &c.force);
        self.sensor.sample(&load, &mut self.noise);
        self.update_truth(&frames, &c, &load, [false; N_JOINTS], [false; N_JOINTS]);
    }

    fn sensor_load(&self, frames: &FkFrames, f_base: &Vector3<f64>) -> [f64; 6] {
        let rs: &Matrix3<f64> = &frames.sensor.r;
        let f = rs.transpose() * f_base;
        let m = self.r_tip_sensor.cross(&f);
        let g = self.tool.gravity_wrench(rs);
        [
            f.x + g[0],
            f.y + g[1],
            f.z + g[2],
            m.x + g[3],
            m.y + g[4],
            m.z + g[5],
        ]
    }

    fn update_truth(
        &mut self,
        frames: &FkFrames,
        c: &ContactResult,
        load: &[f64; 6],
        sat: [bool; N_JOINTS],
        lim: [bool; N_JOINTS],
    ) {
        self.raw = RawTruth {
            tip: frames.tip,
            contact: *c,
            load: *load,
            sat,
            lim,
        };
    }

    /// Motor-side angle of joint `i` (where the encoder is): the link angle minus the cable's
    /// stretch under the external torque (quasi-static, massless cable).
    #[inline]
    fn motor_q(&self, i: usize) -> f64 {
        self.q[i] - self.tau_ext[i] * self.servo.inv_trans[i]
    }

    /// Sines and cosines of the truth joint angles, tracked incrementally (angle-addition with
    /// a series for the small per-tick increment), recomputed exactly every 1000 ticks or after
    /// a large jump.
    fn update_trig(&mut self) {
        self.trig_age += 1;
        if self.trig_age >= 1000 {
            self.trig_age = 0;
            self.trig = self.truth_model.joint_trig(&self.q);
            self.trig_q = self.q;
            return;
        }
        for i in 0..N_JOINTS {
            let d = self.q[i] - self.trig_q[i];
            if d.abs() > 0.02 {
                let off = self.truth_model.dh()[i].theta_offset;
                self.trig[i] = (self.q[i] + off).sin_cos();
            } else {
                let d2 = d * d;
                let sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0));
                let cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0);
                let (s0, c0) = self.trig[i];
                self.trig[i] = (s0 * cd + c0 * sd, c0 * cd - s0 * sd);
            }
        }
        self.trig_q = self.q;
    }

    /// Advance one flight tick (1 ms) with the given servo set-points. A command with a NaN,
    /// an infinite value, a position outside the joint limits or a speed above
    /// [`MAX_JOINT_SPEED`] is refused and nothing is integrated.
    pub fn step(&mut self, cmd: &JointCommand) -> Result<(), SimError> {
        check_command(&self.truth_model, cmd)?;
        self.cmd = *cmd;
        self.update_trig();
        let frames = self.truth_model.fk_frames_trig(&self.trig);
        let jac = WamModel::jacobian_from(&frames);
        let q0 = self.q;
        let p0 = frames.tip.p;
        let dt = self.dt;
        let sv = self.servo;
        let mut sat = [false; N_JOINTS];
        let mut lim = [false; N_JOINTS];
        let mut last = ContactResult::default();
        let mut last_load = [0.0; 6];
        // The joint servo runs at the flight rate: torques from the encoders, held (ZOH).
        let mut tau = [0.0; N_JOINTS];
        for i in 0..N_JOINTS {
            let q_meas = quant(self.motor_q(i), sv.enc_step[i], sv.inv_enc_step[i]);
            let t = sv.kp[i] * (cmd.q[i] - q_meas) + sv.kd[i] * (cmd.qd[i] - self.qd[i]);
            tau[i] = if t > sv.tau_max[i] {
                sat[i] = true;
                sv.tau_max[i]
            } else if t < -sv.tau_max[i] {
                sat[i] = true;
                -sv.tau_max[i]
            } else {
                t
            };
        }
        for s in 0..self.substeps {
            let mut p = p0;
            let mut v = Vector3::zeros();
            for i in 0..N_JOINTS {
                let jv = Vector3::new(jac[(0, i)], jac[(1, i)], jac[(2, i)]);
                p += jv * (self.q[i] - q0[i]);
                v += jv * self.qd[i];
            }
            let c = self.plate.contact(&p, &v);
            for i in 0..N_JOINTS {
                let tau_ext =
                    jac[(0, i)] * c.force.x + jac[(1, i)] * c.force.y + jac[(2, i)] * c.force.z;
                self.tau_ext[i] = tau_ext;
                let qdd = (tau[i] + tau_ext - sv.viscous[i] * self.qd[i]) * sv.inv_inertia[i];
                self.qd[i] += qdd * dt;
                self.q[i] += self.qd[i] * dt;
                let l = self.truth_model.limits[i];
                if self.q[i] < l.min {
                    self.q[i] = l.min;
                    self.qd[i] = self.qd[i].max(0.0);
                    lim[i] = true;
                } else if self.q[i] > l.max {
                    self.q[i] = l.max;
                    self.qd[i] = self.qd[i].min(0.0);
                    lim[i] = true;
                }
            }
            if (s + 1) % self.sensor_every == 0 {
                last_load = self.sensor_load(&frames, &c.force);
                self.sensor.sample(&last_load, &mut self.noise);
            }
            last = c;
        }
        self.sensor.step_drift(&mut self.noise);
        self.steps += 1;
        self.t_s = self.steps as f64 * TICK_S;
        // Encoders and differenced velocity.
        let mut js = JointState {
            seq: self.steps,
            t_s: self.t_s,
            q: [0.0; N_JOINTS],
            qd: self.joint_state.qd,
        };
        for i in 0..N_JOINTS {
            js.q[i] = quant(self.motor_q(i), sv.enc_step[i], sv.inv_enc_step[i]);
            let raw = (js.q[i] - self.q_enc_prev[i]) / TICK_S;
            js.qd[i] += self.vel_alpha * (raw - js.qd[i]);
        }
        self.q_enc_prev = js.q;
        self.joint_state = js;
        // Truth at the end of the tick (position linearised, orientation from the tick's FK).
        let mut tip = frames.tip;
        for i in 0..N_JOINTS {
            let jv = Vector3::new(jac[(0, i)], jac[(1, i)], jac[(2, i)]);
            tip.p += jv * (self.q[i] - q0[i]);
        }
        let fr = FkFrames { tip, ..frames };
        self.update_truth(&fr, &last, &last_load, sat, lim);
        Ok(())
    }

    /// Encoder readings after the latest step.
    pub fn joint_state(&self) -> &JointState {
        &self.joint_state
    }

    /// The latest raw sensor sample.
    pub fn ft_raw(&self) -> &FtRaw {
        self.sensor.latest()
    }

    /// Whether the cutter has dug into the plate (cheap: no truth derived).
    pub fn dig_in(&self) -> bool {
        self.raw.contact.dig_in
    }

    /// Ground truth after the latest step (derived on demand: call it once per tick).
    pub fn truth(&self) -> Truth {
        let r = &self.raw;
        let c = &r.contact;
        let n = self.plate.normal();
        Truth {
            t_s: self.t_s,
            q: self.q,
            qd: self.qd,
            tip: r.tip,
            contact_force: [c.force.x, c.force.y, c.force.z],
            normal_force_n: c.normal_n,
            friction_force_n: c.tangential_n,
            penetration_m: c.penetration_m,
            k_local_n_per_m: c.k_local,
            in_contact: c.in_contact,
            dig_in: c.dig_in,
            slipping: c.slipping,
            alpha_deg: self.plate.alpha_deg(&r.tip.r),
            beta_deg: self.plate.beta_deg(&r.tip.r),
            plate_normal: [n.x, n.y, n.z],
            sensor_load: r.load,
            sensor_drift: self.sensor.drift(),
            torque_saturated: r.sat,
            at_limit: r.lim,
        }
    }

    /// The nominal kinematic model (what the flight side should use).
    pub fn nominal_model(&self) -> &WamModel {
        &self.nominal
    }

    /// The truth kinematic model (nominal plus calibration error).
    pub fn truth_model(&self) -> &WamModel {
        &self.truth_model
    }

    /// The sensor's count scaling.
    pub fn scaling(&self) -> &Jr3Scaling {
        &self.sensor.params().scaling
    }

    /// The tool's mass properties (as the flight side would know them).
    pub fn tool_mass(&self) -> &ToolMass {
        &self.tool
    }

    /// The plate (true and nominal frames, stiffness field).
    pub fn plate(&self) -> &Plate {
        &self.plate
    }

    /// Joint configuration the run started in.
    pub fn start_q(&self) -> &JointVector {
        &self.start_q
    }

    /// The command being applied.
    pub fn command(&self) -> &JointCommand {
        &self.cmd
    }

    /// Simulated time (s).
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The scenario seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }
}

/// Start pose of the cutter: cutter frame aligned with the nominal plate frame, tip
/// `thickness + approach_height` above the nominal plate origin.
pub fn start_pose(sc: &Scenario, plate: &Plate) -> Pose {
    let n = plate.nominal.r.column(2).into_owned();
    Pose {
        r: plate.nominal.r,
        p: plate.nominal.p + n * (sc.blanket.thickness_m + sc.driver.approach_height_m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn incremental_joint_trig_stays_equal_to_the_exact_one() {
        let text = "[run]\nname = \"t\"\nseed = 1\nduration_s = 5.0\n[plate]\norigin_m = [0.55, -0.14, -0.05]\ncut_heading_deg = 90.0\n[operator]\n[[operator.segment]]\nduration_s = 1.0\n";
        let sc = Scenario::from_toml_str(text).unwrap();
        let mut sim = Sim::new(&sc).unwrap();
        let q0 = *sim.start_q();
        let mut worst: f64 = 0.0;
        for k in 0..2500 {
            let t = k as f64 * 1e-3;
            let mut cmd = JointCommand {
                q: q0,
                qd: [0.0; N_JOINTS],
            };
            for i in 0..N_JOINTS {
                cmd.q[i] = q0[i] + 0.2 * (1.0 - (3.0 * t).cos());
            }
            sim.step(&cmd).unwrap();
            let exact = sim.truth_model.joint_trig(&sim.trig_q);
            for i in 0..N_JOINTS {
                worst = worst.max((sim.trig[i].0 - exact[i].0).abs());
                worst = worst.max((sim.trig[i].1 - exact[i].1).abs());
            }
        }
        assert!(worst < 1e-13, "incremental trig drifted by {worst}");
        // And the truth pose is the exact FK up to the within-tick linearisation.
        let tr = sim.truth();
        let fk = sim.truth_model().fk(&tr.q);
        assert!((tr.tip.p - fk.p).norm() < 1e-6);
    }
}
