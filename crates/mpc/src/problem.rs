//! What the predictive controller solves: the problem data, the solver
//! settings and the dual mode's ingredients, each with its checks.

use cesmpc_model::{InvalidParameter, JointLimits, Vector};
use nalgebra::DMatrix;

use crate::condense::Weights;

/// Which QP solver a controller uses (`"auto"`, `"active-set"`,
/// `"dual-active-set"` or `"clarabel"` in a configuration file).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize), serde(rename_all = "kebab-case"))]
pub enum Backend {
    /// The fastest exact backend for the weights (measured in
    /// `docs/benchmarks.md`): [`Backend::DualActiveSet`] on the Hessian's
    /// structure when the weights allow it (R = 0: its inverse in closed
    /// form from a set-up-time part; `R` or a rate weight equal on every
    /// joint: the operator of [`StructuredQp`](crate::StructuredQp), which
    /// never forms `H`), [`Backend::ActiveSet`] otherwise (weights that
    /// differ between joints). The default.
    #[default]
    Auto,
    /// The dense primal active-set method ([`ActiveSet`](cesmpc_qp::ActiveSet)): exact, allocation-free.
    ActiveSet,
    /// The dual active-set method ([`DualActiveSet`](cesmpc_qp::DualActiveSet)): exact, allocation-free; on the
    /// Hessian's structure where the weights allow it (as [`Backend::Auto`]), on the dense `H⁻¹` otherwise.
    DualActiveSet,
    /// Clarabel's interior-point method ([`ClarabelQp`](cesmpc_qp::ClarabelQp)).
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
    /// Joint position and speed limits kept by the predictions over the
    /// whole horizon, as soft rows with an exact penalty
    /// (docs/limits.md); their torque limits must be `torque_limit`.
    /// `None` (the default): torque limits only.
    pub state_limits: Option<JointLimits<N>>,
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
            state_limits: None,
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
    /// Budget of one control step: the working-set changes of all its QP
    /// solves together (the QP without the limit rows, with them, and the
    /// terminal constraint's multiplier search), each solve also capped by
    /// `max_iterations`. When it runs out, the step's torque is a certified
    /// answer instead of the optimum ([`crate::PredictiveController`]: the
    /// local law inside the terminal set, else the last certified plan
    /// shifted, else the iterate made feasible), with the status saying
    /// which. `None` (the default): no bound per step. Not available with
    /// the Clarabel backend, whose iterations only its own cap bounds.
    pub budget: Option<usize>,
    /// Deadline of one control step's solves, from the step's start (wall
    /// time): checked at every iteration and before every solve, it ends
    /// the budget as running out of iterations does, with the same
    /// certified answers. A step can overrun it by the longest work between
    /// two checks (one factorisation of the QP) plus the fallback's (see
    /// docs/realtime.md). `None` (the default): none. Not available with the
    /// Clarabel backend.
    pub deadline: Option<std::time::Duration>,
}

impl SolverSettings {
    /// The iterations one step may take when the step is bounded (by a
    /// budget, or by a deadline alone: then without a count), `None` when it
    /// is not.
    pub fn step_iterations(&self) -> Option<usize> {
        self.budget.or(self.deadline.map(|_| usize::MAX))
    }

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
    /// `H` may be singular), state limits that are not valid
    /// ([`JointLimits::validate`]) or whose torque limits differ from
    /// `torque_limit`, a malformed dual mode, or a terminal weight
    /// other than the dual mode's `P` (the dual mode's terminal cost is its
    /// `P`, eq. 21).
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
        if let (Some(p), Some(d)) = (&self.weights.terminal, &self.dual_mode)
            && p != &d.p
        {
            return bad(
                "terminal".into(),
                p.nrows() as f64,
                "must be unset (or the dual mode's P) with a dual mode, whose P is the terminal weight",
            );
        }
        if let Some(limits) = &self.state_limits {
            limits.validate()?;
            if limits.torque != self.torque_limit {
                return bad("state_limits.torque".into(), limits.torque[0], "must equal torque_limit");
            }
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
    /// [`InvalidParameter`] for an iteration cap or a budget of 0, a
    /// deadline of 0, or a budget or deadline with the Clarabel backend.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        if self.max_iterations == Some(0) {
            return Err(InvalidParameter::new("max_iterations", 0.0, "must be at least 1"));
        }
        if self.deadline == Some(std::time::Duration::ZERO) {
            return Err(InvalidParameter::new("deadline", 0.0, "must be positive"));
        }
        let clarabel = "cannot bound the clarabel backend (only max_iterations does)";
        match (self.budget, self.deadline) {
            (Some(0), _) => Err(InvalidParameter::new("budget", 0.0, "must be at least 1")),
            (Some(b), _) if self.backend == Backend::Clarabel => {
                Err(InvalidParameter::new("budget", b as f64, clarabel))
            }
            (_, Some(d)) if self.backend == Backend::Clarabel => {
                Err(InvalidParameter::new("deadline", d.as_secs_f64(), clarabel))
            }
            _ => Ok(()),
        }
    }
}
