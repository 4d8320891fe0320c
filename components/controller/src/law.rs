//! The pure pieces of the control law, free of the component's plumbing: the desired-force
//! profile, the PI force law with anti-windup, the virtual fixture, and the null-space terms
//! (joint-limit avoidance and the comfortable posture).

use core::f64::consts::PI;
use wam::{Joints, N_JOINTS};

/// Desired normal force: `mean + amplitude sin(2 pi (t - t0) / period)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceProfile {
    /// Mean (N).
    pub mean_n: f64,
    /// Amplitude (N); 0 for a constant force.
    pub amplitude_n: f64,
    /// Period (s).
    pub period_s: f64,
    /// Time the sinusoid's phase starts from (s).
    pub t0_s: f64,
}

impl ForceProfile {
    /// A constant force.
    pub const fn constant(f: f64) -> Self {
        Self {
            mean_n: f,
            amplitude_n: 0.0,
            period_s: 1.0,
            t0_s: 0.0,
        }
    }

    /// The desired force at `t` (N) and its rate (N/s).
    pub fn at(&self, t_s: f64) -> (f64, f64) {
        if self.amplitude_n == 0.0 {
            return (self.mean_n, 0.0);
        }
        let w = 2.0 * PI / self.period_s;
        let (s, c) = wam::trig::sin_cos(w * (t_s - self.t0_s));
        (self.mean_n + self.amplitude_n * s, self.amplitude_n * w * c)
    }
}

/// Gains and limits of the force law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceGains {
    /// Proportional gain (m/s per N).
    pub kp: f64,
    /// Integral gain (m/s per N s).
    pub ki: f64,
    /// Largest `|ki * integral|` (m/s).
    pub integral_limit: f64,
    /// Largest `|v_z|` (m/s).
    pub max_speed: f64,
    /// Stiffness of the feed-forward `v_ff = -fd_rate / k` (N/m; 0: none).
    pub ff_stiffness: f64,
}

/// The PI force law along `z_c`. Pressing is along `-z_c`, so a force below the desired one
/// commands a negative `v_z`: `v_z = -(kp e + ki I) - fd_rate / k`, `e = f_d - f_n`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForceLaw {
    /// The integral of the force error (N s).
    pub integral: f64,
}

/// One step of the force law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceStep {
    /// Commanded speed along `z_c` (m/s).
    pub vz: f64,
    /// The integral term's share of `v_z` (m/s, sign as in `v_z`).
    pub integral_term: f64,
    /// The speed limit was hit.
    pub saturated: bool,
}

impl ForceLaw {
    /// Clears the integral.
    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// One step with error `e = f_d - f_n` (N) and desired-force rate `fd_rate` (N/s).
    /// Anti-windup: no integration while the output saturates in the error's direction, and the
    /// integral term is clamped to `integral_limit`.
    pub fn step(&mut self, g: &ForceGains, e: f64, fd_rate: f64, dt: f64) -> ForceStep {
        let ff = if g.ff_stiffness > 0.0 {
            -fd_rate / g.ff_stiffness
        } else {
            0.0
        };
        let raw = |i: f64| -(g.kp * e + g.ki * i) + ff;
        let trial = self.integral + e * dt;
        let v_trial = raw(trial);
        // Integrate unless that drives the output further past its limit.
        let winds_up = (v_trial < -g.max_speed && e > 0.0) || (v_trial > g.max_speed && e < 0.0);
        if !winds_up {
            self.integral = trial;
        }
        if g.ki > 0.0 {
            let lim = g.integral_limit / g.ki;
            self.integral = self.integral.clamp(-lim, lim);
        } else {
            self.integral = 0.0;
        }
        let v = raw(self.integral);
        let vz = v.clamp(-g.max_speed, g.max_speed);
        ForceStep {
            vz,
            integral_term: -g.ki * self.integral,
            saturated: vz != v,
        }
    }
}

/// The virtual fixture on `y_c`: inside the band `|lateral| <= half_width` the operator's `vy`
/// passes; outside it, the component pushing further out is dropped and a spring of stiffness
/// `k` (1/s) pulls back towards the band.
pub fn fixture(lateral_m: f64, vy_op: f64, half_width_m: f64, k: f64) -> f64 {
    let over = lateral_m.abs() - half_width_m;
    if over <= 0.0 {
        return vy_op;
    }
    let out = lateral_m.signum();
    let vy = if vy_op * out > 0.0 { 0.0 } else { vy_op };
    vy - out * k * over
}

/// Null-space joint rates: a pull towards `comfort` (gain `k_comfort`, 1/s) and a push away from
/// each limit that grows linearly from 0 at `zone` inside the margin to `k_limit` at the margin.
pub fn null_space(
    q: &Joints,
    comfort: &Joints,
    limits: &[(f64, f64); N_JOINTS],
    k_comfort: f64,
    k_limit: f64,
    zone: f64,
    margin: f64,
) -> Joints {
    let mut out = [0.0; N_JOINTS];
    for (((out, q), comfort), l) in out.iter_mut().zip(q).zip(comfort).zip(limits) {
        let (lo, hi) = (l.0 + margin, l.1 - margin);
        let mut v = k_comfort * (comfort - q);
        if zone > 0.0 {
            let dl = q - lo;
            if dl < zone {
                v += k_limit * (1.0 - dl / zone).min(2.0);
            }
            let dh = hi - q;
            if dh < zone {
                v -= k_limit * (1.0 - dh / zone).min(2.0);
            }
        }
        *out = v;
    }
    out
}

/// Scales the whole rate vector so that no joint exceeds `max` (keeps the direction).
/// Returns the scale applied (1 when nothing was scaled).
pub fn limit_rates(qd: &mut Joints, max: f64) -> f64 {
    let peak = qd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if peak > max && peak > 0.0 {
        let s = max / peak;
        qd.iter_mut().for_each(|v| *v *= s);
        s
    } else {
        1.0
    }
}

#[cfg(test)]
// Tests may index and cast freely: a panic there is a failed test.
#[allow(clippy::indexing_slicing, clippy::cast_possible_truncation)]
mod tests {
    use super::*;

    fn gains() -> ForceGains {
        ForceGains {
            kp: 0.002,
            ki: 0.01,
            integral_limit: 0.004,
            max_speed: 0.01,
            ff_stiffness: 0.0,
        }
    }

    #[test]
    fn force_below_desired_presses_and_above_lifts() {
        let mut l = ForceLaw::default();
        assert!(l.step(&gains(), 1.0, 0.0, 1e-3).vz < 0.0);
        let mut l = ForceLaw::default();
        assert!(l.step(&gains(), -1.0, 0.0, 1e-3).vz > 0.0);
    }

    #[test]
    fn integral_is_clamped_and_does_not_wind_up_in_saturation() {
        let g = gains();
        let mut l = ForceLaw::default();
        for _ in 0..5000 {
            l.step(&g, 1.0, 0.0, 1e-3);
        }
        assert!((l.integral - 0.4).abs() < 1e-12, "{}", l.integral);
        // Saturated by the P term alone: no integration at all.
        let mut l = ForceLaw::default();
        for _ in 0..1000 {
            let s = l.step(&g, 10.0, 0.0, 1e-3);
            assert!(s.saturated);
            assert_eq!(s.vz, -0.01);
        }
        assert_eq!(l.integral, 0.0);
    }

    #[test]
    fn feed_forward_follows_the_profile_rate() {
        let mut g = gains();
        g.ff_stiffness = 10_000.0;
        let mut l = ForceLaw::default();
        // Desired force rising 10 N/s on a 10 kN/m surface: press at 1 mm/s.
        let s = l.step(&g, 0.0, 10.0, 1e-3);
        assert!((s.vz + 0.001).abs() < 1e-12);
    }

    #[test]
    fn profile_is_a_sinusoid_with_its_derivative() {
        let p = ForceProfile {
            mean_n: 5.0,
            amplitude_n: 2.0,
            period_s: 4.0,
            t0_s: 1.0,
        };
        assert_eq!(p.at(1.0).0, 5.0);
        assert!((p.at(2.0).0 - 7.0).abs() < 1e-12);
        let h = 1e-6;
        let d = (p.at(1.7 + h).0 - p.at(1.7 - h).0) / (2.0 * h);
        assert!((d - p.at(1.7).1).abs() < 1e-6);
        assert_eq!(ForceProfile::constant(4.0).at(123.0), (4.0, 0.0));
    }

    #[test]
    fn fixture_passes_inside_and_pulls_back_outside() {
        assert_eq!(fixture(0.001, 0.003, 0.002, 5.0), 0.003);
        assert_eq!(fixture(-0.0015, -0.003, 0.002, 5.0), -0.003);
        // 1 mm outside on +y: outward motion dropped, 5 mm/s back.
        assert!((fixture(0.003, 0.004, 0.002, 5.0) + 0.005).abs() < 1e-12);
        // Inward motion is kept.
        assert!((fixture(0.003, -0.004, 0.002, 5.0) + 0.009).abs() < 1e-12);
        assert!((fixture(-0.003, 0.0, 0.002, 5.0) - 0.005).abs() < 1e-12);
    }

    #[test]
    fn null_space_pushes_away_from_limits_and_towards_comfort() {
        let lim = [(-1.0, 1.0); N_JOINTS];
        let mut q = [0.0; N_JOINTS];
        q[0] = 0.9; // within the zone of the upper limit (margin 0.05, zone 0.2)
        q[1] = -0.9;
        let n = null_space(&q, &[0.0; N_JOINTS], &lim, 0.0, 1.0, 0.2, 0.05);
        assert!(n[0] < 0.0 && n[1] > 0.0);
        assert!(n[2..].iter().all(|v| *v == 0.0));
        let mut c = [0.0; N_JOINTS];
        c[3] = 0.5;
        let n = null_space(&[0.0; N_JOINTS], &c, &lim, 2.0, 1.0, 0.2, 0.05);
        assert!((n[3] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rate_limit_keeps_direction() {
        let mut qd = [2.0, -4.0, 1.0, 0.0, 0.0, 0.0, 0.0];
        let s = limit_rates(&mut qd, 1.0);
        assert_eq!(s, 0.25);
        assert_eq!(qd[..3], [0.5, -1.0, 0.25]);
    }
}
