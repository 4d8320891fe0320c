//! The reference driver: a TEST FIXTURE that lets the simulator run alone. It is not the flight
//! controller. It tares the sensor in free air, presses the cutter onto the blanket with a
//! proportional admittance law along z_c, moves it along the scenario's operator profile
//! (uneven speed, stops, lateral wander, corners) by resolved-rate control of the nominal model,
//! holds the orientation on the measured (nominal-FK) orientation, and optionally applies an
//! oracle correction about y_c computed from the TRUE misalignment (Algorithm 2's shape).
//!
//! It sees only what the flight side would see (encoders, raw sensor counts, the nominal model),
//! except for the oracle correction, which is a fixture by design.

use crate::ik::rate_solve;
use crate::kinematics::{FkFrames, JointVector, N_JOINTS, Pose, WamModel};
use crate::noise::Noise;
use crate::scenario::{OracleCorrectionSpec, Scenario, SegmentSpec};
use crate::sensor::{FtRaw, Jr3Scaling, ToolMass};
use crate::sim::{JointCommand, JointState, MAX_JOINT_SPEED, Sim};
use nalgebra::{Rotation3, Vector3, Vector6};

/// What the flight side would measure: the cutter pose from the encoders through the nominal
/// model, and the sensor wrench with bias and tool weight removed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Cutter pose (nominal FK of the encoder readings).
    pub tip: Pose,
    /// Sensor pose (nominal FK).
    pub sensor: Pose,
    /// Compensated wrench in the sensor frame (N, N m): the contact load.
    pub wrench: [f64; 6],
    /// Normal force (N), positive when pressing into the surface.
    pub fz_n: f64,
}

/// Converts raw readings into [`Measurement`]s: tare and gravity compensation.
#[derive(Debug, Clone, Copy)]
pub struct FlightView {
    model: WamModel,
    scaling: Jr3Scaling,
    tool: ToolMass,
    bias: [f64; 6],
    acc: [f64; 6],
    n_acc: u32,
}

impl FlightView {
    /// A view with the nominal model, the sensor scaling and the tool's mass.
    pub fn new(model: WamModel, scaling: Jr3Scaling, tool: ToolMass) -> Self {
        Self {
            model,
            scaling,
            tool,
            bias: [0.0; 6],
            acc: [0.0; 6],
            n_acc: 0,
        }
    }

    /// Add a free-air sample to the tare (bias = mean reading minus the modelled weight).
    pub fn tare_sample(&mut self, js: &JointState, ft: &FtRaw) {
        let fr = self.model.fk_frames(&js.q);
        let w = self.scaling.counts_to_wrench(&ft.counts);
        let g = self.tool.gravity_wrench(&fr.sensor.r);
        for i in 0..6 {
            self.acc[i] += w[i] - g[i];
        }
        self.n_acc += 1;
        for i in 0..6 {
            self.bias[i] = self.acc[i] / f64::from(self.n_acc);
        }
    }

    /// The bias estimate.
    pub fn bias(&self) -> [f64; 6] {
        self.bias
    }

    /// Measure.
    pub fn measure(&self, js: &JointState, ft: &FtRaw) -> Measurement {
        self.measure_with(&self.model.fk_frames(&js.q), ft)
    }

    /// Measure with already computed nominal frames of the encoder readings.
    pub fn measure_with(&self, fr: &FkFrames, ft: &FtRaw) -> Measurement {
        let w = self.scaling.counts_to_wrench(&ft.counts);
        let g = self.tool.gravity_wrench(&fr.sensor.r);
        let mut c = [0.0; 6];
        for i in 0..6 {
            c[i] = w[i] - self.bias[i] - g[i];
        }
        // z_c = -z_s: the contact force on the tool along z_c is -Fz_s.
        Measurement {
            tip: fr.tip,
            sensor: fr.sensor,
            wrench: c,
            fz_n: -c[2],
        }
    }
}

/// The operator model: the scenario's segments made uneven (slow random speed modulation,
/// lateral wander across the motion, an acceleration limit, the speed limit). Sampled once per
/// 1 ms tick; deterministic from the seed (its own noise stream). Usable alone, e.g. to turn a
/// scenario into the operator's realised motion for a teleoperation link.
#[derive(Debug, Clone)]
pub struct OperatorModel {
    rng: Noise,
    segments: Vec<SegmentSpec>,
    start_s: f64,
    vmax: f64,
    amax: f64,
    jitter: f64,
    jitter_a: f64,
    wander: f64,
    wander_a: f64,
    x_jit: f64,
    x_wan: f64,
    v: [f64; 2],
    seg: usize,
    seg_end: f64,
}

impl OperatorModel {
    /// The operator of a scenario (noise stream 4 of its seed).
    pub fn new(sc: &Scenario) -> Self {
        let o = &sc.operator;
        let first_end = o.start_s + o.segment.first().map(|s| s.duration_s).unwrap_or(0.0);
        Self {
            rng: Noise::new(sc.run.seed, 4),
            segments: o.segment.clone(),
            start_s: o.start_s,
            vmax: o.max_speed_mps,
            amax: o.max_accel_mps2,
            jitter: o.speed_jitter,
            jitter_a: (-1e-3 / o.jitter_tau_s).exp(),
            wander: o.wander_mps,
            wander_a: (-1e-3 / o.wander_tau_s).exp(),
            x_jit: 0.0,
            x_wan: 0.0,
            v: [0.0; 2],
            seg: 0,
            seg_end: first_end,
        }
    }

    /// Advance one 1 ms tick to time `t`: the commanded cutter-frame velocity `(vx, vy)` (m/s)
    /// and the yaw rate about z_c (rad/s).
    pub fn update(&mut self, t: f64) -> ([f64; 2], f64) {
        let dt = crate::sim::TICK_S;
        let rng = &mut self.rng;
        self.x_jit =
            self.jitter_a * self.x_jit + (1.0 - self.jitter_a.powi(2)).sqrt() * rng.gauss();
        self.x_wan =
            self.wander_a * self.x_wan + (1.0 - self.wander_a.powi(2)).sqrt() * rng.gauss();
        let mut target = [0.0; 2];
        let mut yaw = 0.0;
        if t >= self.start_s {
            while self.seg < self.segments.len() && t >= self.seg_end {
                self.seg += 1;
                if let Some(s) = self.segments.get(self.seg) {
                    self.seg_end += s.duration_s;
                }
            }
            if let Some(s) = self.segments.get(self.seg) {
                let m = (1.0 + self.jitter * self.x_jit).max(0.0);
                target = [s.vx_mps * m, s.vy_mps * m];
                let speed = (s.vx_mps.powi(2) + s.vy_mps.powi(2)).sqrt();
                if speed > 0.0 {
                    // Wander across the motion direction.
                    let w = self.wander * self.x_wan;
                    target[0] += -s.vy_mps / speed * w;
                    target[1] += s.vx_mps / speed * w;
                }
                let n = (target[0].powi(2) + target[1].powi(2)).sqrt();
                if n > self.vmax {
                    target[0] *= self.vmax / n;
                    target[1] *= self.vmax / n;
                }
                yaw = s.yaw_rate_deg_s.to_radians();
            }
        }
        let dv = [target[0] - self.v[0], target[1] - self.v[1]];
        let n = (dv[0].powi(2) + dv[1].powi(2)).sqrt();
        let lim = self.amax * dt;
        if n > lim {
            self.v[0] += dv[0] * lim / n;
            self.v[1] += dv[1] * lim / n;
        } else {
            self.v = target;
        }
        (self.v, yaw)
    }
}

/// Counters of the driver's run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DriverStats {
    /// Ticks where a joint set-point had to be clamped into its limits.
    pub limit_clamps: u64,
    /// Ticks where the rate solver failed and the driver held still.
    pub solver_failures: u64,
}

/// The reference driver (fixture).
#[derive(Debug, Clone)]
pub struct ReferenceDriver {
    view: FlightView,
    model: WamModel,
    sc: Scenario,
    q_cmd: JointVector,
    r_cmd: nalgebra::Matrix3<f64>,
    comfort: JointVector,
    op: OperatorModel,
    oracle: Option<OracleCorrectionSpec>,
    last: Option<Measurement>,
    stats: DriverStats,
}

impl ReferenceDriver {
    /// A driver for the scenario, starting from the simulator's start state.
    pub fn new(sc: &Scenario, sim: &Sim) -> Self {
        let model = *sim.nominal_model();
        let q0 = *sim.start_q();
        let r_cmd = model.fk(&q0).r;
        Self {
            view: FlightView::new(model, *sim.scaling(), *sim.tool_mass()),
            model,
            sc: sc.clone(),
            q_cmd: q0,
            r_cmd,
            comfort: q0,
            op: OperatorModel::new(sc),
            oracle: sc.driver.oracle_correction.clone(),
            last: None,
            stats: DriverStats::default(),
        }
    }

    /// The flight-side view (tare, compensation).
    pub fn view(&self) -> &FlightView {
        &self.view
    }

    /// The latest measurement (None before the tare is complete).
    pub fn last_measurement(&self) -> Option<&Measurement> {
        self.last.as_ref()
    }

    /// Measure the given readings through the driver's flight view (tare applied).
    pub fn measure_now(&self, js: &JointState, ft: &FtRaw) -> Measurement {
        self.view.measure(js, ft)
    }

    /// Counters.
    pub fn stats(&self) -> DriverStats {
        self.stats
    }

    /// One control tick at time `t` (the time of the readings), returning the joint command.
    /// `true_alpha_deg` feeds only the oracle correction.
    pub fn update(
        &mut self,
        t: f64,
        js: &JointState,
        ft: &FtRaw,
        true_alpha_deg: f64,
    ) -> JointCommand {
        let dt = crate::sim::TICK_S;
        let d = &self.sc.driver;
        if t < d.tare_s {
            self.view.tare_sample(js, ft);
            return JointCommand {
                q: self.q_cmd,
                qd: [0.0; N_JOINTS],
            };
        }
        let frames = self.model.fk_frames(&js.q);
        let m = self.view.measure_with(&frames, ft);
        self.last = Some(m);
        let f_des = self.sc.desired_force(t);
        let vn = (d.admittance_gain * (m.fz_n - f_des))
            .clamp(-d.max_normal_speed_mps, d.max_normal_speed_mps);
        let (vxy, yaw) = self.op.update(t);
        let mut wy = 0.0;
        if let Some(o) = &self.oracle {
            if t >= o.start_s {
                let a = true_alpha_deg;
                let v = if a.abs() > o.upper_deg {
                    o.vel_max_deg_s * a.signum()
                } else if a.abs() < o.lower_deg {
                    0.0
                } else {
                    (o.vel_max_deg_s * a / (o.upper_deg - o.lower_deg))
                        .clamp(-o.vel_max_deg_s, o.vel_max_deg_s)
                };
                wy = v.to_radians();
            }
        }
        let v_local = Vector3::new(vxy[0], vxy[1], vn);
        let w_local = Vector3::new(0.0, wy, yaw);
        let v = self.r_cmd * v_local;
        let w_ff = self.r_cmd * w_local;
        // Advance the commanded orientation.
        let ang = w_ff * dt;
        if ang.norm() > 0.0 {
            self.r_cmd = Rotation3::new(ang).into_inner() * self.r_cmd;
        }
        let e_r = crate::kinematics::rotation_vector(&(self.r_cmd * m.tip.r.transpose()));
        let w = w_ff + e_r * d.orientation_gain;
        let twist = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
        let jac = WamModel::jacobian_from(&frames);
        let mut null = [0.0; N_JOINTS];
        for i in 0..N_JOINTS {
            null[i] = 0.5 * (self.comfort[i] - self.q_cmd[i]);
        }
        let mut qd = match rate_solve(&jac, &twist, &null, 0.01) {
            Some(qd) => qd,
            None => {
                self.stats.solver_failures += 1;
                [0.0; N_JOINTS]
            }
        };
        let mut clamped = false;
        for i in 0..N_JOINTS {
            qd[i] = qd[i].clamp(-0.8 * MAX_JOINT_SPEED, 0.8 * MAX_JOINT_SPEED);
            let l = self.model.limits[i];
            let nq = self.q_cmd[i] + qd[i] * dt;
            let c = nq.clamp(l.min + 1e-3, l.max - 1e-3);
            if c != nq {
                clamped = true;
                qd[i] = 0.0;
            }
            self.q_cmd[i] = c;
        }
        if clamped {
            self.stats.limit_clamps += 1;
        }
        JointCommand { q: self.q_cmd, qd }
    }
}
