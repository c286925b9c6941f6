use cesmpc_baselines::{ComputedTorque, Mpc33, Mpc33Variant};
use cesmpc_contour::{PlanarPath, Timing, Trajectory};
use cesmpc_control::{Controller, ControllerError, JointState, Reference, ReferenceWindow, ReportFields, Step};
use cesmpc_lmi::{TerminalDesign, terminal_ingredients};
use cesmpc_model::{Elbow, Friction, MeasurementNoise, Plant, PlantSettings, TwoLinkArm, TwoLinkParams};
use cesmpc_mpc::{Backend, DualMode, MpcProblem, PredictiveController, SolverSettings, Weights};
use cesmpc_sim::{MetricSettings, Metrics, RunLog, simulate};
use nalgebra::Vector2;

use crate::ScenarioError;
use crate::spec::{
    BackendSpec, ControllerSpec, ControllerSpecs, ElbowSpec, ModeSpec, PathSpec, PerJoint, ScenarioSpec,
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

impl<C: Controller<2, 2>> Controller<2, 2> for Named<C> {
    fn name(&self) -> &str {
        &self.name
    }
    fn report_fields(&self) -> ReportFields {
        self.inner.report_fields()
    }
    fn window_len(&self) -> usize {
        self.inner.window_len()
    }
    fn step(
        &mut self,
        k: usize,
        state: &JointState<2>,
        window: &ReferenceWindow<'_, 2, 2>,
    ) -> Result<Step<2>, ControllerError> {
        self.inner.step(k, state, window)
    }
}

/// A controller as the engine runs it.
pub type BoxedController = Box<dyn Controller<2, 2> + Send>;

/// Everything a run needs, built from a validated scenario.
#[derive(Debug, Clone)]
pub struct Setup {
    /// Scenario name.
    pub name: String,
    /// The controllers' model of the arm.
    pub model: TwoLinkArm,
    /// The simulated arm (the model with the mismatch factors applied).
    pub plant_arm: TwoLinkArm,
    /// Plant settings (period, substeps, limits, friction, noise).
    pub plant_settings: PlantSettings<2>,
    /// The desired path.
    pub path: PlanarPath,
    /// The sampled reference (with look-ahead beyond the run).
    pub reference: Reference<2, 2>,
    /// Number of control steps.
    pub steps: usize,
    /// Initial joint position and velocity, rad and rad/s.
    pub initial_state: (Vector2<f64>, Vector2<f64>),
    /// Metric settings.
    pub metric_settings: MetricSettings,
    controllers: ControllerSpecs,
    /// Terminal sets of the dual-mode controllers, synthesised once at build.
    terminal_sets: Vec<Option<DualMode>>,
}

/// One controller's run and its metrics.
#[derive(Debug, Clone)]
pub struct ControllerRun {
    /// Controller name.
    pub name: String,
    /// The recorded time series.
    pub log: RunLog<2, 2>,
    /// The summary numbers.
    pub metrics: Metrics<2>,
}

fn v2(a: [f64; 2]) -> Vector2<f64> {
    Vector2::new(a[0], a[1])
}

impl Setup {
    pub(crate) fn new(spec: &ScenarioSpec) -> Result<Self, ScenarioError> {
        let a = &spec.arm;
        let params = TwoLinkParams { m1: a.m1, m2: a.m2, l1: a.l1, l2: a.l2, g: a.g };
        let model = TwoLinkArm::new(params).map_err(ScenarioError::build)?;
        let mm = &spec.plant.mismatch;
        let plant_arm = TwoLinkArm::new(TwoLinkParams {
            m1: a.m1 * mm.m1,
            m2: a.m2 * mm.m2,
            l1: a.l1 * mm.l1,
            l2: a.l2 * mm.l2,
            g: a.g,
        })
        .map_err(ScenarioError::build)?;

        let path = match spec.path {
            PathSpec::Circle { center, radius, start_angle } => {
                PlanarPath::Circle { center: v2(center), radius, start_angle }
            }
            PathSpec::Ellipse { center, semi_major, semi_minor, rotation, start_angle } => {
                PlanarPath::Ellipse { center: v2(center), semi_major, semi_minor, rotation, start_angle }
            }
            PathSpec::Lemniscate { center, half_width, half_height } => {
                PlanarPath::Lemniscate { center: v2(center), half_width, half_height }
            }
            PathSpec::Line { start, end } => PlanarPath::Line { start: v2(start), end: v2(end) },
        };
        let t = &spec.timing;
        let timing = match (t.period, t.travel_time) {
            (Some(period), _) => Timing::Cruise { ramp: t.ramp, rate: 1.0 / period },
            (None, Some(duration)) => Timing::RestToRest { ramp: t.ramp, duration },
            (None, None) => return Err(ScenarioError::build("timing has neither period nor travel_time")),
        };
        let r = &spec.run;
        let period = r.sample_period;
        let steps = ((r.duration / period).round() as usize).max(1);
        let elbow = match a.elbow {
            ElbowSpec::Positive => Elbow::Positive,
            ElbowSpec::Negative => Elbow::Negative,
        };
        let reference = Reference::from_inverse_kinematics(
            &Trajectory { path, timing },
            &model,
            |p| model.inverse_kinematics(p, elbow),
            |q| model.singularity_measure(q),
            r.singularity_margin,
            period,
            steps + 1 + spec.controller.max_horizon(),
        )
        .map_err(ScenarioError::build)?;

        let p = &spec.plant;
        let friction = match &p.friction {
            Some(f) => Some(Friction {
                viscous: v2(f.viscous.resolve("plant.friction.viscous")?),
                coulomb: v2(f.coulomb.resolve("plant.friction.coulomb")?),
                smoothing_velocity: f.smoothing_velocity,
            }),
            None => None,
        };
        let plant_settings = PlantSettings {
            period,
            substeps: p.substeps,
            torque_limit: v2(p.torque_limit.resolve("plant.torque_limit")?),
            friction,
            noise: p.noise.map(|n| MeasurementNoise {
                position_std: n.position_std,
                velocity_std: n.velocity_std,
                seed: n.seed,
            }),
        };
        let start = reference.at(0);
        let initial_state = (start.q + v2(r.initial_error.resolve("run.initial_error")?), start.qd);
        let mt = &spec.metrics;
        let metric_settings = MetricSettings {
            settling_window: mt.settling_window,
            contour_tolerance: mt.contour_tolerance,
            path_resolution: mt.path_resolution,
        };
        metric_settings.validate().map_err(ScenarioError::build)?;
        let setup = Self {
            name: spec.name.clone(),
            model,
            plant_arm,
            plant_settings,
            path,
            reference,
            steps,
            initial_state,
            metric_settings,
            controllers: spec.controller.clone(),
            terminal_sets: Vec::new(),
        };
        let mut setup = setup;
        setup.terminal_sets = spec
            .controller
            .0
            .iter()
            .map(|(name, c)| match c {
                ControllerSpec::CesMpc { q1, q2, mode: ModeSpec::Dual, .. } => {
                    let q1 = v2(q1.resolve(&format!("controller.{name}.q1"))?);
                    let q2 = v2(q2.resolve(&format!("controller.{name}.q2"))?);
                    setup.terminal_set(name, &q1, &q2).map(Some)
                }
                _ => Ok(None),
            })
            .collect::<Result<_, _>>()?;
        // Build the plant and the controllers once, so that a bad combination
        // fails here and not half-way through a run.
        setup.plant()?;
        setup.controllers()?;
        Ok(setup)
    }

    /// A fresh plant at the initial state.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] if the plant rejects its settings.
    pub fn plant(&self) -> Result<Plant<TwoLinkArm, 2>, ScenarioError> {
        Plant::new(self.plant_arm, self.plant_settings, self.initial_state.0, self.initial_state.1)
            .map_err(ScenarioError::build)
    }

    /// The scenario's controllers, in file order.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] if a controller rejects its parameters.
    pub fn controllers(&self) -> Result<Vec<BoxedController>, ScenarioError> {
        self.controllers
            .0
            .iter()
            .zip(&self.terminal_sets)
            .map(|((name, spec), terminal)| self.controller(name, spec, terminal.as_ref()))
            .collect()
    }

    fn controller(
        &self,
        name: &str,
        spec: &ControllerSpec,
        terminal: Option<&DualMode>,
    ) -> Result<BoxedController, ScenarioError> {
        let w = |field: &str, v: &PerJoint| v.resolve(&format!("controller.{name}.{field}")).map(v2);
        let err = |e: &dyn std::fmt::Display| ScenarioError::build(format!("controller.{name}: {e}"));
        let period = self.reference.period();
        let mpc33 = |variant, q1: &PerJoint, q2: &PerJoint, r: &PerJoint| -> Result<BoxedController, ScenarioError> {
            let law =
                Mpc33::new(self.model, variant, w("q1", q1)?, w("q2", q2)?, w("r", r)?, period).map_err(|e| err(&e))?;
            Ok(Box::new(Named::new(name, law)))
        };
        let predictive = |lambda, horizon, q1: &PerJoint, q2: &PerJoint, r: &PerJoint, damping, backend| {
            let (q1, q2, r) = (w("q1", q1)?, w("q2", q2)?, w("r", r)?);
            let problem = MpcProblem {
                horizon,
                lambda,
                damping,
                dual_mode: terminal.cloned(),
                ..MpcProblem::new(period, self.plant_settings.torque_limit, Weights { q1, q2, r, terminal: None })
            };
            let backend = match backend {
                BackendSpec::Auto => Backend::Auto,
                BackendSpec::ActiveSet => Backend::ActiveSet,
                BackendSpec::DualActiveSet => Backend::DualActiveSet,
                BackendSpec::Clarabel => Backend::Clarabel,
            };
            let solver = SolverSettings { backend, ..SolverSettings::default() };
            let c = PredictiveController::new(name, self.model, problem, solver).map_err(|e| err(&e))?;
            Ok::<BoxedController, ScenarioError>(Box::new(c))
        };
        match spec {
            ControllerSpec::Ctc { kp, kd } => {
                let ctc = ComputedTorque::new(self.model, w("kp", kp)?, w("kd", kd)?).map_err(|e| err(&e))?;
                Ok(Box::new(Named::new(name, ctc)))
            }
            ControllerSpec::Mpc33Printed { q1, q2, r } => mpc33(Mpc33Variant::AsPrinted, q1, q2, r),
            ControllerSpec::Mpc33OneStep { q1, q2, r } => mpc33(Mpc33Variant::OneStepMinimiser, q1, q2, r),
            ControllerSpec::CesMpc { lambda, horizon, q1, q2, r, damping, backend, .. } => {
                predictive(*lambda, *horizon, q1, q2, r, *damping, *backend)
            }
            ControllerSpec::Mpc { horizon, q1, q2, r, backend } => {
                predictive(0.0, *horizon, q1, q2, r, cesmpc_mpc::DEFAULT_DAMPING, *backend)
            }
        }
    }

    /// The terminal set of the dual mode for stage weights `q1`, `q2`, the
    /// plant's torque limits and the whole reference
    /// ([`terminal_ingredients`]).
    ///
    /// # Errors
    /// [`ScenarioError::Build`] when no acceleration margin remains or the
    /// SDP cannot be solved and certified.
    pub fn terminal_set(&self, name: &str, q1: &Vector2<f64>, q2: &Vector2<f64>) -> Result<DualMode, ScenarioError> {
        let samples: Vec<_> = self.reference.samples().iter().map(|s| (s.q, s.qd, s.qdd)).collect();
        let design = TerminalDesign {
            period: self.reference.period(),
            q1: *q1,
            q2: *q2,
            torque_limit: self.plant_settings.torque_limit,
            reference: &samples,
        };
        let set = terminal_ingredients(&self.model, &design)
            .map_err(|e| ScenarioError::build(format!("controller.{name}: terminal set: {e}")))?;
        Ok(DualMode { p: set.p, h: set.h, penalty: TERMINAL_PENALTY })
    }

    /// Runs one controller on a fresh plant and evaluates the metrics.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] if the plant cannot be built.
    pub fn run(&self, controller: &mut (dyn Controller<2, 2> + Send)) -> Result<ControllerRun, ScenarioError> {
        let mut plant = self.plant()?;
        let log = simulate(&mut plant, controller, &self.reference, self.steps);
        let metrics = Metrics::evaluate(&log, &self.reference, &self.path, &self.metric_settings);
        Ok(ControllerRun { name: log.controller.clone(), log, metrics })
    }

    /// Runs every controller of the scenario.
    ///
    /// # Errors
    /// As [`Setup::controllers`] and [`Setup::run`].
    pub fn run_all(&self) -> Result<Vec<ControllerRun>, ScenarioError> {
        self.controllers()?.iter_mut().map(|c| self.run(c.as_mut())).collect()
    }
}
