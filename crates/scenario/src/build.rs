use std::sync::Arc;

use cesmpc_baselines::{ComputedTorque, Mpc33, Mpc33Variant};
use cesmpc_contour::Path;
use cesmpc_control::{
    Controller, ControllerError, Estimated, GuardSettings, Guarded, HoldTorque, JointState, ModelPrediction, Reference,
    ReferenceWindow, ReportFields, Step,
};
use cesmpc_lmi::{TerminalDesign, TerminalMethod, terminal_ingredients};
use cesmpc_model::{Dynamics, Plant, PlantSettings, Vector};
use cesmpc_mpc::{DualMode, MpcProblem, PredictiveController, SolverSettings, TerminalPolicy, Weights};
use cesmpc_sim::{FailingSteps, Fault, FaultKind, MetricSettings, Metrics, RunLog, simulate_with_faults};

use crate::error::{BuildError, ScenarioError};
use crate::robot::Robot;
use crate::settings::{estimator_settings, per_joint};
use crate::spec::{
    BackupSpec, ControllerSpec, ControllerSpecs, GuardSpec, ModeSpec, PerJoint, ScenarioSpec, TerminalDesignSpec,
};

/// Exact-penalty weight of the terminal-constraint relaxation (equilibrated units).
const TERMINAL_PENALTY: f64 = 1e4;

/// A controller shown under the scenario's name for it.
struct Named<C> {
    name: String,
    inner: C,
}

impl<C> Named<C> {
    fn new(name: &str, inner: C) -> Self {
        Self { name: name.to_owned(), inner }
    }
}

impl<C: Controller<N, D>, const N: usize, const D: usize> Controller<N, D> for Named<C> {
    fn name(&self) -> &str {
        &self.name
    }
    fn report_fields(&self) -> ReportFields {
        self.inner.report_fields()
    }
    fn window_len(&self) -> usize {
        self.inner.window_len()
    }
    fn set_torque_limit(&mut self, limit: &Vector<N>) -> Result<(), ControllerError> {
        self.inner.set_torque_limit(limit)
    }
    fn set_disturbance(&mut self, torque: &Vector<N>) -> Result<(), ControllerError> {
        self.inner.set_disturbance(torque)
    }
    fn step(
        &mut self,
        k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError> {
        self.inner.step(k, state, window)
    }
}

/// A controller as the engine runs it.
pub type BoxedController<const N: usize, const D: usize> = Box<dyn Controller<N, D> + Send>;

/// Everything a run needs, built from a validated scenario, for a robot
/// model `R` with `N` joints and a `D`-dimensional task space.
#[derive(Clone)]
pub struct Setup<R, const N: usize, const D: usize> {
    /// Scenario name.
    pub name: String,
    /// The controllers' model of the arm.
    pub model: R,
    /// The simulated arm (the model with the mismatch applied).
    pub plant_arm: R,
    /// Plant settings (period, substeps, limits, friction, noise).
    pub plant_settings: PlantSettings<N>,
    /// The desired path.
    pub path: Arc<dyn Path<D>>,
    /// The sampled reference (with look-ahead beyond the run).
    pub reference: Reference<N, D>,
    /// Number of control steps.
    pub steps: usize,
    /// Initial joint position and velocity, rad and rad/s.
    pub initial_state: (Vector<N>, Vector<N>),
    /// Metric settings.
    pub metric_settings: MetricSettings,
    /// Faults injected into every run (`[[fault]]`).
    pub faults: Vec<Fault>,
    /// The supervisor every controller runs in, if any (`[guard]`, or any
    /// fault).
    pub guard: Option<GuardSettings<N>>,
    guard_spec: GuardSpec,
    controllers: ControllerSpecs,
    /// Terminal sets of the dual-mode controllers, synthesised once at build.
    terminal_sets: Vec<Option<DualMode>>,
}

impl<R, const N: usize, const D: usize> std::fmt::Debug for Setup<R, N, D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Setup")
            .field("name", &self.name)
            .field("joints", &N)
            .field("task_dimension", &D)
            .field("steps", &self.steps)
            .finish_non_exhaustive()
    }
}

/// One controller's run and its metrics.
#[derive(Debug, Clone)]
pub struct ControllerRun<const N: usize, const D: usize> {
    /// Controller name.
    pub name: String,
    /// The recorded time series.
    pub log: RunLog<N, D>,
    /// The summary numbers.
    pub metrics: Metrics<N>,
}

/// What a robot family contributes to a setup: the two models, the path
/// and the joint reference (inverse kinematics is the robot's own).
pub(crate) struct RobotParts<R, const N: usize, const D: usize> {
    pub(crate) model: R,
    pub(crate) plant_arm: R,
    pub(crate) path: Arc<dyn Path<D>>,
    pub(crate) reference: Reference<N, D>,
    pub(crate) steps: usize,
    /// Torque limits when `[plant]` gives none (a URDF file's efforts).
    pub(crate) default_torque_limit: Option<Vec<f64>>,
}

impl<R: Robot<N, D>, const N: usize, const D: usize> Setup<R, N, D> {
    /// The robot-independent part of building: plant settings, initial state,
    /// metrics, terminal sets; then every controller is built once, so that
    /// a bad combination fails here and not half-way through a run.
    pub(crate) fn assemble(spec: &ScenarioSpec, parts: RobotParts<R, N, D>) -> Result<Self, ScenarioError> {
        let plant_settings = spec.plant_settings::<N>(parts.default_torque_limit.as_deref())?;
        let start = parts.reference.at(0);
        let initial_state = (start.q + per_joint::<N>("run.initial_error", &spec.run.initial_error)?, start.qd);
        let metric_settings = spec.metric_settings();
        metric_settings.validate().map_err(ScenarioError::build)?;
        let faults =
            spec.fault.iter().enumerate().map(|(i, f)| f.to_fault(&format!("fault[{i}]"))).collect::<Result<_, _>>()?;
        // The guard knows the encoders: a repeated count of a slow joint is
        // not a stale reading.
        let guard = (spec.guard.is_some() || !spec.fault.is_empty()).then(|| GuardSettings {
            max_jump: spec.guard.unwrap_or_default().max_jump,
            resolution: plant_settings.sensors.resolution(),
            ..GuardSettings::new(spec.run.sample_period, plant_settings.torque_limit)
        });
        let mut setup = Self {
            name: spec.name.clone(),
            model: parts.model,
            plant_arm: parts.plant_arm,
            plant_settings,
            path: parts.path,
            reference: parts.reference,
            steps: parts.steps,
            initial_state,
            metric_settings,
            faults,
            guard,
            guard_spec: spec.guard.unwrap_or_default(),
            controllers: spec.controller.clone(),
            terminal_sets: Vec::new(),
        };
        let samples = terminal_samples(&setup.reference);
        let mut designed: Vec<(TerminalKey<N>, DualMode)> = Vec::new();
        setup.terminal_sets = spec
            .controller
            .0
            .iter()
            .map(|(name, c)| {
                let Some((key, policy)) = terminal_request::<N>(name, c)? else { return Ok(None) };
                // Controllers with the same design share one synthesis.
                let set = match designed.iter().find(|(k, _)| *k == key) {
                    Some((_, set)) => set.clone(),
                    None => {
                        let (period, limit) = (setup.reference.period(), setup.plant_settings.torque_limit);
                        let set = terminal_set(&setup.model, name, &key, period, &limit, &samples)?;
                        designed.push((key, set.clone()));
                        set
                    }
                };
                Ok(Some(DualMode { policy, ..set }))
            })
            .collect::<Result<_, ScenarioError>>()?;
        setup.plant()?;
        setup.controllers()?;
        Ok(setup)
    }

    /// A fresh plant at the initial state.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] if the plant rejects its settings.
    pub fn plant(&self) -> Result<Plant<R, N>, ScenarioError> {
        Plant::new(self.plant_arm.clone(), self.plant_settings, self.initial_state.0, self.initial_state.1)
            .map_err(ScenarioError::build)
    }

    /// The scenario's controllers, in file order; with the scenario's
    /// solver faults injected and inside the guard, if it has them.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] if a controller rejects its parameters.
    pub fn controllers(&self) -> Result<Vec<BoxedController<N, D>>, ScenarioError> {
        self.controllers
            .0
            .iter()
            .zip(&self.terminal_sets)
            .map(|((name, spec), terminal)| {
                let mut c = self.controller(name, spec, terminal.as_ref())?;
                if self.faults.iter().any(|f| f.kind == FaultKind::SolverError) {
                    c = Box::new(FailingSteps::new(c, &self.faults, self.reference.period()));
                }
                if let Some(guard) = self.guard {
                    let predictor = ModelPrediction(self.model.clone());
                    let guarded = Guarded::with_parts(c, guard, predictor, self.backup()?);
                    c = Box::new(guarded.map_err(|e| ScenarioError::build_at("guard", e))?);
                }
                Ok(c)
            })
            .collect()
    }

    /// The guard's backup law.
    fn backup(&self) -> Result<BoxedController<N, D>, ScenarioError> {
        let g = &self.guard_spec;
        match g.backup {
            BackupSpec::Hold => Ok(Box::new(HoldTorque)),
            BackupSpec::Ctc => {
                let ctc =
                    ComputedTorque::new(self.model.clone(), Vector::repeat(g.backup_kp), Vector::repeat(g.backup_kd))
                        .map_err(|e| ScenarioError::build_at("guard", e))?;
                Ok(Box::new(ctc))
            }
        }
    }

    fn controller(
        &self,
        name: &str,
        spec: &ControllerSpec,
        terminal: Option<&DualMode>,
    ) -> Result<BoxedController<N, D>, ScenarioError> {
        let parts = ControllerParts { model: &self.model, plant: &self.plant_settings };
        build_controller(&parts, name, spec, terminal)
    }

    /// Runs one controller on a fresh plant and evaluates the metrics.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] if the plant cannot be built.
    pub fn run(&self, controller: &mut (dyn Controller<N, D> + Send)) -> Result<ControllerRun<N, D>, ScenarioError> {
        let mut plant = self.plant()?;
        let log = simulate_with_faults(&mut plant, controller, &self.reference, self.steps, &self.faults);
        let metrics = Metrics::evaluate(&log, &self.reference, &*self.path, &self.metric_settings);
        Ok(ControllerRun { name: log.controller.clone(), log, metrics })
    }

    /// Runs every controller of the scenario.
    ///
    /// # Errors
    /// As [`Setup::controllers`] and [`Setup::run`].
    pub fn run_all(&self) -> Result<Vec<ControllerRun<N, D>>, ScenarioError> {
        let mut runs = Vec::new();
        self.run_each(|_, _, run| {
            runs.push(run);
            Ok::<(), ScenarioError>(())
        })?;
        Ok(runs)
    }

    /// Runs every controller of the scenario, one after the other, and
    /// hands each run to `each(done, total, run)` as it finishes (e.g. to
    /// report progress); an error of `each` stops the remaining runs.
    ///
    /// # Errors
    /// As [`Setup::controllers`] and [`Setup::run`], or the error of `each`.
    pub fn run_each<E: From<ScenarioError>>(
        &self,
        mut each: impl FnMut(usize, usize, ControllerRun<N, D>) -> Result<(), E>,
    ) -> Result<(), E> {
        let mut controllers = self.controllers()?;
        let total = controllers.len();
        for (done, controller) in controllers.iter_mut().enumerate() {
            each(done + 1, total, self.run(controller.as_mut())?)?;
        }
        Ok(())
    }
}

/// What every controller of one robot is built from: the controllers' model
/// and the plant's settings (the sampling period `T`, s, the torque limits,
/// N m, and the sensors and noise an estimator's defaults derive from).
pub(crate) struct ControllerParts<'a, R, const N: usize> {
    pub(crate) model: &'a R,
    pub(crate) plant: &'a PlantSettings<N>,
}

/// The controller a `[controller.<name>]` table describes, for `parts`,
/// with the terminal set of its dual or terminal mode.
///
/// # Errors
/// [`ScenarioError::Build`] at `controller.<name>` if it rejects its
/// parameters.
pub(crate) fn build_controller<R: Robot<N, D>, const N: usize, const D: usize>(
    parts: &ControllerParts<'_, R, N>,
    name: &str,
    spec: &ControllerSpec,
    terminal: Option<&DualMode>,
) -> Result<BoxedController<N, D>, ScenarioError> {
    let w = |field: &str, v: &PerJoint| per_joint::<N>(&format!("controller.{name}.{field}"), v);
    let context = format!("controller.{name}");
    let err = |e: BuildError| ScenarioError::build_at(&context, e);
    let period = parts.plant.period;
    let model = || parts.model.clone();
    let estimated = |c: BoxedController<N, D>| -> Result<BoxedController<N, D>, ScenarioError> {
        let Some(e) = spec.estimator() else { return Ok(c) };
        let settings = estimator_settings::<N>(&format!("{context}.estimator"), e, parts.plant)?;
        let estimator = Estimated::new(c, model(), settings)
            .map_err(|e| ScenarioError::build_at(&format!("{context}.estimator"), BuildError::from(e)))?;
        Ok(Box::new(estimator))
    };
    let mpc33 = |variant, q1: &PerJoint, q2: &PerJoint, r: &PerJoint| -> Result<BoxedController<N, D>, ScenarioError> {
        let law =
            Mpc33::new(model(), variant, w("q1", q1)?, w("q2", q2)?, w("r", r)?, period).map_err(|e| err(e.into()))?;
        Ok(Box::new(Named::new(name, law)))
    };
    let predictive =
        |lambda, horizon, q1: &PerJoint, q2: &PerJoint, r: &PerJoint, rate, damping, backend, max_iterations| {
            let (q1, q2, r, rate) = (w("q1", q1)?, w("q2", q2)?, w("r", r)?, w("rate", rate)?);
            let problem = MpcProblem {
                horizon,
                lambda,
                damping,
                dual_mode: terminal.cloned(),
                ..MpcProblem::new(period, parts.plant.torque_limit, Weights { q1, q2, r, rate, terminal: None })
            };
            let solver = SolverSettings { backend, max_iterations };
            let c = PredictiveController::new(name, model(), problem, solver).map_err(|e| err(e.into()))?;
            Ok::<BoxedController<N, D>, ScenarioError>(Box::new(c))
        };
    let controller = match spec {
        ControllerSpec::Ctc { kp, kd, .. } => {
            let ctc = ComputedTorque::new(model(), w("kp", kp)?, w("kd", kd)?).map_err(|e| err(e.into()))?;
            Box::new(Named::new(name, ctc))
        }
        ControllerSpec::Mpc33Printed { q1, q2, r } => mpc33(Mpc33Variant::AsPrinted, q1, q2, r)?,
        ControllerSpec::Mpc33OneStep { q1, q2, r } => mpc33(Mpc33Variant::OneStepMinimiser, q1, q2, r)?,
        ControllerSpec::CesMpc { lambda, horizon, q1, q2, r, rate, damping, backend, max_iterations, .. } => {
            predictive(*lambda, *horizon, q1, q2, r, rate, *damping, *backend, *max_iterations)?
        }
        ControllerSpec::Mpc { horizon, q1, q2, r, rate, backend, max_iterations, .. } => {
            predictive(0.0, *horizon, q1, q2, r, rate, cesmpc_mpc::DEFAULT_DAMPING, *backend, *max_iterations)?
        }
    };
    estimated(controller)
}

/// What a terminal set is designed from: the stage weights `Q1`, `Q2` and
/// the method. Controllers with equal keys share one design.
pub(crate) type TerminalKey<const N: usize> = (Vector<N>, Vector<N>, TerminalMethod);

/// The terminal-set design a controller needs and the policy it runs it
/// with: `None` unless it is CES-MPC in the dual or terminal mode.
///
/// # Errors
/// [`ScenarioError::Invalid`] when a weight has the wrong number of joints.
pub(crate) fn terminal_request<const N: usize>(
    name: &str,
    spec: &ControllerSpec,
) -> Result<Option<(TerminalKey<N>, TerminalPolicy)>, ScenarioError> {
    let ControllerSpec::CesMpc {
        q1,
        q2,
        mode: mode @ (ModeSpec::Dual | ModeSpec::Terminal),
        terminal_design,
        terminal_r,
        ..
    } = spec
    else {
        return Ok(None);
    };
    let q1 = per_joint(&format!("controller.{name}.q1"), q1)?;
    let q2 = per_joint(&format!("controller.{name}.q2"), q2)?;
    let policy = match mode {
        ModeSpec::Terminal => TerminalPolicy::EveryStep,
        _ => TerminalPolicy::Switching,
    };
    let method = match terminal_design {
        TerminalDesignSpec::MaxVolume => TerminalMethod::MaxVolume,
        TerminalDesignSpec::Lqr => TerminalMethod::Lqr { r: *terminal_r },
    };
    Ok(Some(((q1, q2, method), policy)))
}

/// The `(q, q', q'')` of every reference sample, which a terminal set is
/// designed over.
pub(crate) fn terminal_samples<const N: usize, const D: usize>(
    reference: &Reference<N, D>,
) -> Vec<(Vector<N>, Vector<N>, Vector<N>)> {
    reference.samples().iter().map(|s| (s.q, s.qd, s.qdd)).collect()
}

/// The terminal set of the dual mode for the design `key`, the sampling
/// period (s), the torque limits (N m) and the reference `samples`
/// ([`terminal_ingredients`]), with the paper's switching policy.
///
/// # Errors
/// [`ScenarioError::Build`] at `controller.<name>` when no acceleration
/// margin remains or the SDP cannot be solved and certified.
pub(crate) fn terminal_set<R: Dynamics<N>, const N: usize>(
    model: &R,
    name: &str,
    key: &TerminalKey<N>,
    period: f64,
    torque_limit: &Vector<N>,
    samples: &[(Vector<N>, Vector<N>, Vector<N>)],
) -> Result<DualMode, ScenarioError> {
    let (q1, q2, method) = *key;
    let design = TerminalDesign { period, q1, q2, torque_limit: *torque_limit, reference: samples, method };
    let set =
        terminal_ingredients(model, &design).map_err(|e| ScenarioError::build_at(&format!("controller.{name}"), e))?;
    Ok(DualMode { p: set.p, h: set.h, penalty: TERMINAL_PENALTY, policy: TerminalPolicy::Switching })
}
