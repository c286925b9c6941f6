//! The steady-state Kalman filter of a linear time-invariant model: the
//! stabilising solution of the filter Riccati equation, by the structured
//! doubling algorithm.
//!
//! For `x⁺ = A x + w`, `y = C x + v` with `w ~ N(0, Q)`, `v ~ N(0, R)`, the
//! prior covariance `P` of the steady-state filter solves the discrete
//! algebraic Riccati equation (DARE)
//!
//! $$ P = A P A^\top - A P C^\top (C P C^\top + R)^{-1} C P A^\top + Q, $$
//!
//! and the measurement update `x̂ = x̂⁻ + L (y - C x̂⁻)` uses the gain
//! `L = P Cᵀ (C P Cᵀ + R)⁻¹`. Set-up-time code: it allocates.

use cesmpc_model::InvalidParameter;
use nalgebra::DMatrix;

/// Largest number of doubling steps (each squares the convergence factor:
/// 60 are far more than any filter with a closed-loop pole below 1 needs).
const MAX_DOUBLINGS: usize = 60;

/// The steady-state filter of `(A, C, Q, R)`.
#[derive(Debug, Clone, PartialEq)]
pub struct SteadyStateKalman {
    /// Prior (one-step predicted) error covariance `P`, the DARE's
    /// stabilising solution.
    pub covariance: DMatrix<f64>,
    /// Measurement-update gain `L = P Cᵀ (C P Cᵀ + R)⁻¹` (`n x p`).
    pub gain: DMatrix<f64>,
}

impl SteadyStateKalman {
    /// Solves the filter DARE of `x⁺ = A x + w`, `y = C x + v` (`A` is
    /// `n x n`, `C` is `p x n`, `Q` `n x n` symmetric positive
    /// semidefinite, `R` `p x p` symmetric positive definite).
    ///
    /// The structured doubling algorithm (Chu, Fan, Lin, Wang 2004) on the
    /// dual control problem `(Aᵀ, Cᵀ)`: `A₀ = Aᵀ`, `G₀ = Cᵀ R⁻¹ C`,
    /// `H₀ = Q`, and
    /// `A₊ = A (I + G H)⁻¹ A`, `G₊ = G + A (I + G H)⁻¹ G Aᵀ`,
    /// `H₊ = H + Aᵀ H (I + G H)⁻¹ A`, with `H → P` quadratically.
    ///
    /// # Errors
    /// [`InvalidParameter`] for matrices of the wrong shape, non-finite
    /// entries, an `R` that is not positive definite, or no convergence
    /// (an undetectable or unstabilisable model).
    pub fn solve(
        a: &DMatrix<f64>,
        c: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
    ) -> Result<Self, InvalidParameter> {
        let n = a.nrows();
        let p = c.nrows();
        let shapes = [(a, n, n, "kalman.a"), (c, p, n, "kalman.c"), (q, n, n, "kalman.q"), (r, p, p, "kalman.r")];
        for (m, rows, cols, name) in shapes {
            if m.shape() != (rows, cols) {
                return Err(InvalidParameter::new(name, m.nrows() as f64, "has the wrong shape"));
            }
            if m.iter().any(|v| !v.is_finite()) {
                return Err(InvalidParameter::new(name, f64::NAN, "must be finite"));
            }
        }
        let r_inverse = r
            .clone()
            .cholesky()
            .ok_or_else(|| InvalidParameter::new("kalman.r", r[(0, 0)], "must be symmetric positive definite"))?
            .inverse();
        let identity = DMatrix::<f64>::identity(n, n);
        let mut ak = a.transpose();
        let mut gk = c.transpose() * r_inverse * c;
        let mut hk = q.clone();
        for _ in 0..MAX_DOUBLINGS {
            let w = (&identity + &gk * &hk)
                .lu()
                .try_inverse()
                .ok_or_else(|| InvalidParameter::new("kalman", f64::NAN, "the doubling iteration broke down"))?;
            let a_next = &ak * &w * &ak;
            let g_next = &gk + &ak * &w * &gk * ak.transpose();
            let h_next = &hk + ak.transpose() * &hk * &w * &ak;
            let change = (&h_next - &hk).amax();
            ak = a_next;
            gk = symmetric(g_next);
            hk = symmetric(h_next);
            if !hk.iter().all(|v| v.is_finite()) {
                break;
            }
            if change <= 1e-14 * hk.amax().max(f64::MIN_POSITIVE) {
                let innovation = c * &hk * c.transpose() + r;
                let inverse = innovation
                    .cholesky()
                    .ok_or_else(|| InvalidParameter::new("kalman", f64::NAN, "innovation covariance not definite"))?
                    .inverse();
                let gain = &hk * c.transpose() * inverse;
                return Ok(Self { covariance: hk, gain });
            }
        }
        Err(InvalidParameter::new("kalman", f64::NAN, "the Riccati equation did not converge (undetectable model?)"))
    }
}

fn symmetric(m: DMatrix<f64>) -> DMatrix<f64> {
    (&m + m.transpose()) * 0.5
}
