//! The condensed predictive controller and its control step.

use std::time::{Duration, Instant};

use cesmpc_contour::Synchronisation;
use cesmpc_control::{
    Breakdown, Controller, ControllerError, DualModeReport, JointState, Mode, QpReport, QpStatus, ReferenceWindow,
    ReportFields, Step, StepReport,
};
use cesmpc_model::{Dynamics, InvalidParameter, Kinematics, TaylorStep, Vector};
use cesmpc_qp::{BoxQp, Budget, QpInfo, ScaledSolve, SolveStatus};

use crate::condense::Condenser;
use crate::dual_mode::DualState;
use crate::problem::{MpcProblem, SolverSettings, TerminalPolicy};
use crate::qp_solver::Solver;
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
/// Out of iterations (a solve's cap, or the step's budget
/// [`SolverSettings::budget`] or deadline [`SolverSettings::deadline`]), the
/// step takes a certified answer, in this order, and its report says which
/// ([`QpStatus`]):
/// 1. inside the terminal set (dual and terminal modes), the local law
///    (ERRATA 12), where it keeps the torque limits and its next state the
///    position and speed limits (status `LocalLaw`);
/// 2. else the last plan solved to optimality with every limit row and the
///    terminal constraint kept, shifted by the steps since, while the torques
///    applied since were that plan's (status `ShiftedPlan`): feasible by
///    the recursive feasibility of the terminal constraint, its nominal
///    prediction within the limits;
/// 3. else, in the terminal and dual modes, the local law wherever the
///    state is, its acceleration clamped so that the next state keeps the
///    position and speed limits, then to the torque limits (status
///    `ClampedLaw`): a stabilising law with a one-step limit guarantee
///    (measured to keep the limits where the iterate does not,
///    docs/realtime.md);
/// 4. else (single mode) the solver's best iterate (within the torque box)
///    made feasible: its joint acceleration clamped so that the next state
///    keeps the position and speed limits
///    ([`cesmpc_model::JointLimits::clamp_acceleration`]), clamped again to
///    the torque limits, which win (status `MaxIterations`).
///
/// If the solver fails, the controller returns the local law inside the
/// terminal set, else its previous torque (or the gravity torque at the
/// first step), clamped to the limits, and logs status 2. The torque is
/// never NaN and always within the limits.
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
    /// The iterations left to this step, shared by every solver (unlimited
    /// without [`SolverSettings::budget`] or [`SolverSettings::deadline`]).
    budget: Budget,
    /// The last certified plan (`N Z` torques) and the steps since it was
    /// solved; `None` when there is none, or a torque applied since was not
    /// its.
    plan: Vec<f64>,
    plan_age: Option<usize>,
    /// The step's solution of the QP without the limit rows, valid where
    /// `relaxed_optimal` (it was solved to optimality and the rows were then
    /// needed): a candidate iterate when the solve with the rows runs out;
    /// shifted at the step's end, the next relaxation's warm start after a
    /// step with the rows.
    relaxed: Vec<f64>,
    relaxed_optimal: bool,
    /// The set-up times of the solve with the limit rows, where a deadline
    /// is set: without the time for one, the step does not start it.
    row_set_up: SetUpTimes,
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
        let mut dual = match &problem.dual_mode {
            Some(d) => Some(DualState::new(d, N, m, (solver_settings.backend, operator), cap)?),
            None => None,
        };
        let mut limit_rows = limit_rows;
        let budget = match solver_settings.step_iterations() {
            Some(iterations) => {
                let budget = Budget::limited();
                let bounded =
                    solver.set_budget(budget.clone()) && dual.as_mut().is_none_or(|d| d.set_budget(budget.clone()));
                if !bounded {
                    return Err(InvalidParameter::new(
                        "budget",
                        iterations as f64,
                        "this backend cannot be bounded per step",
                    ));
                }
                if let Some(rows) = limit_rows.as_mut() {
                    rows.set_budget(budget.clone());
                }
                budget
            }
            None => Budget::unlimited(),
        };
        let mut controller = Self {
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
            budget,
            plan: vec![0.0; m],
            plan_age: None,
            relaxed: vec![0.0; m],
            relaxed_optimal: false,
            row_set_up: SetUpTimes::default(),
            problem,
            solver_settings,
        };
        if controller.solver_settings.deadline.is_some() && controller.limit_rows.is_some() {
            controller.probe_row_set_up();
        }
        Ok(controller)
    }

    /// Times the set-up of a solve with the limit rows (the dense QP and its
    /// rows built, `H⁻¹` written) at rest at `q = 0`, three times, and keeps
    /// the least: the set-up's cost before any step has measured one (its
    /// work depends on the sizes, not on the state). Each probe solve is
    /// given one iteration; everything it leaves is reset.
    fn probe_row_set_up(&mut self) {
        let (q, qd) = (Vector::<N>::zeros(), Vector::<N>::zeros());
        let Ok(step) = TaylorStep::at(&self.model, &q, &qd, self.problem.period) else { return };
        let previous = self.within_torque_limits(self.model.gravity(&q));
        let mut least: Option<Duration> = None;
        for _ in 0..3 {
            if let Some(structured) = self.solver.operator()
                && !structured.prepare(&self.problem.torque_limit, &step.mass_inverse)
            {
                return;
            }
            self.budget.reset(1);
            self.u.fill(0.0);
            let started = Instant::now();
            self.solve_with_rows(&step, &q, &qd, &previous);
            let set_up = self.limit_rows.as_ref().and_then(LimitRows::inverted_at).map(|end| end - started);
            least = match (least, set_up) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
        }
        self.u.fill(0.0);
        if let Some(rows) = self.limit_rows.as_mut() {
            rows.solved_with_rows(false);
        }
        self.row_set_up.probe = least.unwrap_or_default();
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

    /// The last certified plan, `N Z` torques (N m, step by step), and the
    /// steps since it was solved: the torque it gives now is the one at
    /// `age N`. `None` when there is none, or a torque applied since was
    /// not the plan's. A plan is certified when its step was solved to
    /// optimality with every limit row and the terminal constraint kept
    /// (what a supervisor can play out when a step is late).
    pub fn certified_plan(&self) -> Option<(&[f64], usize)> {
        self.plan_age.map(|age| (self.plan.as_slice(), age))
    }

    /// `tau` within the torque limits (a non-finite entry becomes 0).
    fn within_torque_limits(&self, tau: Vector<N>) -> Vector<N> {
        tau.zip_map(&self.problem.torque_limit, |t, l| if t.is_finite() { t.clamp(-l, l) } else { 0.0 })
    }

    /// The previous torque (or the gravity torque before the first step),
    /// clamped to the limits.
    fn fallback(&self, q: &Vector<N>) -> Vector<N> {
        self.within_torque_limits(self.last.unwrap_or_else(|| self.model.gravity(q)))
    }

    /// The dual mode's local law at the last deviation (terminal value
    /// `terminal_value`), where the state is inside `Ω`, the torque within
    /// its limits and, with state limits, the law's next state within them.
    fn local_law(
        &self,
        terminal_value: f64,
        (q, qd): (&Vector<N>, &Vector<N>),
        qdd_ref: &Vector<N>,
    ) -> Option<Vector<N>> {
        let dual = self.dual.as_ref().filter(|_| terminal_value <= 1.0)?;
        let admitted =
            self.limit_rows.as_ref().is_none_or(|rows| rows.admits(q, qd, &dual.local_acceleration(qdd_ref)));
        if !admitted {
            return None;
        }
        dual.local_law(&self.model, (q, qd), qdd_ref, &self.disturbance, &self.problem.torque_limit)
    }

    /// The torque of a step whose solves ran out of iterations, and its
    /// status: the local law, the certified plan shifted, or the iterate
    /// in `u` made feasible (the order of [`PredictiveController`]'s
    /// documentation).
    fn certified_answer(
        &mut self,
        taylor: &TaylorStep<N>,
        (q, qd): (&Vector<N>, &Vector<N>),
        terminal_value: f64,
        qdd_ref: &Vector<N>,
    ) -> (Vector<N>, QpStatus) {
        if let Some(tau) = self.local_law(terminal_value, (q, qd), qdd_ref) {
            self.plan_age = None;
            return (tau, QpStatus::LocalLaw);
        }
        if let Some(age) = self.plan_age.filter(|age| *age < self.problem.horizon) {
            let tau = self.within_torque_limits(Vector::<N>::from_fn(|j, _| self.plan[age * N + j]));
            return (tau, QpStatus::ShiftedPlan);
        }
        self.plan_age = None;
        if let Some(tau) = self.clamped_law((q, qd), qdd_ref) {
            return (tau, QpStatus::ClampedLaw);
        }
        (self.feasible_iterate(taylor, q, qd), QpStatus::MaxIterations)
    }

    /// The dual mode's local law at the last deviation, wherever the state
    /// is (terminal and dual modes; `None` in single mode): its joint
    /// acceleration `q''_rc + H δ` clamped so that the next state keeps the
    /// position, speed and acceleration limits
    /// ([`cesmpc_model::JointLimits::clamp_acceleration`]), by inverse
    /// dynamics, then clamped to the torque limits (which win).
    fn clamped_law(&self, (q, qd): (&Vector<N>, &Vector<N>), qdd_ref: &Vector<N>) -> Option<Vector<N>> {
        let dual = self.dual.as_ref()?;
        let mut a = dual.local_acceleration(qdd_ref);
        if let Some(limits) = self.problem.state_limits.as_ref() {
            a = limits.clamp_acceleration(&a, q, qd, self.problem.period);
        }
        let tau = self.model.inverse_dynamics(q, qd, &a) - self.disturbance;
        tau.iter().all(|t| t.is_finite()).then(|| self.within_torque_limits(tau))
    }

    /// The first torque of the best iterate (of the iterate in `u` and,
    /// where it was optimal and the solve with the rows then ran out, the
    /// solution without them, the one whose nominal prediction goes least
    /// beyond the kept limits, [`LimitRows::excess`]) within the torque
    /// limits, its
    /// Taylor acceleration `a = a₀ + M⁻¹ τ` clamped so that the next state
    /// keeps the position, speed and acceleration limits
    /// ([`cesmpc_model::JointLimits::clamp_acceleration`]) by `τ + M (a' -
    /// a)`, then clamped to the torque limits again (which win).
    fn feasible_iterate(&self, taylor: &TaylorStep<N>, q: &Vector<N>, qd: &Vector<N>) -> Vector<N> {
        let iterate = match self.limit_rows.as_ref() {
            Some(rows) if self.relaxed_optimal => {
                let previous = self.last.unwrap_or_else(|| self.fallback(q));
                let excess = |u: &[f64]| rows.excess(taylor, (q, qd), &previous, u);
                if excess(&self.relaxed) < excess(&self.u) { &self.relaxed } else { &self.u }
            }
            _ => &self.u,
        };
        let tau = self.within_torque_limits(Vector::<N>::from_fn(|j, _| iterate[j]));
        let Some(limits) = self.problem.state_limits.as_ref() else { return tau };
        let a = taylor.drift + taylor.mass_inverse * tau;
        let kept = limits.clamp_acceleration(&a, q, qd, self.problem.period);
        if kept == a {
            return tau;
        }
        self.within_torque_limits(tau + self.model.mass_matrix(q) * (kept - a))
    }

    /// Builds the condensed QP at `(q, q')` for the current targets (with
    /// the terminal constraint in dual mode), solves it warm-started from
    /// `u` and leaves the sequence in `u`. Returns the info, the
    /// relaxation `ξ` (NaN in single mode) and the Taylor step.
    fn solve_qp(&mut self, q: &Vector<N>, qd: &Vector<N>) -> Result<(QpInfo, f64, TaylorStep<N>), ControllerError> {
        let mut step = TaylorStep::at(&self.model, q, qd, self.problem.period)?;
        step.drift += step.mass_inverse * self.disturbance;
        let previous = self.last.unwrap_or_else(|| self.fallback(q));
        self.relaxed_optimal = false;
        if let Some(rows) = self.limit_rows.as_mut() {
            rows.keep_shifted(&self.u);
            // After a step with the rows, the relaxation starts from its own
            // last solution, shifted, rather than from the rows' (from which
            // it would first have to leave every active row's bounds).
            if rows.last_with_rows() {
                self.u.copy_from_slice(&self.relaxed);
            }
        }
        let (info, relaxation) = self.solve_torque_limited(&step, q, qd, &previous);
        // The QP without the limit rows is a relaxation: where its solution
        // keeps every row, it is the solution with them.
        match self.limit_rows.as_mut() {
            Some(rows) if info.status != SolveStatus::Failed && rows.violated(&step, (q, qd), &previous, &self.u) => {
                self.relaxed.copy_from_slice(&self.u);
                self.relaxed_optimal = info.status == SolveStatus::Optimal;
                // Without the time to set the row QP up before the deadline
                // (past it no check divides the work), the relaxation is the
                // step's iterate.
                if !self.budget.affords(self.row_set_up.estimate()) {
                    rows.solved_with_rows(false);
                    return Ok((QpInfo { status: SolveStatus::MaxIterations, ..info }, relaxation, step));
                }
                // After a step with the rows, their shifted solution is the
                // better warm start (its active rows and bounds), else the
                // relaxation's (the rows it violates).
                rows.warm_start(&mut self.u);
                let started = Instant::now();
                let (with_rows, relaxation) = self.solve_with_rows(&step, q, qd, &previous);
                if let Some(rows) = self.limit_rows.as_mut() {
                    rows.solved_with_rows(with_rows.status != SolveStatus::Failed);
                    if self.budget.has_deadline()
                        && let Some(end) = rows.inverted_at().filter(|end| *end >= started)
                    {
                        self.row_set_up.record(end - started);
                    }
                }
                Ok((QpInfo { iterations: info.iterations + with_rows.iterations, ..with_rows }, relaxation, step))
            }
            Some(rows) => {
                rows.solved_with_rows(false);
                Ok((info, relaxation, step))
            }
            None => Ok((info, relaxation, step)),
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

    /// Solves the first step's QP at `state` without the step's budget or
    /// deadline (each solve's own cap still holds) and keeps its sequence
    /// as the first step's warm start: that step then starts from its
    /// answer, at the cost of one warm solve. The applied torque, the
    /// certified plan and the step count are left as they were.
    fn prepare(&mut self, state: &JointState<N>, window: &ReferenceWindow<'_, N, D>) -> Result<(), ControllerError> {
        let step = self.advance(state, window, false)?;
        // Undo the step's shift: the warm start is the sequence from now.
        let m = self.u.len();
        self.u.copy_within(..m - N, N);
        self.u[..N].copy_from_slice(step.torque.as_slice());
        self.relaxed.copy_within(..m - N, N);
        self.last = None;
        self.plan_age = None;
        Ok(())
    }

    fn step(
        &mut self,
        _k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError> {
        self.advance(state, window, true)
    }
}

impl<R, const N: usize> PredictiveController<R, N> {
    /// The control step ([`Controller::step`]); `bounded`: under the
    /// step's budget and deadline (else only each solve's own cap).
    fn advance<const D: usize>(
        &mut self,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
        bounded: bool,
    ) -> Result<Step<N>, ControllerError>
    where
        R: Dynamics<N> + Kinematics<N, D>,
    {
        let entered = Instant::now();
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
        if let Some(iterations) = self.solver_settings.step_iterations() {
            self.budget.reset(if bounded { iterations } else { usize::MAX });
        }
        if let Some(deadline) = self.solver_settings.deadline.filter(|_| bounded) {
            // From the step's start: the synchronisation error counts.
            self.budget.set_deadline(deadline.saturating_sub(entered.elapsed()));
        }
        self.plan_age = self.plan_age.map(|age| age + 1);
        // Inside Ω the local law, when it is within the limits (eq. 22).
        let mut terminal_value = f64::NAN;
        if let Some(dual) = self.dual.as_mut() {
            terminal_value = dual.deviation(&q, &qd, sample, &offset);
            if dual.policy == TerminalPolicy::Switching
                && let Some(tau) = self.local_law(terminal_value, (&q, &qd), &sample.qdd)
            {
                let local_time = start.elapsed().as_secs_f64();
                self.u.copy_within(N.., 0);
                self.relaxed.copy_within(N.., 0);
                self.last = Some(tau);
                self.plan_age = None;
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
        let (info, relaxation, taylor) = self.solve_qp(&q, &qd)?;
        let (tau, status) = if info.status == SolveStatus::Failed || self.u.iter().any(|v| !v.is_finite()) {
            self.u.fill(0.0);
            self.plan_age = None;
            // Inside Ω the local law is the certified fallback.
            let local = self.local_law(terminal_value, (&q, &qd), &sample.qdd);
            (local.unwrap_or_else(|| self.fallback(&q)), QpStatus::Failed)
        } else if info.status == SolveStatus::MaxIterations {
            self.certified_answer(&taylor, (&q, &qd), terminal_value, &sample.qdd)
        } else {
            // Optimal: a certified plan where every row and the terminal
            // constraint hold (ξ is NaN without one).
            let terminal_kept = relaxation.is_nan() || relaxation <= 1e-9;
            let kept = terminal_kept && self.limit_rows.as_ref().is_none_or(LimitRows::kept_limits);
            if kept {
                self.plan.copy_from_slice(&self.u);
            }
            self.plan_age = kept.then_some(0);
            (Vector::<N>::from_fn(|j, _| self.u[j]), QpStatus::Optimal)
        };
        let qp_time = start.elapsed().as_secs_f64();
        let limit = self.problem.torque_limit;
        let active = self.u.iter().enumerate().filter(|(i, u)| u.abs() >= limit[i % N] * (1.0 - 1e-9)).count();
        // Warm start of the next step: the sequences shifted by one sample.
        self.u.copy_within(N.., 0);
        self.relaxed.copy_within(N.., 0);
        self.last = Some(tau);
        let report = StepReport {
            qp: Some(QpReport { status, iterations: info.iterations, active_bounds: active }),
            solve_time: Some(qp_time),
            sync_error: Some(sync.epsilon.norm()),
            dual_mode: self.dual.as_ref().map(|_| DualModeReport { mode: Mode::Mpc, terminal_value, relaxation }),
            faults: None,
        };
        Ok(Step { torque: tau, report })
    }
}

/// The set-up times of the solve with the limit rows: the probe's at
/// construction and the last five measured (zero until measured).
#[derive(Debug, Default)]
struct SetUpTimes {
    probe: Duration,
    recent: [Duration; 5],
    next: usize,
}

impl SetUpTimes {
    /// The larger of the probe's time and the median of the last five: a
    /// cold set-up counts, one preempted by the OS does not stay.
    fn estimate(&self) -> Duration {
        let mut sorted = self.recent;
        sorted.sort_unstable();
        self.probe.max(sorted[2])
    }

    fn record(&mut self, time: Duration) {
        self.recent[self.next] = time;
        self.next = (self.next + 1) % self.recent.len();
    }
}
