//! The online estimator: sample validation, Algorithm 1 (sliding-window sampling), stiffness
//! compensation (eq. 1), the principal directions of the window (SVD or incremental), alpha_e,
//! the full plate normal when observable, the uncertainty, and Algorithm 2's correction velocity.
//!
//! Frames. Positions are kept in the robot base frame, where the plate does not move even while
//! the cutter rotates during correction. Every estimate is expressed in the cutter frame of the
//! newest accepted sample, because that is the frame the correction acts on: alpha_e is the
//! misalignment of the cutter as it is now. Stiffness compensation shifts each sample along its
//! own cutter axis z_c (the direction of its own force), and the difference dz of a pair is taken
//! along the z_c of the newer sample of the pair.
//!
//! Signs. z_c points away from the surface and f_z > 0 presses into it, so pressing harder
//! compresses the blanket and moves the tip along -z_c: dz = -df / k with k > 0. The shift to
//! the nominal force is therefore z_shifted = z + (f_z - f_nom) / k, which is the paper's eq. 1
//! with its force sign (sensor reading along z_c, negative when pressing) flipped.

use crate::math::{
    MAX_SWEEPS, V3, atan2, axpy, dot, normalize, quat_axes, scale, sqrt, sub, svd_n3, sym_eigen3,
    to_frame,
};
use crate::params::{DistanceMode, EstimationMethod, MAX_WINDOW, Method, ParamError, Params};
use crate::sums::{Pair, PairStats, Sums, pair_stats_exact, point_stats_exact};

/// One measurement: time, cutter tip position, measured normal force, cutter orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time (s); must not decrease.
    pub t_s: f64,
    /// Cutter tip position in the robot base frame (m).
    pub p_base: [f64; 3],
    /// Measured normal contact force (N), positive when pressing into the surface.
    pub fz_n: f64,
    /// Unit quaternion (w, x, y, z) rotating cutter-frame vectors into the base frame.
    pub q_cutter_to_base: [f64; 4],
}

/// Which field of a sample is bad.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleField {
    /// `t_s`.
    Time,
    /// `p_base`.
    Position,
    /// `fz_n`.
    Force,
    /// `q_cutter_to_base`.
    Quaternion,
}

/// Why a sample was rejected (it is counted and otherwise ignored).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RejectReason {
    /// A NaN or infinite value.
    NonFinite(SampleField),
    /// A position coordinate or the force beyond its configured bound.
    OutOfRange(SampleField),
    /// The quaternion's norm is too far from 1.
    BadQuaternion {
        /// Its norm.
        norm: f64,
    },
    /// The time is earlier than the previous valid sample's.
    TimeBackwards {
        /// The previous valid sample's time (s).
        last_t_s: f64,
    },
}

/// Why an accepted sample produced no estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoEstimateReason {
    /// The window does not yet hold N_min samples.
    FillingWindow {
        /// Samples in the window.
        have: usize,
        /// N_min.
        need: usize,
    },
    /// The window's RMS spread along its principal direction is below `min_spread_m`.
    TooLittleSpread {
        /// That spread (m).
        rms_m: f64,
    },
    /// Not fully observable and lambda_2 / lambda_1 above `max_lateral_ratio`: no clear
    /// cutting direction.
    AmbiguousDirection {
        /// lambda_2 / lambda_1.
        lateral_ratio: f64,
    },
    /// A straight cut whose direction is turned from x_c (about z_c) by more than
    /// `max_cut_yaw_deg`.
    CutNotAlongXc {
        /// The cut's yaw from x_c, atan2(|v_c . y_c|, v_c . x_c) (deg).
        yaw_deg: f64,
    },
    /// The eigen solver or SVD did not converge within its sweep bound.
    SolverDidNotConverge,
}

/// What the stiffness compensation step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Compensation {
    /// Turned off by parameter.
    Disabled,
    /// The force (or dz) did not vary over the window: no correlation to test.
    NoForceVariation,
    /// |r| below the correlation threshold: no compensation (the paper's zero-k case).
    LowCorrelation,
    /// The fitted k is negative or outside [k_min, k_max]: ignored.
    NonPhysical {
        /// The fitted value (N/m).
        k_n_per_m: f64,
    },
    /// Applied with this k.
    Applied {
        /// The fitted stiffness (N/m).
        k_n_per_m: f64,
    },
}

/// Which components of the plate normal the window determines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Observability {
    /// A straight cut: only the rotation about y_c (alpha_e).
    AboutYc,
    /// A non-collinear window (e.g. after a corner): both rotations.
    Full,
}

/// One estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Time of the newest sample (s).
    pub t_s: f64,
    /// alpha_e: the misalignment about y_c (rad), positive when the plate's in-plane direction is
    /// x_c turned by a positive angle about y_c.
    pub alpha_e_rad: f64,
    /// 1-sigma uncertainty of alpha_e from the window's residual spread and size (rad).
    pub alpha_sigma_rad: f64,
    /// The misalignment about x_c (rad) when observable: normal = R_y(alpha) R_x(beta) z_c.
    pub beta_rad: Option<f64>,
    /// 1-sigma uncertainty of beta (rad) when observable.
    pub beta_sigma_rad: Option<f64>,
    /// Which components are known.
    pub observability: Observability,
    /// The plate normal in the newest cutter frame (unit, n . z_c > 0). On a straight cut only
    /// its rotation about y_c is known and it is reported as R_y(alpha_e) z_c (n . y_c = 0).
    pub normal_cutter: [f64; 3],
    /// The same normal in the base frame.
    pub normal_base: [f64; 3],
    /// v_c, the principal (cutting) direction in the newest cutter frame (v_c . x_c >= 0).
    pub cut_direction_cutter: [f64; 3],
    /// The stiffness compensation step.
    pub compensation: Compensation,
    /// Correlation of (dz, df) over the window (physically negative), if defined: Pearson's r for
    /// the paper's fit, the partial correlation given (dx, dy) for the slope-corrected fit.
    pub correlation: Option<f64>,
    /// Correction angular velocity about y_c (deg/s, Algorithm 2; positive reduces alpha_e).
    pub corr_y_deg_s: f64,
    /// Correction angular velocity about x_c (deg/s; positive reduces beta; 0 unless observable).
    pub corr_x_deg_s: f64,
    /// Samples in the window.
    pub window_len: usize,
    /// Eigenvalues of the window's covariance, descending (m^2).
    pub eigenvalues_m2: [f64; 3],
}

impl Estimate {
    /// The applied stiffness (N/m), if compensation was applied.
    pub fn stiffness_n_per_m(&self) -> Option<f64> {
        match self.compensation {
            Compensation::Applied { k_n_per_m } => Some(k_n_per_m),
            _ => None,
        }
    }

    /// alpha_e in degrees.
    pub fn alpha_e_deg(&self) -> f64 {
        self.alpha_e_rad.to_degrees()
    }

    /// The correction angular velocity in the cutter frame (rad/s): (about x_c, about y_c, 0).
    pub fn correction_rad_s(&self) -> [f64; 3] {
        [
            self.corr_x_deg_s.to_radians(),
            self.corr_y_deg_s.to_radians(),
            0.0,
        ]
    }
}

/// The result of pushing one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Update {
    /// The sample was invalid; counted and ignored.
    Rejected(RejectReason),
    /// Valid but within l_min of the last accepted sample (Algorithm 1 returned false).
    NotSampled {
        /// The measured distance (m).
        distance_m: f64,
    },
    /// Accepted into the window, but no estimate.
    NoEstimate(NoEstimateReason),
    /// Accepted and estimated.
    Estimate(Estimate),
}

/// Counts of rejected samples, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectCounts {
    /// NaN or infinite values.
    pub non_finite: u64,
    /// Position or force beyond bounds.
    pub out_of_range: u64,
    /// Quaternion norm off.
    pub bad_quaternion: u64,
    /// Time going backwards.
    pub time_backwards: u64,
}

impl RejectCounts {
    /// All rejected samples.
    pub fn total(&self) -> u64 {
        self.non_finite + self.out_of_range + self.bad_quaternion + self.time_backwards
    }
}

/// Event counters since construction (or the last [`Estimator::reset_counters`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Samples pushed.
    pub pushed: u64,
    /// Rejected samples by reason.
    pub rejected: RejectCounts,
    /// Valid samples not sampled (too close).
    pub not_sampled: u64,
    /// Samples accepted into the window.
    pub sampled: u64,
    /// Estimates produced.
    pub estimates: u64,
    /// Accepted samples with no estimate (including while filling).
    pub no_estimate: u64,
    /// Solver non-convergence (also counted in `no_estimate`).
    pub solver_failures: u64,
    /// Stiffness fits ignored as non-physical.
    pub nonphysical_k: u64,
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    p: V3,
    z: V3,
    f: f64,
    /// [dx, dy, df, dz] with the previous sample in the window: dx, dy, dz = (p - p_prev) along
    /// this sample's x_c, y_c, z_c; df = f - f_prev.
    w: Pair,
}

const EMPTY: Entry = Entry {
    p: [0.0; 3],
    z: [0.0; 3],
    f: 0.0,
    w: [0.0; 4],
};

/// Algorithm 2: the correction velocity (deg/s) for a misalignment (deg), exactly as printed in
/// the paper (note that just below alpha_upper it gives vel_max * upper / (upper - lower), more
/// than vel_max).
pub fn correction_velocity(alpha_deg: f64, p: &Params) -> f64 {
    let a = alpha_deg.abs();
    if a > p.alpha_upper_deg {
        alpha_deg.signum() * p.vel_max_deg_s
    } else if a < p.alpha_lower_deg {
        0.0
    } else {
        p.vel_max_deg_s * alpha_deg / (p.alpha_upper_deg - p.alpha_lower_deg)
    }
}

/// The estimator. Fixed-capacity storage ([`MAX_WINDOW`] samples); [`Estimator::push`] does not
/// allocate and every solver in it has a bounded iteration count. It is about 100 KB: box it
/// once at start-up if it should not live on a stack.
pub struct Estimator {
    params: Params,
    buf: [Entry; MAX_WINDOW],
    head: usize,
    len: usize,
    last_t: Option<f64>,
    active: Sums,
    shadow: Sums,
    shadow_on: bool,
    /// The incremental method's last eigenvectors (base frame), a warm start for the next
    /// solve: the window changes by one sample, so the rotated covariance is nearly diagonal.
    warm: Option<[V3; 3]>,
    work: [V3; MAX_WINDOW],
    counters: Counters,
}

impl core::fmt::Debug for Estimator {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Estimator")
            .field("params", &self.params)
            .field("len", &self.len)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

struct Decision {
    compensation: Compensation,
    correlation: Option<f64>,
    c: f64,
}

impl Estimator {
    /// A new estimator with validated parameters.
    pub fn new(params: Params) -> Result<Self, ParamError> {
        params.validate()?;
        Ok(Self {
            params,
            buf: [EMPTY; MAX_WINDOW],
            head: 0,
            len: 0,
            last_t: None,
            active: Sums::new([0.0; 3]),
            shadow: Sums::new([0.0; 3]),
            shadow_on: false,
            warm: None,
            work: [[0.0; 3]; MAX_WINDOW],
            counters: Counters::default(),
        })
    }

    /// The current parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Replaces the parameters after validating them (on error nothing changes). The window is
    /// kept (its oldest samples dropped if N_min shrinks) and the running sums are rebuilt
    /// exactly, an O(N) step off the per-sample path.
    pub fn set_params(&mut self, params: Params) -> Result<(), ParamError> {
        params.validate()?;
        self.params = params;
        while self.len > self.params.n_min {
            self.head = (self.head + 1) % MAX_WINDOW;
            self.len -= 1;
        }
        self.rebuild();
        Ok(())
    }

    /// Empties the window (the counters are kept).
    pub fn reset(&mut self) {
        self.warm = None;
        self.head = 0;
        self.len = 0;
        self.last_t = None;
        self.shadow_on = false;
        self.active = Sums::new([0.0; 3]);
    }

    /// The counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Zeroes the counters.
    pub fn reset_counters(&mut self) {
        self.counters = Counters::default();
    }

    /// Samples in the window.
    pub fn window_len(&self) -> usize {
        self.len
    }

    /// Window fill in [0, 1] (samples / N_min).
    pub fn window_fill(&self) -> f64 {
        self.len as f64 / self.params.n_min as f64
    }

    fn get(&self, i: usize) -> &Entry {
        ring(&self.buf, self.head, i)
    }

    fn g_of(&self, e: &Entry) -> f64 {
        e.f - self.params.f_nom_n
    }

    fn rebuild(&mut self) {
        self.warm = None;
        self.shadow_on = false;
        if self.len == 0 {
            self.active = Sums::new([0.0; 3]);
            return;
        }
        let mut s = Sums::new(self.get(0).p);
        for i in 0..self.len {
            let e = *self.get(i);
            s.point(e.p, self.g_of(&e), e.z, 1.0);
            if i > 0 {
                s.pair(e.w, 1.0);
            }
        }
        self.active = s;
    }

    fn validate(&self, s: &Sample) -> Result<[V3; 3], RejectReason> {
        use SampleField::*;
        if !s.t_s.is_finite() {
            return Err(RejectReason::NonFinite(Time));
        }
        if s.p_base.iter().any(|x| !x.is_finite()) {
            return Err(RejectReason::NonFinite(Position));
        }
        if !s.fz_n.is_finite() {
            return Err(RejectReason::NonFinite(Force));
        }
        if s.q_cutter_to_base.iter().any(|x| !x.is_finite()) {
            return Err(RejectReason::NonFinite(Quaternion));
        }
        if s.p_base
            .iter()
            .any(|x| x.abs() > self.params.max_abs_position_m)
        {
            return Err(RejectReason::OutOfRange(Position));
        }
        if s.fz_n.abs() > self.params.max_abs_force_n {
            return Err(RejectReason::OutOfRange(Force));
        }
        let q = s.q_cutter_to_base;
        let qn = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
        if (qn - 1.0).abs() > self.params.quat_norm_tol {
            return Err(RejectReason::BadQuaternion { norm: qn });
        }
        if let Some(lt) = self.last_t
            && s.t_s < lt
        {
            return Err(RejectReason::TimeBackwards { last_t_s: lt });
        }
        Ok(quat_axes([q[0] / qn, q[1] / qn, q[2] / qn, q[3] / qn]))
    }

    fn count_reject(&mut self, r: &RejectReason) {
        let c = &mut self.counters.rejected;
        match r {
            RejectReason::NonFinite(_) => c.non_finite += 1,
            RejectReason::OutOfRange(_) => c.out_of_range += 1,
            RejectReason::BadQuaternion { .. } => c.bad_quaternion += 1,
            RejectReason::TimeBackwards { .. } => c.time_backwards += 1,
        }
    }

    /// Pushes one sample: validation, Algorithm 1, and (once the window is full) an estimate.
    /// No allocation; bounded work (O(1) incremental, O(N_min) SVD).
    pub fn push(&mut self, s: Sample) -> Update {
        self.counters.pushed += 1;
        let axes = match self.validate(&s) {
            Ok(a) => a,
            Err(r) => {
                self.count_reject(&r);
                return Update::Rejected(r);
            }
        };
        self.last_t = Some(s.t_s);
        let z = axes[2];
        let mut entry = Entry {
            p: s.p_base,
            z,
            f: s.fz_n,
            w: [0.0; 4],
        };
        let has_prev = self.len > 0;
        if has_prev {
            let last = *self.get(self.len - 1);
            let d = sub(s.p_base, last.p);
            let dist = match self.params.distance_mode {
                DistanceMode::Euclidean => sqrt(dot(d, d)),
                DistanceMode::Tangential => {
                    let (a, b) = (dot(d, axes[0]), dot(d, axes[1]));
                    sqrt(a * a + b * b)
                }
                DistanceMode::AlongXc => dot(d, axes[0]).abs(),
            };
            // Written so that a NaN distance (impossible after validation) is not sampled.
            if dist.is_nan() || dist <= self.params.l_min_m {
                self.counters.not_sampled += 1;
                return Update::NotSampled { distance_m: dist };
            }
            entry.w = [dot(d, axes[0]), dot(d, axes[1]), s.fz_n - last.f, dot(d, z)];
        }
        self.enqueue(entry, has_prev);
        self.counters.sampled += 1;
        if self.len < self.params.n_min {
            self.counters.no_estimate += 1;
            return Update::NoEstimate(NoEstimateReason::FillingWindow {
                have: self.len,
                need: self.params.n_min,
            });
        }
        let r = self.estimate(s.t_s, &axes);
        match &r {
            Update::Estimate(e) => {
                self.counters.estimates += 1;
                if let Compensation::NonPhysical { .. } = e.compensation {
                    self.counters.nonphysical_k += 1;
                }
            }
            Update::NoEstimate(reason) => {
                self.counters.no_estimate += 1;
                if *reason == NoEstimateReason::SolverDidNotConverge {
                    self.counters.solver_failures += 1;
                }
            }
            _ => {}
        }
        r
    }

    fn enqueue(&mut self, e: Entry, has_pair: bool) {
        let incremental = self.params.method == Method::Incremental;
        if self.len >= self.params.n_min {
            let old = *self.get(0);
            self.head = (self.head + 1) % MAX_WINDOW;
            self.len -= 1;
            if incremental {
                let g = self.g_of(&old);
                self.active.point(old.p, g, old.z, -1.0);
                if self.len > 0 {
                    let first = *self.get(0);
                    self.active.pair(first.w, -1.0);
                }
            }
        }
        if self.len == 0 {
            self.active = Sums::new(e.p);
            self.shadow_on = false;
        }
        // Reduced modulo MAX_WINDOW, the length of `buf`: always in bounds.
        #[allow(clippy::indexing_slicing)]
        {
            self.buf[(self.head + self.len) % MAX_WINDOW] = e;
        }
        self.len += 1;
        if !incremental {
            return;
        }
        let g = self.g_of(&e);
        self.active.point(e.p, g, e.z, 1.0);
        // The pair of the oldest sample is never in the sums.
        if has_pair && self.len > 1 {
            self.active.pair(e.w, 1.0);
        }
        if self.len == self.params.n_min {
            if self.shadow_on {
                self.shadow.point(e.p, g, e.z, 1.0);
                self.shadow.pair(e.w, 1.0);
            } else {
                self.shadow = Sums::new(e.p);
                self.shadow.point(e.p, g, e.z, 1.0);
                self.shadow_on = true;
            }
            if self.shadow.n == self.len {
                self.active = self.shadow;
                self.shadow_on = false;
            }
        }
    }

    /// The compensation decision from the fit's statistics: the 4x4 covariance of
    /// [x, y, f, z] (adjacent differences for the paper's and the slope-corrected fit, window
    /// positions for the best), the first two partialled out when `partial`.
    fn decide(&self, ps: Option<PairStats>, partial: bool) -> Decision {
        let p = &self.params;
        let mut d = Decision {
            compensation: Compensation::NoForceVariation,
            correlation: None,
            c: 0.0,
        };
        let Some(ps) = ps else {
            if !p.compensation {
                d.compensation = Compensation::Disabled;
            }
            return d;
        };
        let mut c = ps.cov;
        if partial {
            // Frisch-Waugh: partial the tangential steps dx, dy out of df and dz, so that the
            // plate's slope times an uneven step length is not mistaken for compliance. A
            // regressor with (almost) no own variation left is skipped.
            // Constant bounds: j < 2 and a, b < 4 index the 4x4 covariance.
            #[allow(clippy::indexing_slicing)]
            for j in 0..2 {
                let piv = c[j][j];
                if !(piv > 1e-12 * ps.cov[j][j] && piv > 1e-30) {
                    continue;
                }
                for a in j + 1..4 {
                    for b in j + 1..4 {
                        c[a][b] -= c[a][j] * c[j][b] / piv;
                    }
                }
            }
        }
        let (var_f, var_z, cov_zf) = (c[2][2], c[3][3], c[3][2]);
        // Variances at the rounding floor count as no variation.
        let varies = var_f > 1e-18 && var_z > 1e-30 && ps.m >= 2;
        if varies {
            let r = cov_zf / sqrt(var_z * var_f);
            if r.is_finite() {
                d.correlation = Some(r.clamp(-1.0, 1.0));
            }
        }
        if !p.compensation || p.estimation == EstimationMethod::None {
            d.compensation = Compensation::Disabled;
            return d;
        }
        let Some(r) = d.correlation else {
            return d;
        };
        if r.abs() < p.corr_threshold {
            d.compensation = Compensation::LowCorrelation;
            return d;
        }
        // dz = s df + b; physically s = -1/k.
        let slope = cov_zf / var_f;
        let k = -1.0 / slope;
        if !(k.is_finite() && k >= p.k_min_n_per_m && k <= p.k_max_n_per_m) {
            d.compensation = Compensation::NonPhysical { k_n_per_m: k };
            return d;
        }
        d.compensation = Compensation::Applied { k_n_per_m: k };
        d.c = 1.0 / k;
        d
    }

    fn estimate(&mut self, t_s: f64, axes: &[V3; 3]) -> Update {
        let n = self.len;
        let method = self.params.estimation;
        let by_points = method == EstimationMethod::Best;
        let partial = matches!(
            method,
            EstimationMethod::SlopeCorrected | EstimationMethod::Best
        );
        let (decision, eig) = match self.params.method {
            Method::Incremental => {
                let stats = if by_points {
                    self.active.point_stats(axes)
                } else {
                    self.active.pair_stats()
                };
                let dec = self.decide(stats, partial);
                let cov = self.active.covariance(dec.c);
                let eig = eigen_warm(&cov, self.warm);
                self.warm = eig.map(|(_, v)| v);
                (dec, eig)
            }
            Method::Svd => {
                let stats = if by_points {
                    let f_nom = self.params.f_nom_n;
                    let points = (0..n).map(|i| {
                        let e = self.get(i);
                        (e.p, e.f - f_nom)
                    });
                    point_stats_exact(points, axes)
                } else {
                    pair_stats_exact((1..n).map(|i| self.get(i).w))
                };
                let dec = self.decide(stats, partial);
                let p0 = self.get(0).p;
                let mut mean = [0.0; 3];
                // The window (n <= N_min <= MAX_WINDOW entries) into `work` (MAX_WINDOW rows).
                let f_nom = self.params.f_nom_n;
                let window = (0..n).map(|i| *ring(&self.buf, self.head, i));
                for (w, e) in self.work.iter_mut().zip(window) {
                    let q = axpy(sub(e.p, p0), dec.c, scale(e.f - f_nom, e.z));
                    *w = q;
                    mean = axpy(mean, 1.0, q);
                }
                let mean = scale(1.0 / n as f64, mean);
                for w in self.work.iter_mut().take(n) {
                    *w = sub(*w, mean);
                }
                // `get_mut` is always `Some` (n <= MAX_WINDOW); `None` would be no estimate.
                let svd = self.work.get_mut(..n).and_then(svd_n3).map(|(s, v)| {
                    let nf = n as f64;
                    ([s[0] * s[0] / nf, s[1] * s[1] / nf, s[2] * s[2] / nf], v)
                });
                (dec, svd)
            }
        };
        let Some((lam, vecs)) = eig else {
            return Update::NoEstimate(NoEstimateReason::SolverDidNotConverge);
        };
        self.finish(t_s, axes, n, decision, lam, vecs)
    }

    fn finish(
        &self,
        t_s: f64,
        axes: &[V3; 3],
        n: usize,
        dec: Decision,
        lam: [f64; 3],
        vecs: [V3; 3],
    ) -> Update {
        let p = &self.params;
        let lam = [lam[0].max(0.0), lam[1].max(0.0), lam[2].max(0.0)];
        // f64::max maps NaN to 0, so lam has no NaN here.
        if lam[0] <= p.min_spread_m * p.min_spread_m {
            return Update::NoEstimate(NoEstimateReason::TooLittleSpread {
                rms_m: sqrt(lam[0]),
            });
        }
        let e = [
            to_frame(axes, vecs[0]),
            to_frame(axes, vecs[1]),
            to_frame(axes, vecs[2]),
        ];
        // Variance of the window along a cutter-frame unit direction w.
        let var_along = |w: V3| -> f64 {
            let (a, b, c) = (dot(w, e[0]), dot(w, e[1]), dot(w, e[2]));
            lam[0] * a * a + lam[1] * b * b + lam[2] * c * c
        };
        // An angle's 1-sigma from the residual variance per degree of freedom and the variance
        // along the direction: white noise, plus the model error in quadrature.
        let model = p.model_error_m;
        let sigma = |resid_per_dof: f64, var_dir: f64| -> f64 {
            sqrt(resid_per_dof / var_dir + model * model / (4.0 * var_dir))
        };
        let nf = n as f64;
        let mut v = e[0];
        if v[0] < 0.0 {
            v = scale(-1.0, v);
        }

        // The full normal, if the window determines it.
        let mut normal = e[2];
        if normal[2] < 0.0 {
            normal = scale(-1.0, normal);
        }
        // The plane fit, if the window is not collinear: the sigmas of both angles.
        let plane = if p.estimation.plane_branch()
            && lam[1] >= p.observe_spread_m * p.observe_spread_m
            && normal[2] > 0.5
        {
            let wx = normalize(axpy([1.0, 0.0, 0.0], -normal[0], normal));
            let wy = normalize(axpy([0.0, 1.0, 0.0], -normal[1], normal));
            match (wx, wy) {
                (Some(wx), Some(wy)) => {
                    let dof = (nf - 3.0).max(1.0);
                    let sa = sigma(lam[2] / dof, var_along(wx));
                    let sb = sigma(lam[2] / dof, var_along(wy));
                    (sa.is_finite() && sb.is_finite()).then_some((sa, sb))
                }
                _ => None,
            }
        } else {
            None
        };
        let gate = p.observe_max_sigma_deg.to_radians();
        let plane_alpha = atan2(normal[0], normal[2]);

        // Full when both angles are determined (right after a corner the new side is still
        // short and one of them rests on a few millimetres); alpha alone from the plane fit when
        // only it is (a window with some lateral spread, where the paper's alpha of a turned
        // principal direction would mix in beta); otherwise the paper's straight cut.
        let (alpha, sigma_a, beta, sigma_b, obs) = match plane {
            Some((sa, sb)) if sa <= gate && sb <= gate => {
                let beta = atan2(
                    -normal[1],
                    sqrt(normal[0] * normal[0] + normal[2] * normal[2]),
                );
                (plane_alpha, sa, Some(beta), Some(sb), Observability::Full)
            }
            Some((sa, _)) if sa <= gate => {
                normal = [libm::sin(plane_alpha), 0.0, libm::cos(plane_alpha)];
                (plane_alpha, sa, None, None, Observability::AboutYc)
            }
            _ => {
                let ratio = lam[1] / lam[0];
                if ratio > p.max_lateral_ratio {
                    return Update::NoEstimate(NoEstimateReason::AmbiguousDirection {
                        lateral_ratio: ratio,
                    });
                }
                let yaw_deg = atan2(v[1].abs(), v[0]).to_degrees();
                if yaw_deg.is_nan() || yaw_deg > p.max_cut_yaw_deg {
                    return Update::NoEstimate(NoEstimateReason::CutNotAlongXc { yaw_deg });
                }
                // The paper's alpha_e from v_c, and the normal closest to z_c orthogonal to v_c.
                let alpha = atan2(-v[2], v[0]);
                let Some(nrm) = normalize(axpy([0.0, 0.0, 1.0], -v[2], v)) else {
                    return Update::NoEstimate(NoEstimateReason::CutNotAlongXc { yaw_deg });
                };
                // Only the rotation about y_c is known: report the normal R_y(alpha) z_c.
                normal = [libm::sin(alpha), 0.0, libm::cos(alpha)];
                let dof = (nf - 2.0).max(1.0);
                let sa = sigma(var_along(nrm) / dof, lam[0]);
                (alpha, sa, None, None, Observability::AboutYc)
            }
        };

        let corr_y = correction_velocity(alpha.to_degrees(), p);
        let corr_x = beta.map_or(0.0, |b| correction_velocity(b.to_degrees(), p));
        let normal_base = axpy(
            axpy(scale(normal[0], axes[0]), normal[1], axes[1]),
            normal[2],
            axes[2],
        );
        Update::Estimate(Estimate {
            t_s,
            alpha_e_rad: alpha,
            alpha_sigma_rad: sigma_a,
            beta_rad: beta,
            beta_sigma_rad: sigma_b,
            observability: obs,
            normal_cutter: normal,
            normal_base,
            cut_direction_cutter: v,
            compensation: dec.compensation,
            correlation: dec.correlation,
            corr_y_deg_s: corr_y,
            corr_x_deg_s: corr_x,
            window_len: n,
            eigenvalues_m2: lam,
        })
    }
}

/// Entry `i` of the ring buffer `buf` whose oldest entry is at `head`.
#[inline]
fn ring(buf: &[Entry; MAX_WINDOW], head: usize, i: usize) -> &Entry {
    // Reduced modulo MAX_WINDOW, the length of `buf`: always in bounds.
    #[allow(clippy::indexing_slicing)]
    &buf[(head + i) % MAX_WINDOW]
}

/// Eigen decomposition of the symmetric `c`, warm-started from the orthonormal basis `warm` if
/// given: Jacobi runs on `W^T c W` (nearly diagonal when `c` changed little), the result is
/// mapped back and re-orthonormalised (Gram-Schmidt) so rounding cannot accumulate.
fn eigen_warm(c: &[[f64; 3]; 3], warm: Option<[V3; 3]>) -> Option<([f64; 3], [V3; 3])> {
    let Some(w) = warm else {
        return sym_eigen3(c);
    };
    let cw = |v: V3| -> V3 { [dot(c[0], v), dot(c[1], v), dot(c[2], v)] };
    let cwv = [cw(w[0]), cw(w[1]), cw(w[2])];
    let mut b = [[0.0; 3]; 3];
    for (row, wi) in b.iter_mut().zip(&w) {
        for (x, cv) in row.iter_mut().zip(&cwv) {
            *x = dot(*wi, *cv);
        }
    }
    let (vals, y) = sym_eigen3(&b)?;
    let map = |yk: V3| -> V3 { axpy(axpy(scale(yk[0], w[0]), yk[1], w[1]), yk[2], w[2]) };
    let e0 = normalize(map(y[0]))?;
    let e1 = normalize(axpy(map(y[1]), -dot(map(y[1]), e0), e0))?;
    let e2 = crate::math::cross(e0, e1);
    Some((vals, [e0, e1, e2]))
}

/// The largest number of sweeps any solver in [`Estimator::push`] runs.
pub const SOLVER_MAX_SWEEPS: usize = MAX_SWEEPS;
