//! The dual mode at run time (paper section 3.3, ERRATA 11-12): the
//! deviation from the corrected reference and its terminal value, the
//! local law, and the box QP with the terminal constraint.

use cesmpc_control::ReferenceSample;
use cesmpc_model::{Dynamics, InvalidParameter, TaylorStep, Vector};
use cesmpc_qp::{BoxQp, Budget, ClarabelTerminalQp, QpInfo, TerminalConstrainedQp};
use faer::MatRef;
use nalgebra::{DMatrix, DVector};

use crate::condense::Condenser;
use crate::problem::{Backend, DualMode, TerminalPolicy};
use crate::state_limits::TerminalRows;
use crate::structured_qp::{FAILED, StructuredQp};

/// The dual mode's ingredients and work data, allocated once.
pub(crate) struct DualState {
    /// Terminal weight `P`.
    p: DMatrix<f64>,
    /// `Lᵀ` with `P = L Lᵀ`, so that `δᵀPδ = |Lᵀδ|²`.
    lt: DMatrix<f64>,
    /// Local gain `H`.
    gain: DMatrix<f64>,
    /// Exact-penalty weight of the relaxation, relative to the equilibrated QP.
    penalty: f64,
    /// How the ingredients are used.
    pub(crate) policy: TerminalPolicy,
    /// `δ(h+Z) = G_Z U + r_Z`: `G_Z`.
    g: DMatrix<f64>,
    /// `r_Z`.
    r: DVector<f64>,
    /// The constraint rows `Lᵀ G_Z` (scaled in place to the equilibrated QP).
    rows: DMatrix<f64>,
    /// The constraint offset `Lᵀ r_Z`.
    offset: DVector<f64>,
    /// `δ(h)` at the current sample.
    delta: Vec<f64>,
    /// `None` on the operator path, where [`StructuredQp::solve_terminal`]
    /// solves the constrained QP.
    solver: Option<ConeSolver>,
}

/// The solver of the box QP with the terminal constraint.
enum ConeSolver {
    /// The primal active set with the multiplier search (exact, allocation-free).
    ActiveSet(Box<TerminalConstrainedQp>),
    /// Clarabel's second-order cone (when the backend is Clarabel).
    Clarabel(Box<ClarabelTerminalQp>),
}

impl DualState {
    /// The run-time state of `dual` for `n` joints and `m = N Z` torques,
    /// with the cone solved by Clarabel when `backend` is Clarabel, by the
    /// structured QP when `operator` (nothing dense is allocated then) and by
    /// the active set otherwise, `cap` iterations per solve.
    ///
    /// # Errors
    /// [`InvalidParameter`] when `P` has no Cholesky factor.
    pub(crate) fn new(
        dual: &DualMode,
        n: usize,
        m: usize,
        (backend, operator): (Backend, bool),
        cap: usize,
    ) -> Result<Self, InvalidParameter> {
        let Some(cholesky) = dual.p.clone().cholesky() else {
            return Err(InvalidParameter::new(
                "dual_mode.p",
                dual.p.nrows() as f64,
                "must be symmetric positive definite",
            ));
        };
        Ok(Self {
            p: dual.p.clone(),
            lt: cholesky.l().transpose(),
            gain: dual.h.clone(),
            penalty: dual.penalty,
            policy: dual.policy,
            g: DMatrix::zeros(2 * n, m),
            r: DVector::zeros(2 * n),
            rows: DMatrix::zeros(2 * n, m),
            offset: DVector::zeros(2 * n),
            delta: vec![0.0; 2 * n],
            solver: match backend {
                _ if operator => None,
                Backend::Clarabel => Some(ConeSolver::Clarabel(Box::new(ClarabelTerminalQp::new(cap)))),
                _ => Some(ConeSolver::ActiveSet(Box::new(TerminalConstrainedQp::new(m, cap)))),
            },
        })
    }

    /// Shares the step's `budget` with the cone's solver; `false` where it
    /// cannot be bounded so (Clarabel).
    pub(crate) fn set_budget(&mut self, budget: Budget) -> bool {
        match &mut self.solver {
            Some(ConeSolver::ActiveSet(cone)) => {
                cone.set_budget(budget);
                true
            }
            Some(ConeSolver::Clarabel(_)) => false,
            None => true,
        }
    }

    /// Sets `δ(h) = x - x_rc(h)` (eq. 13: the sample's reference plus the
    /// synchronisation offset, at the sample's velocity) and returns the
    /// terminal value `V = δᵀPδ` (`<= 1`: inside `Ω`).
    pub(crate) fn deviation<const N: usize, const D: usize>(
        &mut self,
        q: &Vector<N>,
        qd: &Vector<N>,
        sample: &ReferenceSample<N, D>,
        offset: &Vector<N>,
    ) -> f64 {
        for i in 0..N {
            self.delta[i] = q[i] - (sample.q[i] + offset[i]);
            self.delta[N + i] = qd[i] - sample.qd[i];
        }
        quadratic_form(&self.p, &self.delta)
    }

    /// The local law (ERRATA 12) `τ = M (q''_rc + H δ) + C q' + G - τ_d` at
    /// the last [`DualState::deviation`], if it is within the torque limits.
    pub(crate) fn local_law<R: Dynamics<N>, const N: usize>(
        &self,
        model: &R,
        (q, qd): (&Vector<N>, &Vector<N>),
        qdd_ref: &Vector<N>,
        disturbance: &Vector<N>,
        limit: &Vector<N>,
    ) -> Option<Vector<N>> {
        let tau = model.inverse_dynamics(q, qd, &self.local_acceleration(qdd_ref)) - disturbance;
        tau.iter().zip(limit.iter()).all(|(t, l)| t.abs() <= *l).then_some(tau)
    }

    /// The local law's joint acceleration `q''_rc + H δ` at the last
    /// [`DualState::deviation`].
    pub(crate) fn local_acceleration<const N: usize>(&self, qdd_ref: &Vector<N>) -> Vector<N> {
        qdd_ref + Vector::<N>::from_fn(|j, _| (0..2 * N).map(|c| self.gain[(j, c)] * self.delta[c]).sum::<f64>())
    }

    /// Sets the terminal constraint `|Lᵀ δ(h+Z)| <= 1 (+ ξ)` of the built
    /// QP, `δ(h+Z) = G_Z U + r_Z`, for the Taylor `step` at `(q, q')` and
    /// the last target of the horizon.
    pub(crate) fn constrain<const N: usize>(
        &mut self,
        condenser: &Condenser<N>,
        step: &TaylorStep<N>,
        (q, qd): (&Vector<N>, &Vector<N>),
        last: &(Vector<N>, Vector<N>),
    ) {
        condenser.terminal_map(step, q, qd, last, &mut self.g, &mut self.r);
        self.rows.gemm(1.0, &self.lt, &self.g, 0.0);
        self.offset.gemv(1.0, &self.lt, &self.r, 0.0);
    }

    /// Solves the QP of `structured` (its `f` and step prepared) with the
    /// terminal constraint `|Lᵀ δ(h+Z)| <= 1 (+ ξ)` for the Taylor `step` at
    /// `(q, q')` and the last target of the horizon, warm-started from the
    /// torques `u`. Returns the info and the relaxation `ξ`.
    pub(crate) fn solve_structured<const N: usize>(
        &mut self,
        structured: &mut StructuredQp<N>,
        condenser: &Condenser<N>,
        step: &TaylorStep<N>,
        (q, qd): (&Vector<N>, &Vector<N>),
        last: &(Vector<N>, Vector<N>),
        u: &mut [f64],
    ) -> (QpInfo, f64) {
        condenser.terminal_offset(step, q, qd, last, self.r.as_mut_slice());
        structured.solve_terminal(self.r.as_slice(), self.penalty, u)
    }

    /// Solves the equilibrated QP (`x = D z`, `D = diag(scale)`) with the
    /// terminal constraint into `z`; `plain` solves it without the
    /// constraint (the active set starts from that solution). Returns the
    /// info and the relaxation `ξ`.
    pub(crate) fn solve(
        &mut self,
        qp: &BoxQp,
        scale: &[f64],
        z: &mut [f64],
        plain: impl FnOnce(&BoxQp, &[f64], &mut [f64]) -> QpInfo,
    ) -> (QpInfo, f64) {
        let rho = self.scale_rows(qp, scale);
        let rows = MatRef::from_column_major_slice(self.rows.as_slice(), self.rows.nrows(), self.rows.ncols());
        let offset = self.offset.as_slice();
        match &mut self.solver {
            Some(ConeSolver::ActiveSet(cone)) => {
                let info = plain(qp, scale, z);
                cone.solve_from(qp, rows, offset, rho, z, info)
            }
            Some(ConeSolver::Clarabel(cone)) => cone.solve(qp, rows, offset, rho, z),
            None => (FAILED, f64::NAN),
        }
    }
}

impl DualState {
    /// Scales the constraint rows in place to the equilibrated QP `qp`
    /// (`x = D z`, `D = diag(scale)`) and returns the penalty `ρ = penalty
    /// (1 + |f|∞)` of its relaxation.
    fn scale_rows(&mut self, qp: &BoxQp, scale: &[f64]) -> f64 {
        for (j, s) in scale.iter().enumerate() {
            self.rows.column_mut(j).scale_mut(*s);
        }
        let f_max = (0..qp.dim()).map(|i| qp.f[i].abs()).fold(0.0, f64::max);
        self.penalty * (1.0 + f_max)
    }

    /// The terminal constraint of the last [`DualState::constrain`] in the
    /// equilibrated QP `qp` (scale `scale`), for a solver of its own.
    pub(crate) fn scaled_cone(&mut self, qp: &BoxQp, scale: &[f64]) -> TerminalRows<'_> {
        let rho = self.scale_rows(qp, scale);
        TerminalRows { rows: self.rows.as_slice(), offset: self.offset.as_slice(), rho }
    }
}

/// `xᵀ P x` without allocation.
fn quadratic_form(p: &DMatrix<f64>, x: &[f64]) -> f64 {
    let mut v = 0.0;
    for (j, xj) in x.iter().enumerate() {
        for (i, xi) in x.iter().enumerate() {
            v += xi * p[(i, j)] * xj;
        }
    }
    v
}
