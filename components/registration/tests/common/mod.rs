//! Synthetic cutting data of known geometry for the tests: a rigid plate of known normal under a
//! compliant blanket (deflection along -z_c, f / k, as a hybrid controller that force-controls
//! along z_c sees it), a cutter driven along a cutter-frame direction projected onto the plate,
//! uneven speed, white position and force noise, seeded (ChaCha8) for reproducibility.
#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use registration::Sample;
use registration::math::{V3, axpy, dot, normalize, quat_axes, scale, to_frame};

/// Quaternion (w, x, y, z) from an axis and an angle (rad).
pub fn quat_axis_angle(axis: V3, angle: f64) -> [f64; 4] {
    let k = normalize(axis).unwrap();
    let (s, c) = (angle / 2.0).sin_cos();
    [c, k[0] * s, k[1] * s, k[2] * s]
}

/// Hamilton product a * b.
pub fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [aw, ax, ay, az] = a;
    let [bw, bx, by, bz] = b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

/// The plate normal in the cutter frame for misalignments alpha (about y_c) and beta (about x_c):
/// R_y(alpha) R_x(beta) z_c.
pub fn normal_cutter(alpha: f64, beta: f64) -> V3 {
    [
        alpha.sin() * beta.cos(),
        -beta.sin(),
        alpha.cos() * beta.cos(),
    ]
}

/// A deterministic pseudo-random base orientation.
pub fn random_quat(rng: &mut ChaCha8Rng) -> [f64; 4] {
    let axis = [
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    ];
    quat_axis_angle(axis, rng.random_range(-3.0..3.0))
}

/// Standard normal by Box-Muller.
pub fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// The generator's state.
pub struct Gen {
    /// Noise source.
    pub rng: ChaCha8Rng,
    /// Cutter orientation (cutter to base).
    pub q: [f64; 4],
    /// Plate normal in the base frame.
    pub n_base: V3,
    /// Tip position on the (undeflected) plate surface, base frame.
    pub p_surf: V3,
    /// Time (s).
    pub t: f64,
    /// Tick (s).
    pub dt: f64,
    /// Position noise std per axis (m).
    pub pos_noise: f64,
    /// Force noise std (N).
    pub force_noise: f64,
    /// Mean force (N).
    pub f0: f64,
    /// Sinusoid amplitude (N) and period (s).
    pub f_amp: f64,
    /// Period of the force sinusoid (s).
    pub f_period: f64,
    /// Stiffness along z_c (N/m); infinite for a rigid plate.
    pub k: f64,
    /// Mean speed (m/s).
    pub speed: f64,
    /// Relative speed variation (uneven operator motion).
    pub speed_var: f64,
    /// Commanded direction in the cutter frame.
    pub dir_c: V3,
}

impl Gen {
    /// A cut on a plate misaligned by (alpha, beta) rad from a cutter with a random base
    /// orientation, positions offset by `offset` (m).
    pub fn new(seed: u64, alpha: f64, beta: f64, offset: V3) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let q = random_quat(&mut rng);
        let axes = quat_axes(q);
        let nc = normal_cutter(alpha, beta);
        let n_base = axpy(axpy(scale(nc[0], axes[0]), nc[1], axes[1]), nc[2], axes[2]);
        Self {
            rng,
            q,
            n_base,
            p_surf: offset,
            t: 0.0,
            dt: 0.01,
            pos_noise: 1e-4,
            force_noise: 0.05,
            f0: 5.0,
            f_amp: 0.0,
            f_period: 8.0,
            k: 12_400.0,
            speed: 0.03,
            speed_var: 0.5,
            dir_c: [1.0, 0.0, 0.0],
        }
    }

    /// The true misalignment (alpha, beta) of the current cutter orientation (rad).
    pub fn truth(&self) -> (f64, f64) {
        let n = to_frame(&quat_axes(self.q), self.n_base);
        let alpha = n[0].atan2(n[2]);
        let beta = (-n[1]).atan2((n[0] * n[0] + n[2] * n[2]).sqrt());
        (alpha, beta)
    }

    /// Rotates the cutter about its own y_c (and x_c) by the given angles (rad).
    pub fn rotate_cutter(&mut self, about_x: f64, about_y: f64) {
        if about_y != 0.0 {
            self.q = quat_mul(self.q, quat_axis_angle([0.0, 1.0, 0.0], about_y));
        }
        if about_x != 0.0 {
            self.q = quat_mul(self.q, quat_axis_angle([1.0, 0.0, 0.0], about_x));
        }
    }

    /// Turns the cutter about its own z_c by `angle` (rad).
    pub fn yaw_cutter(&mut self, angle: f64) {
        self.q = quat_mul(self.q, quat_axis_angle([0.0, 0.0, 1.0], angle));
    }

    /// The noiseless force at time t.
    pub fn force(&self, t: f64) -> f64 {
        self.f0 + self.f_amp * (2.0 * std::f64::consts::PI * t / self.f_period).sin()
    }

    /// Advances one tick and returns the measured sample.
    pub fn step(&mut self) -> Sample {
        let axes = quat_axes(self.q);
        let cmd = axpy(
            axpy(scale(self.dir_c[0], axes[0]), self.dir_c[1], axes[1]),
            self.dir_c[2],
            axes[2],
        );
        let v = normalize(axpy(cmd, -dot(cmd, self.n_base), self.n_base)).unwrap();
        let sp =
            self.speed * (1.0 + self.speed_var * (2.0 * std::f64::consts::PI * self.t / 3.7).sin());
        self.p_surf = axpy(self.p_surf, sp * self.dt, v);
        self.t += self.dt;
        let f = self.force(self.t) + self.force_noise * gauss(&mut self.rng);
        let defl = if self.k.is_finite() { f / self.k } else { 0.0 };
        let mut p = axpy(self.p_surf, -defl, axes[2]);
        for c in p.iter_mut() {
            *c += self.pos_noise * gauss(&mut self.rng);
        }
        Sample {
            t_s: self.t,
            p_base: p,
            fz_n: f,
            q_cutter_to_base: self.q,
        }
    }
}
