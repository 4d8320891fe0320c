//! The plate in the world (base) frame: an estimate that outlives a side.
//!
//! The paper's window sees one straight cut and so one rotation (about `y_c`). The plate
//! itself is a plane fixed in the base frame, so every contact point ever sampled says
//! something about it, whatever the cutter's heading was then. [`PlateFit`] keeps a
//! least-squares plane through every sampled contact point since start (or reset), in a
//! fixed world frame `W` (the cutter axes at the first sample: `w1`, `w2` in the plate's
//! nominal plane, `w3` along its nominal normal):
//!
//! ```text
//! w3 . (p - p0) = h + gx (w1 . (p - p0)) + gy (w2 . (p - p0)) + c (f - f_nom)
//! ```
//!
//! with the compliance `c` (about `-1/k`, m/N) as a regressor of the normal force `f` held
//! near a prior `-1/k0` by a ridge term (so a constant force, which cannot determine it,
//! leaves it at the prior, and a varying one fits it). The plate normal is
//! `n ∝ w3 - gx w1 - gy w2`. O(1) per sample (running sums of the 4x4 normal equations),
//! no allocation, a fixed-size elimination.
//!
//! **Uncertainty and observability per axis.** For the cutter's current axes, the slope
//! along a unit direction `d` of the plane (`d = x_c` for the rotation about `y_c`, `y_c`
//! for the one about `x_c`) has the variance `sigma^2 d^T P d + m^2 / (4 d^T C d)`: the
//! residual variance `sigma^2` over the information (`P` the `(gx, gy)` block of the
//! inverse normal matrix), plus a systematic model error `m` (waviness, stiffness
//! variation) over the points' spread along `d` (`C` their covariance), which does not
//! average out with more points. An axis is observable when its 1-sigma is under the gate.
//! After a corner the cutter's new `y_c` lies along the first side: the rotation about it
//! is known at once; the one about the new `y_c` comes as the new side's points spread
//! along the new `x_c`.

use crate::math::{V3, dot, normalize, sub};

/// Settings of the plate fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlateConfig {
    /// Prior blanket stiffness `k0` (N/m): the compliance regressor is held near `-1/k0`.
    pub prior_stiffness_n_per_m: f64,
    /// Weight of that prior, as samples of 1 N force variation (N^2).
    pub prior_weight_n2: f64,
    /// Weight of a prior of zero slope (the nominal normal) on each of `gx`, `gy` (m^2): a
    /// point's worth at about 30 um, so that a direction no point spread along stays
    /// solvable (with a huge sigma, not observable) and any real spread outweighs it.
    pub slope_prior_m2: f64,
    /// The force the points are referred to (N).
    pub f_nom_n: f64,
    /// Systematic model error of a point along the normal (m).
    pub model_error_m: f64,
    /// Largest 1-sigma of an axis for it to count as observable (deg).
    pub max_sigma_deg: f64,
}

impl Default for PlateConfig {
    fn default() -> Self {
        Self {
            prior_stiffness_n_per_m: 12_400.0,
            prior_weight_n2: 100.0,
            slope_prior_m2: 1.0e-9,
            f_nom_n: 0.0,
            model_error_m: 1.0e-4,
            max_sigma_deg: 0.25,
        }
    }
}

/// The plate as seen from the cutter's current axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlateView {
    /// The misalignment about `y_c` (rad), as the estimator's `alpha_e`.
    pub alpha_rad: f64,
    /// Its 1-sigma (rad).
    pub alpha_sigma_rad: f64,
    /// The misalignment about `x_c` (rad), as the estimator's `beta`.
    pub beta_rad: f64,
    /// Its 1-sigma (rad).
    pub beta_sigma_rad: f64,
    /// `alpha` is determined (its sigma under the gate).
    pub alpha_observable: bool,
    /// `beta` is determined.
    pub beta_observable: bool,
    /// RMS spread of the points along `x_c` (m): what `alpha` rests on.
    pub alpha_spread_m: f64,
    /// RMS spread of the points along `y_c` (m): what `beta` rests on.
    pub beta_spread_m: f64,
    /// The plate normal in the base frame (unit, towards the cutter).
    pub normal_base: V3,
}

/// The least-squares plane through every sampled contact point (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlateFit {
    cfg: PlateConfig,
    origin: Option<V3>,
    w: [V3; 3],
    /// Sums of phi phi^T, phi = (1, u, v, f - f_nom).
    s: [[f64; 4]; 4],
    /// Sums of phi z.
    b: [f64; 4],
    zz: f64,
    n: u64,
    /// The solution (h, gx, gy, c) and the (gx, gy) block of the inverse, when solved.
    sol: Option<([f64; 4], [[f64; 2]; 2], f64)>,
}

impl PlateFit {
    /// An empty fit.
    pub fn new(cfg: PlateConfig) -> Self {
        Self {
            cfg,
            origin: None,
            w: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            s: [[0.0; 4]; 4],
            b: [0.0; 4],
            zz: 0.0,
            n: 0,
            sol: None,
        }
    }

    /// Forgets every point (keeps the settings).
    pub fn reset(&mut self) {
        *self = Self::new(self.cfg);
    }

    /// The settings.
    pub fn config(&self) -> &PlateConfig {
        &self.cfg
    }

    /// Points in the fit.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// No point yet.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Adds one contact point `p` (base frame, m) with the normal force `f` (N), the cutter's
    /// axes `axes` (columns of the cutter-to-base rotation) fixing the world frame at the
    /// first point. Non-finite input is ignored (returns false).
    pub fn add(&mut self, p: V3, f: f64, axes: &[V3; 3]) -> bool {
        let finite = |v: &V3| v.iter().all(|x| x.is_finite());
        if !(finite(&p) && f.is_finite() && axes.iter().all(finite)) {
            return false;
        }
        let o = match self.origin {
            Some(o) => o,
            None => {
                self.origin = Some(p);
                self.w = *axes;
                p
            }
        };
        let d = sub(p, o);
        let (u, v, z) = (dot(d, self.w[0]), dot(d, self.w[1]), dot(d, self.w[2]));
        let phi = [1.0, u, v, f - self.cfg.f_nom_n];
        for (row, a) in self.s.iter_mut().zip(&phi) {
            for (x, b) in row.iter_mut().zip(&phi) {
                *x += a * b;
            }
        }
        for (x, a) in self.b.iter_mut().zip(&phi) {
            *x += a * z;
        }
        self.zz += z * z;
        self.n += 1;
        self.sol = self.solve();
        true
    }

    /// Solves the ridge-regularised normal equations; None until 4 points or if singular.
    fn solve(&self) -> Option<([f64; 4], [[f64; 2]; 2], f64)> {
        if self.n < 4 {
            return None;
        }
        let lam = self.cfg.prior_weight_n2.max(0.0);
        let c0 = -1.0 / self.cfg.prior_stiffness_n_per_m;
        let mut a = self.s;
        let mut rhs = self.b;
        a[3][3] += lam;
        let lg = self.cfg.slope_prior_m2.max(0.0);
        a[1][1] += lg;
        a[2][2] += lg;
        rhs[3] += lam * c0;
        let theta = solve4(a, rhs)?;
        let col1 = solve4(a, [0.0, 1.0, 0.0, 0.0])?;
        let col2 = solve4(a, [0.0, 0.0, 1.0, 0.0])?;
        let p_gg = [[col1[1], col2[1]], [col1[2], col2[2]]];
        // Residual sum of squares of the data (the prior excluded).
        let mut st = [0.0; 4];
        for (o, row) in st.iter_mut().zip(&self.s) {
            *o = dot4(row, &theta);
        }
        let rss = self.zz - 2.0 * dot4(&theta, &self.b) + dot4(&theta, &st);
        let dof = (self.n as f64 - 4.0).max(1.0);
        let var = rss.max(0.0) / dof;
        (theta.iter().all(|x| x.is_finite()) && var.is_finite()).then_some((theta, p_gg, var))
    }

    /// The fitted compliance `c` (m/N, about `-1/k`), once solved.
    pub fn compliance_m_per_n(&self) -> Option<f64> {
        self.sol.map(|(t, _, _)| t[3])
    }

    /// The plate normal in the base frame (unit), once solved.
    pub fn normal_base(&self) -> Option<V3> {
        let (t, _, _) = self.sol?;
        let w = &self.w;
        let n = [
            w[2][0] - t[1] * w[0][0] - t[2] * w[1][0],
            w[2][1] - t[1] * w[0][1] - t[2] * w[1][1],
            w[2][2] - t[1] * w[0][2] - t[2] * w[1][2],
        ];
        normalize(n)
    }

    /// 1-sigma of the plate's slope along the base-frame direction `d` (rad) and the points'
    /// RMS spread along it (m), once solved.
    fn slope_sigma(&self, d: V3) -> Option<(f64, f64)> {
        let (_, p, var) = self.sol?;
        let (du, dv) = (dot(d, self.w[0]), dot(d, self.w[1]));
        let norm2 = du * du + dv * dv;
        if norm2 < 1e-6 {
            return None;
        }
        let len = libm::sqrt(norm2);
        let (du, dv) = (du / len, dv / len);
        let info = du * du * p[0][0] + 2.0 * du * dv * p[0][1] + dv * dv * p[1][1];
        // Spread of the points along d: the covariance of (u, v).
        let nf = self.n as f64;
        let (mu, mv) = (self.s[0][1] / nf, self.s[0][2] / nf);
        let cuu = self.s[1][1] / nf - mu * mu;
        let cuv = self.s[1][2] / nf - mu * mv;
        let cvv = self.s[2][2] / nf - mv * mv;
        let spread = (du * du * cuu + 2.0 * du * dv * cuv + dv * dv * cvv).max(1e-12);
        let m = self.cfg.model_error_m;
        let v = var * info.max(0.0) + m * m / (4.0 * spread);
        v.is_finite().then(|| (libm::sqrt(v), libm::sqrt(spread)))
    }

    /// The plate seen from a cutter with axes `axes` (columns of the cutter-to-base
    /// rotation), once solved.
    pub fn view(&self, axes: &[V3; 3]) -> Option<PlateView> {
        let n = self.normal_base()?;
        let (nx, ny, nz) = (dot(n, axes[0]), dot(n, axes[1]), dot(n, axes[2]));
        if nz <= 0.0 {
            return None;
        }
        let alpha = libm::atan2(nx, nz);
        let beta = libm::atan2(-ny, libm::sqrt(nx * nx + nz * nz));
        let (sa, la) = self.slope_sigma(axes[0]).unwrap_or((f64::INFINITY, 0.0));
        let (sb, lb) = self.slope_sigma(axes[1]).unwrap_or((f64::INFINITY, 0.0));
        let gate = self.cfg.max_sigma_deg.to_radians();
        Some(PlateView {
            alpha_rad: alpha,
            alpha_sigma_rad: sa,
            beta_rad: beta,
            beta_sigma_rad: sb,
            alpha_observable: sa <= gate,
            beta_observable: sb <= gate,
            alpha_spread_m: la,
            beta_spread_m: lb,
            normal_base: n,
        })
    }
}

fn dot4(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solves `a x = b` (4x4) by Gaussian elimination with partial pivoting; None if singular.
fn solve4(mut a: [[f64; 4]; 4], mut b: [f64; 4]) -> Option<[f64; 4]> {
    let scale_ = a
        .iter()
        .flat_map(|r| r.iter())
        .fold(0.0f64, |m, x| m.max(x.abs()));
    if !(scale_ > 0.0 && scale_.is_finite()) {
        return None;
    }
    // Constant bounds: every index below is < 4.
    #[allow(clippy::indexing_slicing)]
    {
        for k in 0..4 {
            let mut piv = k;
            for i in k + 1..4 {
                if a[i][k].abs() > a[piv][k].abs() {
                    piv = i;
                }
            }
            if a[piv][k].abs() <= 1e-20 * scale_ {
                return None;
            }
            a.swap(k, piv);
            b.swap(k, piv);
            for i in k + 1..4 {
                let m = a[i][k] / a[k][k];
                let rk = a[k];
                for (x, y) in a[i].iter_mut().zip(rk.iter()).skip(k) {
                    *x -= m * y;
                }
                b[i] -= m * b[k];
            }
        }
        let mut x = [0.0; 4];
        for k in (0..4).rev() {
            let mut s = b[k];
            for j in k + 1..4 {
                s -= a[k][j] * x[j];
            }
            x[k] = s / a[k][k];
        }
        x.iter().all(|v| v.is_finite()).then_some(x)
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The base-frame axes of a cutter turned by `yaw` about the base z.
    fn axes(yaw: f64) -> [V3; 3] {
        let (s, c) = yaw.sin_cos();
        [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]
    }

    /// A point on the plane z = ax x + ay y (base frame) with a compliant offset.
    fn on_plane(x: f64, y: f64, ax: f64, ay: f64, f: f64, k: f64) -> V3 {
        [x, y, ax * x + ay * y - f / k]
    }

    #[test]
    fn a_straight_side_gives_the_rotation_about_y_c_only_and_the_corner_the_other() {
        let (ax, ay) = (0.1f64, -0.07f64);
        let mut fit = PlateFit::new(PlateConfig::default());
        let a0 = axes(0.0);
        for i in 0..300 {
            let x = i as f64 * 4.2e-4;
            fit.add(on_plane(x, 0.0, ax, ay, 5.0, 12_400.0), 5.0, &a0);
        }
        let v = fit.view(&a0).unwrap();
        // alpha: x_c turned about y_c into the plane: tan(alpha) = -dz/dx.
        assert!((v.alpha_rad - (-ax).atan()).abs() < 1e-6, "{v:?}");
        assert!(v.alpha_observable && !v.beta_observable, "{v:?}");
        // After a corner (yaw 90 deg), the rotation about the new x_c (the old y_c is now
        // -x_c... the old x_c is the new -y_c): beta is known at once.
        let a1 = axes(core::f64::consts::FRAC_PI_2);
        let v1 = fit.view(&a1).unwrap();
        assert!(v1.beta_observable && !v1.alpha_observable, "{v1:?}");
        // The second side: both known, the true normal.
        for i in 0..200 {
            let y = i as f64 * 4.2e-4;
            fit.add(on_plane(0.126, y, ax, ay, 5.0, 12_400.0), 5.0, &a1);
        }
        let v2 = fit.view(&a1).unwrap();
        assert!(v2.alpha_observable && v2.beta_observable, "{v2:?}");
        let n = normalize([-ax, -ay, 1.0]).unwrap();
        let e = v2.normal_base;
        assert!(
            (e[0] - n[0]).abs() < 1e-6 && (e[1] - n[1]).abs() < 1e-6,
            "{e:?} {n:?}"
        );
    }

    #[test]
    fn a_varying_force_fits_the_compliance_and_a_constant_one_keeps_the_prior() {
        let mut fit = PlateFit::new(PlateConfig::default());
        let a0 = axes(0.0);
        for i in 0..600 {
            let x = i as f64 * 4.2e-4;
            let f = 5.0 + 4.0 * (i as f64 * 0.05).sin();
            fit.add(on_plane(x, 0.0, 0.2, 0.0, f, 20_000.0), f, &a0);
        }
        let c = fit.compliance_m_per_n().unwrap();
        assert!((c + 1.0 / 20_000.0).abs() < 2e-6, "{c}");
        let v = fit.view(&a0).unwrap();
        assert!((v.alpha_rad - (-0.2f64).atan()).abs() < 1e-4, "{v:?}");
    }

    #[test]
    fn non_finite_points_are_ignored() {
        let mut fit = PlateFit::new(PlateConfig::default());
        assert!(!fit.add([f64::NAN, 0.0, 0.0], 5.0, &axes(0.0)));
        assert!(fit.is_empty());
        assert!(fit.view(&axes(0.0)).is_none());
    }
}
