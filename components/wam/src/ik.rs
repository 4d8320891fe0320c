//! Differential inverse kinematics for the 7-DOF arm: a damped least-squares rate solver with a
//! null-space term, and a bounded iterative pose solver built on it (start-up use).

use crate::kinematics::{Jacobian, JointVector, N_JOINTS, Pose, WamModel, rotation_vector};
use nalgebra::{Matrix6, SVector, Vector6};

/// Joint rates `qd = J^+ twist + (I - J^+ J) qd_null` with damping `lambda^2` on `J J^T`.
/// Returns `None` if the damped system cannot be factorised (never for `lambda > 0` and finite
/// input).
pub fn rate_solve(
    j: &Jacobian,
    twist: &Vector6<f64>,
    qd_null: &JointVector,
    lambda: f64,
) -> Option<JointVector> {
    // J J^T + lambda^2 I by its lower triangle, the only part the Cholesky factorisation
    // reads: a symmetric rank-1 update per column of J (147 products, not the 252 of the
    // whole product, and no transposed copy of J).
    let mut a = Matrix6::identity() * (lambda * lambda);
    for col in j.column_iter() {
        a.syger(1.0, &col, &col, 1.0);
    }
    let qn = SVector::<f64, N_JOINTS>::from_column_slice(qd_null);
    let rhs = twist - j * qn;
    let chol = a.cholesky()?;
    let x = chol.solve(&rhs);
    let qd = j.tr_mul(&x) + qn;
    let mut out = [0.0; N_JOINTS];
    for (o, v) in out.iter_mut().zip(qd.iter()) {
        if !v.is_finite() {
            return None;
        }
        *o = *v;
    }
    Some(out)
}

/// Pose error `(p_target - p, rotvec(R_target R^T))` in the base frame.
pub fn pose_error(target: &Pose, actual: &Pose) -> Vector6<f64> {
    let dp = target.p - actual.p;
    let dr = rotation_vector(&(target.r * actual.r.transpose()));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Solve `fk(q) = target` from `seed` in at most `max_iter` iterations, pulling the redundancy
/// towards `seed` and staying inside the joint limits (with a 0.05 rad margin). Returns `None`
/// when it does not converge to 1e-9 m / 1e-9 rad.
pub fn solve(
    model: &WamModel,
    target: &Pose,
    seed: &JointVector,
    max_iter: usize,
) -> Option<JointVector> {
    let mut q = *seed;
    for _ in 0..max_iter {
        let frames = model.fk_frames(&q);
        let mut e = pose_error(target, &frames.tip);
        let (ep, er) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        if ep < 1e-9 && er < 1e-9 {
            return Some(q);
        }
        // Limit the step: at most 5 cm and 0.2 rad per iteration.
        let scale = (0.05 / ep.max(1e-12)).min(0.2 / er.max(1e-12)).min(1.0);
        e *= scale;
        let j = WamModel::jacobian_from(&frames);
        let mut null = [0.0; N_JOINTS];
        for ((n, s), qi) in null.iter_mut().zip(seed).zip(&q) {
            *n = 0.1 * (s - qi);
        }
        let dq = rate_solve(&j, &e, &null, 1e-6)?;
        for ((qi, d), l) in q.iter_mut().zip(&dq).zip(&model.limits) {
            *qi = (*qi + d).clamp(l.min + 0.05, l.max - 0.05);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The damped least-squares rates from the whole product `J J^T`: the definition.
    fn reference(
        j: &Jacobian,
        twist: &Vector6<f64>,
        qd_null: &JointVector,
        lambda: f64,
    ) -> Option<SVector<f64, N_JOINTS>> {
        let a: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * (lambda * lambda);
        let qn = SVector::<f64, N_JOINTS>::from_column_slice(qd_null);
        let x = a.cholesky()?.solve(&(twist - j * qn));
        Some(j.transpose() * x + qn)
    }

    #[test]
    fn rate_solve_gives_the_damped_least_squares_rates() {
        let m = WamModel::nominal();
        let mut seed = 0x1234_5678_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            #[allow(clippy::cast_precision_loss)]
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            u * 2.0 - 1.0
        };
        for _ in 0..500 {
            let q: JointVector = core::array::from_fn(|_| next() * 1.5);
            let j = m.jacobian(&q);
            let tw = Vector6::from_fn(|_, _| next() * 0.1);
            let null: JointVector = core::array::from_fn(|_| next() * 0.2);
            let lambda = 0.01 + next().abs() * 0.1;
            let want = reference(&j, &tw, &null, lambda).unwrap();
            let got = rate_solve(&j, &tw, &null, lambda).unwrap();
            for (g, w) in got.iter().zip(want.iter()) {
                assert!((g - w).abs() <= 1e-9 * (1.0 + w.abs()), "{g} vs {w}");
            }
        }
    }

    #[test]
    fn rate_solve_refuses_what_cannot_be_factorised_or_is_not_finite() {
        let tw = Vector6::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0);
        // No damping and a Jacobian of rank zero: J J^T is singular.
        assert_eq!(
            rate_solve(&Jacobian::zeros(), &tw, &[0.0; N_JOINTS], 0.0),
            None
        );
        let j = WamModel::nominal().jacobian(&[0.1; N_JOINTS]);
        let mut null = [0.0; N_JOINTS];
        null[3] = f64::NAN;
        assert_eq!(rate_solve(&j, &tw, &null, 0.01), None);
    }
}
