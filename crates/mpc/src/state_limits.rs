//! The joint position and speed limits over the horizon as soft rows of
//! the condensed QP, and its solve by the dual method over rows.
//!
//! With the Taylor model frozen at the measured state (eq. 4-5) the
//! predicted joint positions and speeds are affine in the torques (the
//! condenser's `G`): for `i = 1..=Z`,
//!
//! $$ q(h+i) = q + iT\dot q + \tfrac{T^2 i^2}{2} a_0 + \sum_{j<i} T^2 (i - j - \tfrac12) M^{-1} \tau(h+j), $$
//! $$ \dot q(h+i) = \dot q + iT a_0 + \sum_{j<i} T M^{-1} \tau(h+j), $$
//!
//! with the drift `a_0 = M⁻¹(τ_d - C q' - G)`. Each joint's limits
//! `q_lower <= q(h+i) <= q_upper` and `|q'(h+i)| <= v` are one row each,
//! lower block-triangular in the horizon. The rows are soft with an exact
//! penalty ([`RowQp`]): the rows of one joint and one kind (position or
//! speed) share a slack `s`, the penalty is `ρ s + s²/2` with
//! `ρ = penalty (1 + |f|∞)` of the
//! equilibrated QP (as the terminal constraint's), so the solution is the
//! hard-constrained one whenever that exists and the multipliers stay
//! below `ρ`, and the QP is never infeasible. The rows are scaled to unit
//! norm in the equilibrated variables, so that rows and bounds compare by
//! the same measure.

use crate::StructuredInverse;
use cesmpc_model::{JointLimits, TaylorStep, Vector};
use cesmpc_qp::{BoxQp, Budget, MultiplierSearch, QpInfo, RowDualActiveSet, RowPenalty, RowQp, SolveStatus};
use faer::{Col, Mat};
use std::time::Instant;

/// Exact-penalty weight of the limit rows, relative to the equilibrated QP
/// (`ρ = LIMIT_PENALTY (1 + |f|∞)`).
pub const LIMIT_PENALTY: f64 = 1e4;

/// How many times the terminal constraint's exact-penalty weight the limit
/// rows' weight is at least, in the terminal and dual modes.
const LIMIT_PRIORITY: f64 = 100.0;

/// The quadratic weight `σ` of the slacks in the equilibrated QP, whose
/// Hessian has a unit diagonal, with rows of unit norm: the linear price
/// `ρ` dominates a violation up to `ρ / σ` units, so the groups trade
/// violations at that price, and `1/σ` in `H⁻¹` is of the size of its
/// other entries.
const LIMIT_SLACK_CURVATURE: f64 = 1.0;

/// The limit rows of a controller and their solver, allocated once.
pub(crate) struct LimitRows<const N: usize> {
    horizon: usize,
    period: f64,
    limits: JointLimits<N>,
    /// The kinds of rows, in their order.
    kinds: Vec<Kind>,
    qp: RowQp,
    solver: RowDualActiveSet,
    /// The terminal constraint's penalty terms at `μ`: `CᵀC` and `Cᵀc` in
    /// the equilibrated variables.
    ctc: Mat<f64>,
    ctv: Col<f64>,
    search: MultiplierSearch,
    /// The solution without the terminal constraint, while the search runs.
    without_terminal: Vec<f64>,
    /// The step's warm start (the last solution shifted), in torques.
    shifted: Vec<f64>,
    /// Whether the last step was solved with the rows.
    last_with_rows: bool,
    /// The objective of the last solve at its answer, penalties included.
    last_objective: f64,
    /// Each slack group's largest violation, for the objective.
    slacks: Vec<f64>,
    /// The step's budget, shared with `solver`.
    budget: Budget,
    /// When the last step's first solve had written `H⁻¹` (`None`: it
    /// stopped before, or there was none).
    inverted: Option<Instant>,
}

/// A kind of limit rows, `Z` rows per joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// `q_lower <= q(h+i) <= q_upper`, `i = 1..=Z`.
    Position,
    /// `|q'(h+i)| <= v`, `i = 1..=Z`.
    Speed,
    /// `|a_0 + M⁻¹ τ(h+i)| <= a`, `i = 0..Z-1` (the Taylor model's
    /// acceleration over each period).
    Acceleration,
    /// `|τ(h+i) - τ(h+i-1)| <= r T`, `i = 0..Z-1`, `τ(h-1)` the torque
    /// applied over the last period.
    TorqueRate,
}

/// The terminal constraint `|C z + c| <= 1 + ξ` in the equilibrated
/// variables, with its penalty.
#[derive(Clone, Copy)]
pub(crate) struct TerminalRows<'a> {
    /// `C` (`k x m`), column-major.
    pub(crate) rows: &'a [f64],
    /// `c`.
    pub(crate) offset: &'a [f64],
    /// The exact-penalty weight `ρ` of the relaxation.
    pub(crate) rho: f64,
}

impl TerminalRows<'_> {
    /// `|C z + c|`.
    fn radius(&self, z: &[f64]) -> f64 {
        let k = self.offset.len();
        let row = |r: usize| {
            self.offset[r] + self.rows.chunks_exact(k).zip(z).map(|(column, zj)| column[r] * zj).sum::<f64>()
        };
        (0..k).map(|r| row(r).powi(2)).sum::<f64>().sqrt()
    }

    /// The relaxation's penalty `ρ max(0, |C z + c| - 1)` at `z`.
    fn penalty(&self, z: &[f64]) -> f64 {
        self.rho * (self.radius(z) - 1.0).max(0.0)
    }
}

impl<const N: usize> LimitRows<N> {
    /// The rows of `limits` (positions and speeds; the torque box is the
    /// caller's) over `horizon` steps of `period`; `cap` iterations per
    /// solve.
    pub(crate) fn new(limits: JointLimits<N>, horizon: usize, period: f64, cap: usize) -> Self {
        let finite = |v: &Vector<N>| v.iter().any(|x| x.is_finite());
        let mut kinds = vec![Kind::Position, Kind::Speed];
        if finite(&limits.acceleration) {
            kinds.push(Kind::Acceleration);
        }
        if finite(&limits.torque_rate) {
            kinds.push(Kind::TorqueRate);
        }
        let m = N * horizon;
        let k = kinds.len() * N * horizon;
        // Row (kind, i, r) at kind * N Z + i * N + r; group kind * N + r.
        let group = (0..k).map(|row| (row / (N * horizon)) * N + row % N).collect();
        let groups = kinds.len() * N;
        let penalty = RowPenalty { linear: LIMIT_PENALTY, quadratic: LIMIT_SLACK_CURVATURE };
        Self {
            horizon,
            period,
            limits,
            kinds,
            qp: RowQp::zeros(m, group, groups, penalty),
            solver: RowDualActiveSet::new(m, k, groups, cap),
            ctc: Mat::zeros(m, m),
            ctv: Col::zeros(m),
            search: MultiplierSearch::new(m),
            without_terminal: vec![0.0; m],
            shifted: vec![0.0; m],
            last_with_rows: false,
            last_objective: f64::NAN,
            slacks: vec![0.0; groups],
            budget: Budget::unlimited(),
            inverted: None,
        }
    }

    /// Writes the rows for the Taylor `step` at `(q, q')` after the torque
    /// `previous` in the equilibrated variables (`τ = D z`, `D =
    /// diag(scale)`), each scaled to unit norm with its bounds.
    fn write_rows(
        &mut self,
        step: &TaylorStep<N>,
        (q, qd): (&Vector<N>, &Vector<N>),
        previous: &Vector<N>,
        scale: &[f64],
    ) {
        let (z, t) = (self.horizon, self.period);
        let minv = &step.mass_inverse;
        let l = &self.limits;
        for (index, kind) in self.kinds.iter().enumerate() {
            for i in 0..z {
                // Prediction i + 1 for the positions and speeds; torque i for
                // the accelerations and the torque rates.
                let n = (i + 1) as f64;
                let (free, lower, upper) = match kind {
                    Kind::Position => (q + qd * (n * t) + step.drift * (0.5 * t * t * n * n), l.lower, l.upper),
                    Kind::Speed => (qd + step.drift * (n * t), -l.velocity, l.velocity),
                    Kind::Acceleration => (step.drift, -l.acceleration, l.acceleration),
                    Kind::TorqueRate => {
                        let before = if i == 0 { -previous } else { Vector::zeros() };
                        (before, -l.torque_rate * t, l.torque_rate * t)
                    }
                };
                for r in 0..N {
                    let row = index * N * z + i * N + r;
                    let values = self.qp.rows_t.col_as_slice_mut(row);
                    values.fill(0.0);
                    match kind {
                        Kind::Position | Kind::Speed => {
                            for j in 0..=i {
                                let a = match kind {
                                    Kind::Position => t * t * (n - j as f64 - 0.5),
                                    _ => t,
                                };
                                for c in 0..N {
                                    values[j * N + c] = a * minv[(r, c)] * scale[j * N + c];
                                }
                            }
                        }
                        Kind::Acceleration => {
                            for c in 0..N {
                                values[i * N + c] = minv[(r, c)] * scale[i * N + c];
                            }
                        }
                        Kind::TorqueRate => {
                            values[i * N + r] = scale[i * N + r];
                            if i > 0 {
                                values[(i - 1) * N + r] = -scale[(i - 1) * N + r];
                            }
                        }
                    }
                    let norm = values.iter().map(|v| v * v).sum::<f64>().sqrt();
                    let unit = if norm > 0.0 { 1.0 / norm } else { 1.0 };
                    for v in values.iter_mut() {
                        *v *= unit;
                    }
                    // A row with no torque in it (never, for M⁻¹ > 0) cannot be
                    // changed by the controller: it does not bind.
                    let (lower, upper) =
                        if norm > 0.0 { (lower[r], upper[r]) } else { (f64::NEG_INFINITY, f64::INFINITY) };
                    self.qp.row_lower[row] = (lower - free[r]) * unit;
                    self.qp.row_upper[row] = (upper - free[r]) * unit;
                }
            }
        }
    }

    /// Solves the equilibrated box QP `qp` (scale `scale`) with the limit
    /// rows of the Taylor `step` at `(q, q')` and, if given, the terminal
    /// constraint, warm-started from `z` (which receives the solution).
    /// With `structure`, the Hessian's inverse (prepared for this step) is
    /// taken from it instead of inverting `qp.h`: the terminal search's
    /// `H + μ CᵀC` is the Hessian with the terminal weight scaled by `σ = 1
    /// + μ`. With the terminal constraint, the rows' penalty is at least
    /// [`LIMIT_PRIORITY`] times its: where both cannot be met, the limits
    /// come first. Returns the info and the terminal relaxation `ξ` (NaN
    /// without the constraint). Where the multiplier search breaks down (a large
    /// multiplier makes `H + μ CᵀC` too ill-conditioned for the dual
    /// method), the solution without the terminal constraint, with status
    /// `MaxIterations` and `ξ` NaN. Keeps the objective at the answer, on
    /// every exit, for [`LimitRows::last_objective`].
    pub(crate) fn solve(
        &mut self,
        (qp, scale): (&BoxQp, &[f64]),
        step: &TaylorStep<N>,
        (state, previous): ((&Vector<N>, &Vector<N>), &Vector<N>),
        terminal: Option<TerminalRows<'_>>,
        structure: Option<&mut StructuredInverse<N>>,
        z: &mut [f64],
    ) -> (QpInfo, f64) {
        let m = qp.dim();
        self.write_rows(step, state, previous, scale);
        let f_max = (0..m).map(|i| qp.f[i].abs()).fold(0.0, f64::max);
        // Where the limits and the terminal constraint cannot both be met,
        // the limits come first: their price is far above the terminal's.
        let terminal_rho = terminal.as_ref().map_or(0.0, |t| t.rho);
        let rho = (LIMIT_PENALTY * (1.0 + f_max)).max(LIMIT_PRIORITY * terminal_rho);
        self.qp.penalty = RowPenalty { linear: rho, quadratic: LIMIT_SLACK_CURVATURE };
        self.qp.h.copy_from(&qp.h);
        self.qp.f.copy_from(&qp.f);
        self.qp.lower.copy_from(&qp.lower);
        self.qp.upper.copy_from(&qp.upper);
        let mut structure = structure;
        // σ = 1: the Hessian as built (a box search may have left another).
        let info = solve_scaled(&mut self.solver, &self.qp, structure.as_deref_mut(), (1.0, scale), z);
        self.inverted = self.solver.inverted_at();
        let answer = match terminal {
            Some(terminal) => self.search_terminal((qp, scale), terminal, structure, info, z),
            None => (info, f64::NAN),
        };
        self.last_objective = qp.objective(z) + self.row_penalty(z) + terminal.map_or(0.0, |t| t.penalty(z));
        answer
    }

    /// The terminal constraint's multiplier search over the row QP, from
    /// its solution `z` without the constraint (`info`): the rest of
    /// [`LimitRows::solve`].
    fn search_terminal(
        &mut self,
        (qp, scale): (&BoxQp, &[f64]),
        terminal: TerminalRows<'_>,
        mut structure: Option<&mut StructuredInverse<N>>,
        info: QpInfo,
        z: &mut [f64],
    ) -> (QpInfo, f64) {
        let (m, k) = (qp.dim(), terminal.offset.len());
        let r0 = terminal.radius(z);
        if let Some(answer) = MultiplierSearch::settled(r0, info) {
            return answer;
        }
        if info.status == SolveStatus::MaxIterations && self.budget.exhausted() {
            // The search would stop at its first solve, which starts with
            // nothing left: its answer, without building CᵀC.
            return (info, (r0 - 1.0).max(0.0));
        }
        let column = |j: usize| &terminal.rows[j * k..(j + 1) * k];
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a * b).sum::<f64>();
        for j in 0..m {
            for i in 0..=j {
                let v = dot(column(i), column(j));
                self.ctc[(i, j)] = v;
                self.ctc[(j, i)] = v;
            }
            self.ctv[j] = dot(column(j), terminal.offset);
        }
        self.without_terminal[..m].copy_from_slice(&z[..m]);
        // The row QP's H and f become qp's (kept unchanged) plus the penalty at μ.
        let (row_qp, solver, ctc, ctv) = (&mut self.qp, &mut self.solver, &self.ctc, &self.ctv);
        let (info, relaxation) = self.search.run(r0, terminal.rho, info, z, |mu, z| {
            for j in 0..m {
                let (h, base, penalty) = (row_qp.h.col_as_slice_mut(j), qp.h.col_as_slice(j), ctc.col_as_slice(j));
                for ((h, b), p) in h.iter_mut().zip(base).zip(penalty) {
                    *h = b + mu * p;
                }
                row_qp.f[j] = qp.f[j] + mu * ctv[j];
            }
            // H + μ CᵀC is the Hessian with the terminal weight scaled by 1 + μ.
            let info = solve_scaled(solver, row_qp, structure.as_deref_mut(), (1.0 + mu, scale), z);
            (terminal.radius(z), info)
        });
        if info.status == SolveStatus::Failed {
            // A large multiplier makes H + μ CᵀC too ill-conditioned for the
            // dual method: the rows' solution without the terminal
            // constraint, which keeps the limits, is the step's answer.
            z[..m].copy_from_slice(&self.without_terminal[..m]);
            return (QpInfo { status: SolveStatus::MaxIterations, iterations: info.iterations }, f64::NAN);
        }
        (info, relaxation)
    }

    /// The rows' slack penalty at `z`: each group's largest violation `s`
    /// costs `ρ s + σ/2 s²` (the slack that is optimal for `z`).
    fn row_penalty(&mut self, z: &[f64]) -> f64 {
        let (qp, slack) = (&self.qp, &mut self.slacks);
        slack.fill(0.0);
        for (i, &g) in qp.group.iter().enumerate() {
            let value: f64 = qp.rows_t.col_as_slice(i).iter().zip(z).map(|(c, z)| c * z).sum();
            slack[g] = slack[g].max(qp.row_lower[i] - value).max(value - qp.row_upper[i]);
        }
        slack.iter().map(|s| qp.penalty.linear * s + qp.penalty.quadratic / 2.0 * s * s).sum()
    }

    /// When the last solve with the rows had written `H⁻¹` for its first
    /// QP ([`RowDualActiveSet::inverted_at`]).
    pub(crate) fn inverted_at(&self) -> Option<Instant> {
        self.inverted
    }

    /// Shares the step's `budget` with the row solver.
    pub(crate) fn set_budget(&mut self, budget: Budget) {
        self.budget = budget.clone();
        self.solver.set_budget(budget);
    }

    /// Whether the last step kept every row: it did not need them, or its
    /// answer with them has no slack (each group's largest violation at
    /// most `1e-9` in the equilibrated rows, of unit norm).
    pub(crate) fn kept_limits(&self) -> bool {
        !self.last_with_rows || self.slacks.iter().all(|s| *s <= 1e-9)
    }

    /// Keeps the step's warm start `u` (the last solution shifted).
    pub(crate) fn keep_shifted(&mut self, u: &[f64]) {
        self.shifted.copy_from_slice(u);
    }

    /// Replaces `u` (the relaxation's solution) by the kept warm start when
    /// the last step was solved with the rows.
    pub(crate) fn warm_start(&self, u: &mut [f64]) {
        if self.last_with_rows {
            u.copy_from_slice(&self.shifted);
        }
    }

    /// The objective of the last step's QP with the rows at its answer, if
    /// it was solved with them.
    pub(crate) fn last_objective(&self) -> Option<f64> {
        self.last_with_rows.then_some(self.last_objective)
    }

    /// The row QP of the last step, if it was solved with the rows.
    pub(crate) fn last_qp(&self) -> Option<&RowQp> {
        self.last_with_rows.then_some(&self.qp)
    }

    /// Records whether this step was solved with the rows.
    pub(crate) fn solved_with_rows(&mut self, with_rows: bool) {
        self.last_with_rows = with_rows;
    }

    /// Whether the last step was solved with the rows.
    pub(crate) fn last_with_rows(&self) -> bool {
        self.last_with_rows
    }

    /// Whether the nominal prediction of the sequence `u` from `(q, q')`,
    /// with `previous` the torque before it, leaves a kept limit (beyond
    /// rounding): [`LimitRows::excess`] above `1e-12`.
    pub(crate) fn violated(
        &self,
        step: &TaylorStep<N>,
        state: (&Vector<N>, &Vector<N>),
        previous: &Vector<N>,
        u: &[f64],
    ) -> bool {
        self.excess(step, state, previous, u) > 1e-12
    }

    /// How far the nominal prediction of the sequence `u` from `(q, q')`
    /// (the Taylor `step` frozen over the horizon), with `previous` the
    /// torque before it, goes beyond the kept position, speed, acceleration
    /// and torque-rate limits: the largest excess over the horizon, each
    /// relative to `1 + |limit|` (0 within them all).
    pub(crate) fn excess(
        &self,
        step: &TaylorStep<N>,
        (q, qd): (&Vector<N>, &Vector<N>),
        previous: &Vector<N>,
        u: &[f64],
    ) -> f64 {
        let t = self.period;
        let (mut position, mut speed, mut before) = (*q, *qd, *previous);
        let l = &self.limits;
        // An infinite limit is never exceeded (and a NaN prediction is).
        let side = |excess: f64, limit: f64| if limit.is_finite() { excess / (1.0 + limit.abs()) } else { 0.0 };
        let beyond = |v: f64, lower: f64, upper: f64| {
            if v.is_nan() {
                return f64::INFINITY;
            }
            side(lower - v, lower).max(side(v - upper, upper)).max(0.0)
        };
        let mut worst = 0.0_f64;
        for i in 0..self.horizon {
            let tau = Vector::<N>::from_column_slice(&u[i * N..(i + 1) * N]);
            let acceleration = step.drift + step.mass_inverse * tau;
            position += speed * t + acceleration * (0.5 * t * t);
            speed += acceleration * t;
            let rate = tau - before;
            before = tau;
            for r in 0..N {
                worst = worst
                    .max(beyond(position[r], l.lower[r], l.upper[r]))
                    .max(beyond(speed[r], -l.velocity[r], l.velocity[r]))
                    .max(beyond(acceleration[r], -l.acceleration[r], l.acceleration[r]))
                    .max(beyond(rate[r], -l.torque_rate[r] * t, l.torque_rate[r] * t));
            }
        }
        worst
    }

    /// Whether the local law's acceleration `qdd` held over one period from
    /// `(q, q')` keeps the next state and the acceleration within the
    /// limits (its torque's rate is not checked: the law's torque depends
    /// on the model's `M`, `C` and `G` at the state).
    pub(crate) fn admits(&self, q: &Vector<N>, qd: &Vector<N>, qdd: &Vector<N>) -> bool {
        let t = self.period;
        let l = &self.limits;
        l.contains(&(q + qd * t + qdd * (0.5 * t * t)), &(qd + qdd * t))
            && (0..N).all(|r| qdd[r].abs() <= l.acceleration[r])
    }
}

/// Solves the equilibrated row QP `qp` (scale `scale`) with `solver`,
/// warm-started from `z`: with `structure`, on its `H⁻¹` with the terminal
/// weight scaled by `sigma` (`qp.h` is not read), else by inverting `qp.h`.
fn solve_scaled<const N: usize>(
    solver: &mut RowDualActiveSet,
    qp: &RowQp,
    structure: Option<&mut StructuredInverse<N>>,
    (sigma, scale): (f64, &[f64]),
    z: &mut [f64],
) -> QpInfo {
    match structure {
        Some(inverse) => {
            let write = |s: &mut [f64], budget: &Budget| {
                inverse.scale_terminal(sigma) && inverse.write_equilibrated(scale, s, || budget.past_deadline())
            };
            solver.solve_with_inverse(qp, write, z)
        }
        None => solver.solve(qp, z),
    }
}
