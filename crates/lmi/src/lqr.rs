use nalgebra::DMatrix;

use crate::certificate::{TerminalSet, certify_terminal_set};
use crate::problem::TerminalSetProblem;
use crate::{LmiError, Uncertified};
use cesmpc_model::InvalidParameter;

/// Largest number of Riccati iterations.
const MAX_RICCATI_ITERATIONS: usize = 1_000_000;
/// Relative change of `P` at which the Riccati iteration has converged.
const RICCATI_TOLERANCE: f64 = 1e-13;

/// Terminal ingredients whose local gain is the unconstrained optimum of
/// the weights: the LQR of the problem's `(A, B̄)` with its `Q` and the
/// acceleration weight `r` (> 0, per input), `P` the stabilising solution of
/// the discrete algebraic Riccati equation
///
/// `P = Q + AᵀPA - AᵀPB̄ (R + B̄ᵀPB̄)⁻¹ B̄ᵀPA`,  `H = -(R + B̄ᵀPB̄)⁻¹ B̄ᵀPA`,
///
/// and `Ω` the largest level set of `P` on which the local law meets
/// `v_max`: `{δᵀPδ <= c}`, `c = min_j v_max_j² / (h_j P⁻¹ h_jᵀ)`. In the
/// project's convention `Ω = {δᵀ P_t δ <= 1}` with the terminal cost `P_t`,
/// so `P_t = P / c` when `c <= 1` (then `P_t` still satisfies the decrease
/// inequality: `(1/c) (A_clᵀPA_cl - P) + Q + HᵀRH = (1 - 1/c)(Q + HᵀRH) ⪯ 0`)
/// and `P_t = P` otherwise (Ω kept at level 1, inside the largest set).
/// The result is certified by [`certify_terminal_set`] like the SDP's.
///
/// # Errors
/// [`LmiError::InvalidParameter`] for a non-positive or wrongly sized `r`,
/// [`LmiError::Uncertified`] when the iteration does not converge or the
/// certificate fails.
pub fn lqr_terminal_set(problem: &TerminalSetProblem, r: &[f64]) -> Result<TerminalSet, LmiError> {
    let inputs = problem.b.ncols();
    if r.len() != inputs {
        return Err(InvalidParameter::new("r", r.len() as f64, "needs one weight per input").into());
    }
    for (j, v) in r.iter().enumerate() {
        InvalidParameter::positive(&format!("r[{j}]"), *v)?;
    }
    let (a, b, q) = (&problem.a, &problem.b, &problem.q);
    let rm = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(r));
    let mut p = q.clone();
    let mut converged = false;
    for _ in 0..MAX_RICCATI_ITERATIONS {
        let btp = b.transpose() * &p;
        let s = &rm + &btp * b;
        let k = s.cholesky().ok_or(LmiError::Uncertified(Uncertified::NotPositiveDefinite))?;
        let gain = k.solve(&(&btp * a));
        let next = q + a.transpose() * &p * a - (a.transpose() * &btp.transpose()) * gain;
        let next = (&next + next.transpose()) * 0.5;
        let change = (&next - &p).abs().max() / next.abs().max().max(f64::MIN_POSITIVE);
        p = next;
        if change <= RICCATI_TOLERANCE {
            converged = true;
            break;
        }
    }
    if !converged || p.iter().any(|v| !v.is_finite()) {
        return Err(LmiError::Uncertified(Uncertified::NoRiccatiFixedPoint));
    }
    let btp = b.transpose() * &p;
    let s = &rm + &btp * b;
    let h = -s.cholesky().ok_or(LmiError::Uncertified(Uncertified::NotPositiveDefinite))?.solve(&(&btp * a));
    let p_inverse = p.clone().try_inverse().ok_or(LmiError::Uncertified(Uncertified::Singular("P")))?;
    let level = (0..inputs)
        .map(|j| problem.v_max[j] * problem.v_max[j] / (h.row(j) * &p_inverse * h.row(j).transpose())[(0, 0)])
        .fold(f64::INFINITY, f64::min);
    if !(level.is_finite() && level > 0.0) {
        return Err(LmiError::Uncertified(Uncertified::NoLevelSet { level }));
    }
    certify_terminal_set(problem, p / level.min(1.0), h)
}
