//! The JR3-like 6-axis force/torque sensor: count scaling (shared with the flight side), the raw
//! sample type, and the sensor model (tool weight, bias, drift, noise, low-pass, quantization,
//! saturation).
//!
//! Channels are `[Fx, Fy, Fz, Mx, My, Mz]`. The raw frame is left-handed like the JR3's: its z
//! axis is the right-handed sensor frame's (of [`crate::kinematics`]) reflected, so the raw
//! channels are `(Fx, Fy, -Fz, -Mx, -My, Mz)` (a moment is an axial vector: a reflection flips
//! the components it does not reverse). [`Jr3Scaling::counts_to_wrench`] undoes the scaling and the
//! flip and gives the wrench in the right-handed sensor frame (N, N m; moments about the sensor
//! origin). The wrench is the load the tool puts on the sensor, i.e. the contact force acting on
//! the tool plus the tool's weight.

use crate::noise::Noise;
pub use wam::jr3::{COUNTS_FULL_SCALE, G, Jr3Scaling, ToolMass};

/// The drift process advances every this many milliseconds.
pub const DRIFT_TICKS: u32 = 10;

/// One raw sensor sample as the hardware gives it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FtRaw {
    /// Raw counts `[Fx, Fy, Fz, Mx, My, Mz]` (left-handed raw frame, see the module docs).
    pub counts: [i16; 6],
    /// Channels that hit full scale.
    pub saturated: [bool; 6],
    /// Sample counter, incremented at the sensor's rate.
    pub seq: u64,
}

/// Sensor error model parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorParams {
    /// Count scaling.
    pub scaling: Jr3Scaling,
    /// Tool weight.
    pub tool: ToolMass,
    /// Constant bias per channel (N, N m).
    pub bias: [f64; 6],
    /// White noise std for force channels (N) and moment channels (N m).
    pub noise: [f64; 2],
    /// Stationary std of the slow drift (force N, moment N m).
    pub drift: [f64; 2],
    /// Drift time constant (s).
    pub drift_tau_s: f64,
    /// First-order low-pass cutoff of the sensor's output (Hz); 0 disables.
    pub lowpass_hz: f64,
    /// Sample rate (Hz).
    pub rate_hz: f64,
}

/// Sensor state.
#[derive(Debug, Clone)]
pub struct Sensor {
    p: SensorParams,
    drift: [f64; 6],
    filt: [f64; 6],
    lp_alpha: f64,
    drift_a: f64,
    drift_b: [f64; 6],
    drift_tick: u32,
    k_counts: [f64; 6],
    sample: FtRaw,
    primed: bool,
}

impl Sensor {
    /// A sensor with the given parameters, drift starting at zero.
    pub fn new(p: SensorParams) -> Self {
        let dt = 1.0 / p.rate_hz;
        let lp_alpha = if p.lowpass_hz > 0.0 {
            1.0 - (-2.0 * core::f64::consts::PI * p.lowpass_hz * dt).exp()
        } else {
            1.0
        };
        // Ornstein-Uhlenbeck drift updated every DRIFT_TICKS milliseconds (it is slow).
        let dtd = 1e-3 * f64::from(DRIFT_TICKS);
        let drift_a = if p.drift_tau_s > 0.0 {
            (-dtd / p.drift_tau_s).exp()
        } else {
            0.0
        };
        let s = (1.0 - drift_a * drift_a).sqrt();
        let drift_b = [
            p.drift[0] * s,
            p.drift[0] * s,
            p.drift[0] * s,
            p.drift[1] * s,
            p.drift[1] * s,
            p.drift[1] * s,
        ];
        Self {
            p,
            drift: [0.0; 6],
            filt: [0.0; 6],
            lp_alpha,
            drift_a,
            drift_b,
            drift_tick: 0,
            k_counts: p.scaling.counts_per_unit(),
            sample: FtRaw::default(),
            primed: false,
        }
    }

    /// Parameters.
    pub fn params(&self) -> &SensorParams {
        &self.p
    }

    /// Advance the drift by one millisecond (it moves every [`DRIFT_TICKS`] calls).
    pub fn step_drift(&mut self, rng: &mut Noise) {
        self.drift_tick += 1;
        if self.drift_tick < DRIFT_TICKS {
            return;
        }
        self.drift_tick = 0;
        for i in 0..6 {
            self.drift[i] = self.drift_a * self.drift[i] + self.drift_b[i] * rng.gauss();
        }
    }

    /// Current drift (N, N m), for truth output.
    pub fn drift(&self) -> [f64; 6] {
        self.drift
    }

    /// Take one sample of the true load `w` (sensor frame; contact plus weight already summed).
    pub fn sample(&mut self, w: &[f64; 6], rng: &mut Noise) {
        let mut v = [0.0; 6];
        for i in 0..6 {
            let sd = self.p.noise[i / 3];
            v[i] = w[i] + self.p.bias[i] + self.drift[i] + sd * rng.gauss();
        }
        if !self.primed {
            self.filt = v;
            self.primed = true;
        } else {
            for i in 0..6 {
                self.filt[i] += self.lp_alpha * (v[i] - self.filt[i]);
            }
        }
        let (counts, saturated) = self
            .p
            .scaling
            .wrench_to_counts_with(&self.filt, &self.k_counts);
        self.sample = FtRaw {
            counts,
            saturated,
            seq: self.sample.seq.wrapping_add(1),
        };
    }

    /// The latest sample.
    pub fn latest(&self) -> &FtRaw {
        &self.sample
    }
}
