use std::time::Instant;

use cesmpc_contour::Synchronisation;
use cesmpc_control::{
    Breakdown, Controller, ControllerError, DualModeReport, JointState, Mode, QpReport, QpStatus, ReferenceWindow,
    ReportFields, Step, StepReport,
};
use cesmpc_model::{Dynamics, InvalidParameter, Kinematics, Matrix, TaylorStep, Vector};
use faer::MatRef;
use nalgebra::{DMatrix, DVector};

use cesmpc_qp::kernels::SpdInverse;
use cesmpc_qp::{
    ActiveSet, BoxQp, BoxQpSolver, ClarabelQp, ClarabelTerminalQp, DualActiveSet, ScaledSolve, SolveStatus,
    TerminalConstrainedQp,
};

use crate::condense::{Condenser, Weights};

/// Which QP solver a controller uses (`"auto"`, `"active-set"`,
/// `"dual-active-set"` or `"clarabel"` in a configuration file).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize), serde(rename_all = "kebab-case"))]
pub enum Backend {
    /// The fastest exact backend for the weights (measured in
    /// `docs/performance.md`): [`Backend::DualActiveSet`] when R = 0 (its
    /// Hessian inverse is then computed once at set-up),
    /// [`Backend::ActiveSet`] otherwise. The default.
    #[default]
    Auto,
    /// The dense primal active-set method ([`ActiveSet`]): exact, allocation-free.
    ActiveSet,
    /// The dense dual active-set method ([`DualActiveSet`]): exact, allocation-free.
    DualActiveSet,
    /// Clarabel's interior-point method ([`ClarabelQp`]).
    Clarabel,
}

/// Default prediction horizon `Z` (the paper's).
pub const DEFAULT_HORIZON: usize = 10;
/// Default coupling coefficient `λ` (the paper's).
pub const DEFAULT_LAMBDA: f64 = 1.0;
/// Default damping `μ` of `J⁺`, m.
pub const DEFAULT_DAMPING: f64 = 1e-4;

/// The control problem the predictive controller solves each step. Units:
/// s, rad, N m.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcProblem<const N: usize> {
    /// Sampling period `T`, s.
    pub period: f64,
    /// Symmetric torque limits `|τ_j| <= limit_j`, N m.
    pub torque_limit: Vector<N>,
    /// Cost weights.
    pub weights: Weights<N>,
    /// Prediction horizon `Z` (default [`DEFAULT_HORIZON`]).
    pub horizon: usize,
    /// Coupling coefficient `λ` of eq. (12)-(13) (default [`DEFAULT_LAMBDA`];
    /// 0 is plain MPC).
    pub lambda: f64,
    /// Damping `μ` of the least-squares inverse `J⁺` (ERRATA 5), m (default
    /// [`DEFAULT_DAMPING`]).
    pub damping: f64,
    /// Dual mode (paper section 3.3): the terminal set and local law. `None`
    /// (the default) is the single-mode controller.
    pub dual_mode: Option<DualMode>,
}

impl<const N: usize> MpcProblem<N> {
    /// The problem for period `T`, torque limits and weights, with the
    /// default horizon, `λ` and damping, in single mode.
    pub fn new(period: f64, torque_limit: Vector<N>, weights: Weights<N>) -> Self {
        Self {
            period,
            torque_limit,
            weights,
            horizon: DEFAULT_HORIZON,
            lambda: DEFAULT_LAMBDA,
            damping: DEFAULT_DAMPING,
            dual_mode: None,
        }
    }
}

/// How the QP is solved; `SolverSettings::default()` is the fastest exact
/// backend with the default iteration cap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SolverSettings {
    /// QP solver (default [`Backend::Auto`]).
    pub backend: Backend,
    /// Cap on the iterations of one QP solve, the same for every backend:
    /// working-set changes of the active-set methods, interior-point
    /// iterations of Clarabel (also for the dual mode's terminal cone). A
    /// capped solve returns its feasible iterate with status
    /// `MaxIterations`. `None` (the default): `10 max(N Z, 20)`.
    pub max_iterations: Option<usize>,
}

impl SolverSettings {
    /// The iteration cap for a QP of `m = N Z` variables.
    pub fn iteration_cap(&self, m: usize) -> usize {
        self.max_iterations.unwrap_or(10 * m.max(20))
    }
}

/// The ingredients of the dual mode, from the terminal-set synthesis
/// (`cesmpc-lmi`): `Ω = {δ : δᵀPδ <= 1}` and the local law `v = H δ`.
#[derive(Debug, Clone, PartialEq)]
pub struct DualMode {
    /// Terminal weight `P` (`2N x 2N`, SPD), also the terminal cost of the MPC.
    pub p: DMatrix<f64>,
    /// Local gain `H` (`N x 2N`), rad/s² per unit of δ.
    pub h: DMatrix<f64>,
    /// Exact-penalty weight of the terminal-constraint relaxation, relative
    /// to the equilibrated QP (e.g. 1e4).
    pub penalty: f64,
    /// How the terminal ingredients are used.
    pub policy: TerminalPolicy,
}

/// How a controller with terminal ingredients uses them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TerminalPolicy {
    /// The paper's dual mode (section 3.3): the local law `v = H δ` inside
    /// `Ω`, the MPC with terminal cost `P` and terminal constraint
    /// `δ(h+Z) ∈ Ω` outside it.
    #[default]
    Switching,
    /// Quasi-infinite horizon (Chen & Allgöwer): the MPC with the terminal
    /// cost and constraint at every step; the local law only certifies the
    /// ingredients and is the fallback when the QP fails.
    EveryStep,
}

impl<const N: usize> MpcProblem<N> {
    /// Checks the problem.
    ///
    /// # Errors
    /// [`InvalidParameter`] for a zero horizon, negative or
    /// non-finite `λ`, weights (`rate` included) or damping, non-positive
    /// limits or period, a terminal weight of the wrong size, `Q1`, `R` and
    /// `S` all zero on a joint (then the cost does not pin the position and
    /// `H` may be singular) or a malformed dual mode.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        let bad = |name: String, value: f64, reason| Err(InvalidParameter::new(name, value, reason));
        if self.horizon == 0 {
            return bad("horizon".into(), 0.0, "must be at least 1");
        }
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            return bad("lambda".into(), self.lambda, "must be finite and >= 0");
        }
        if !(self.period.is_finite() && self.period > 0.0) {
            return bad("period".into(), self.period, "must be finite and > 0");
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return bad("damping".into(), self.damping, "must be finite and >= 0");
        }
        for j in 0..N {
            let w = &self.weights;
            for (name, v) in [("q1", w.q1[j]), ("q2", w.q2[j]), ("r", w.r[j]), ("rate", w.rate[j])] {
                if !(v.is_finite() && v >= 0.0) {
                    return bad(format!("{name}[{j}]"), v, "must be finite and >= 0");
                }
            }
            if !(w.q1[j] > 0.0 || w.r[j] > 0.0 || w.rate[j] > 0.0) {
                return bad(format!("q1[{j}]"), w.q1[j], "q1, r and rate are all zero on this joint");
            }
            let l = self.torque_limit[j];
            if !(l.is_finite() && l > 0.0) {
                return bad(format!("torque_limit[{j}]"), l, "must be finite and > 0");
            }
        }
        if let Some(p) = &self.weights.terminal
            && (p.nrows() != 2 * N || p.ncols() != 2 * N || p.iter().any(|v| !v.is_finite()))
        {
            return bad("terminal".into(), p.nrows() as f64, "must be a finite 2N x 2N matrix");
        }
        if let Some(d) = &self.dual_mode {
            if d.p.shape() != (2 * N, 2 * N) || d.p.clone().cholesky().is_none() {
                return bad(
                    "dual_mode.p".into(),
                    d.p.nrows() as f64,
                    "must be a symmetric positive definite 2N x 2N matrix",
                );
            }
            if d.h.shape() != (N, 2 * N) || d.h.iter().any(|v| !v.is_finite()) {
                return bad("dual_mode.h".into(), d.h.nrows() as f64, "must be a finite N x 2N matrix");
            }
            if !(d.penalty.is_finite() && d.penalty > 0.0) {
                return bad("dual_mode.penalty".into(), d.penalty, "must be finite and > 0");
            }
        }
        Ok(())
    }
}

impl SolverSettings {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`InvalidParameter`] for an iteration cap of 0.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        if self.max_iterations == Some(0) {
            return Err(InvalidParameter::new("max_iterations", 0.0, "must be at least 1"));
        }
        Ok(())
    }
}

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
    qp: BoxQp,
    solver: Solver,
    scaled: ScaledSolve,
    u: Vec<f64>,
    targets: Vec<(Vector<N>, Vector<N>)>,
    last: Option<Vector<N>>,
    /// Estimated input disturbance torque `τ_d`, N m (zero unless set).
    disturbance: Vector<N>,
    dual: Option<DualState>,
}

/// The single mode's QP solver.
enum Solver {
    /// Any backend, solving the QP as built.
    Generic(Box<dyn BoxQpSolver + Send>),
    /// The dual active set with `H⁻¹ = (I ⊗ M) K⁻¹ (I ⊗ M)`, valid for
    /// R = 0 (then `K` is the whole Hessian in joint-acceleration
    /// coordinates and constant): `K⁻¹` (column-major) is computed once at
    /// set-up instead of inverting `H` every step.
    Structured { dual: Box<DualActiveSet>, k_inverse: Vec<f64> },
}

/// Work data of the dual mode, allocated once.
struct DualState {
    /// `Lᵀ` with `P = L Lᵀ`, so that `δᵀPδ = |Lᵀδ|²`.
    lt: DMatrix<f64>,
    g: DMatrix<f64>,
    r: DVector<f64>,
    rows: DMatrix<f64>,
    offset: DVector<f64>,
    delta: Vec<f64>,
    solver: ConeSolver,
}

/// The solver of the box QP with the terminal constraint.
enum ConeSolver {
    /// The primal active set with the multiplier search (exact, allocation-free).
    ActiveSet(Box<TerminalConstrainedQp>),
    /// Clarabel's second-order cone (when the backend is Clarabel).
    Clarabel(Box<ClarabelTerminalQp>),
}

impl<R: Dynamics<N>, const N: usize> PredictiveController<R, N> {
    /// Builds the controller for `problem` on the controller's `model` of
    /// the arm; `name` is shown in tables (`ces-mpc`, `mpc`). Everything is
    /// validated and allocated here, once.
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
        let mut settings = problem;
        let cap = solver_settings.iteration_cap(N * settings.horizon);
        let dual = settings.dual_mode.as_ref().map(|d| {
            let m = N * settings.horizon;
            DualState {
                lt: d.p.clone().cholesky().expect("validated SPD").l().transpose(),
                g: DMatrix::zeros(2 * N, m),
                r: DVector::zeros(2 * N),
                rows: DMatrix::zeros(2 * N, m),
                offset: DVector::zeros(2 * N),
                delta: vec![0.0; 2 * N],
                solver: match solver_settings.backend {
                    Backend::Clarabel => ConeSolver::Clarabel(Box::new(ClarabelTerminalQp::new(cap))),
                    _ => ConeSolver::ActiveSet(Box::new(TerminalConstrainedQp::new(m, cap))),
                },
            }
        });
        if let Some(d) = &settings.dual_mode {
            // The terminal cost of (21) is the terminal set's P.
            settings.weights.terminal = Some(d.p.clone());
        }
        let condenser = Condenser::new(settings.horizon, settings.period, settings.weights.clone());
        let m = condenser.dim();
        // The structured inverse needs H = D K D exactly: no R and no rate term.
        let r_zero = settings.weights.r.iter().chain(settings.weights.rate.iter()).all(|r| *r == 0.0);
        let solver = match solver_settings.backend {
            Backend::ActiveSet => Solver::Generic(Box::new(ActiveSet::new(m, cap))),
            Backend::Auto if !r_zero => Solver::Generic(Box::new(ActiveSet::new(m, cap))),
            Backend::Auto | Backend::DualActiveSet => {
                let mut k_inverse = vec![0.0; m * m];
                if r_zero && SpdInverse::new(m).invert(&condenser.k_matrix(), &mut k_inverse) {
                    Solver::Structured { dual: Box::new(DualActiveSet::new(m, cap)), k_inverse }
                } else {
                    Solver::Generic(Box::new(DualActiveSet::new(m, cap)))
                }
            }
            Backend::Clarabel => Solver::Generic(Box::new(ClarabelQp::new(cap))),
        };
        let mut qp = BoxQp::zeros(m);
        for i in 0..m {
            qp.upper[i] = settings.torque_limit[i % N];
            qp.lower[i] = -settings.torque_limit[i % N];
        }
        Ok(Self {
            name: name.to_owned(),
            model,
            condenser,
            qp,
            solver,
            scaled: ScaledSolve::new(m),
            u: vec![0.0; m],
            targets: vec![(Vector::<N>::zeros(), Vector::<N>::zeros()); settings.horizon],
            last: None,
            disturbance: Vector::zeros(),
            dual,
            problem: settings,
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

    fn fallback(&self, q: &Vector<N>) -> Vector<N> {
        let tau = self.last.unwrap_or_else(|| self.model.gravity(q));
        tau.zip_map(&self.problem.torque_limit, |t, l| if t.is_finite() { t.clamp(-l, l) } else { 0.0 })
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
        let (q, qd) = (state.q, state.qd);
        let sample = window.current();
        let e1 = q - sample.q;
        let jacobian = self.model.jacobian(&q);
        let sync = Synchronisation::new(&e1, &jacobian, &sample.tangent, self.problem.damping)
            .ok_or(ControllerError::Numerical(Breakdown::SingularJacobian))?;
        let offset = sync.reference_offset(self.problem.lambda);
        for (i, target) in self.targets.iter_mut().enumerate() {
            let r = window.sample(i + 1);
            *target = (r.q + offset, r.qd);
        }
        let start = Instant::now();
        let mut terminal_value = f64::NAN;
        if let (Some(dual), Some(dm)) = (self.dual.as_mut(), self.problem.dual_mode.as_ref()) {
            // δ(h) = x - x_rc(h) (eq. 13) and V = δᵀPδ.
            let r0 = sample;
            for i in 0..N {
                dual.delta[i] = q[i] - (r0.q[i] + offset[i]);
                dual.delta[N + i] = qd[i] - r0.qd[i];
            }
            terminal_value = quadratic_form(&dm.p, &dual.delta);
            let limit = &self.problem.torque_limit;
            if dm.policy == TerminalPolicy::Switching
                && terminal_value <= 1.0
                && let Some(tau) = local_law(&self.model, dm, &dual.delta, &q, &qd, &r0.qdd, &self.disturbance, limit)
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
        let mut step = TaylorStep::at(&self.model, &q, &qd, self.problem.period)?;
        step.drift += step.mass_inverse * self.disturbance;
        let previous = self.last.unwrap_or_else(|| self.fallback(&q));
        let m = self.condenser.dim();
        for i in 0..m {
            self.qp.upper[i] = self.problem.torque_limit[i % N];
            self.qp.lower[i] = -self.problem.torque_limit[i % N];
        }
        let targets = &self.targets;
        self.condenser.build(&step, &q, &qd, |i| targets[i - 1], &previous, &mut self.qp);
        let mut relaxation = f64::NAN;
        // The box QP without the terminal constraint, by the single mode's solver.
        let plain = |solver: &mut Solver, qp: &BoxQp, scale: &[f64], z: &mut [f64]| match solver {
            Solver::Generic(solver) => solver.solve(qp, z),
            Solver::Structured { dual, k_inverse } => {
                let mass = self.model.mass_matrix(&q);
                dual.solve_with_inverse(qp, |s| structured_inverse(k_inverse, &mass, scale, s), z)
            }
        };
        let info = match (self.dual.as_mut(), self.problem.dual_mode.as_ref()) {
            (Some(dual), Some(dm)) => {
                // Terminal constraint |Lᵀ δ(h+Z)| <= 1 (+ ξ), δ(h+Z) = G_Z U + r_Z.
                let last = self.targets[self.problem.horizon - 1];
                self.condenser.terminal_map(&step, &q, &qd, &last, &mut dual.g, &mut dual.r);
                dual.rows.gemm(1.0, &dual.lt, &dual.g, 0.0);
                dual.offset.gemv(1.0, &dual.lt, &dual.r, 0.0);
                let (rows, offset, cone) = (&mut dual.rows, dual.offset.as_slice(), &mut dual.solver);
                let solver = &mut self.solver;
                let (info, xi) = self.scaled.solve_with(&mut self.qp, &mut self.u, |qp, scale, z| {
                    for (j, s) in scale.iter().enumerate() {
                        rows.column_mut(j).scale_mut(*s);
                    }
                    let f_max = (0..qp.dim()).map(|i| qp.f[i].abs()).fold(0.0, f64::max);
                    let rho = dm.penalty * (1.0 + f_max);
                    let rows = MatRef::from_column_major_slice(rows.as_slice(), rows.nrows(), rows.ncols());
                    match cone {
                        ConeSolver::ActiveSet(cone) => {
                            let info = plain(solver, qp, scale, z);
                            cone.solve_from(qp, rows, offset, rho, z, info)
                        }
                        ConeSolver::Clarabel(cone) => cone.solve(qp, rows, offset, rho, z),
                    }
                });
                relaxation = xi;
                info
            }
            _ => {
                let solver = &mut self.solver;
                self.scaled.solve_with(&mut self.qp, &mut self.u, |qp, scale, z| plain(solver, qp, scale, z))
            }
        };
        let qp_time = start.elapsed().as_secs_f64();
        let tau = if info.status == SolveStatus::Failed || self.u.iter().any(|v| !v.is_finite()) {
            self.u.fill(0.0);
            // Inside Ω the local law is the certified fallback.
            let local = match (self.dual.as_ref(), self.problem.dual_mode.as_ref()) {
                (Some(dual), Some(dm)) if terminal_value <= 1.0 => {
                    let (qdd, limit) = (&window.current().qdd, &self.problem.torque_limit);
                    local_law(&self.model, dm, &dual.delta, &q, &qd, qdd, &self.disturbance, limit)
                }
                _ => None,
            };
            local.unwrap_or_else(|| self.fallback(&q))
        } else {
            Vector::<N>::from_fn(|j, _| self.u[j])
        };
        let active = (0..m).filter(|&i| self.u[i].abs() >= self.problem.torque_limit[i % N] * (1.0 - 1e-9)).count();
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

/// The report's status of a solve.
fn report_status(status: SolveStatus) -> QpStatus {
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

/// The local law (ERRATA 12) `τ = M (q''_rc + H δ) + C q' + G - τ_d`, if it
/// is within the torque limits.
#[allow(clippy::too_many_arguments, reason = "the law's inputs, each named")]
fn local_law<R: Dynamics<N>, const N: usize>(
    model: &R,
    dm: &DualMode,
    delta: &[f64],
    q: &Vector<N>,
    qd: &Vector<N>,
    qdd_ref: &Vector<N>,
    disturbance: &Vector<N>,
    limit: &Vector<N>,
) -> Option<Vector<N>> {
    let v = Vector::<N>::from_fn(|j, _| (0..2 * N).map(|c| dm.h[(j, c)] * delta[c]).sum::<f64>());
    let tau = model.inverse_dynamics(q, qd, &(qdd_ref + v)) - disturbance;
    tau.iter().zip(limit.iter()).all(|(t, l)| t.abs() <= *l).then_some(tau)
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
