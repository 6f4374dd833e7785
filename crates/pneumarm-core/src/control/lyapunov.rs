//! The LESO's Lyapunov certificate (paper Eqs. 17-20).
//!
//! For the continuous error dynamics `x̃' = A x̃ + D n(t)` of Eq. 16 with
//! `A = [[-β1, 1, 0], [-β2, 0, 1], [-β3, 0, 0]]`, solves `Aᵀ P + P A = -Q` (Eq. 17) for a given
//! symmetric `Q`, and reports whether `P` is positive definite and the decay rate
//! `(λmin(Q) - H) / λmax(P)` of Eq. 20 for a disturbance-rate bound `H`.
//!
//! ```
//! use pneumarm_core::control::lyapunov::leso_certificate;
//! let q = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
//! let c = leso_certificate([30.0, 300.0, 1000.0], &q, 0.5).unwrap();
//! assert!(c.positive_definite && c.decay_rate > 0.0);
//! ```

use crate::error::{finite, ParamError};
use libm::{acos, cos, sqrt};

/// 3×3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// Result of the Eq. 17 check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LesoCertificate {
    /// Solution `P` of `Aᵀ P + P A = -Q`.
    pub p: Mat3,
    /// Whether `P` is symmetric positive definite (Cholesky succeeds).
    pub positive_definite: bool,
    /// Smallest eigenvalue of `Q`.
    pub lambda_min_q: f64,
    /// Largest eigenvalue of `P`.
    pub lambda_max_p: f64,
    /// `(λmin(Q) - H) / λmax(P)` of Eq. 20; the bound guarantees convergence when > 0.
    pub decay_rate: f64,
}

/// The error-dynamics matrix `A` of Eq. 16 for gains `β`.
pub fn error_matrix(beta: [f64; 3]) -> Mat3 {
    [[-beta[0], 1.0, 0.0], [-beta[1], 0.0, 1.0], [-beta[2], 0.0, 0.0]]
}

/// Solves Eq. 17 for `P` and evaluates Eq. 20. `q` must be symmetric and finite, `beta` and
/// `disturbance_rate_bound` finite. A singular Lyapunov operator (an eigenvalue pair of `A`
/// summing to zero) is reported as an error on `beta`.
pub fn leso_certificate(
    beta: [f64; 3],
    q: &Mat3,
    disturbance_rate_bound: f64,
) -> Result<LesoCertificate, ParamError> {
    for b in beta {
        finite("beta", b)?;
    }
    for i in 0..3 {
        for j in 0..3 {
            finite("q", q[i][j])?;
            if q[i][j] != q[j][i] {
                return Err(ParamError {
                    name: "q (must be symmetric)",
                    value: q[i][j] - q[j][i],
                    min: 0.0,
                    max: 0.0,
                    min_open: false,
                    max_open: false,
                });
            }
        }
    }
    finite("disturbance_rate_bound", disturbance_rate_bound)?;
    let a = error_matrix(beta);
    let p = solve_lyapunov(&a, q).ok_or(ParamError {
        name: "beta (Lyapunov operator singular)",
        value: beta[0],
        min: 0.0,
        max: f64::INFINITY,
        min_open: true,
        max_open: true,
    })?;
    let positive_definite = cholesky_ok(&p);
    let lambda_min_q = symmetric_eigenvalues(q)[0];
    let lambda_max_p = symmetric_eigenvalues(&p)[2];
    Ok(LesoCertificate {
        p,
        positive_definite,
        lambda_min_q,
        lambda_max_p,
        decay_rate: (lambda_min_q - disturbance_rate_bound) / lambda_max_p,
    })
}

/// `Aᵀ P + P A = -Q` as the 9×9 system `(I ⊗ Aᵀ + Aᵀ ⊗ I) vec(P) = -vec(Q)`, solved by
/// Gaussian elimination with partial pivoting.
fn solve_lyapunov(a: &Mat3, q: &Mat3) -> Option<Mat3> {
    let mut m = [[0.0f64; 10]; 9];
    for i in 0..3 {
        for j in 0..3 {
            let row = 3 * i + j;
            for k in 0..3 {
                // (Aᵀ P)_ij = Σ_k A_ki P_kj ; (P A)_ij = Σ_k P_ik A_kj
                m[row][3 * k + j] += a[k][i];
                m[row][3 * i + k] += a[k][j];
            }
            m[row][9] = -q[i][j];
        }
    }
    for col in 0..9 {
        let pivot = (col..9).max_by(|&x, &y| m[x][col].abs().total_cmp(&m[y][col].abs()))?;
        if m[pivot][col].abs() < 1e-300 {
            return None;
        }
        m.swap(col, pivot);
        for row in 0..9 {
            if row != col {
                let f = m[row][col] / m[col][col];
                for c in col..10 {
                    m[row][c] -= f * m[col][c];
                }
            }
        }
    }
    let mut p = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            p[i][j] = m[3 * i + j][9] / m[3 * i + j][3 * i + j];
        }
    }
    // Symmetrise away round-off.
    for i in 0..3 {
        for j in 0..i {
            let s = 0.5 * (p[i][j] + p[j][i]);
            p[i][j] = s;
            p[j][i] = s;
        }
    }
    Some(p)
}

fn cholesky_ok(p: &Mat3) -> bool {
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let mut s = p[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s <= 0.0 {
                    return false;
                }
                l[i][i] = sqrt(s);
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    true
}

/// Eigenvalues of a symmetric 3×3 matrix, ascending (trigonometric closed form).
pub fn symmetric_eigenvalues(m: &Mat3) -> [f64; 3] {
    let off = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
    if off == 0.0 {
        let mut d = [m[0][0], m[1][1], m[2][2]];
        d.sort_unstable_by(f64::total_cmp);
        return d;
    }
    let q = (m[0][0] + m[1][1] + m[2][2]) / 3.0;
    let p2 = (m[0][0] - q) * (m[0][0] - q)
        + (m[1][1] - q) * (m[1][1] - q)
        + (m[2][2] - q) * (m[2][2] - q)
        + 2.0 * off;
    let p = sqrt(p2 / 6.0);
    let mut b = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            b[i][j] = (m[i][j] - if i == j { q } else { 0.0 }) / p;
        }
    }
    let det = b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1])
        - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]);
    let phi = acos((det / 2.0).clamp(-1.0, 1.0)) / 3.0;
    let largest = q + 2.0 * p * cos(phi);
    let smallest = q + 2.0 * p * cos(phi + 2.0 * core::f64::consts::PI / 3.0);
    [smallest, 3.0 * q - largest - smallest, largest]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solution_satisfies_equation() {
        let beta = [150.0, 7500.0, 125000.0];
        let q = [[2.0, 0.5, 0.0], [0.5, 1.0, 0.1], [0.0, 0.1, 3.0]];
        let c = leso_certificate(beta, &q, 0.0).unwrap();
        let a = error_matrix(beta);
        let scale = c.p.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs())) * beta[2];
        for i in 0..3 {
            for j in 0..3 {
                let mut r = q[i][j];
                for k in 0..3 {
                    r += a[k][i] * c.p[k][j] + c.p[i][k] * a[k][j];
                }
                assert!(r.abs() < 1e-12 * scale, "{r} vs scale {scale}");
            }
        }
        assert!(c.positive_definite);
    }

    #[test]
    fn unstable_gains_give_indefinite_p() {
        // β1 < 0 makes A unstable; P solving Eq. 17 cannot be positive definite.
        let q = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let c = leso_certificate([-3.0, 3.0, 1.0], &q, 0.0).unwrap();
        assert!(!c.positive_definite);
    }

    #[test]
    fn eigenvalues_of_known_matrix() {
        let m = [[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]];
        let e = symmetric_eigenvalues(&m);
        for (x, y) in e.iter().zip([1.0, 3.0, 5.0]) {
            assert!((x - y).abs() < 1e-12);
        }
    }

    /// The doc example's certificate against SciPy: β = (30, 300, 1000), Q = I, H = 0.5.
    /// `scipy.linalg.solve_continuous_lyapunov(A.T, -Q)` gives P (below), `numpy.linalg.eigvalsh`
    /// its largest eigenvalue 70.07664488266505, so Eq. 20's decay rate is
    /// (1 - 0.5) / 70.07664488266505 = 0.007135044790417551.
    #[test]
    fn certificate_matches_scipy() {
        let q = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let c = leso_certificate([30.0, 300.0, 1000.0], &q, 0.5).unwrap();
        let scipy = [[70.0187499999998, -0.5000000000000259, -1.9500624999999885], [-0.500000000000022, 1.9500625000000065, -0.5000000000000016], [-1.9500624999999892, -0.5000000000000014, 0.2080018750000002]];
        for i in 0..3 {
            for j in 0..3 {
                assert!((c.p[i][j] - scipy[i][j]).abs() < 1e-9, "P[{i}][{j}] = {}", c.p[i][j]);
            }
        }
        assert_eq!(c.lambda_min_q, 1.0);
        assert!((c.lambda_max_p - 70.07664488266505).abs() < 1e-9, "{}", c.lambda_max_p);
        assert!((c.decay_rate - 0.007135044790417551).abs() < 1e-12, "{}", c.decay_rate);
    }

    /// Eigenvalues whose mean is not the middle one (so the closed form's determinant is not
    /// 0, unlike 1, 3, 5): a block rotated by 45° with eigenvalues 1.5 ± 0.5 and 6 gives 1, 2,
    /// 6 by hand; a full matrix against `numpy.linalg.eigvalsh`.
    #[test]
    fn eigenvalues_of_uneven_spectra() {
        let cases = [
            ([[1.5, 0.5, 0.0], [0.5, 1.5, 0.0], [0.0, 0.0, 6.0]], [1.0, 2.0, 6.0]),
            ([[4.0, 1.0, 2.0], [1.0, 3.0, 0.0], [2.0, 0.0, 5.0]], [1.854897308799576, 3.4760236029181333, 6.669079088282287]),
        ];
        for (m, expected) in cases {
            let e = symmetric_eigenvalues(&m);
            for (x, y) in e.iter().zip(expected) {
                assert!((x - y).abs() < 1e-12, "{e:?} vs {expected:?}");
            }
        }
    }

    /// The singular-operator threshold is strict: for A = diag(0.5e-300, -1, -1) the first
    /// pivot, 2 · 0.5e-300, is exactly 1e-300 and is kept, so P = diag(-1 / 1e-300, 1/2, 1/2)
    /// (P_ii = -q_ii / (2 a_ii) for a diagonal A); a zero eigenvalue has no solution.
    #[test]
    fn a_pivot_of_exactly_the_threshold_is_solved() {
        let q = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let a = [[0.5e-300, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
        let p = solve_lyapunov(&a, &q).unwrap();
        assert_eq!(p, [[-1.0 / 1e-300, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.5]]);
        let a = [[0.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
        assert_eq!(solve_lyapunov(&a, &q), None);
    }
}
