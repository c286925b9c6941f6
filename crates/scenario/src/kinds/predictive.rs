//! `kind = "ces-mpc"` and `"mpc"`: the condensed MPC
//! ([`PredictiveController`]), tracking the corrected reference of eq. (13)
//! (CES-MPC) or the joint reference itself (λ = 0).

use cesmpc_lmi::TerminalMethod;
use cesmpc_model::{InvalidParameter, JointLimits};
use cesmpc_mpc::{Backend, DualMode, MpcProblem, PredictiveController, SolverSettings, TerminalPolicy, Weights};
use serde::Deserialize;

use super::{ControllerKind, KindContext, KindLaw, Resolved};
use crate::config::{BoxedController, TerminalRequest};
use crate::error::{BuildError, ScenarioError};
use crate::robot::Robot;
use crate::spec::{EstimatorSpec, ModeSpec, PerJoint, TerminalDesignSpec, default_zero};

/// `[controller.<name>]` of `kind = "ces-mpc"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CesMpcSpec {
    /// Coupling coefficient λ (default 1, the paper's).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// Horizon Z (default 10, the paper's).
    #[serde(default = "default_horizon")]
    pub horizon: usize,
    /// Position weight Q1, 1/rad² (default 10, the paper's).
    #[serde(default = "default_q1")]
    pub q1: PerJoint,
    /// Velocity weight Q2, s²/rad² (default 0, the paper's).
    #[serde(default = "default_zero")]
    pub q2: PerJoint,
    /// Torque weight R, 1/(N m)² (default 1e-8: recommended; the paper's is 0).
    #[serde(default = "default_r")]
    pub r: PerJoint,
    /// Torque-rate weight S, 1/(N m)² per sample (default 0, the paper's).
    #[serde(default = "default_zero")]
    pub rate: PerJoint,
    /// State estimator in front of the controller (default: none).
    pub estimator: Option<EstimatorSpec>,
    /// Damping μ of J⁺, m (default 1e-4).
    #[serde(default = "default_damping")]
    pub damping: f64,
    /// QP solver (default auto; with `"clarabel"` the terminal and dual
    /// modes' MPC steps use Clarabel's cone for the terminal constraint
    /// too).
    #[serde(default)]
    pub backend: Backend,
    /// Iteration cap of the QP solver (default 10 max(N Z, 20)).
    #[serde(default)]
    pub max_iterations: Option<usize>,
    /// Iterations of all the QP solves of one step together, >= 1 (default:
    /// no bound per step); out of them, the step takes a certified answer
    /// (`cesmpc_mpc::PredictiveController`).
    #[serde(default)]
    pub budget: Option<usize>,
    /// Deadline of one step's solves from the step's start, s (default:
    /// none); past it the step takes a certified answer as out of `budget`.
    #[serde(default)]
    pub deadline: Option<f64>,
    /// `"terminal"` (default: terminal ingredients at every step), `"dual"`
    /// (the paper's: local law inside the terminal set) or `"single"`.
    #[serde(default)]
    pub mode: ModeSpec,
    /// Design of the terminal ingredients (dual and terminal modes):
    /// `"max-volume"` (default, the paper's SDP) or `"lqr"`.
    #[serde(default)]
    pub terminal_design: TerminalDesignSpec,
    /// Acceleration weight of the `"lqr"` design, (rad/s²)⁻² (default 1e-6).
    #[serde(default = "default_terminal_r")]
    pub terminal_r: f64,
}

/// `[controller.<name>]` of `kind = "mpc"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcSpec {
    /// Horizon Z (default 10).
    #[serde(default = "default_horizon")]
    pub horizon: usize,
    /// Position weight Q1 (default 10).
    #[serde(default = "default_q1")]
    pub q1: PerJoint,
    /// Velocity weight Q2 (default 0).
    #[serde(default = "default_zero")]
    pub q2: PerJoint,
    /// Torque weight R (default 1e-8).
    #[serde(default = "default_r")]
    pub r: PerJoint,
    /// Torque-rate weight S, 1/(N m)² per sample (default 0).
    #[serde(default = "default_zero")]
    pub rate: PerJoint,
    /// State estimator in front of the controller (default: none).
    pub estimator: Option<EstimatorSpec>,
    /// QP solver (default auto).
    #[serde(default)]
    pub backend: Backend,
    /// Iteration cap of the QP solver (default 10 max(N Z, 20)).
    #[serde(default)]
    pub max_iterations: Option<usize>,
    /// Iterations of all the QP solves of one step together, >= 1 (default:
    /// no bound per step); out of them, the step takes a certified answer
    /// (`cesmpc_mpc::PredictiveController`).
    #[serde(default)]
    pub budget: Option<usize>,
    /// Deadline of one step's solves from the step's start, s (default:
    /// none); past it the step takes a certified answer as out of `budget`.
    #[serde(default)]
    pub deadline: Option<f64>,
}

fn default_lambda() -> f64 {
    cesmpc_mpc::DEFAULT_LAMBDA
}
fn default_horizon() -> usize {
    cesmpc_mpc::DEFAULT_HORIZON
}
fn default_q1() -> PerJoint {
    PerJoint(vec![10.0])
}
fn default_r() -> PerJoint {
    PerJoint(vec![1e-8])
}
fn default_damping() -> f64 {
    cesmpc_mpc::DEFAULT_DAMPING
}
fn default_terminal_r() -> f64 {
    1e-6
}

/// The condensed MPC's problem; `problem.dual_mode` holds the terminal set
/// of a dual or terminal mode once designed ([`KindLaw::set_terminal`]).
#[derive(Debug, Clone)]
pub(crate) struct PredictiveLaw<const N: usize> {
    pub(crate) problem: Box<MpcProblem<N>>,
    solver: SolverSettings,
}

/// The keys of a predictive table besides its weights.
struct Predictive<'a> {
    lambda: f64,
    horizon: usize,
    damping: f64,
    weights: (&'a PerJoint, &'a PerJoint, &'a PerJoint, &'a PerJoint),
    solver: (Backend, Option<usize>, Option<usize>, Option<f64>),
}

impl Predictive<'_> {
    /// The law for the arm, checked by the problem's and the solver's
    /// validation.
    fn resolve<const N: usize>(&self, arm: &KindContext<'_, N>) -> Result<PredictiveLaw<N>, ScenarioError> {
        let solver = solver_settings(arm, self.solver)?;
        let (q1, q2, r, rate) = self.weights;
        let w = |key, v| arm.per_joint(key, v);
        let weights = Weights { q1: w("q1", q1)?, q2: w("q2", q2)?, r: w("r", r)?, rate: w("rate", rate)?, terminal: None };
        let (period, torque_limit) = (arm.plant.period, arm.plant.torque_limit);
        let problem = MpcProblem {
            horizon: self.horizon,
            lambda: self.lambda,
            damping: self.damping,
            state_limits: Some(*arm.limits),
            ..MpcProblem::new(period, torque_limit, weights)
        };
        problem.validate().map_err(|e| arm.refused(e))?;
        solver.validate().map_err(|e| arm.refused(e))?;
        Ok(PredictiveLaw { problem: Box::new(problem), solver })
    }
}

/// The solver settings of a predictive controller's table; a `deadline`
/// (s) that is not finite and positive is an error naming it.
fn solver_settings<const N: usize>(
    arm: &KindContext<'_, N>,
    (backend, max_iterations, budget, deadline): (Backend, Option<usize>, Option<usize>, Option<f64>),
) -> Result<SolverSettings, ScenarioError> {
    let deadline = match deadline {
        Some(d) if !(d.is_finite() && d > 0.0 && d < 1e9) => {
            return Err(ScenarioError::invalid(arm.table.key("deadline"), d, "must be a positive number of seconds"));
        }
        d => d.map(std::time::Duration::from_secs_f64),
    };
    Ok(SolverSettings { backend, max_iterations, budget, deadline })
}

impl ControllerKind for CesMpcSpec {
    type Law<const N: usize> = PredictiveLaw<N>;

    fn resolve<const N: usize>(&self, arm: &KindContext<'_, N>) -> Result<Resolved<PredictiveLaw<N>, N>, ScenarioError> {
        InvalidParameter::positive("terminal_r", self.terminal_r).map_err(|e| arm.refused(e))?;
        let method = match self.terminal_design {
            TerminalDesignSpec::MaxVolume => TerminalMethod::MaxVolume,
            TerminalDesignSpec::Lqr => TerminalMethod::Lqr { r: self.terminal_r },
        };
        let law = Predictive {
            lambda: self.lambda,
            horizon: self.horizon,
            damping: self.damping,
            weights: (&self.q1, &self.q2, &self.r, &self.rate),
            solver: (self.backend, self.max_iterations, self.budget, self.deadline),
        }
        .resolve(arm)?;
        let policy = match self.mode {
            ModeSpec::Terminal => Some(TerminalPolicy::EveryStep),
            ModeSpec::Dual => Some(TerminalPolicy::Switching),
            ModeSpec::Single => None,
        };
        let weights = &law.problem.weights;
        let terminal = policy.map(|policy| TerminalRequest::new((weights.q1, weights.q2, method), policy));
        Ok((law, terminal))
    }

    fn estimator(&self) -> Option<&EstimatorSpec> {
        self.estimator.as_ref()
    }

    fn horizon(&self) -> usize {
        self.horizon
    }

    fn budget(&self) -> (Option<usize>, Option<f64>) {
        (self.budget, self.deadline)
    }
}

impl ControllerKind for MpcSpec {
    type Law<const N: usize> = PredictiveLaw<N>;

    fn resolve<const N: usize>(&self, arm: &KindContext<'_, N>) -> Result<Resolved<PredictiveLaw<N>, N>, ScenarioError> {
        let law = Predictive {
            lambda: 0.0,
            horizon: self.horizon,
            damping: cesmpc_mpc::DEFAULT_DAMPING,
            weights: (&self.q1, &self.q2, &self.r, &self.rate),
            solver: (self.backend, self.max_iterations, self.budget, self.deadline),
        }
        .resolve(arm)?;
        Ok((law, None))
    }

    fn estimator(&self) -> Option<&EstimatorSpec> {
        self.estimator.as_ref()
    }

    fn horizon(&self) -> usize {
        self.horizon
    }

    fn budget(&self) -> (Option<usize>, Option<f64>) {
        (self.budget, self.deadline)
    }
}

impl<const N: usize> KindLaw<N> for PredictiveLaw<N> {
    fn instantiate<R: Robot<N, D>, const D: usize>(
        &self,
        name: &str,
        model: &R,
    ) -> Result<BoxedController<N, D>, BuildError> {
        let c = PredictiveController::new(name, model.clone(), (*self.problem).clone(), self.solver)?;
        Ok(Box::new(c))
    }

    fn kept_limits(&self) -> Option<&JointLimits<N>> {
        self.problem.state_limits.as_ref()
    }

    fn set_terminal(&mut self, set: DualMode) {
        self.problem.dual_mode = Some(set);
    }
}
