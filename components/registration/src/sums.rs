//! Running sums over the window for the incremental estimator: positions (relative to a
//! reference point, against cancellation with large offsets), the force-weighted cutter axes used
//! by stiffness compensation, and the adjacent (dz, df) differences used by the stiffness fit.
//!
//! Adding then removing a sample does not restore the sums bit for bit; the estimator bounds the
//! drift by building a fresh "shadow" copy from additions only and swapping it in once it covers
//! the whole window (every `N_min` samples), which keeps the cost O(1) in the worst case.

use crate::math::{M3, V3, sub};

/// A pair's differences: [dx, dy, df, dz] (m, m, N, m), dx/dy/dz along the newer sample's
/// cutter axes.
pub(crate) type Pair = [f64; 4];

/// Population covariance of the window's adjacent differences [dx, dy, df, dz].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PairStats {
    /// Number of pairs.
    pub m: usize,
    /// The 4x4 covariance.
    pub cov: [[f64; 4]; 4],
}

/// The sums themselves.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sums {
    /// Number of points.
    pub n: usize,
    /// Reference point subtracted from every position.
    r: V3,
    /// Sum of d = p - r.
    sd: V3,
    /// Sum of u = (f - f_nom) z.
    su: V3,
    /// Sum of d d^T.
    sdd: M3,
    /// Sum of d u^T.
    sdu: M3,
    /// Sum of u u^T.
    suu: M3,
    /// Sum of g = f - f_nom.
    sg: f64,
    /// Sum of g^2.
    sgg: f64,
    /// Sum of d g.
    sdg: V3,
    /// Number of pairs.
    m: usize,
    /// Whether the pair reference has been set.
    rp_set: bool,
    /// Reference pair subtracted from every pair.
    rp: Pair,
    /// Sum of the pairs.
    sw: Pair,
    /// Sum of their outer products.
    sww: [[f64; 4]; 4],
}

const Z3: M3 = [[0.0; 3]; 3];

impl Sums {
    /// Empty sums with the given reference point.
    pub fn new(r: V3) -> Self {
        Self {
            n: 0,
            r,
            sd: [0.0; 3],
            su: [0.0; 3],
            sdd: Z3,
            sdu: Z3,
            suu: Z3,
            sg: 0.0,
            sgg: 0.0,
            sdg: [0.0; 3],
            m: 0,
            rp_set: false,
            rp: [0.0; 4],
            sw: [0.0; 4],
            sww: [[0.0; 4]; 4],
        }
    }

    /// Adds (`sgn = 1`) or removes (`sgn = -1`) a point p with its force offset g = f - f_nom
    /// and its cutter axis z (the compensation vector is u = g z).
    pub fn point(&mut self, p: V3, g: f64, z: V3, sgn: f64) {
        let u = [g * z[0], g * z[1], g * z[2]];
        let d = sub(p, self.r);
        self.sg += sgn * g;
        self.sgg += sgn * g * g;
        for (s, di) in self.sdg.iter_mut().zip(d) {
            *s += sgn * di * g;
        }
        let rows = self.sdd.iter_mut().zip(&mut self.sdu).zip(&mut self.suu);
        for ((((sd, su), ((sdd, sdu), suu)), di), ui) in
            self.sd.iter_mut().zip(&mut self.su).zip(rows).zip(d).zip(u)
        {
            *sd += sgn * di;
            *su += sgn * ui;
            for (((sdd, sdu), suu), (dj, uj)) in sdd
                .iter_mut()
                .zip(sdu.iter_mut())
                .zip(suu.iter_mut())
                .zip(d.iter().zip(&u))
            {
                *sdd += sgn * di * dj;
                *sdu += sgn * di * uj;
                *suu += sgn * ui * uj;
            }
        }
        if sgn > 0.0 {
            self.n += 1;
        } else {
            self.n = self.n.saturating_sub(1);
        }
    }

    /// Adds (`sgn = 1`) or removes (`sgn = -1`) an adjacent difference.
    pub fn pair(&mut self, w: Pair, sgn: f64) {
        if !self.rp_set {
            self.rp = w;
            self.rp_set = true;
        }
        let d = [
            w[0] - self.rp[0],
            w[1] - self.rp[1],
            w[2] - self.rp[2],
            w[3] - self.rp[3],
        ];
        for ((sw, sww), di) in self.sw.iter_mut().zip(&mut self.sww).zip(d) {
            *sw += sgn * di;
            for (sww, dj) in sww.iter_mut().zip(&d) {
                *sww += sgn * di * dj;
            }
        }
        if sgn > 0.0 {
            self.m += 1;
        } else {
            self.m = self.m.saturating_sub(1);
        }
    }

    /// The pair statistics, or `None` with fewer than two pairs.
    pub fn pair_stats(&self) -> Option<PairStats> {
        if self.m < 2 {
            return None;
        }
        let m = self.m as f64;
        let mean = [
            self.sw[0] / m,
            self.sw[1] / m,
            self.sw[2] / m,
            self.sw[3] / m,
        ];
        let mut cov = [[0.0; 4]; 4];
        for ((row, sww), mi) in cov.iter_mut().zip(&self.sww).zip(&mean) {
            for ((c, s), mj) in row.iter_mut().zip(sww).zip(&mean) {
                *c = s / m - mi * mj;
            }
        }
        Some(PairStats { m: self.m, cov })
    }

    /// The population covariance of the window's points as [x, y, g, z] (x, y, z the
    /// positions along the unit axes `axes`, g = f - f_nom), or `None` with fewer than three
    /// points.
    pub fn point_stats(&self, axes: &[V3; 3]) -> Option<PairStats> {
        if self.n < 3 {
            return None;
        }
        let n = self.n as f64;
        let md = [self.sd[0] / n, self.sd[1] / n, self.sd[2] / n];
        let mg = self.sg / n;
        let cdd = |a: V3, b: V3| -> f64 {
            let mut s = 0.0;
            for ((row, ai), mi) in self.sdd.iter().zip(a).zip(md) {
                for ((sij, bj), mj) in row.iter().zip(b).zip(md) {
                    s += ai * bj * (sij / n - mi * mj);
                }
            }
            s
        };
        let cdg = |a: V3| -> f64 {
            a.iter()
                .zip(self.sdg.iter().zip(md))
                .map(|(ai, (s, mi))| ai * (s / n - mi * mg))
                .sum()
        };
        let vg = self.sgg / n - mg * mg;
        Some(point_cov(axes, cdd, cdg, vg, self.n))
    }

    /// The population covariance of the compensated points p + c u.
    // i, j in 0..3 index 3-vectors and 3x3 arrays (the transposed `sdu[j][i]` is why this
    // stays an index loop): never out of bounds.
    #[allow(clippy::indexing_slicing)]
    pub fn covariance(&self, c: f64) -> M3 {
        let n = self.n.max(1) as f64;
        let md = [self.sd[0] / n, self.sd[1] / n, self.sd[2] / n];
        let mu = [self.su[0] / n, self.su[1] / n, self.su[2] / n];
        let mut out = Z3;
        for i in 0..3 {
            for j in 0..3 {
                let cdd = self.sdd[i][j] / n - md[i] * md[j];
                let cdu = self.sdu[i][j] / n - md[i] * mu[j];
                let cud = self.sdu[j][i] / n - md[j] * mu[i];
                let cuu = self.suu[i][j] / n - mu[i] * mu[j];
                out[i][j] = cdd + c * (cdu + cud) + c * c * cuu;
            }
        }
        out
    }
}

/// The 4x4 covariance of [x, y, g, z] from the position covariance along pairs of axes, the
/// position-force covariance along an axis and the force variance.
fn point_cov(
    axes: &[V3; 3],
    cdd: impl Fn(V3, V3) -> f64,
    cdg: impl Fn(V3) -> f64,
    vg: f64,
    n: usize,
) -> PairStats {
    let [ax, ay, az] = *axes;
    let (xx, xy, xz, yy, yz, zz) = (
        cdd(ax, ax),
        cdd(ax, ay),
        cdd(ax, az),
        cdd(ay, ay),
        cdd(ay, az),
        cdd(az, az),
    );
    let (xg, yg, zg) = (cdg(ax), cdg(ay), cdg(az));
    PairStats {
        m: n,
        cov: [
            [xx, xy, xg, xz],
            [xy, yy, yg, yz],
            [xg, yg, vg, zg],
            [xz, yz, zg, zz],
        ],
    }
}

/// Two-pass population statistics of points (p, g) as [x, y, g, z] along `axes` (the exact
/// reference of [`Sums::point_stats`]).
pub(crate) fn point_stats_exact(
    points: impl Iterator<Item = (V3, f64)> + Clone,
    axes: &[V3; 3],
) -> Option<PairStats> {
    let mut n = 0usize;
    let mut mp = [0.0; 3];
    let mut mg = 0.0;
    for (p, g) in points.clone() {
        n += 1;
        for (m, x) in mp.iter_mut().zip(p) {
            *m += x;
        }
        mg += g;
    }
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mp = [mp[0] / nf, mp[1] / nf, mp[2] / nf];
    let mg = mg / nf;
    let mut cpp = Z3;
    let mut cpg = [0.0; 3];
    let mut vg = 0.0;
    for (p, g) in points {
        let d = sub(p, mp);
        let e = g - mg;
        for ((row, di), cg) in cpp.iter_mut().zip(d).zip(cpg.iter_mut()) {
            for (c, dj) in row.iter_mut().zip(d) {
                *c += di * dj / nf;
            }
            *cg += di * e / nf;
        }
        vg += e * e / nf;
    }
    let cdd = |a: V3, b: V3| -> f64 {
        let mut s = 0.0;
        for (row, ai) in cpp.iter().zip(a) {
            for (c, bj) in row.iter().zip(b) {
                s += ai * bj * c;
            }
        }
        s
    };
    let cdg = |a: V3| -> f64 { a.iter().zip(cpg).map(|(ai, c)| ai * c).sum() };
    Some(point_cov(axes, cdd, cdg, vg, n))
}

/// Two-pass population statistics of the pairs (the exact reference).
pub(crate) fn pair_stats_exact(pairs: impl Iterator<Item = Pair> + Clone) -> Option<PairStats> {
    let mut m = 0usize;
    let mut sum = [0.0; 4];
    for w in pairs.clone() {
        m += 1;
        for (s, x) in sum.iter_mut().zip(w) {
            *s += x;
        }
    }
    if m < 2 {
        return None;
    }
    let mf = m as f64;
    let mean = [sum[0] / mf, sum[1] / mf, sum[2] / mf, sum[3] / mf];
    let mut cov = [[0.0; 4]; 4];
    for w in pairs {
        let d = [
            w[0] - mean[0],
            w[1] - mean[1],
            w[2] - mean[2],
            w[3] - mean[3],
        ];
        for (row, di) in cov.iter_mut().zip(&d) {
            for (c, dj) in row.iter_mut().zip(&d) {
                *c += di * dj;
            }
        }
    }
    for row in cov.iter_mut() {
        for c in row.iter_mut() {
            *c /= mf;
        }
    }
    Some(PairStats { m, cov })
}
