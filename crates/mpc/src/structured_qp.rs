//! The condensed QP solved on the structure of its Hessian (issue 23): the
//! dual active set on `H⁻¹` as an operator ([`StructuredInverse`]), so that
//! neither `H` nor `H⁻¹` is formed; with a terminal constraint, the same
//! multiplier search as the dense path ([`MultiplierSearch`]), whose box QP
//! of multiplier `μ` is the structured one with the terminal weight scaled
//! by `1 + μ` (the constraint's penalty `μ/2 |Lᵀ(G U + r)|²` is `μ/2 (G U
//! + r)ᵀ P (G U + r)`, the terminal cost's own form).

use cesmpc_model::{Matrix, Vector};
use cesmpc_qp::{DualActiveSet, MultiplierSearch, QpInfo, SolveStatus};

use crate::condense::Weights;
use crate::structured::StructuredInverse;

/// The box QP `min 1/2 Uᵀ H U + fᵀ U`, `|U| <= limit`, on the structure of
/// `H`, in torques (unscaled), with its buffers: allocation-free after
/// construction.
pub(crate) struct StructuredQp<const N: usize> {
    inverse: StructuredInverse<N>,
    dual: DualActiveSet,
    /// `f`, written by the caller each step.
    f: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// The terminal search's `f + μ Gᵀ P r`, `Gᵀ P r` and `diag(H)`.
    shifted: Vec<f64>,
    gradient: Vec<f64>,
    diagonal: Vec<f64>,
    search: MultiplierSearch,
}

/// A failed solve's info.
pub(crate) const FAILED: QpInfo = QpInfo { status: SolveStatus::Failed, iterations: 0 };

impl<const N: usize> StructuredQp<N> {
    /// The solver for horizon `Z`, period `T` and `weights` (with their
    /// terminal weight, if any), `cap` working-set changes per box-QP
    /// solve; `None` where [`StructuredInverse::new`] does not apply.
    pub(crate) fn new(horizon: usize, period: f64, weights: &Weights<N>, cap: usize) -> Option<Self> {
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
            search: MultiplierSearch::new(m),
        })
    }

    /// The linear term `f` (`N Z`), for the caller to write.
    pub(crate) fn linear_term(&mut self) -> &mut [f64] {
        &mut self.f
    }

    /// Prepares a step: the box `|U| <= limit` and `H⁻¹` for the step's
    /// `M⁻¹`; `false` when the structure cannot take `M⁻¹`.
    pub(crate) fn prepare(&mut self, limit: &Vector<N>, mass_inverse: &Matrix<N>) -> bool {
        for (i, (l, u)) in self.lower.iter_mut().zip(self.upper.iter_mut()).enumerate() {
            (*l, *u) = (-limit[i % N], limit[i % N]);
        }
        self.inverse.factor(mass_inverse)
    }

    /// Solves the box QP warm-started from `u` (the solution on exit, within
    /// the box).
    pub(crate) fn solve(&mut self, u: &mut [f64]) -> QpInfo {
        self.dual.solve_operator(&mut self.inverse, &self.f, &self.lower, &self.upper, u)
    }

    /// Solves the box QP with the soft terminal constraint `|Lᵀ(G U + r)|
    /// <= 1 + ξ`, penalty `ρ ξ` with `ρ = penalty (1 + max_i |f_i| /
    /// sqrt(H_ii))` (the penalty relative to the equilibrated QP, as the
    /// dense path's), for the terminal offset `r` (`[q; q']`, `2N`),
    /// warm-started from `u`. Returns the info and the relaxation `ξ`.
    pub(crate) fn solve_terminal(&mut self, offset: &[f64], penalty: f64, u: &mut [f64]) -> (QpInfo, f64) {
        let info = self.solve(u);
        let Some(r0) = self.inverse.terminal_radius(u, offset) else { return (info, 0.0) };
        self.inverse.diagonal(&mut self.diagonal);
        let f_max = self.f.iter().zip(&self.diagonal).map(|(f, h)| f.abs() / h.sqrt()).fold(0.0, f64::max);
        let rho = penalty * (1.0 + f_max);
        self.inverse.terminal_gradient(offset, &mut self.gradient);
        let Self { inverse, dual, f, lower, upper, shifted, gradient, search, .. } = self;
        search.run(r0, rho, info, u, |mu, u| {
            if !inverse.scale_terminal(1.0 + mu) {
                return (f64::NAN, FAILED);
            }
            for ((s, f), g) in shifted.iter_mut().zip(f.iter()).zip(gradient.iter()) {
                *s = f + mu * g;
            }
            let info = dual.solve_operator(inverse, shifted, lower, upper, u);
            (inverse.terminal_radius(u, offset).unwrap_or(f64::NAN), info)
        })
    }
}
