//! The single mode's QP solver: a backend of `cesmpc-qp` chosen by the
//! settings, or the dual active set on the structured inverse of the
//! Hessian when R = 0.

use cesmpc_control::QpStatus;
use cesmpc_model::Matrix;
use cesmpc_qp::kernels::SpdInverse;
use cesmpc_qp::{ActiveSet, BoxQp, BoxQpSolver, ClarabelQp, DualActiveSet, QpInfo, SolveStatus};

use crate::condense::{Condenser, Weights};
use crate::problem::Backend;
use crate::structured::StructuredInverse;

/// The box QP's solver, without the terminal constraint.
pub(crate) enum Solver<const N: usize> {
    /// Any backend, solving the QP as built.
    Generic(Box<dyn BoxQpSolver + Send>),
    /// The dual active set with `H⁻¹ = (I ⊗ M) K⁻¹ (I ⊗ M)`, valid for
    /// R = 0 (then `K` is the whole Hessian in joint-acceleration
    /// coordinates and constant): `K⁻¹` (column-major) is computed once at
    /// set-up instead of inverting `H` every step.
    Structured { dual: Box<DualActiveSet>, k_inverse: Vec<f64> },
    /// The dual active set with `H⁻¹` written from the Hessian's Kronecker
    /// structure ([`StructuredInverse`]) instead of inverted: for `R` or a
    /// rate weight, with weights equal on every joint, when the dual active
    /// set is asked for.
    Kronecker { dual: Box<DualActiveSet>, inverse: Box<StructuredInverse<N>> },
}

impl<const N: usize> Solver<N> {
    /// The solver `backend` names for the condensed QP of `condenser` with
    /// `weights`, each solve capped at `cap` iterations. [`Backend::Auto`] takes the
    /// structured dual active set when the weights allow it (no R and no
    /// rate term: then `H = D K D` exactly), the primal active set
    /// otherwise. [`Backend::DualActiveSet`] with `R` or a rate weight
    /// writes `H⁻¹` from its structure when the weights are equal on every
    /// joint, and inverts `H` otherwise.
    pub(crate) fn new(backend: Backend, condenser: &Condenser<N>, weights: &Weights<N>, cap: usize) -> Self {
        let m = condenser.dim();
        let r_zero = weights.r.iter().chain(weights.rate.iter()).all(|r| *r == 0.0);
        match backend {
            Backend::ActiveSet => Solver::Generic(Box::new(ActiveSet::new(m, cap))),
            Backend::Auto if !r_zero => Solver::Generic(Box::new(ActiveSet::new(m, cap))),
            Backend::Auto | Backend::DualActiveSet => {
                let mut k_inverse = vec![0.0; m * m];
                let kronecker = (!r_zero && weights.terminal.is_none())
                    .then(|| StructuredInverse::new(condenser.horizon(), condenser.period(), weights))
                    .flatten();
                if r_zero && SpdInverse::new(m).invert(&condenser.k_matrix(), &mut k_inverse) {
                    Solver::Structured { dual: Box::new(DualActiveSet::new(m, cap)), k_inverse }
                } else if let Some(inverse) = kronecker {
                    Solver::Kronecker { dual: Box::new(DualActiveSet::new(m, cap)), inverse: Box::new(inverse) }
                } else {
                    Solver::Generic(Box::new(DualActiveSet::new(m, cap)))
                }
            }
            Backend::Clarabel => Solver::Generic(Box::new(ClarabelQp::new(cap))),
        }
    }

    /// Solves the equilibrated `qp` (`x = D z`, `D = diag(scale)`) into `z`
    /// (warm start in, solution out); `mass_inverse` is the `M⁻¹` the QP was
    /// condensed with (for the Kronecker inverse) and `mass` gives `M(q)` for
    /// the structured inverse of R = 0.
    pub(crate) fn solve(
        &mut self,
        qp: &BoxQp,
        scale: &[f64],
        z: &mut [f64],
        mass_inverse: &Matrix<N>,
        mass: impl FnOnce() -> Matrix<N>,
    ) -> QpInfo {
        match self {
            Solver::Generic(solver) => solver.solve(qp, z),
            Solver::Structured { dual, k_inverse } => {
                let mass = mass();
                dual.solve_with_inverse(qp, |s| structured_inverse(k_inverse, &mass, scale, s), z)
            }
            // A mass matrix the structure cannot take: H inverted as built.
            Solver::Kronecker { dual, inverse } => {
                if inverse.factor(mass_inverse) {
                    dual.solve_with_inverse(qp, |s| inverse.write_inverse(scale, s), z)
                } else {
                    dual.solve(qp, z)
                }
            }
        }
    }
}

/// The step report's status of a solve.
pub(crate) fn report_status(status: SolveStatus) -> QpStatus {
    match status {
        SolveStatus::Optimal => QpStatus::Optimal,
        SolveStatus::MaxIterations => QpStatus::MaxIterations,
        SolveStatus::Failed => QpStatus::Failed,
    }
}

/// `S_z = D⁻¹ (I ⊗ M) K⁻¹ (I ⊗ M) D⁻¹`, the inverse of the equilibrated
/// Hessian `D H D` (`x = D z`, `D = diag(scale)`) when `H = (I ⊗ M⁻¹) K
/// (I ⊗ M⁻¹)`; column-major into `out`, block by block (`N x N`).
fn structured_inverse<const N: usize>(k_inverse: &[f64], mass: &Matrix<N>, scale: &[f64], out: &mut [f64]) {
    let m = scale.len();
    let z = m / N;
    for bk in 0..z {
        for bj in 0..=bk {
            let block = Matrix::<N>::from_fn(|r, c| k_inverse[(bk * N + c) * m + bj * N + r]);
            let b = mass * block * mass;
            for c in 0..N {
                let col = bk * N + c;
                for r in 0..N {
                    let row = bj * N + r;
                    let v = b[(r, c)] / (scale[row] * scale[col]);
                    out[col * m + row] = v;
                    out[row * m + col] = v;
                }
            }
        }
    }
}
