//! Sine and cosine together for the control cycle: the seven joint angles of every FK
//! evaluation (twice a cycle) and the phase of the controller's force profile. The C library's `sincos` is about 110 instructions a
//! call (argument checks, a reduction for any size, table lookups); joint angles lie within a
//! few radians, where a two-part Cody-Waite reduction by pi/2 and Taylor polynomials of the
//! reduced angle (at most pi/4) reach within an ulp or two of it in about a third of that,
//! branch-free. Anything outside (beyond 1e6 rad, infinite, NaN) goes to the C library.

use core::f64::consts::{FRAC_2_PI, FRAC_PI_2};

/// `pi/2` with its low 20 mantissa bits cleared (33 significant bits): `k * PIO2_HI` is exact
/// for any integer `|k| < 2^20`.
const PIO2_HI: f64 = f64::from_bits(FRAC_PI_2.to_bits() & !0xf_ffff);
/// `pi/2 - PIO2_HI` to double precision: the cleared bits plus the part of `pi/2` that
/// [`FRAC_PI_2`] itself rounds away (`pi/2 - FRAC_PI_2 = 6.123233995736766e-17`).
const PIO2_LO: f64 = (FRAC_PI_2 - PIO2_HI) + 6.123_233_995_736_766e-17;
/// Adding it rounds a double below 2^51 in magnitude to an integer (round to nearest even),
/// held in the low mantissa bits.
const ROUND: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
/// Beyond this the reduction's product `k * PIO2_HI` is no longer exact.
const MAX_FAST: f64 = 1.0e6;

// Taylor coefficients 1/n! with signs, of sin(r)/r - 1 in r^2 (r^2 .. r^16) and of cos(r) - 1 +
// r^2/2 in r^2 (r^4 .. r^16): at |r| <= pi/4 the first term left out is below 1e-19.
const S3: f64 = -1.0 / 6.0;
const S5: f64 = 1.0 / 120.0;
const S7: f64 = -1.0 / 5_040.0;
const S9: f64 = 1.0 / 362_880.0;
const S11: f64 = -1.0 / 39_916_800.0;
const S13: f64 = 1.0 / 6_227_020_800.0;
const S15: f64 = -1.0 / 1_307_674_368_000.0;
const S17: f64 = 1.0 / 355_687_428_096_000.0;
const C4: f64 = 1.0 / 24.0;
const C6: f64 = -1.0 / 720.0;
const C8: f64 = 1.0 / 40_320.0;
const C10: f64 = -1.0 / 3_628_800.0;
const C12: f64 = 1.0 / 479_001_600.0;
const C14: f64 = -1.0 / 87_178_291_200.0;
const C16: f64 = 1.0 / 20_922_789_888_000.0;

/// `(sin x, cos x)` for `|x| <= 1e6`, within 2.5e-16 of the C library's values (within 2
/// ulp over the joints' range); the C library's `sin_cos` beyond.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    // NaN fails the comparison too.
    let fast = x.abs() <= MAX_FAST;
    if !fast {
        return x.sin_cos();
    }
    // k = round(x / (pi/2)), its low two bits the quadrant.
    let t = x * FRAC_2_PI + ROUND;
    let quadrant = t.to_bits() & 3;
    let k = t - ROUND;
    // r = x - k pi/2, |r| <= pi/4 (plus a rounding): the first product is exact, the
    // subtraction nearly so (x and k * PIO2_HI are close).
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let r2 = r * r;
    let ps =
        S3 + r2 * (S5 + r2 * (S7 + r2 * (S9 + r2 * (S11 + r2 * (S13 + r2 * (S15 + r2 * S17))))));
    let s = r + r * r2 * ps;
    let pc = C4 + r2 * (C6 + r2 * (C8 + r2 * (C10 + r2 * (C12 + r2 * (C14 + r2 * C16)))));
    let c = (1.0 - 0.5 * r2) + r2 * r2 * pc;
    match quadrant {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
// Tests may cast freely.
#[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation)]
mod tests {
    use super::*;

    /// The distance between two doubles in ulps of the larger.
    fn ulps(a: f64, b: f64) -> f64 {
        let scale = a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
        (a - b).abs() / (scale * f64::EPSILON)
    }

    #[test]
    fn agrees_with_the_c_library_over_the_joint_range_and_beyond() {
        let mut worst_abs: f64 = 0.0;
        let mut worst_ulp: f64 = 0.0;
        let n = 2_000_000;
        for i in 0..=n {
            // -8 .. 8 rad, every joint's range with margin, and the quadrant edges.
            let x = -8.0 + 16.0 * (i as f64) / (n as f64);
            for x in [x, x + 1e-9] {
                let (s, c) = sin_cos(x);
                let (s0, c0) = x.sin_cos();
                worst_abs = worst_abs.max((s - s0).abs()).max((c - c0).abs());
                // Relative to the value, away from the zeros (where 1 ulp of x matters).
                if s0.abs() > 1e-3 {
                    worst_ulp = worst_ulp.max(ulps(s, s0));
                }
                if c0.abs() > 1e-3 {
                    worst_ulp = worst_ulp.max(ulps(c, c0));
                }
            }
        }
        assert!(worst_abs <= 2.5e-16, "absolute error {worst_abs}");
        assert!(worst_ulp <= 2.0, "{worst_ulp} ulp");
    }

    #[test]
    fn holds_for_large_arguments_up_to_the_fast_limit() {
        // The phase of a force profile grows with the time: up to 1e6 rad, log-spaced.
        let n = 200_000;
        for i in 0..=n {
            let x = 8.0 * (MAX_FAST / 8.0).powf(f64::from(i) / f64::from(n));
            for x in [x, -x] {
                let (s, c) = sin_cos(x);
                let (s0, c0) = x.sin_cos();
                assert!(
                    (s - s0).abs() <= 2.5e-16 && (c - c0).abs() <= 2.5e-16,
                    "x = {x}"
                );
            }
        }
    }

    #[test]
    fn near_the_zeros_and_the_quadrant_edges_the_error_stays_absolute_ulp_sized() {
        for k in -6..=6 {
            let edge = f64::from(k) * FRAC_PI_2;
            for d in [0.0, 1e-300, 1e-17, 1e-12, 1e-6, -1e-6, 0.785, -0.785] {
                let x = edge + d;
                let (s, c) = sin_cos(x);
                let (s0, c0) = x.sin_cos();
                assert!(
                    (s - s0).abs() <= 2.5e-16 && (c - c0).abs() <= 2.5e-16,
                    "x = {x}"
                );
            }
        }
        // Tiny arguments: sin x = x exactly, cos x = 1.
        assert_eq!(sin_cos(1e-200), (1e-200, 1.0));
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
    }

    #[test]
    fn large_infinite_and_nan_arguments_go_to_the_c_library() {
        for x in [1e7, -3e9, 1e300] {
            assert_eq!(sin_cos(x), x.sin_cos());
        }
        let (s, c) = sin_cos(f64::INFINITY);
        assert!(s.is_nan() && c.is_nan());
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
    }
}
