//! Small fixed-size linear algebra with bounded iteration counts: 3-vectors, quaternion axes, a
//! cyclic Jacobi eigen solver for symmetric 3x3 matrices and a one-sided (Hestenes) Jacobi SVD of
//! an `N x 3` matrix. No allocation; every solver stops after a fixed number of sweeps and says
//! whether it converged.

/// A 3-vector.
pub type V3 = [f64; 3];
/// A 3x3 matrix, row major (`m[row][col]`).
pub type M3 = [[f64; 3]; 3];

/// Largest number of sweeps of either Jacobi solver (both converge quadratically; 3x3 and
/// N x 3 problems need about 4 to 8).
pub const MAX_SWEEPS: usize = 40;

/// Dot product.
#[inline]
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// a - b.
#[inline]
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// a + s * b.
#[inline]
pub fn axpy(a: V3, s: f64, b: V3) -> V3 {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
}

/// s * a.
#[inline]
pub fn scale(s: f64, a: V3) -> V3 {
    [s * a[0], s * a[1], s * a[2]]
}

/// Square root (libm: the same bits with or without std, on every platform).
#[inline]
pub fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}

/// atan2(y, x) (libm).
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// Euclidean norm.
#[inline]
pub fn norm(a: V3) -> f64 {
    sqrt(dot(a, a))
}

/// Cross product.
#[inline]
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// a / |a|, or `None` when |a| is zero or not finite.
#[inline]
pub fn normalize(a: V3) -> Option<V3> {
    let n = norm(a);
    if n > 0.0 && n.is_finite() {
        Some(scale(1.0 / n, a))
    } else {
        None
    }
}

/// The cutter axes (x_c, y_c, z_c) in the base frame: the columns of the rotation matrix of the
/// unit quaternion `q = (w, x, y, z)` that rotates cutter-frame vectors into the base frame.
pub fn quat_axes(q: [f64; 4]) -> [V3; 3] {
    let [w, x, y, z] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + w * z),
            2.0 * (x * z - w * y),
        ],
        [
            2.0 * (x * y - w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z + w * x),
        ],
        [
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Expresses the base-frame vector `v` in the frame whose axes (in the base frame) are `axes`.
#[inline]
pub fn to_frame(axes: &[V3; 3], v: V3) -> V3 {
    [dot(axes[0], v), dot(axes[1], v), dot(axes[2], v)]
}

/// Eigen decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations, at most
/// [`MAX_SWEEPS`] sweeps. Returns the eigenvalues in descending order and the matching unit
/// eigenvectors, or `None` if the input is not finite or the iteration did not converge.
// Every index is a constant pair (0, 1), (0, 2), (1, 2) or the third index `3 - p - q`, all
// below 3, into 3x3 arrays: none can be out of bounds.
#[allow(clippy::indexing_slicing)]
pub fn sym_eigen3(m: &M3) -> Option<([f64; 3], [V3; 3])> {
    let mut a = *m;
    // Symmetrise (callers pass symmetric matrices; this removes rounding asymmetry).
    for (p, q) in [(0, 1), (0, 2), (1, 2)] {
        let s = 0.5 * (a[p][q] + a[q][p]);
        a[p][q] = s;
        a[q][p] = s;
    }
    if a.iter().flatten().any(|x| !x.is_finite()) {
        return None;
    }
    let mut v: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut converged = false;
    for _ in 0..MAX_SWEEPS {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        let diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if off == 0.0 || off <= 1e-36 * diag {
            converged = true;
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let apq = a[p][q];
            if apq == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            let t = if theta.abs() > 1e150 {
                0.5 / theta
            } else {
                theta.signum() / (theta.abs() + sqrt(theta * theta + 1.0))
            };
            let c = 1.0 / sqrt(t * t + 1.0);
            let s = t * c;
            a[p][p] -= t * apq;
            a[q][q] += t * apq;
            a[p][q] = 0.0;
            a[q][p] = 0.0;
            let r = 3 - p - q;
            let arp = a[r][p];
            let arq = a[r][q];
            a[r][p] = c * arp - s * arq;
            a[p][r] = a[r][p];
            a[r][q] = s * arp + c * arq;
            a[q][r] = a[r][q];
            for row in v.iter_mut() {
                let vp = row[p];
                let vq = row[q];
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    if !converged {
        return None;
    }
    let vals = [a[0][0], a[1][1], a[2][2]];
    let vecs = [
        [v[0][0], v[1][0], v[2][0]],
        [v[0][1], v[1][1], v[2][1]],
        [v[0][2], v[1][2], v[2][2]],
    ];
    Some(sort_desc(vals, vecs))
}

// A bubble sort of three: `j + 1 <= 2` indexes 3-element arrays.
#[allow(clippy::indexing_slicing)]
fn sort_desc(mut vals: [f64; 3], mut vecs: [V3; 3]) -> ([f64; 3], [V3; 3]) {
    for i in 0..2 {
        for j in 0..2 - i {
            if vals[j] < vals[j + 1] {
                vals.swap(j, j + 1);
                vecs.swap(j, j + 1);
            }
        }
    }
    (vals, vecs)
}

/// One-sided Jacobi SVD of the `n x 3` matrix whose rows are `rows` (modified in place: on
/// return its columns are `U * Sigma`). At most [`MAX_SWEEPS`] sweeps. Returns the singular
/// values in descending order and the matching right singular vectors (columns of V), or `None`
/// if the input is not finite or the iteration did not converge.
// Every index is a constant column pair (0, 1), (0, 2), (1, 2) into 3-element rows and 3x3
// arrays: none can be out of bounds.
#[allow(clippy::indexing_slicing)]
pub fn svd_n3(rows: &mut [V3]) -> Option<([f64; 3], [V3; 3])> {
    if rows.iter().flatten().any(|x| !x.is_finite()) {
        return None;
    }
    // Relative orthogonality tolerance; the rounding floor of an n-term dot product is about
    // sqrt(n) * eps, so this stays reachable for n up to the window capacity.
    const TOL: f64 = 1e-13;
    let mut v: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut converged = false;
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for (j, k) in [(0, 1), (0, 2), (1, 2)] {
            let mut alpha = 0.0;
            let mut beta = 0.0;
            let mut gamma = 0.0;
            for r in rows.iter() {
                alpha += r[j] * r[j];
                beta += r[k] * r[k];
                gamma += r[j] * r[k];
            }
            if gamma == 0.0 || gamma.abs() <= TOL * sqrt(alpha * beta) {
                continue;
            }
            rotated = true;
            let zeta = (beta - alpha) / (2.0 * gamma);
            let t = if zeta.abs() > 1e150 {
                0.5 / zeta
            } else {
                zeta.signum() / (zeta.abs() + sqrt(1.0 + zeta * zeta))
            };
            let c = 1.0 / sqrt(1.0 + t * t);
            let s = c * t;
            for r in rows.iter_mut() {
                let a = r[j];
                let b = r[k];
                r[j] = c * a - s * b;
                r[k] = s * a + c * b;
            }
            for row in v.iter_mut() {
                let a = row[j];
                let b = row[k];
                row[j] = c * a - s * b;
                row[k] = s * a + c * b;
            }
        }
        if !rotated {
            converged = true;
            break;
        }
    }
    if !converged {
        return None;
    }
    let mut sig = [0.0; 3];
    for r in rows.iter() {
        for (s, x) in sig.iter_mut().zip(r.iter()) {
            *s += x * x;
        }
    }
    let sig = [sqrt(sig[0]), sqrt(sig[1]), sqrt(sig[2])];
    let vecs = [
        [v[0][0], v[1][0], v[2][0]],
        [v[0][1], v[1][1], v[2][1]],
        [v[0][2], v[1][2], v[2][2]],
    ];
    Some(sort_desc(sig, vecs))
}

#[cfg(test)]
// Tests may index and cast freely: a panic there is a failed test.
#[allow(clippy::indexing_slicing, clippy::cast_possible_truncation)]
mod tests {
    use super::*;

    /// Rodrigues' formula, written independently of the quaternion code.
    fn rodrigues(axis: V3, angle: f64, v: V3) -> V3 {
        let k = normalize(axis).unwrap();
        let (s, c) = angle.sin_cos();
        let kxv = cross(k, v);
        let kdv = dot(k, v);
        [
            v[0] * c + kxv[0] * s + k[0] * kdv * (1.0 - c),
            v[1] * c + kxv[1] * s + k[1] * kdv * (1.0 - c),
            v[2] * c + kxv[2] * s + k[2] * kdv * (1.0 - c),
        ]
    }

    #[test]
    fn quaternion_axes_match_rodrigues() {
        for (axis, angle) in [
            ([0.0, 1.0, 0.0], 0.3),
            ([1.0, 2.0, -0.5], 1.7),
            ([0.0, 0.0, 1.0], -2.9),
            ([-0.3, 0.1, 0.9], 0.01),
        ] {
            let k = normalize(axis).unwrap();
            let (s, c) = (angle / 2.0_f64).sin_cos();
            let q = [c, k[0] * s, k[1] * s, k[2] * s];
            let ax = quat_axes(q);
            let e = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            for i in 0..3 {
                let r = rodrigues(axis, angle, e[i]);
                for j in 0..3 {
                    assert!((ax[i][j] - r[j]).abs() < 1e-14, "{i} {j}");
                }
            }
        }
    }

    #[test]
    fn eigen_reconstructs_matrix() {
        let m = [[4.0, 1.0, -2.0], [1.0, 2.0, 0.5], [-2.0, 0.5, 3.0]];
        let (l, v) = sym_eigen3(&m).unwrap();
        assert!(l[0] >= l[1] && l[1] >= l[2]);
        for i in 0..3 {
            // m v = l v
            let mv = [dot(m[0], v[i]), dot(m[1], v[i]), dot(m[2], v[i])];
            for j in 0..3 {
                assert!((mv[j] - l[i] * v[i][j]).abs() < 1e-12);
            }
            assert!((norm(v[i]) - 1.0).abs() < 1e-14);
        }
        assert!(dot(v[0], v[1]).abs() < 1e-14);
    }

    #[test]
    fn eigen_rejects_nan_and_handles_diagonal() {
        let mut m = [[1.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 2.0]];
        let (l, v) = sym_eigen3(&m).unwrap();
        assert_eq!(l, [3.0, 2.0, 1.0]);
        assert_eq!(v[0], [0.0, 1.0, 0.0]);
        m[0][1] = f64::NAN;
        assert!(sym_eigen3(&m).is_none());
    }

    #[test]
    fn svd_matches_eigen_of_gram() {
        let mut rows: Vec<V3> = (0..50)
            .map(|i| {
                let t = i as f64 * 0.1;
                [
                    t,
                    0.3 * t + (t * 7.0).sin() * 0.01,
                    -0.1 * t + (t * 3.0).cos() * 0.02,
                ]
            })
            .collect();
        let mut g = [[0.0; 3]; 3];
        for r in &rows {
            for i in 0..3 {
                for j in 0..3 {
                    g[i][j] += r[i] * r[j];
                }
            }
        }
        let (l, ve) = sym_eigen3(&g).unwrap();
        let (s, vs) = svd_n3(&mut rows).unwrap();
        for i in 0..3 {
            assert!((s[i] * s[i] - l[i]).abs() < 1e-10 * l[0]);
            assert!((dot(ve[i], vs[i]).abs() - 1.0).abs() < 1e-10);
        }
    }
}
