//! The condensed predictive controller and its control step.

use std::time::Instant;

use cesmpc_contour::Synchronisation;
use cesmpc_control::{
    Breakdown, Controller, ControllerError, DualModeReport, JointState, Mode, QpReport, ReferenceWindow, ReportFields,
    Step, StepReport,
};
use cesmpc_model::{Dynamics, InvalidParameter, Kinematics, TaylorStep, Vector};
use cesmpc_qp::{BoxQp, QpInfo, ScaledSolve, SolveStatus};

use crate::condense::Condenser;
use crate::dual_mode::DualState;
use crate::problem::{MpcProblem, SolverSettings, TerminalPolicy};
use crate::qp_solver::{Solver, report_status};
use crate::state_limits::LimitRows;
use crate::structured_qp::FAILED;

/// The condensed predictive controller. With `λ > 0` it tracks the corrected
/// reference of eq. (13) (CES-MPC, single mode); with `λ = 0` it is the plain
/// MPC that tracks `x_r` (the ablation of the synchronisation term).
///
/// Per step: `ε = J⁺ T_c J e1` at the measured `q` and the tangent of the
/// current sample; the tangential offset `λ/(1+λ)(e1 - ε)` is held over the
/// horizon (ERRATA 7); the Taylor model is frozen at the measured state; the
/// QP is built, equilibrated and solved warm-started from the shifted
/// previous solution. The first torque is applied.
///
/// Fallback: if the solver fails, the controller returns its previous torque
/// (or the gravity torque at the first step), clamped to the limits, and logs
/// status 2. An iteration limit returns the solver's feasible iterate
/// (status 1). The torque is never NaN and always within the limits.
pub struct PredictiveController<R, const N: usize> {
    name: String,
    model: R,
    problem: MpcProblem<N>,
    solver_settings: SolverSettings,
    condenser: Condenser<N>,
    /// The dense QP, built at every step; `None` on the operator path,
    /// which builds only `f` (and allocates nothing of size `m x m` here).
    qp: Option<BoxQp>,
    solver: Solver<N>,
    scaled: ScaledSolve,
    u: Vec<f64>,
    targets: Vec<(Vector<N>, Vector<N>)>,
    last: Option<Vector<N>>,
    /// Estimated input disturbance torque `τ_d`, N m (zero unless set).
    disturbance: Vector<N>,
    /// The dual mode's ingredients and work data (`None`: single mode).
    dual: Option<DualState>,
    /// The position and speed rows and their solver (`None`: torque limits
    /// only).
    limit_rows: Option<LimitRows<N>>,
}

impl<R: Dynamics<N>, const N: usize> PredictiveController<R, N> {
    /// Builds the controller for `problem` on the controller's `model` of
    /// the arm; `name` is shown in tables (`ces-mpc`, `mpc`). Everything is
    /// validated and allocated here, once. With a dual mode, its `P` is the
    /// terminal weight (eq. 21).
    ///
    /// # Errors
    /// As [`MpcProblem::validate`] and [`SolverSettings::validate`].
    pub fn new(
        name: &str,
        model: R,
        problem: MpcProblem<N>,
        solver_settings: SolverSettings,
    ) -> Result<Self, InvalidParameter> {
        problem.validate()?;
        solver_settings.validate()?;
        let mut problem = problem;
        let m = N * problem.horizon;
        let cap = solver_settings.iteration_cap(m);
        if let Some(d) = &problem.dual_mode {
            problem.weights.terminal = Some(d.p.clone());
        }
        let mut condenser = Condenser::new(problem.horizon, problem.period, problem.weights.clone());
        // The limit rows are solved on the dense QP, whatever the backend.
        let limit_rows = problem
            .state_limits
            .filter(|l| l.has_state_limits() || l.has_rate_limits())
            .map(|l| LimitRows::new(l, problem.horizon, problem.period, cap));
        let mut solver = Solver::new(solver_settings.backend, &mut condenser, &problem.weights, cap);
        if limit_rows.is_some() {
            condenser.prepare_hessian();
        }
        let operator = solver.operator().is_some();
        let dual = match &problem.dual_mode {
            Some(d) => Some(DualState::new(d, N, m, (solver_settings.backend, operator), cap)?),
            None => None,
        };
        Ok(Self {
            name: name.to_owned(),
            model,
            condenser,
            // Its bounds are set from the current limits at every step.
            qp: (!operator || limit_rows.is_some()).then(|| BoxQp::zeros(m)),
            solver,
            scaled: ScaledSolve::new(m),
            u: vec![0.0; m],
            targets: vec![(Vector::<N>::zeros(), Vector::<N>::zeros()); problem.horizon],
            last: None,
            disturbance: Vector::zeros(),
            dual,
            limit_rows,
            problem,
            solver_settings,
        })
    }

    /// The problem as solved: with a dual mode, its `P` is also the terminal
    /// weight.
    pub fn problem(&self) -> &MpcProblem<N> {
        &self.problem
    }

    /// The solver settings.
    pub fn solver_settings(&self) -> &SolverSettings {
        &self.solver_settings
    }

    /// The QP the last step solved with the position and speed rows, in the
    /// equilibrated variables (torques `τ = D z`), when the last step needed
    /// them: `None` when its relaxation kept the limits or the problem has
    /// none. In the terminal mode its `H` and `f` hold the terminal
    /// penalty at the multiplier the search ended at. For exporting and
    /// benchmarking the constrained QPs against other solvers.
    pub fn last_row_qp(&self) -> Option<&cesmpc_qp::RowQp> {
        self.limit_rows.as_ref().and_then(|rows| rows.last_qp())
    }

    /// The objective of the QP the last step solved with the limit rows, at
    /// its answer, when it needed them (as [`Self::last_row_qp`]): in the
    /// equilibrated variables, `½ zᵀHz + fᵀz` of the QP without the terminal
    /// penalty, plus each slack group's `ρ s + σ/2 s²` at its largest
    /// violation, plus `ρ ξ` of the terminal constraint's relaxation `ξ`
    /// (terminal mode). Lower is better: it compares two solves of one
    /// step.
    pub fn last_row_objective(&self) -> Option<f64> {
        self.limit_rows.as_ref().and_then(|rows| rows.last_objective())
    }

    /// The previous torque (or the gravity torque before the first step),
    /// clamped to the limits.
    fn fallback(&self, q: &Vector<N>) -> Vector<N> {
        let tau = self.last.unwrap_or_else(|| self.model.gravity(q));
        tau.zip_map(&self.problem.torque_limit, |t, l| if t.is_finite() { t.clamp(-l, l) } else { 0.0 })
    }

    /// Builds the condensed QP at `(q, q')` for the current targets (with
    /// the terminal constraint in dual mode), solves it warm-started from
    /// `u` and leaves the sequence in `u`. Returns the info and the
    /// relaxation `ξ` (NaN in single mode).
    fn solve_qp(&mut self, q: &Vector<N>, qd: &Vector<N>) -> Result<(QpInfo, f64), ControllerError> {
        let mut step = TaylorStep::at(&self.model, q, qd, self.problem.period)?;
        step.drift += step.mass_inverse * self.disturbance;
        let previous = self.last.unwrap_or_else(|| self.fallback(q));
        if let Some(rows) = self.limit_rows.as_mut() {
            rows.keep_shifted(&self.u);
        }
        let (info, relaxation) = self.solve_torque_limited(&step, q, qd, &previous);
        // The QP without the limit rows is a relaxation: where its solution
        // keeps every row, it is the solution with them.
        match self.limit_rows.as_mut() {
            Some(rows) if info.status != SolveStatus::Failed && rows.violated(&step, (q, qd), &previous, &self.u) => {
                // After a step with the rows, their shifted solution is the
                // better warm start (its active rows and bounds), else the
                // relaxation's (the rows it violates).
                rows.warm_start(&mut self.u);
                let (with_rows, relaxation) = self.solve_with_rows(&step, q, qd, &previous);
                if let Some(rows) = self.limit_rows.as_mut() {
                    rows.solved_with_rows(with_rows.status != SolveStatus::Failed);
                }
                Ok((QpInfo { iterations: info.iterations + with_rows.iterations, ..with_rows }, relaxation))
            }
            Some(rows) => {
                rows.solved_with_rows(false);
                Ok((info, relaxation))
            }
            None => Ok((info, relaxation)),
        }
    }

    /// The QP with torque limits only (and the terminal constraint in dual
    /// mode) for the Taylor `step` at `(q, q')`, into `u`.
    fn solve_torque_limited(
        &mut self,
        step: &TaylorStep<N>,
        q: &Vector<N>,
        qd: &Vector<N>,
        previous: &Vector<N>,
    ) -> (QpInfo, f64) {
        if let Some(structured) = self.solver.operator() {
            // Only f is built; H is applied from its structure.
            let targets = &self.targets;
            self.condenser.linear(step, q, qd, |i| targets[i - 1], previous, structured.linear_term());
            if !structured.prepare(&self.problem.torque_limit, &step.mass_inverse) {
                return (FAILED, f64::NAN);
            }
            return match self.dual.as_mut() {
                Some(dual) => {
                    let last = &self.targets[self.problem.horizon - 1];
                    dual.solve_structured(structured, &self.condenser, step, (q, qd), last, &mut self.u)
                }
                None => (structured.solve(&mut self.u), f64::NAN),
            };
        }
        if !self.build_dense(step, q, qd, previous) {
            return (FAILED, f64::NAN);
        }
        let Some(dense) = self.qp.as_mut() else { return (FAILED, f64::NAN) };
        let (solver, model) = (&mut self.solver, &self.model);
        let mut plain = |qp: &BoxQp, scale: &[f64], z: &mut [f64]| solver.solve(qp, scale, z, || model.mass_matrix(q));
        match self.dual.as_mut() {
            Some(dual) => {
                dual.constrain(&self.condenser, step, (q, qd), &self.targets[self.problem.horizon - 1]);
                self.scaled.solve_with(dense, &mut self.u, |qp, scale, z| dual.solve(qp, scale, z, plain))
            }
            None => (self.scaled.solve_with(dense, &mut self.u, |qp, scale, z| plain(qp, scale, z)), f64::NAN),
        }
    }

    /// Builds the dense QP (torque bounds, `H`, `f`); `false` without one.
    fn build_dense(&mut self, step: &TaylorStep<N>, q: &Vector<N>, qd: &Vector<N>, previous: &Vector<N>) -> bool {
        let Some(dense) = self.qp.as_mut() else { return false };
        for i in 0..self.condenser.dim() {
            dense.upper[i] = self.problem.torque_limit[i % N];
            dense.lower[i] = -self.problem.torque_limit[i % N];
        }
        let targets = &self.targets;
        self.condenser.build(step, q, qd, |i| targets[i - 1], previous, dense);
        true
    }

    /// The QP with the limit rows as well, on the dense QP, into `u`.
    fn solve_with_rows(
        &mut self,
        step: &TaylorStep<N>,
        q: &Vector<N>,
        qd: &Vector<N>,
        previous: &Vector<N>,
    ) -> (QpInfo, f64) {
        // Built anew: the operator path built none, the dense one's was
        // equilibrated in place.
        if !self.build_dense(step, q, qd, previous) {
            return (FAILED, f64::NAN);
        }
        let (Some(dense), Some(rows)) = (self.qp.as_mut(), self.limit_rows.as_mut()) else {
            return (FAILED, f64::NAN);
        };
        let last = &self.targets[self.problem.horizon - 1];
        let (dual, condenser) = (&mut self.dual, &self.condenser);
        // The operator path has prepared H⁻¹ from its structure for this step.
        let structure = self.solver.operator().map(|operator| operator.inverse_mut());
        self.scaled.solve_with(dense, &mut self.u, |qp, scale, z| match dual.as_mut() {
            Some(dual) => {
                dual.constrain(condenser, step, (q, qd), last);
                let cone = dual.scaled_cone(qp, scale);
                rows.solve((qp, scale), step, ((q, qd), previous), Some(cone), structure, z)
            }
            None => rows.solve((qp, scale), step, ((q, qd), previous), None, structure, z),
        })
    }
}

impl<R, const N: usize, const D: usize> Controller<N, D> for PredictiveController<R, N>
where
    R: Dynamics<N> + Kinematics<N, D>,
{
    fn name(&self) -> &str {
        &self.name
    }

    fn report_fields(&self) -> ReportFields {
        ReportFields { qp: true, sync_error: true, dual_mode: self.dual.is_some(), faults: false }
    }

    fn window_len(&self) -> usize {
        self.problem.horizon + 1
    }

    /// The QP's bounds and the fallback use the new limits from the next
    /// step on. A dual mode's terminal set was certified for the old limits
    /// and no longer is after a drop.
    fn set_torque_limit(&mut self, limit: &Vector<N>) -> Result<(), ControllerError> {
        InvalidParameter::positive_each("torque_limit", limit.as_slice())?;
        self.problem.torque_limit = *limit;
        if let Some(limits) = self.problem.state_limits.as_mut() {
            limits.torque = *limit;
        }
        Ok(())
    }

    /// The disturbance enters the prediction as a known input (the Taylor
    /// drift becomes `M⁻¹(τ_d - C q' - G)`) and the local law subtracts it.
    fn set_disturbance(&mut self, torque: &Vector<N>) -> Result<(), ControllerError> {
        InvalidParameter::finite_each("disturbance", torque.as_slice())?;
        self.disturbance = *torque;
        Ok(())
    }

    fn step(
        &mut self,
        _k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError> {
        state.validate()?;
        window.require(self.problem.horizon + 1)?;
        let (q, qd) = (state.q, state.qd);
        let sample = window.current();
        let jacobian = self.model.jacobian(&q);
        let sync = Synchronisation::new(&(q - sample.q), &jacobian, &sample.tangent, self.problem.damping)
            .ok_or(ControllerError::Numerical(Breakdown::SingularJacobian))?;
        let offset = sync.reference_offset(self.problem.lambda);
        for (i, target) in self.targets.iter_mut().enumerate() {
            let r = window.sample(i + 1);
            *target = (r.q + offset, r.qd);
        }
        let start = Instant::now();
        let limit = self.problem.torque_limit;
        // Inside Ω the local law, when it is within the limits (eq. 22).
        let mut terminal_value = f64::NAN;
        if let Some(dual) = self.dual.as_mut() {
            terminal_value = dual.deviation(&q, &qd, sample, &offset);
            // With state limits, only where its next state keeps them.
            let admitted = |dual: &DualState| {
                self.limit_rows.as_ref().is_none_or(|rows| rows.admits(&q, &qd, &dual.local_acceleration(&sample.qdd)))
            };
            if dual.policy == TerminalPolicy::Switching
                && terminal_value <= 1.0
                && admitted(dual)
                && let Some(tau) = dual.local_law(&self.model, (&q, &qd), &sample.qdd, &self.disturbance, &limit)
            {
                let local_time = start.elapsed().as_secs_f64();
                self.u.copy_within(N.., 0);
                self.last = Some(tau);
                let report = StepReport {
                    qp: None,
                    solve_time: Some(local_time),
                    sync_error: Some(sync.epsilon.norm()),
                    dual_mode: Some(DualModeReport { mode: Mode::LocalLaw, terminal_value, relaxation: 0.0 }),
                    faults: None,
                };
                return Ok(Step { torque: tau, report });
            }
        }
        let (info, relaxation) = self.solve_qp(&q, &qd)?;
        let qp_time = start.elapsed().as_secs_f64();
        let tau = if info.status == SolveStatus::Failed || self.u.iter().any(|v| !v.is_finite()) {
            self.u.fill(0.0);
            // Inside Ω the local law is the certified fallback.
            let local = match self.dual.as_ref() {
                Some(dual) if terminal_value <= 1.0 => {
                    dual.local_law(&self.model, (&q, &qd), &sample.qdd, &self.disturbance, &limit)
                }
                _ => None,
            };
            local.unwrap_or_else(|| self.fallback(&q))
        } else {
            Vector::<N>::from_fn(|j, _| self.u[j])
        };
        let active = self.u.iter().enumerate().filter(|(i, u)| u.abs() >= limit[i % N] * (1.0 - 1e-9)).count();
        // Warm start of the next step: the sequence shifted by one sample.
        self.u.copy_within(N.., 0);
        self.last = Some(tau);
        let report = StepReport {
            qp: Some(QpReport {
                status: report_status(info.status),
                iterations: info.iterations,
                active_bounds: active,
            }),
            solve_time: Some(qp_time),
            sync_error: Some(sync.epsilon.norm()),
            dual_mode: self.dual.as_ref().map(|_| DualModeReport { mode: Mode::Mpc, terminal_value, relaxation }),
            faults: None,
        };
        Ok(Step { torque: tau, report })
    }
}
