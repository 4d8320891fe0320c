//! The wrench low-pass filter: one biquad per channel (direct form I), first order (the pole
//! matched to the analogue `1 / (1 + s tau)`, `tau = 1 / (2 pi fc)`) or second order
//! (Butterworth by the bilinear transform with the cutoff pre-warped), discretised at the
//! 1 kHz cycle. Both are stable for every cutoff in `(0, fs / 2)`; the component allows
//! [`CUTOFF_RANGE_HZ`]. DC gain 1.

// Index loops over the six channels read like the difference equation.
#![allow(clippy::needless_range_loop)]

use core::f64::consts::{PI, SQRT_2};

/// Allowed cutoffs (Hz): a decade below a tenth of a hertz is pointless, and 200 Hz keeps the
/// second-order design well below the 500 Hz Nyquist frequency of the 1 kHz cycle.
pub const CUTOFF_RANGE_HZ: (f64, f64) = (0.1, 200.0);

/// Number of channels: `[Fx, Fy, Fz, Mx, My, Mz]`.
pub const N_CH: usize = 6;

/// Filter order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// First order (exponential smoothing, time constant `1 / (2 pi fc)`).
    First = 1,
    /// Second-order Butterworth.
    Second = 2,
}

/// Coefficients of `y = b0 x + b1 x1 + b2 x2 - a1 y1 - a2 y2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coeffs {
    /// Feed-forward coefficients.
    pub b: [f64; 3],
    /// Feedback coefficients `a1`, `a2` (`a0 = 1`).
    pub a: [f64; 2],
}

impl Coeffs {
    /// The design for `order` at cutoff `fc_hz`, sampled every `dt_s`. `None` unless
    /// `0 < fc_hz < 1 / (2 dt_s)` (and both finite).
    pub fn design(order: Order, fc_hz: f64, dt_s: f64) -> Option<Self> {
        let nyquist = 0.5 / dt_s;
        if !(fc_hz.is_finite() && dt_s.is_finite() && fc_hz > 0.0 && dt_s > 0.0 && fc_hz < nyquist)
        {
            return None;
        }
        Some(match order {
            Order::First => {
                let p = (-2.0 * PI * fc_hz * dt_s).exp();
                Self {
                    b: [1.0 - p, 0.0, 0.0],
                    a: [-p, 0.0],
                }
            }
            Order::Second => {
                let k = (PI * fc_hz * dt_s).tan();
                let k2 = k * k;
                let n = 1.0 / (1.0 + SQRT_2 * k + k2);
                let b0 = k2 * n;
                Self {
                    b: [b0, 2.0 * b0, b0],
                    a: [2.0 * (k2 - 1.0) * n, (1.0 - SQRT_2 * k + k2) * n],
                }
            }
        })
    }

    /// The poles' largest magnitude (stable when below 1).
    pub fn pole_radius(&self) -> f64 {
        let [a1, a2] = self.a;
        // z^2 + a1 z + a2 = 0.
        let disc = a1 * a1 - 4.0 * a2;
        if disc >= 0.0 {
            let r = disc.sqrt();
            ((-a1 + r) / 2.0).abs().max(((-a1 - r) / 2.0).abs())
        } else {
            a2.abs().sqrt()
        }
    }
}

/// A six-channel low-pass filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LowPass {
    c: Coeffs,
    order: Order,
    cutoff_hz: f64,
    dt_s: f64,
    x1: [f64; N_CH],
    x2: [f64; N_CH],
    y1: [f64; N_CH],
    y2: [f64; N_CH],
}

impl LowPass {
    /// A filter of `order` at `cutoff_hz`, sampled every `dt_s`, all states zero. `None` if
    /// the cutoff is not in `(0, fs / 2)`.
    pub fn new(order: Order, cutoff_hz: f64, dt_s: f64) -> Option<Self> {
        let c = Coeffs::design(order, cutoff_hz, dt_s)?;
        Some(Self {
            c,
            order,
            cutoff_hz,
            dt_s,
            x1: [0.0; N_CH],
            x2: [0.0; N_CH],
            y1: [0.0; N_CH],
            y2: [0.0; N_CH],
        })
    }

    /// A filter that passes its input through (used only if a design is refused).
    pub fn passthrough(dt_s: f64) -> Self {
        Self {
            c: Coeffs {
                b: [1.0, 0.0, 0.0],
                a: [0.0, 0.0],
            },
            order: Order::First,
            cutoff_hz: 0.5 / dt_s,
            dt_s,
            x1: [0.0; N_CH],
            x2: [0.0; N_CH],
            y1: [0.0; N_CH],
            y2: [0.0; N_CH],
        }
    }

    /// Changes the design, keeping the states (no jump). `false` (nothing changed) if the
    /// cutoff is not allowed.
    pub fn set(&mut self, order: Order, cutoff_hz: f64) -> bool {
        match Coeffs::design(order, cutoff_hz, self.dt_s) {
            Some(c) => {
                self.c = c;
                self.order = order;
                self.cutoff_hz = cutoff_hz;
                true
            }
            None => false,
        }
    }

    /// The coefficients.
    pub fn coeffs(&self) -> &Coeffs {
        &self.c
    }

    /// The order.
    pub fn order(&self) -> Order {
        self.order
    }

    /// The cutoff (Hz).
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// Sets every state as if `x` had always been the input (the output is then `x`).
    pub fn prime(&mut self, x: &[f64; N_CH]) {
        self.x1 = *x;
        self.x2 = *x;
        self.y1 = *x;
        self.y2 = *x;
    }

    /// Subtracts the constant `d` from the whole input history, which (DC gain 1) is the same
    /// as subtracting it from every state: the output drops by `d` at once.
    pub fn shift(&mut self, d: &[f64; N_CH]) {
        for state in [&mut self.x1, &mut self.x2, &mut self.y1, &mut self.y2] {
            for (s, d) in state.iter_mut().zip(d) {
                *s -= d;
            }
        }
    }

    /// Filters one sample.
    pub fn step(&mut self, x: &[f64; N_CH]) -> [f64; N_CH] {
        let Coeffs { b, a } = self.c;
        let mut y = [0.0; N_CH];
        for (((((y, x), x1), x2), y1), y2) in y
            .iter_mut()
            .zip(x)
            .zip(&self.x1)
            .zip(&self.x2)
            .zip(&self.y1)
            .zip(&self.y2)
        {
            *y = b[0] * x + b[1] * x1 + b[2] * x2 - a[0] * y1 - a[1] * y2;
        }
        self.x2 = self.x1;
        self.x1 = *x;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }
}

#[cfg(test)]
// Tests may index and cast freely: a panic there is a failed test.
#[allow(clippy::indexing_slicing, clippy::cast_possible_truncation)]
mod tests {
    use super::*;

    fn cutoffs() -> impl Iterator<Item = f64> {
        // 60 cutoffs log-spaced over the allowed range, both ends included.
        let (lo, hi) = CUTOFF_RANGE_HZ;
        (0..60).map(move |k| lo * (hi / lo).powf(f64::from(k) / 59.0))
    }

    #[test]
    fn every_allowed_cutoff_gives_a_stable_filter_with_unit_dc_gain() {
        for order in [Order::First, Order::Second] {
            for fc in cutoffs() {
                let c = Coeffs::design(order, fc, 1e-3).expect("allowed");
                assert!(
                    c.pole_radius() < 1.0,
                    "{order:?} {fc} Hz: {}",
                    c.pole_radius()
                );
                let dc = c.b.iter().sum::<f64>() / (1.0 + c.a[0] + c.a[1]);
                assert!((dc - 1.0).abs() < 1e-9, "{order:?} {fc} Hz: DC gain {dc}");
                // A step settles to 1 without blowing up (a Butterworth overshoots 4.3 %, a little more near Nyquist).
                let mut f = LowPass::new(order, fc, 1e-3).expect("allowed");
                let tau_cycles = 1.0 / (2.0 * PI * fc * 1e-3);
                let n = (40.0 * tau_cycles).ceil() as usize + 10;
                let mut y = [0.0; N_CH];
                for _ in 0..n {
                    y = f.step(&[1.0; N_CH]);
                    assert!(y[0].abs() <= 1.1, "{order:?} {fc} Hz: {}", y[0]);
                }
                assert!(
                    (y[0] - 1.0).abs() < 1e-6,
                    "{order:?} {fc} Hz settles: {}",
                    y[0]
                );
            }
        }
    }

    #[test]
    fn cutoffs_outside_zero_to_nyquist_are_refused() {
        for fc in [0.0, -1.0, 500.0, 600.0, f64::NAN, f64::INFINITY] {
            assert!(Coeffs::design(Order::Second, fc, 1e-3).is_none(), "{fc}");
            assert!(LowPass::new(Order::First, fc, 1e-3).is_none(), "{fc}");
        }
        let mut f = LowPass::new(Order::First, 10.0, 1e-3).unwrap();
        assert!(!f.set(Order::Second, f64::NAN));
        assert_eq!(f.cutoff_hz(), 10.0);
        assert_eq!(f.order(), Order::First);
    }

    #[test]
    fn the_first_order_pole_is_the_sampled_analogue_pole() {
        let c = Coeffs::design(Order::First, 10.0, 1e-3).unwrap();
        assert!((c.pole_radius() - (-2.0 * PI * 10.0 * 1e-3).exp()).abs() < 1e-15);
    }

    #[test]
    fn the_second_order_has_minus_3_db_at_its_cutoff() {
        for fc in [1.0, 30.0, 150.0] {
            let c = Coeffs::design(Order::Second, fc, 1e-3).unwrap();
            let w = 2.0 * PI * fc * 1e-3;
            let z = nalgebra::Complex::new(w.cos(), w.sin());
            let zi = z.inv();
            let num = c.b[0] + c.b[1] * zi + c.b[2] * zi * zi;
            let den = 1.0 + c.a[0] * zi + c.a[1] * zi * zi;
            let g = (num / den).norm_sqr().sqrt();
            assert!(
                (g - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9,
                "{fc}: {g}"
            );
        }
    }

    #[test]
    fn prime_and_shift_act_on_the_output_at_once() {
        for order in [Order::First, Order::Second] {
            let mut f = LowPass::new(order, 5.0, 1e-3).unwrap();
            f.prime(&[3.0; N_CH]);
            assert!((f.step(&[3.0; N_CH])[2] - 3.0).abs() < 1e-12);
            f.shift(&[1.0; N_CH]);
            assert!((f.step(&[2.0; N_CH])[2] - 2.0).abs() < 1e-12);
        }
    }
}
