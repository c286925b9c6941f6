//! The condensed QP solved on the structure of its Hessian: the
//! dual active set on `H⁻¹` as an operator ([`StructuredInverse`]), so that
//! neither `H` nor `H⁻¹` is formed; with a terminal constraint, the same
//! multiplier search as the dense path ([`MultiplierSearch`]), whose box QP
//! of multiplier `μ` is the structured one with the terminal weight scaled
//! by `1 + μ` (the constraint's penalty `μ/2 |Lᵀ(G U + r)|²` is `μ/2 (G U
//! + r)ᵀ P (G U + r)`, the terminal cost's own form).

use cesmpc_model::{Matrix, Vector};
use cesmpc_qp::{BoxQpSolver, Budget, DualActiveSet, MultiplierSearch, QpInfo, SolveStatus};

use crate::condense::Weights;
use crate::structured::StructuredInverse;

/// The condensed box QP of [`crate::Condenser`], `min 1/2 Uᵀ H U + fᵀ U`
/// over `|U| <= limit`, solved on the structure of `H` (weights equal on
/// every joint, `R` or a rate weight set): in torques (no equilibration),
/// exactly (the dual active set), allocation-free after construction.
///
/// Per step: write `f` into [`StructuredQp::linear_term`] (e.g. with
/// [`crate::Condenser::linear`]), [`StructuredQp::prepare`] with the
/// limits and the step's `M⁻¹`, then [`StructuredQp::solve`] (or
/// [`StructuredQp::solve_terminal`] with the terminal constraint).
///
/// ```
/// use cesmpc_model::{Matrix, Vector};
/// use cesmpc_mpc::{StructuredQp, Weights};
///
/// let weights = Weights::new(Vector::<2>::repeat(10.0), Vector::<2>::zeros(), Vector::<2>::repeat(1e-8));
/// let mut qp = StructuredQp::<2>::new(10, 0.002, &weights, 200).expect("equal weights, R > 0");
/// qp.linear_term().fill(-1.0);
/// assert!(qp.prepare(&Vector::<2>::new(10.0, 1.0), &Matrix::<2>::identity()));
/// let mut u = vec![0.0; 20];
/// let info = qp.solve(&mut u);
/// assert_eq!(info.status, cesmpc_mpc::qp::SolveStatus::Optimal);
/// assert!(u.iter().enumerate().all(|(i, u)| u.abs() <= [10.0, 1.0][i % 2]));
/// ```
pub struct StructuredQp<const N: usize> {
    inverse: StructuredInverse<N>,
    dual: DualActiveSet,
    /// `f`, written by the caller each step.
    f: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// The terminal search's `f + μ Gᵀ P r` and `Gᵀ P r`.
    shifted: Vec<f64>,
    gradient: Vec<f64>,
    /// `diag(H)` and its square roots (the violations' weights).
    diagonal: Vec<f64>,
    priority: Vec<f64>,
    search: MultiplierSearch,
}

/// A failed solve's info.
pub(crate) const FAILED: QpInfo = QpInfo { status: SolveStatus::Failed, iterations: 0 };

impl<const N: usize> StructuredQp<N> {
    /// The solver for horizon `Z`, period `T` (s) and `weights` (with their
    /// terminal weight, if any), `cap` working-set changes per box-QP
    /// solve; `None` where [`StructuredInverse::new`] does not apply.
    pub fn new(horizon: usize, period: f64, weights: &Weights<N>, cap: usize) -> Option<Self> {
        let inverse = StructuredInverse::new(horizon, period, weights)?;
        let m = inverse.dim();
        Some(Self {
            inverse,
            dual: DualActiveSet::new(m, cap),
            f: vec![0.0; m],
            lower: vec![0.0; m],
            upper: vec![0.0; m],
            shifted: vec![0.0; m],
            gradient: vec![0.0; m],
            diagonal: vec![0.0; m],
            priority: vec![1.0; m],
            search: MultiplierSearch::new(m),
        })
    }

    /// Number of variables `N Z`.
    pub fn dim(&self) -> usize {
        self.f.len()
    }

    /// Shares `budget` ([`Budget`]) with the dual active set: its
    /// working-set changes over every solve take from it. Returns `true`.
    pub fn set_budget(&mut self, budget: Budget) -> bool {
        self.dual.set_budget(budget)
    }

    /// The linear term `f` (`N Z`), for the caller to write.
    pub fn linear_term(&mut self) -> &mut [f64] {
        &mut self.f
    }

    /// Prepares a step: the box `|U| <= limit` (N m), `H⁻¹` for the step's
    /// `M⁻¹` (symmetric positive definite) and `diag(H)` (the dual active
    /// set weighs the violations by its square roots, as the equilibrated
    /// dense path sees them); `false` when the structure cannot take `M⁻¹`.
    pub fn prepare(&mut self, limit: &Vector<N>, mass_inverse: &Matrix<N>) -> bool {
        for (i, (l, u)) in self.lower.iter_mut().zip(self.upper.iter_mut()).enumerate() {
            (*l, *u) = (-limit[i % N], limit[i % N]);
        }
        if !self.inverse.factor(mass_inverse) {
            return false;
        }
        self.inverse.diagonal(&mut self.diagonal);
        for (p, d) in self.priority.iter_mut().zip(&self.diagonal) {
            *p = d.sqrt();
        }
        true
    }

    /// The structured `H⁻¹` of the last [`StructuredQp::prepare`], for a
    /// solver of the same QP with more constraints.
    pub(crate) fn inverse_mut(&mut self) -> &mut StructuredInverse<N> {
        &mut self.inverse
    }

    /// Solves the box QP warm-started from `u` (`N Z` torques, step after
    /// step; the solution on exit, within the box).
    pub fn solve(&mut self, u: &mut [f64]) -> QpInfo {
        self.dual.solve_operator(&mut self.inverse, (&self.f, &self.priority), &self.lower, &self.upper, u)
    }

    /// Solves the box QP with the soft terminal constraint `|Lᵀ(G U + r)|
    /// <= 1 + ξ`, penalty `ρ ξ` with `ρ = penalty (1 + max_i |f_i| /
    /// sqrt(H_ii))` (the penalty relative to the equilibrated QP, as the
    /// dense path's), for the terminal offset `r` (`[q; q']`, `2N`),
    /// warm-started from `u`. Returns the info and the relaxation `ξ`
    /// (0 without a terminal weight, which makes this [`StructuredQp::solve`]).
    pub fn solve_terminal(&mut self, offset: &[f64], penalty: f64, u: &mut [f64]) -> (QpInfo, f64) {
        let info = self.solve(u);
        let Some(r0) = self.inverse.terminal_radius(u, offset) else { return (info, 0.0) };
        let f_max = self.f.iter().zip(&self.diagonal).map(|(f, h)| f.abs() / h.sqrt()).fold(0.0, f64::max);
        let rho = penalty * (1.0 + f_max);
        self.inverse.terminal_gradient(offset, &mut self.gradient);
        let Self { inverse, dual, f, lower, upper, shifted, gradient, priority, search, .. } = self;
        search.run(r0, rho, info, u, |mu, u| {
            if !inverse.scale_terminal(1.0 + mu) {
                return (f64::NAN, FAILED);
            }
            for ((s, f), g) in shifted.iter_mut().zip(f.iter()).zip(gradient.iter()) {
                *s = f + mu * g;
            }
            let info = dual.solve_operator(inverse, (shifted, priority), lower, upper, u);
            (inverse.terminal_radius(u, offset).unwrap_or(f64::NAN), info)
        })
    }
}
