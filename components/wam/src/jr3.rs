//! The JR3 force/torque sensor's count scaling and the tool's mass properties: what the
//! flight F/T component needs to turn raw counts into a wrench, and what the simulator's
//! sensor model uses to make them. Channels are `[Fx, Fy, Fz, Mx, My, Mz]`; the raw frame is
//! left-handed like the JR3's (z reflected), which [`Jr3Scaling::counts_to_wrench`] undoes.

use nalgebra::{Matrix3, Vector3};

/// Counts at full scale (`+-16384`).
pub const COUNTS_FULL_SCALE: i32 = 16384;
/// [`COUNTS_FULL_SCALE`] as the counts' own type.
const COUNTS_FULL_SCALE_I16: i16 = 16384;
const _: () = assert!(COUNTS_FULL_SCALE_I16 as i32 == COUNTS_FULL_SCALE);
/// Standard gravity (m/s^2).
pub const G: f64 = 9.80665;
/// JR3 count scaling: full scale per channel and the raw frame's handedness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jr3Scaling {
    /// Full scale per channel `[Fx, Fy, Fz (N), Mx, My, Mz (N m)]`, reached at 16384 counts.
    pub full_scale: [f64; 6],
    /// Sign of each raw channel relative to the right-handed sensor frame.
    pub sign: [f64; 6],
}

impl Default for Jr3Scaling {
    fn default() -> Self {
        Self::jr3_default()
    }
}

impl Jr3Scaling {
    /// The default sensor: 100, 100, 200 N and 5, 5, 5 N m full scale, left-handed raw frame
    /// (signs `+, +, -, -, -, +`).
    pub const fn jr3_default() -> Self {
        Self {
            full_scale: [100.0, 100.0, 200.0, 5.0, 5.0, 5.0],
            sign: [1.0, 1.0, -1.0, -1.0, -1.0, 1.0],
        }
    }

    /// Size of one count of channel `i` in N or N m; NaN for a channel past the sixth (`i > 5`).
    pub fn lsb(&self, i: usize) -> f64 {
        self.full_scale
            .get(i)
            .map_or(f64::NAN, |fs| fs / f64::from(COUNTS_FULL_SCALE))
    }

    /// Size of one count of every channel in N or N m ([`Jr3Scaling::lsb`] of each).
    pub fn lsbs(&self) -> [f64; 6] {
        self.full_scale.map(|fs| fs / f64::from(COUNTS_FULL_SCALE))
    }

    /// Raw counts to the wrench in the right-handed sensor frame (N, N m).
    pub fn counts_to_wrench(&self, counts: &[i16; 6]) -> [f64; 6] {
        let mut w = [0.0; 6];
        for (((w, c), lsb), sign) in w.iter_mut().zip(counts).zip(self.lsbs()).zip(&self.sign) {
            *w = f64::from(*c) * lsb * sign;
        }
        w
    }

    /// Wrench (right-handed sensor frame) to counts, rounded and clamped at full scale. Returns
    /// the counts and per-channel saturation flags.
    pub fn wrench_to_counts(&self, w: &[f64; 6]) -> ([i16; 6], [bool; 6]) {
        self.wrench_to_counts_with(w, &self.counts_per_unit())
    }

    /// Counts per N or N m of each channel, sign included (what
    /// [`Jr3Scaling::wrench_to_counts`] multiplies by).
    pub fn counts_per_unit(&self) -> [f64; 6] {
        let mut k = [0.0; 6];
        for ((k, sign), lsb) in k.iter_mut().zip(&self.sign).zip(self.lsbs()) {
            *k = sign / lsb;
        }
        k
    }

    /// [`Jr3Scaling::wrench_to_counts`] with the per-channel factors (sign / lsb)
    /// precomputed by the caller.
    pub fn wrench_to_counts_with(&self, w: &[f64; 6], k: &[f64; 6]) -> ([i16; 6], [bool; 6]) {
        let mut c = [0i16; 6];
        let mut sat = [false; 6];
        let fs = f64::from(COUNTS_FULL_SCALE);
        for (((c, sat), w), k) in c.iter_mut().zip(sat.iter_mut()).zip(w).zip(k) {
            // Round half to even with the 1.5 * 2^52 trick (cheap, exact in this range).
            const MAGIC: f64 = 6_755_399_441_055_744.0;
            let x = (w * k).clamp(-1e9, 1e9);
            let x = (x + MAGIC) - MAGIC;
            let x = if x.is_nan() { 0.0 } else { x };
            if x >= fs {
                *c = COUNTS_FULL_SCALE_I16;
                *sat = true;
            } else if x <= -fs {
                *c = -COUNTS_FULL_SCALE_I16;
                *sat = true;
            } else {
                // An integer strictly inside (-16384, 16384) here: it fits an i16 exactly.
                #[allow(clippy::cast_possible_truncation)]
                let x = x as i16;
                *c = x;
            }
        }
        (c, sat)
    }
}
/// The tool's mass properties as seen by the sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolMass {
    /// Mass of the tool on the sensor (kg).
    pub mass_kg: f64,
    /// Centre of mass along the sensor z (m).
    pub com_m: f64,
}

impl ToolMass {
    /// Wrench (sensor frame) that the tool's weight puts on the sensor, for a sensor whose
    /// rotation into the base frame is `r_base_sensor`.
    pub fn gravity_wrench(&self, r_base_sensor: &Matrix3<f64>) -> [f64; 6] {
        let f = r_base_sensor.transpose() * Vector3::new(0.0, 0.0, -self.mass_kg * G);
        let m = Vector3::new(0.0, 0.0, self.com_m).cross(&f);
        [f.x, f.y, f.z, m.x, m.y, m.z]
    }
}
