//! Kinematic model of the 7-DOF Barrett WAM with its JR3 sensor and cutter.
//!
//! The DH table is libbarrett's `wam7w` (Spong convention, see DESIGN-NOTES §2). [`WamModel`]
//! holds a DH table, the joint limits and the tool transform (flange -> sensor -> cutter tip);
//! it gives forward kinematics and the geometric Jacobian with fixed-size nalgebra types and no
//! allocation. The flight side uses [`WamModel::nominal`]; the simulator may use a perturbed copy
//! ([`WamModel::perturbed`]) as its truth, so that a calibration error exists between the two.
//!
//! Frames: the cutter frame is the tool tip frame. `x_c` is the cutting direction, `z_c` the cutter
//! axis pointing away from the surface (the tool pushes along `-z_c`), `y_c = z_c x x_c`. The
//! sensor's `z_s` points out of the flange towards the tool, so `z_c = -z_s`, `x_c = x_s` and
//! `y_c = -y_s` (a rotation of pi about `x_s`).

use core::f64::consts::PI;
use nalgebra::{Matrix3, SMatrix, Vector3};

/// Number of joints of the WAM.
pub const N_JOINTS: usize = 7;

/// A 6 x 7 geometric Jacobian: rows 0..3 linear velocity, rows 3..6 angular velocity.
pub type Jacobian = SMatrix<f64, 6, N_JOINTS>;

/// Joint vector (rad or rad/s).
pub type JointVector = [f64; N_JOINTS];

/// One row of a Spong DH table: `A = Rz(theta + theta_offset) Tz(d) Tx(a) Rx(alpha)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhParam {
    /// Link twist alpha (rad).
    pub alpha: f64,
    /// Link length a (m).
    pub a: f64,
    /// Link offset d (m).
    pub d: f64,
    /// Joint angle offset added to the joint variable (rad); zero in the nominal model.
    pub theta_offset: f64,
}

/// Position limits of one joint (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    /// Lower limit (rad).
    pub min: f64,
    /// Upper limit (rad).
    pub max: f64,
}

impl JointLimit {
    /// True when `q` lies inside `[min, max]`.
    pub fn contains(&self, q: f64) -> bool {
        q >= self.min && q <= self.max
    }
}

/// The tool: JR3 sensor on the flange and the cutter on the sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolTransform {
    /// Distance from the flange (toolplate) to the sensor origin along the flange z (m).
    pub sensor_offset_m: f64,
    /// Distance from the sensor origin to the cutter tip along the sensor z (m).
    pub tip_m: f64,
}

impl ToolTransform {
    /// The JHU tool: sensor on the flange, tip 0.09 m out.
    pub const fn nominal() -> Self {
        Self {
            sensor_offset_m: 0.0,
            tip_m: 0.09,
        }
    }

    /// Rotation from the cutter frame to the sensor frame (a rotation of pi about `x_s`).
    pub fn r_sensor_cutter() -> Matrix3<f64> {
        Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)
    }
}

/// A rigid transform kept as rotation matrix plus translation (cheaper than a 4x4 here).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation: maps local vectors into the parent (base) frame.
    pub r: Matrix3<f64>,
    /// Origin of the local frame in the parent frame (m).
    pub p: Vector3<f64>,
}

impl Pose {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            r: Matrix3::identity(),
            p: Vector3::zeros(),
        }
    }

    /// Composition `self * other`.
    pub fn mul(&self, other: &Pose) -> Pose {
        Pose {
            r: self.r * other.r,
            p: self.p + self.r * other.p,
        }
    }

    /// Unit quaternion of the rotation, as `[w, x, y, z]` with `w >= 0`.
    pub fn quaternion_wxyz(&self) -> [f64; 4] {
        let rot = nalgebra::Rotation3::from_matrix_unchecked(self.r);
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
        let c = q.coords; // x, y, z, w
        if c.w < 0.0 {
            [-c.w, -c.x, -c.y, -c.z]
        } else {
            [c.w, c.x, c.y, c.z]
        }
    }
}

/// All frames of one forward-kinematics evaluation.
#[derive(Debug, Clone, Copy)]
pub struct FkFrames {
    /// Joint axis `z_{i-1}` of joint i (in the base frame), i = 0..7.
    pub axis: [Vector3<f64>; N_JOINTS],
    /// Origin `o_{i-1}` of the frame joint i turns about (base frame).
    pub origin: [Vector3<f64>; N_JOINTS],
    /// Sensor frame in the base frame.
    pub sensor: Pose,
    /// Cutter (tip) frame in the base frame.
    pub tip: Pose,
}

/// The WAM model: DH table, toolplate, limits and tool. The DH rows are read-only (the model
/// caches the sines and cosines of the twists); build a changed model with [`WamModel::new`] or
/// [`WamModel::perturbed`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WamModel {
    dh: [DhParam; N_JOINTS],
    toolplate: DhParam,
    /// How the twist of each of the 7 rows and the toolplate enters the chain.
    twist: [Twist; N_JOINTS + 1],
    /// `(sin, cos)` of the toolplate's fixed joint angle (its theta offset).
    toolplate_theta: (f64, f64),
    /// Joint limits (rad).
    pub limits: [JointLimit; N_JOINTS],
    /// Sensor and cutter.
    pub tool: ToolTransform,
}

/// A DH row's twist as the forward kinematics applies it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Twist {
    /// `alpha = pi/2` (`FRAC_PI_2` exactly, as the WAM's nominal rows are): `sin = 1` and
    /// `cos = 0` exactly (not the `6.1e-17` of `FRAC_PI_2.cos()`, the rounding of pi/2 to a
    /// double), so the columns swap with a sign, without a multiplication.
    PlusQuarter,
    /// `alpha = -pi/2` exactly, likewise.
    MinusQuarter,
    /// Any other twist: `(sin alpha, cos alpha)`.
    Any(f64, f64),
}

impl Twist {
    fn of(alpha: f64) -> Self {
        if alpha == core::f64::consts::FRAC_PI_2 {
            Self::PlusQuarter
        } else if alpha == -core::f64::consts::FRAC_PI_2 {
            Self::MinusQuarter
        } else {
            let (s, c) = alpha.sin_cos();
            Self::Any(s, c)
        }
    }
}

const fn dh(alpha_pi: f64, a: f64, d: f64) -> DhParam {
    DhParam {
        alpha: alpha_pi * PI,
        a,
        d,
        theta_offset: 0.0,
    }
}

const fn lim(min: f64, max: f64) -> JointLimit {
    JointLimit { min, max }
}

/// libbarrett's home position `(0, -1.9, 0, 3.14, 0, 0, 0)` (rad; 3.14 as libbarrett writes it).
/// Joint 4 at 3.14 lies just past the table's 3.1 limit: clamp it before commanding it (the
/// simulator refuses set-points outside the limits).
#[allow(clippy::approx_constant)]
pub const HOME: JointVector = [0.0, -1.9, 0.0, 3.14, 0.0, 0.0, 0.0];

impl WamModel {
    /// A model from its DH rows (joints 1..7), the toolplate row, the limits and the tool.
    pub fn new(
        dh: [DhParam; N_JOINTS],
        toolplate: DhParam,
        limits: [JointLimit; N_JOINTS],
        tool: ToolTransform,
    ) -> Self {
        let mut twist = [Twist::Any(0.0, 1.0); N_JOINTS + 1];
        for (t, row) in twist
            .iter_mut()
            .zip(dh.iter().chain(core::iter::once(&toolplate)))
        {
            *t = Twist::of(row.alpha);
        }
        Self {
            dh,
            toolplate,
            twist,
            toolplate_theta: toolplate.theta_offset.sin_cos(),
            limits,
            tool,
        }
    }

    /// DH rows of joints 1..7.
    pub fn dh(&self) -> &[DhParam; N_JOINTS] {
        &self.dh
    }

    /// The fixed toolplate row after joint 7 (theta fixed at its offset).
    pub fn toolplate(&self) -> &DhParam {
        &self.toolplate
    }

    /// A copy with another tool.
    pub fn with_tool(&self, tool: ToolTransform) -> Self {
        Self { tool, ..*self }
    }

    /// The nominal model: libbarrett `wam7w` DH table, limits, JHU tool.
    pub fn nominal() -> Self {
        Self::new(
            [
                dh(-0.5, 0.0, 0.0),
                dh(0.5, 0.0, 0.0),
                dh(-0.5, 0.045, 0.55),
                dh(0.5, -0.045, 0.0),
                dh(-0.5, 0.0, 0.30),
                dh(0.5, 0.0, 0.0),
                dh(-0.5, 0.0, 0.0609),
            ],
            dh(0.5, 0.0, 0.0),
            [
                lim(-2.6, 2.6),
                lim(-2.0, 2.0),
                lim(-2.8, 2.8),
                lim(-0.9, 3.1),
                lim(-4.76, 1.24),
                lim(-1.6, 1.6),
                lim(-3.0, 3.0),
            ],
            ToolTransform::nominal(),
        )
    }

    /// A copy with every DH length (a, d) offset by `length_m[i]` and every angle (alpha, theta
    /// offset) by `angle_rad[i]`: a kinematic calibration error. Offsets are given per joint as
    /// `(da, dd, dalpha, dtheta)`.
    pub fn perturbed(&self, offsets: &[[f64; 4]; N_JOINTS]) -> Self {
        let mut dh = self.dh;
        for (row, o) in dh.iter_mut().zip(offsets.iter()) {
            row.a += o[0];
            row.d += o[1];
            row.alpha += o[2];
            row.theta_offset += o[3];
        }
        Self::new(dh, self.toolplate, self.limits, self.tool)
    }

    /// True when every joint of `q` is inside its limits.
    pub fn within_limits(&self, q: &JointVector) -> bool {
        q.iter()
            .zip(self.limits.iter())
            .all(|(x, l)| l.contains(*x))
    }

    /// Forward kinematics with every frame needed for the Jacobian and the sensor.
    #[inline]
    pub fn fk_frames(&self, q: &JointVector) -> FkFrames {
        self.fk_frames_trig(&self.joint_trig(q))
    }

    /// `(sin, cos)` of every joint angle plus its offset, as [`WamModel::fk_frames_trig`]
    /// takes them ([`crate::trig::sin_cos`]: within 2 ulp of the C library's, a third of
    /// its cost).
    pub fn joint_trig(&self, q: &JointVector) -> [(f64, f64); N_JOINTS] {
        let mut t = [(0.0, 1.0); N_JOINTS];
        for ((t, q), row) in t.iter_mut().zip(q).zip(&self.dh) {
            *t = crate::trig::sin_cos(q + row.theta_offset);
        }
        t
    }

    /// Forward kinematics from the sines and cosines of `q_i + theta_offset_i` (lets a caller
    /// that tracks them incrementally skip the trigonometry).
    pub fn fk_frames_trig(&self, trig: &[(f64, f64); N_JOINTS]) -> FkFrames {
        let mut r = Matrix3::identity();
        let mut p = Vector3::zeros();
        let mut axis = [Vector3::zeros(); N_JOINTS];
        let mut origin = [Vector3::zeros(); N_JOINTS];
        // `twist` has one more row (the toolplate's) than the joints: the zip stops at 7.
        for ((((a, o), &(st, ct)), row), &tw) in axis
            .iter_mut()
            .zip(origin.iter_mut())
            .zip(trig)
            .zip(&self.dh)
            .zip(&self.twist)
        {
            *a = r.column(2).into_owned();
            *o = p;
            Self::chain(&mut r, &mut p, row, tw, st, ct);
        }
        let (st, ct) = self.toolplate_theta;
        Self::chain(
            &mut r,
            &mut p,
            &self.toolplate,
            self.twist[N_JOINTS],
            st,
            ct,
        );
        let sensor = Pose {
            r,
            p: p + r.column(2) * self.tool.sensor_offset_m,
        };
        // `sensor.r * ToolTransform::r_sensor_cutter()`, a rotation of pi about x: the
        // second and third columns negated.
        let mut tip_r = sensor.r;
        tip_r.set_column(1, &-sensor.r.column(1));
        tip_r.set_column(2, &-sensor.r.column(2));
        let tip = Pose {
            r: tip_r,
            p: sensor.p + sensor.r.column(2) * self.tool.tip_m,
        };
        FkFrames {
            axis,
            origin,
            sensor,
            tip,
        }
    }

    /// `(r, p) <- (r, p) * Rz(theta) Tz(d) Tx(a) Rx(alpha)`, by columns. The terms a zero
    /// length or a quarter-turn twist make zero are not computed (the WAM's rows have at most
    /// one of `a`, `d` and all twists of +-pi/2: half the multiplications of the general
    /// row); the others are the general row's, in its order.
    #[inline(always)]
    fn chain(
        r: &mut Matrix3<f64>,
        p: &mut Vector3<f64>,
        row: &DhParam,
        twist: Twist,
        st: f64,
        ct: f64,
    ) {
        let c0 = r.column(0).into_owned();
        let c1 = r.column(1).into_owned();
        let c2 = r.column(2).into_owned();
        let n0 = c0 * ct + c1 * st;
        let n1 = c1 * ct - c0 * st;
        match (row.a != 0.0, row.d != 0.0) {
            (true, true) => *p += n0 * row.a + c2 * row.d,
            (true, false) => *p += n0 * row.a,
            (false, true) => *p += c2 * row.d,
            (false, false) => {}
        }
        let (m1, m2) = match twist {
            Twist::PlusQuarter => (c2, -n1),
            Twist::MinusQuarter => (-c2, n1),
            Twist::Any(sa, ca) => (n1 * ca + c2 * sa, c2 * ca - n1 * sa),
        };
        r.set_column(0, &n0);
        r.set_column(1, &m1);
        r.set_column(2, &m2);
    }

    /// Pose of the cutter frame (tip) in the base frame.
    pub fn fk(&self, q: &JointVector) -> Pose {
        self.fk_frames(q).tip
    }

    /// Geometric Jacobian of the cutter tip from already computed frames.
    #[inline]
    pub fn jacobian_from(frames: &FkFrames) -> Jacobian {
        // Column by column into an array of columns (no zeroed matrix filled afterwards).
        let mut cols = [[0.0; 6]; N_JOINTS];
        for ((col, z), o) in cols.iter_mut().zip(&frames.axis).zip(&frames.origin) {
            let lin = z.cross(&(frames.tip.p - o));
            *col = [lin.x, lin.y, lin.z, z.x, z.y, z.z];
        }
        Jacobian::from(cols)
    }

    /// The cutter tip's linear velocity (base frame) at joint rates `qd` from already
    /// computed frames: the linear rows of [`WamModel::jacobian_from`] times `qd`, summed
    /// column by column in joint order.
    #[inline]
    pub fn tip_velocity_from(frames: &FkFrames, qd: &JointVector) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        for ((z, o), qd) in frames.axis.iter().zip(&frames.origin).zip(qd) {
            v += z.cross(&(frames.tip.p - o)) * *qd;
        }
        v
    }

    /// Geometric Jacobian of the cutter tip (base frame; linear rows first).
    pub fn jacobian(&self, q: &JointVector) -> Jacobian {
        Self::jacobian_from(&self.fk_frames(q))
    }
}

/// Rotation matrix about x by `a` (rad).
pub fn rot_x(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Rotation matrix about y by `a` (rad).
pub fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Rotation matrix about z by `a` (rad).
pub fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Rotation vector (axis * angle, rad) of `r`: `theta = atan2(|v|, (tr - 1) / 2)` with
/// `v = vee(R - R^T) / 2`, accurate near the identity; near pi it falls back to nalgebra's axis.
pub fn rotation_vector(r: &Matrix3<f64>) -> Vector3<f64> {
    let v = 0.5
        * Vector3::new(
            // `mRC` is row R, column C counted from 1: r[(2, 1)] - r[(1, 2)], ...
            r.m32 - r.m23,
            r.m13 - r.m31,
            r.m21 - r.m12,
        );
    let s = v.norm();
    let c = 0.5 * (r.trace() - 1.0);
    if s > 1e-6 {
        // The angle only here: near the identity (the IK's pose error every cycle) no
        // arctangent is taken.
        let theta = s.atan2(c);
        v * (theta / s)
    } else if c > 0.0 {
        // Near the identity: theta ~ s, v ~ axis * theta.
        v
    } else {
        let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
        rot.scaled_axis()
    }
}

#[cfg(test)]
// Tests may index and cast freely: a panic there is a failed test.
#[allow(
    clippy::indexing_slicing,
    clippy::cast_possible_truncation,
    clippy::needless_range_loop
)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    /// An independent FK: nalgebra isometries built from axis-angle rotations.
    fn fk_iso(m: &WamModel, q: &JointVector) -> Isometry3<f64> {
        let row = |p: &DhParam, th: f64| {
            Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), th + p.theta_offset),
            ) * Isometry3::translation(0.0, 0.0, p.d)
                * Isometry3::translation(p.a, 0.0, 0.0)
                * Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), p.alpha),
                )
        };
        let mut t = Isometry3::identity();
        for i in 0..N_JOINTS {
            t *= row(&m.dh()[i], q[i]);
        }
        t *= row(m.toolplate(), 0.0);
        t *= Isometry3::translation(0.0, 0.0, m.tool.sensor_offset_m + m.tool.tip_m);
        t *= Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
        );
        t
    }

    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 11) as f64) / ((1u64 << 53) as f64)
    }

    fn random_q(m: &WamModel, s: &mut u64) -> JointVector {
        let mut q = [0.0; N_JOINTS];
        for i in 0..N_JOINTS {
            let l = m.limits[i];
            q[i] = l.min + (l.max - l.min) * lcg(s);
        }
        q
    }

    #[test]
    fn zero_pose_is_straight_up_with_cutter_pointing_down() {
        let m = WamModel::nominal();
        let t = m.fk(&[0.0; N_JOINTS]);
        // 0.55 + 0.30 + 0.0609 + tool 0.09 straight up; the elbow offsets cancel.
        assert!(
            (t.p - Vector3::new(0.0, 0.0, 1.0009)).norm() < 1e-12,
            "{:?}",
            t.p
        );
        let expect = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        assert!((t.r - expect).norm() < 1e-12, "{:?}", t.r);
    }

    #[test]
    fn straight_arm_reaches_its_full_length_in_any_shoulder_pose() {
        let m = WamModel::nominal();
        let mut s = 7;
        for _ in 0..50 {
            let mut q = random_q(&m, &mut s);
            q[3] = 0.0;
            q[4] = 0.0;
            q[5] = 0.0;
            let t = m.fk(&q);
            assert!((t.p.norm() - 1.0009).abs() < 1e-12);
        }
    }

    #[test]
    fn fk_matches_an_independent_isometry_chain() {
        let m = WamModel::nominal();
        let mut s = 11;
        for _ in 0..200 {
            let q = random_q(&m, &mut s);
            let a = m.fk(&q);
            let b = fk_iso(&m, &q);
            assert!((a.p - b.translation.vector).norm() < 1e-12);
            let rb = b.rotation.to_rotation_matrix().into_inner();
            assert!((a.r - rb).norm() < 1e-12);
        }
        // The perturbed model too.
        let off = [[1e-3, -2e-3, 1e-3, -2e-3]; N_JOINTS];
        let mp = m.perturbed(&off);
        let q = random_q(&m, &mut s);
        let b = fk_iso(&mp, &q);
        assert!((mp.fk(&q).p - b.translation.vector).norm() < 1e-12);
        assert!(
            (mp.fk(&q).p - m.fk(&q).p).norm() > 1e-4,
            "perturbation must show"
        );
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let m = WamModel::nominal();
        let mut s = 3;
        let h = 1e-6;
        for _ in 0..50 {
            let q = random_q(&m, &mut s);
            let j = m.jacobian(&q);
            let t0 = m.fk(&q);
            for i in 0..N_JOINTS {
                let mut qp = q;
                let mut qm = q;
                qp[i] += h;
                qm[i] -= h;
                let (tp, tm) = (m.fk(&qp), m.fk(&qm));
                let dp = (tp.p - tm.p) / (2.0 * h);
                let dr = (rotation_vector(&(tp.r * t0.r.transpose()))
                    - rotation_vector(&(tm.r * t0.r.transpose())))
                    / (2.0 * h);
                for k in 0..3 {
                    assert!((j[(k, i)] - dp[k]).abs() < 1e-7, "lin {k},{i}");
                    assert!((j[(k + 3, i)] - dr[k]).abs() < 1e-7, "ang {k},{i}");
                }
            }
        }
    }

    #[test]
    fn the_quarter_turn_rows_give_the_general_rows_fk_to_rounding() {
        let m = WamModel::nominal();
        assert!(
            m.twist
                .iter()
                .all(|t| matches!(t, Twist::PlusQuarter | Twist::MinusQuarter)),
            "the WAM's rows all twist by a quarter turn"
        );
        // The same model through the general row: sines and cosines of the twists.
        let mut g = m;
        for (t, row) in g.twist.iter_mut().zip(m.dh.iter().chain([&m.toolplate])) {
            let (sa, ca) = row.alpha.sin_cos();
            *t = Twist::Any(sa, ca);
        }
        let mut s = 11;
        for _ in 0..200 {
            let q = random_q(&m, &mut s);
            let (a, b) = (m.fk_frames(&q), g.fk_frames(&q));
            assert!((a.tip.p - b.tip.p).norm() < 1e-15);
            assert!((a.tip.r - b.tip.r).norm() < 1e-15);
            assert!((a.sensor.r - b.sensor.r).norm() < 1e-15);
            for i in 0..N_JOINTS {
                assert!((a.axis[i] - b.axis[i]).norm() < 1e-15);
                assert!((a.origin[i] - b.origin[i]).norm() < 1e-15);
            }
        }
        // The tip's rotation is the sensor's turned by pi about x.
        let q = random_q(&m, &mut s);
        let fr = m.fk_frames(&q);
        assert!((fr.tip.r - fr.sensor.r * ToolTransform::r_sensor_cutter()).norm() < 1e-15);
    }

    #[test]
    fn tip_velocity_is_the_jacobians_linear_rows_times_the_rates() {
        let m = WamModel::nominal();
        let mut s = 5;
        for _ in 0..50 {
            let q = random_q(&m, &mut s);
            let mut qd = random_q(&m, &mut s);
            qd.iter_mut().for_each(|x| *x *= 0.3);
            let fr = m.fk_frames(&q);
            let j = WamModel::jacobian_from(&fr);
            let want = j.fixed_rows::<3>(0) * nalgebra::SVector::<f64, N_JOINTS>::from(qd);
            let got = WamModel::tip_velocity_from(&fr, &qd);
            assert!((got - want).norm() < 1e-12, "{got} vs {want}");
            assert!(want.norm() > 1e-3, "a motion that shows");
        }
    }

    #[test]
    fn rotation_vector_matches_axis_angle_construction() {
        let mut s = 5;
        for n in 0..300 {
            let axis = nalgebra::Unit::new_normalize(Vector3::new(
                lcg(&mut s) - 0.5,
                lcg(&mut s) - 0.5,
                lcg(&mut s) - 0.5,
            ));
            // Angles from tiny to nearly pi.
            let angle = match n % 3 {
                0 => 1e-9 + 1e-4 * lcg(&mut s),
                1 => 3.0 * lcg(&mut s),
                _ => PI - 1e-3 * lcg(&mut s) - 1e-6,
            };
            let r = nalgebra::Rotation3::from_axis_angle(&axis, angle).into_inner();
            let v = rotation_vector(&r);
            assert!(
                (v - axis.into_inner() * angle).norm() < 1e-9,
                "angle {angle}: {v:?}"
            );
        }
    }

    #[test]
    fn quaternion_rotates_cutter_vectors_into_base() {
        let m = WamModel::nominal();
        let t = m.fk(&[0.3, 0.7, -0.2, 1.5, 0.1, 0.4, -0.6]);
        let [w, x, y, z] = t.quaternion_wxyz();
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = 1.0;
            assert!((q * e - t.r.column(k)).norm() < 1e-12);
        }
        assert!(w >= 0.0);
    }
}
