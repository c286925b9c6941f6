use std::sync::Arc;

use cesmpc_contour::Path;
use cesmpc_control::{ApproachSettings, Controller, GuardSettings, Reference};
use cesmpc_model::{JointLimits, Plant, PlantSettings, Vector};
use cesmpc_mpc::DualMode;
use cesmpc_sim::{FailingSteps, Fault, FaultKind, MetricSettings, Metrics, RunLog, simulate_with_faults};

use crate::FieldPath;
use crate::config::{BoxedController, Components, ControllerConfig, GuardConfig};
use crate::error::ScenarioError;
use crate::robot::Robot;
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
    /// `[approach]`, if any.
    approach: Option<ApproachPlan<N>>,
}

/// How a setup approaches its path from the start posture.
#[derive(Debug, Clone)]
struct ApproachPlan<const N: usize> {
    settings: ApproachSettings,
    /// The limits the approach keeps (the controllers' own).
    kept: JointLimits<N>,
    /// `[metrics] settling_window` of the path alone, s.
    settling_window: f64,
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
}

impl<R: Robot<N, D>, const N: usize, const D: usize> Setup<R, N, D> {
    /// The robot-independent part of building, from the scenario's
    /// `components` resolved for `N` joints: the initial state and the
    /// terminal sets of the dual- and terminal-mode controllers (one
    /// synthesis per design).
    pub(crate) fn assemble(
        spec: &ScenarioSpec,
        parts: RobotParts<R, N, D>,
        components: Components<N>,
    ) -> Result<Self, ScenarioError> {
        let Components {
            plant, limits, metrics, faults, guard, initial_error, approach, controllers: resolved, ..
        } = components;
        // The start first: a wrong start is the error a user should see.
        let start = parts.reference.at(0).q + initial_error;
        check_start(&limits, &start)?;
        let samples = terminal_samples(&parts.reference);
        let mut designed: Vec<(TerminalKey<N>, DualMode)> = Vec::new();
        let mut controllers = Vec::with_capacity(resolved.len());
        for (mut config, request) in resolved {
            if let Some(request) = request {
                // Controllers with the same design share one synthesis.
                let set = match designed.iter().find(|(key, _)| *key == request.key) {
                    Some((_, set)) => set.clone(),
                    None => {
                        let set = request.design(&parts.model, &config, &plant, &samples)?;
                        designed.push((request.key, set.clone()));
                        set
                    }
                };
                request.apply(&mut config, set);
            }
            controllers.push(config);
        }
        let approach =
            approach.map(|(settings, kept)| ApproachPlan { settings, kept, settling_window: metrics.settling_window });
        let mut setup = Self {
            name: spec.name.clone(),
            model: parts.model,
            plant_arm: parts.plant_arm,
            plant_settings: plant,
            limits,
            path: parts.path,
            reference: parts.reference,
            steps: parts.steps,
            initial_state: (start, Vector::zeros()),
            metric_settings: metrics,
            approach,
            faults,
            guard,
            controllers,
        };
        setup.start_at(start)?;
        setup.plant()?;
        Ok(setup)
    }

    /// This setup started at rest at the posture `q0` (rad), within the
    /// position limits: with `[approach]`, the reference's approach now
    /// starts there (and the run's steps and settled window follow its new
    /// duration); without, the arm starts at `q0` with the path's first
    /// velocity, as `run.initial_error = q0 - q_r(0)` would.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] (at `run.initial_error[j]`) for a posture
    /// outside joint `j`'s position limits, [`ScenarioError::Build`] (at
    /// `approach`) when the approach cannot be kept within the limits.
    pub fn starting_at(&self, q0: Vector<N>) -> Result<Self, ScenarioError> {
        let mut setup = self.clone();
        setup.start_at(q0)?;
        Ok(setup)
    }

    /// Puts the start at `q0`: the initial state, and the approach to the
    /// path from there.
    fn start_at(&mut self, q0: Vector<N>) -> Result<(), ScenarioError> {
        check_start(&self.limits, &q0)?;
        let path_steps = self.steps - self.reference.approach_steps();
        match &self.approach {
            Some(plan) => {
                self.reference = self
                    .reference
                    .with_approach(&q0, &plan.kept, &plan.settings, &self.model)
                    .map_err(|e| ScenarioError::build_at("approach", e))?;
                let k = self.reference.approach_steps();
                self.steps = path_steps + k;
                // The settled metrics start their window after the approach.
                self.metric_settings.settling_window = plan.settling_window + k as f64 * self.reference.period();
                self.initial_state = (q0, Vector::zeros());
            }
            None => self.initial_state = (q0, self.reference.at(0).qd),
        }
        Ok(())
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

/// A start posture `q0` within the position `limits`.
///
/// # Errors
/// [`ScenarioError::Invalid`] at `run.initial_error[j]` for the first joint
/// `j` outside its range.
fn check_start<const N: usize>(limits: &JointLimits<N>, q0: &Vector<N>) -> Result<(), ScenarioError> {
    match (0..N).find(|&j| !limits.position_within(j, q0[j])) {
        None => Ok(()),
        Some(j) => Err(ScenarioError::invalid(
            FieldPath::parse("run.initial_error").index(j),
            q0[j],
            format!(
                "starts joint {} at {} rad, outside its position limits [{}, {}] ([limits], margins included)",
                j + 1,
                q0[j],
                limits.lower[j],
                limits.upper[j]
            ),
        )),
    }
}

/// The `(q, q', q'')` of every sample of the path's reference (an approach
/// in front of it excluded), which a terminal set is designed over.
pub(crate) fn terminal_samples<const N: usize, const D: usize>(
    reference: &Reference<N, D>,
) -> Vec<(Vector<N>, Vector<N>, Vector<N>)> {
    reference.samples()[reference.approach_steps()..].iter().map(|s| (s.q, s.qd, s.qdd)).collect()
}
