//! Estimator parameters (Table I of the paper plus the extensions), their defaults and their
//! validation. Every parameter has a documented allowed range; [`Params::validate`] names the
//! first one that is out of range.

use core::fmt;

/// The largest window the estimator can hold (fixed-capacity storage, no allocation).
pub const MAX_WINDOW: usize = 1024;

/// The smallest window that still defines a plane and at least two force/position differences.
pub const MIN_WINDOW: usize = 8;

/// Which implementation computes the principal directions of the window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The paper exactly: stiffness fit over the window's adjacent differences and a one-sided
    /// Jacobi SVD of the centred `N x 3` window at every accepted sample (O(N) per sample).
    Svd,
    /// Running sums over the window and the eigenvectors of the 3x3 covariance (O(1) per sample).
    Incremental,
}

/// Which estimation method runs: how (and whether) the stiffness is compensated and whether
/// the plane branch (the full normal from a non-collinear window) is used. See the crate's
/// README for the equations of each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimationMethod {
    /// No compensation: the PCA of the raw window, straight-cut alpha_e only (the paper's
    /// "without compensation").
    None,
    /// The paper as printed: Algorithm 1, the plain least-squares fit of the adjacent
    /// differences dz on df (Pearson correlation test), eq. 1, the PCA; straight-cut alpha_e
    /// only (no plane branch, no slope correction).
    Paper,
    /// The project's former default: the difference fit with the tangential steps (dx, dy)
    /// partialled out (slope-corrected), eq. 1, the PCA, and the plane branch.
    SlopeCorrected,
    /// The project's best (default): the joint least-squares fit of tilt and compliance on the
    /// window's positions, `z = a + b x + d y + c (f - f_mean)` in the newest cutter frame
    /// (k = -1/c, partial correlation test), eq. 1 with that k, the PCA, and the plane branch.
    /// O(1) per sample from running sums with the incremental solver.
    Best,
}

impl EstimationMethod {
    /// All methods, in the order of their parameter codes (0, 1, 2, 3).
    pub const ALL: [EstimationMethod; 4] = [
        EstimationMethod::None,
        EstimationMethod::Paper,
        EstimationMethod::Best,
        EstimationMethod::SlopeCorrected,
    ];

    /// The method's name as the replay CLI spells it.
    pub fn name(self) -> &'static str {
        match self {
            EstimationMethod::None => "none",
            EstimationMethod::Paper => "paper",
            EstimationMethod::SlopeCorrected => "slope-corrected",
            EstimationMethod::Best => "best",
        }
    }

    /// The component parameter's code: 0 none, 1 paper, 2 best, 3 slope-corrected.
    pub fn code(self) -> u32 {
        match self {
            EstimationMethod::None => 0,
            EstimationMethod::Paper => 1,
            EstimationMethod::Best => 2,
            EstimationMethod::SlopeCorrected => 3,
        }
    }

    /// The method of a parameter code, `None` for an unknown code.
    pub fn from_code(c: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.code() == c)
    }

    /// Whether the method may use the plane branch (the full normal of a non-collinear window).
    pub fn plane_branch(self) -> bool {
        matches!(
            self,
            EstimationMethod::SlopeCorrected | EstimationMethod::Best
        )
    }
}

/// How Algorithm 1 measures the distance between a sample and the last accepted one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DistanceMode {
    /// The plain 3-D Euclidean distance.
    Euclidean,
    /// The distance projected onto the cutter's tangent plane (x_c, y_c) of the new sample:
    /// motion along the force-controlled axis z_c does not count. The default ("directional").
    Tangential,
    /// Only the progress along x_c of the new sample counts (|dp . x_c|).
    AlongXc,
}

/// The estimator's parameters. [`Params::default`] gives the paper's Table I values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// l_min: minimum distance between two consecutive accepted samples (m). Range (0, 1].
    pub l_min_m: f64,
    /// How l_min is measured.
    pub distance_mode: DistanceMode,
    /// N_min: the window length (samples). Range [`MIN_WINDOW`]..=[`MAX_WINDOW`].
    pub n_min: usize,
    /// f_nom: nominal normal force the samples are shifted to (N). Range [-1000, 1000].
    pub f_nom_n: f64,
    /// alpha_upper: above it the correction runs at vel_max (deg). Range (alpha_lower, 90].
    pub alpha_upper_deg: f64,
    /// alpha_lower: below it there is no correction (deg). Range [0, alpha_upper).
    pub alpha_lower_deg: f64,
    /// vel_max: the largest correction angular velocity (deg/s). Range [0, 10].
    pub vel_max_deg_s: f64,
    /// Whether stiffness compensation may be applied (it still needs the correlation test).
    pub compensation: bool,
    /// The estimation method (compensation fit and plane branch).
    pub estimation: EstimationMethod,
    /// Threshold on |r|, the correlation of (dz, df) over the window. Range [0, 1].
    pub corr_threshold: f64,
    /// Smallest plausible stiffness (N/m); a fitted k below it is ignored. Range (0, k_max).
    pub k_min_n_per_m: f64,
    /// Largest plausible stiffness (N/m); a fitted k above it is ignored. Range (k_min, 1e9].
    pub k_max_n_per_m: f64,
    /// Smallest RMS spread of the window along its principal direction for any estimate (m).
    /// Range (0, 1].
    pub min_spread_m: f64,
    /// Largest ratio lambda_2 / lambda_1 for which a not fully observable window still defines a
    /// cutting direction. Range (0, 1].
    pub max_lateral_ratio: f64,
    /// Smallest RMS spread along the second principal direction for the full normal to be
    /// declared observable (m). Range (0, 1].
    pub observe_spread_m: f64,
    /// Largest 1-sigma uncertainty of either rotation (about y_c and about x_c) for the full
    /// normal to be declared observable (deg). Range (0, 90].
    pub observe_max_sigma_deg: f64,
    /// Largest yaw of a straight cut's direction from x_c, atan2(|v_c . y_c|, v_c . x_c), for
    /// the paper's alpha_e (deg). A cut turned by psi mixes the rotation about x_c into alpha_e by
    /// about beta tan(psi), so off-axis windows (e.g. across a corner) give no estimate.
    /// Range (0, 90].
    pub max_cut_yaw_deg: f64,
    /// Unmodelled surface offset (m): blanket thickness and stiffness varying along the path
    /// shift parts of the window by about this much. Adds model_error / (2 x RMS spread along the
    /// direction) in quadrature to every angle's white-noise sigma (so also to the observability
    /// test). Range [0, 0.01].
    pub model_error_m: f64,
    /// Samples with any |position coordinate| above this are rejected (m). Range (0, 1e9].
    pub max_abs_position_m: f64,
    /// Samples with |f_z| above this are rejected (N). Range (0, 1e9].
    pub max_abs_force_n: f64,
    /// Samples whose quaternion norm differs from 1 by more than this are rejected.
    /// Range (0, 0.5].
    pub quat_norm_tol: f64,
    /// Which implementation to run.
    pub method: Method,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            l_min_m: 4.2e-4,
            distance_mode: DistanceMode::Tangential,
            n_min: 300,
            f_nom_n: 0.0,
            alpha_upper_deg: 3.0,
            alpha_lower_deg: 0.5,
            vel_max_deg_s: 0.05,
            compensation: true,
            estimation: EstimationMethod::Best,
            corr_threshold: 0.5,
            k_min_n_per_m: 500.0,
            k_max_n_per_m: 1.0e6,
            min_spread_m: 2.0e-3,
            max_lateral_ratio: 0.25,
            observe_spread_m: 3.0e-3,
            observe_max_sigma_deg: 0.25,
            max_cut_yaw_deg: 5.0,
            model_error_m: 1.0e-4,
            max_abs_position_m: 1.0e5,
            max_abs_force_n: 1.0e4,
            quat_norm_tol: 1.0e-3,
            method: Method::Svd,
        }
    }
}

/// A parameter outside its allowed range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamError {
    /// The parameter's field name.
    pub param: &'static str,
    /// The rejected value (as f64; integers are converted).
    pub value: f64,
    /// The allowed range, human readable.
    pub allowed: &'static str,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "parameter {} = {} is out of range (allowed: {})",
            self.param, self.value, self.allowed
        )
    }
}

impl core::error::Error for ParamError {}

fn check(
    ok: bool,
    param: &'static str,
    value: f64,
    allowed: &'static str,
) -> Result<(), ParamError> {
    // NaN fails every comparison, so `ok` is false for it.
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ParamError {
            param,
            value,
            allowed,
        })
    }
}

impl Params {
    /// Checks every parameter against its range; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ParamError> {
        let p = self;
        check(
            p.l_min_m > 0.0 && p.l_min_m <= 1.0,
            "l_min_m",
            p.l_min_m,
            "(0, 1] m",
        )?;
        check(
            (MIN_WINDOW..=MAX_WINDOW).contains(&p.n_min),
            "n_min",
            p.n_min as f64,
            "8..=1024 samples",
        )?;
        check(
            p.f_nom_n.abs() <= 1000.0,
            "f_nom_n",
            p.f_nom_n,
            "[-1000, 1000] N",
        )?;
        check(
            p.alpha_lower_deg >= 0.0 && p.alpha_lower_deg < 90.0,
            "alpha_lower_deg",
            p.alpha_lower_deg,
            "[0, 90) deg and below alpha_upper_deg",
        )?;
        check(
            p.alpha_upper_deg > p.alpha_lower_deg && p.alpha_upper_deg <= 90.0,
            "alpha_upper_deg",
            p.alpha_upper_deg,
            "(alpha_lower_deg, 90] deg",
        )?;
        check(
            (0.0..=10.0).contains(&p.vel_max_deg_s),
            "vel_max_deg_s",
            p.vel_max_deg_s,
            "[0, 10] deg/s",
        )?;
        check(
            (0.0..=1.0).contains(&p.corr_threshold),
            "corr_threshold",
            p.corr_threshold,
            "[0, 1]",
        )?;
        check(
            p.k_min_n_per_m > 0.0 && p.k_min_n_per_m < p.k_max_n_per_m,
            "k_min_n_per_m",
            p.k_min_n_per_m,
            "(0, k_max_n_per_m) N/m",
        )?;
        check(
            p.k_max_n_per_m <= 1.0e9,
            "k_max_n_per_m",
            p.k_max_n_per_m,
            "(k_min_n_per_m, 1e9] N/m",
        )?;
        check(
            p.min_spread_m > 0.0 && p.min_spread_m <= 1.0,
            "min_spread_m",
            p.min_spread_m,
            "(0, 1] m",
        )?;
        check(
            p.max_lateral_ratio > 0.0 && p.max_lateral_ratio <= 1.0,
            "max_lateral_ratio",
            p.max_lateral_ratio,
            "(0, 1]",
        )?;
        check(
            p.observe_spread_m > 0.0 && p.observe_spread_m <= 1.0,
            "observe_spread_m",
            p.observe_spread_m,
            "(0, 1] m",
        )?;
        check(
            p.observe_max_sigma_deg > 0.0 && p.observe_max_sigma_deg <= 90.0,
            "observe_max_sigma_deg",
            p.observe_max_sigma_deg,
            "(0, 90] deg",
        )?;
        check(
            p.max_cut_yaw_deg > 0.0 && p.max_cut_yaw_deg <= 90.0,
            "max_cut_yaw_deg",
            p.max_cut_yaw_deg,
            "(0, 90] deg",
        )?;
        check(
            (0.0..=0.01).contains(&p.model_error_m),
            "model_error_m",
            p.model_error_m,
            "[0, 0.01] m",
        )?;
        check(
            p.max_abs_position_m > 0.0 && p.max_abs_position_m <= 1.0e9,
            "max_abs_position_m",
            p.max_abs_position_m,
            "(0, 1e9] m",
        )?;
        check(
            p.max_abs_force_n > 0.0 && p.max_abs_force_n <= 1.0e9,
            "max_abs_force_n",
            p.max_abs_force_n,
            "(0, 1e9] N",
        )?;
        check(
            p.quat_norm_tol > 0.0 && p.quat_norm_tol <= 0.5,
            "quat_norm_tol",
            p.quat_norm_tol,
            "(0, 0.5]",
        )?;
        Ok(())
    }
}

#[cfg(test)]
// Tests may index and cast freely: a panic there is a failed test.
#[allow(clippy::indexing_slicing, clippy::cast_possible_truncation)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table_one_and_valid() {
        let p = Params::default();
        assert_eq!(p.l_min_m, 4.2e-4);
        assert_eq!(p.n_min, 300);
        assert_eq!(p.f_nom_n, 0.0);
        assert_eq!(p.alpha_upper_deg, 3.0);
        assert_eq!(p.alpha_lower_deg, 0.5);
        assert_eq!(p.vel_max_deg_s, 0.05);
        assert_eq!(p.validate(), Ok(()));
    }

    #[test]
    fn errors_name_the_parameter() {
        let mut p = Params {
            n_min: 2000,
            ..Params::default()
        };
        assert_eq!(p.validate().unwrap_err().param, "n_min");
        p.n_min = 300;
        p.l_min_m = f64::NAN;
        assert_eq!(p.validate().unwrap_err().param, "l_min_m");
        p.l_min_m = 1e-3;
        p.alpha_upper_deg = 0.2;
        let e = p.validate().unwrap_err();
        assert_eq!(e.param, "alpha_upper_deg");
        assert!(e.to_string().contains("alpha_upper_deg"));
        p.alpha_upper_deg = 3.0;
        p.k_min_n_per_m = 2e6;
        assert_eq!(p.validate().unwrap_err().param, "k_min_n_per_m");
        p.k_min_n_per_m = 500.0;
        p.corr_threshold = 1.5;
        assert_eq!(p.validate().unwrap_err().param, "corr_threshold");
        p.corr_threshold = 0.5;
        p.vel_max_deg_s = f64::INFINITY;
        assert_eq!(p.validate().unwrap_err().param, "vel_max_deg_s");
    }
}
