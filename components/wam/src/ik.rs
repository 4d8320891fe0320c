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
    let a: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * (lambda * lambda);
    let qn = SVector::<f64, N_JOINTS>::from_column_slice(qd_null);
    let rhs = twist - j * qn;
    let chol = a.cholesky()?;
    let x = chol.solve(&rhs);
    let qd = j.transpose() * x + qn;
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
