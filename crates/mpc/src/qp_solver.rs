//! The single mode's QP solver: a backend of `cesmpc-qp` chosen by the
//! settings, or the dual active set on the structured inverse of the
//! Hessian (in closed form when R = 0, as an operator otherwise).

use cesmpc_model::Matrix;
use cesmpc_qp::kernels::SpdInverse;
use cesmpc_qp::{ActiveSet, BoxQp, BoxQpSolver, Budget, ClarabelQp, DualActiveSet, QpInfo, SolveStatus};

use crate::condense::{Condenser, Weights};
use crate::problem::Backend;
use crate::structured_qp::StructuredQp;

/// The box QP's solver, without the terminal constraint.
pub(crate) enum Solver<const N: usize> {
    /// Any backend, solving the QP as built.
    Generic(Box<dyn BoxQpSolver + Send>),
    /// The dual active set with `H⁻¹ = (I ⊗ M) K⁻¹ (I ⊗ M)`, valid for
    /// R = 0 (then `K` is the whole Hessian in joint-acceleration
    /// coordinates and constant): `K⁻¹` (column-major) is computed once at
    /// set-up instead of inverting `H` every step.
    Structured { dual: Box<DualActiveSet>, k_inverse: Vec<f64> },
    /// The dual active set on `H⁻¹` applied from the Hessian's Kronecker
    /// structure ([`StructuredQp`]): for `R` or a rate weight, with weights
    /// equal on every joint, when the dual active set is asked for. Neither
    /// `H` nor `H⁻¹` is formed: the controller writes only `f`.
    Operator(Box<StructuredQp<N>>),
}

impl<const N: usize> Solver<N> {
    /// The solver `backend` names for the condensed QP of `condenser` with
    /// `weights`, each solve capped at `cap` iterations. [`Backend::Auto`]
    /// takes the dual active set on the Hessian's structure when the
    /// weights allow it (no R and no rate term: `H⁻¹ = D⁻¹ K⁻¹ D⁻¹` in closed
    /// form; `R` or a rate weight equal on every joint: the operator of
    /// [`StructuredQp`]), the primal active set otherwise (weights that
    /// differ between joints). [`Backend::DualActiveSet`] with `R` or a rate weight
    /// solves on the operator `H⁻¹` of the Hessian's structure when the
    /// weights are equal on every joint, and inverts `H` otherwise. Off
    /// the operator path, `condenser` is made to keep `K`
    /// ([`Condenser::prepare_hessian`]): those paths build `H` every step.
    pub(crate) fn new(backend: Backend, condenser: &mut Condenser<N>, weights: &Weights<N>, cap: usize) -> Self {
        let m = condenser.dim();
        let r_zero = weights.r.iter().chain(weights.rate.iter()).all(|r| *r == 0.0);
        let operator = match backend {
            Backend::Auto | Backend::DualActiveSet if !r_zero => {
                StructuredQp::new(condenser.horizon(), condenser.period(), weights, cap)
            }
            _ => None,
        };
        if let Some(operator) = operator {
            return Solver::Operator(Box::new(operator));
        }
        // Every other path builds the dense H (or, with R = 0, inverts K): K is kept.
        condenser.prepare_hessian();
        match backend {
            Backend::Auto | Backend::DualActiveSet if r_zero => {
                let mut k_inverse = vec![0.0; m * m];
                if SpdInverse::new(m).invert(&condenser.k_matrix(), &mut k_inverse) {
                    Solver::Structured { dual: Box::new(DualActiveSet::new(m, cap)), k_inverse }
                } else {
                    Solver::Generic(Box::new(DualActiveSet::new(m, cap)))
                }
            }
            Backend::ActiveSet | Backend::Auto => Solver::Generic(Box::new(ActiveSet::new(m, cap))),
            Backend::DualActiveSet => Solver::Generic(Box::new(DualActiveSet::new(m, cap))),
            Backend::Clarabel => Solver::Generic(Box::new(ClarabelQp::new(cap))),
        }
    }

    /// Solves the equilibrated `qp` (`x = D z`, `D = diag(scale)`) into `z`
    /// (warm start in, solution out); `mass` gives `M(q)` for the structured
    /// inverse of R = 0. The operator path does not take this route (see
    /// [`Solver::operator`]) and reports a failure here.
    pub(crate) fn solve(
        &mut self,
        qp: &BoxQp,
        scale: &[f64],
        z: &mut [f64],
        mass: impl FnOnce() -> Matrix<N>,
    ) -> QpInfo {
        match self {
            Solver::Generic(solver) => solver.solve(qp, z),
            Solver::Structured { dual, k_inverse } => {
                let mass = mass();
                dual.solve_with_inverse(qp, |s| structured_inverse(k_inverse, &mass, scale, s), z)
            }
            Solver::Operator(_) => QpInfo { status: SolveStatus::Failed, iterations: 0 },
        }
    }

    /// Shares the step's `budget` with the solver; `false` where it cannot
    /// be bounded so (Clarabel).
    pub(crate) fn set_budget(&mut self, budget: Budget) -> bool {
        match self {
            Solver::Generic(solver) => solver.set_budget(budget),
            Solver::Structured { dual, .. } => dual.set_budget(budget),
            Solver::Operator(operator) => operator.set_budget(budget),
        }
    }

    /// The operator path's solver, if this is it.
    pub(crate) fn operator(&mut self) -> Option<&mut StructuredQp<N>> {
        match self {
            Solver::Operator(operator) => Some(operator),
            _ => None,
        }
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
