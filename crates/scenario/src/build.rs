use std::sync::Arc;

use cesmpc_contour::Path;
use cesmpc_control::{Controller, GuardSettings, Reference};
use cesmpc_model::{JointLimits, Plant, PlantSettings, Vector};
use cesmpc_mpc::DualMode;
use cesmpc_sim::{FailingSteps, Fault, FaultKind, MetricSettings, Metrics, RunLog, simulate_with_faults};

use crate::FieldPath;
use crate::config::{BoxedController, Components, ControllerConfig, GuardConfig};
use crate::error::ScenarioError;
use crate::robot::Robot;
use crate::settings::ArmLimits;
use crate::spec::ScenarioSpec;
use crate::terminal_set::TerminalKey;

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
    /// The arm's limits (`[limits]` and the plant's torque limits applied):
    /// what the predictive controllers keep and the metrics count.
    pub limits: JointLimits<N>,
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
    guard: Option<GuardConfig<N>>,
    /// The controllers, resolved, with their terminal sets designed.
    controllers: Vec<ControllerConfig<N>>,
}

impl<R, const N: usize, const D: usize> Setup<R, N, D> {
    /// The settings of the guard every controller runs in, if any
    /// (`[guard]`, or any fault).
    pub fn guard(&self) -> Option<&GuardSettings<N>> {
        self.guard.as_ref().map(|g| &g.settings)
    }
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
    /// The limits the arm states (a URDF file's `<limit>`s).
    pub(crate) arm_limits: ArmLimits,
}

impl<R: Robot<N, D>, const N: usize, const D: usize> Setup<R, N, D> {
    /// The robot-independent part of building: the scenario's components
    /// resolved for `N` joints, the initial state and the terminal sets of
    /// the dual- and terminal-mode controllers (one synthesis per design).
    pub(crate) fn assemble(spec: &ScenarioSpec, parts: RobotParts<R, N, D>) -> Result<Self, ScenarioError> {
        let Components { plant, limits, metrics, faults, guard, initial_error, mut controllers } =
            spec.components::<N>(&parts.arm_limits)?;
        let start = parts.reference.at(0);
        let initial_state = (start.q + initial_error, start.qd);
        if let Some(j) = (0..N).find(|&j| !limits.position_within(j, initial_state.0[j])) {
            return Err(ScenarioError::invalid(
                FieldPath::parse("run.initial_error").index(j),
                initial_state.0[j],
                format!(
                    "starts joint {} at {} rad, outside its position limits [{}, {}] ([limits], margins included)",
                    j + 1,
                    initial_state.0[j],
                    limits.lower[j],
                    limits.upper[j]
                ),
            ));
        }
        let samples = terminal_samples(&parts.reference);
        let mut designed: Vec<(TerminalKey<N>, DualMode)> = Vec::new();
        for config in &mut controllers {
            let Some(request) = config.terminal_request() else { continue };
            // Controllers with the same design share one synthesis.
            let set = match designed.iter().find(|(key, _)| *key == request.key) {
                Some((_, set)) => set.clone(),
                None => {
                    let period = parts.reference.period();
                    let set = request.design(&parts.model, config.table(), period, &plant.torque_limit, &samples)?;
                    designed.push((request.key, set.clone()));
                    set
                }
            };
            config.set_terminal_set(set);
        }
        let setup = Self {
            name: spec.name.clone(),
            model: parts.model,
            plant_arm: parts.plant_arm,
            plant_settings: plant,
            limits,
            path: parts.path,
            reference: parts.reference,
            steps: parts.steps,
            initial_state,
            metric_settings: metrics,
            faults,
            guard,
            controllers,
        };
        setup.plant()?;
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

    /// The scenario's controllers, in file order, instantiated from their
    /// resolved configuration; with the scenario's solver faults injected
    /// and inside the guard, if it has them.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] if a controller breaks down numerically
    /// while it is put together (its parameters were checked when the
    /// scenario was resolved).
    pub fn controllers(&self) -> Result<Vec<BoxedController<N, D>>, ScenarioError> {
        self.controllers.iter().map(|config| self.instantiate(config)).collect()
    }

    /// The scenario's controller `name` alone, as [`Setup::controllers`]
    /// makes it; `None` when the scenario has no controller of that name.
    ///
    /// # Errors
    /// As [`Setup::controllers`].
    pub fn controller(&self, name: &str) -> Result<Option<BoxedController<N, D>>, ScenarioError> {
        self.controllers.iter().find(|c| c.name() == name).map(|config| self.instantiate(config)).transpose()
    }

    /// One controller from its configuration, with the scenario's solver
    /// faults and guard.
    fn instantiate(&self, config: &ControllerConfig<N>) -> Result<BoxedController<N, D>, ScenarioError> {
        let mut c = config.instantiate(&self.model)?;
        if self.faults.iter().any(|f| f.kind == FaultKind::SolverError) {
            c = Box::new(FailingSteps::new(c, &self.faults, self.reference.period()));
        }
        match &self.guard {
            Some(guard) => guard.wrap(c, &self.model),
            None => Ok(c),
        }
    }

    /// Runs one controller on a fresh plant and evaluates the metrics.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] if the plant cannot be built.
    pub fn run(&self, controller: &mut (dyn Controller<N, D> + Send)) -> Result<ControllerRun<N, D>, ScenarioError> {
        let mut plant = self.plant()?;
        let log = simulate_with_faults(&mut plant, controller, &self.reference, self.steps, &self.faults);
        let metrics = Metrics::evaluate(&log, &self.reference, &*self.path, Some(&self.limits), &self.metric_settings);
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

/// The `(q, q', q'')` of every reference sample, which a terminal set is
/// designed over.
pub(crate) fn terminal_samples<const N: usize, const D: usize>(
    reference: &Reference<N, D>,
) -> Vec<(Vector<N>, Vector<N>, Vector<N>)> {
    reference.samples().iter().map(|s| (s.q, s.qd, s.qdd)).collect()
}
