//! The typed configuration a scenario's tables resolve to for an arm of `N`
//! joints: the plant, metrics, faults, guard and every controller as library
//! values, converted once and checked by the libraries' own validation (each
//! rule written once, in the crate that owns it), with the fields named by
//! their path. Validation resolves it; a [`Setup`](crate::Setup) keeps it,
//! and a controller is then only instantiated from it.

use cesmpc_baselines::ComputedTorque;
use cesmpc_control::{
    ApproachSettings, Controller, Estimated, EstimatorSettings, GuardSettings, Guarded, HoldTorque, ModelPrediction,
};
use cesmpc_lmi::{TerminalDesign, terminal_ingredients, terminal_ingredients_within};
use cesmpc_model::{InvalidParameter, JointLimits, PlantSettings, TorqueBounds, Vector, VelocityReading};
use cesmpc_mpc::{DualMode, TerminalPolicy};
use cesmpc_sim::{Fault, MetricSettings};

use crate::FieldPath;
use crate::error::{BuildError, ScenarioError, field_error};
use crate::kinds::{KindContext, KindLaw, Law};
use crate::robot::Robot;
use crate::settings::{ArmLimits, estimator_settings, per_joint};
use crate::spec::{BackupSpec, ControllerSpec, GuardSpec, ScenarioSpec};
use crate::terminal_set::{TerminalKey, TerminalSet};

/// Exact-penalty weight of the terminal-constraint relaxation (equilibrated units).
const TERMINAL_PENALTY: f64 = 1e4;

/// A controller as the engine runs it.
pub type BoxedController<const N: usize, const D: usize> = Box<dyn Controller<N, D> + Send>;

/// Everything of a scenario that a setup needs besides the robot, resolved
/// for `N` joints.
#[derive(Debug, Clone)]
pub(crate) struct Components<const N: usize> {
    /// `[plant]` with the run's period.
    pub(crate) plant: PlantSettings<N>,
    /// The arm's limits with `[limits]` and the plant's torque limits (the
    /// controllers keep them tightened by `[limits]`'s margins).
    pub(crate) limits: JointLimits<N>,
    /// The limits the controllers keep: `limits` tightened by `[limits]`'s
    /// margins.
    pub(crate) kept: JointLimits<N>,
    /// `[metrics]`.
    pub(crate) metrics: MetricSettings,
    /// `[[fault]]`.
    pub(crate) faults: Vec<Fault>,
    /// The supervisor every controller runs in: `[guard]`, or its defaults
    /// when there is any fault.
    pub(crate) guard: Option<GuardConfig<N>>,
    /// `run.initial_error`, rad.
    pub(crate) initial_error: Vector<N>,
    /// `[approach]`, with the limits it keeps (the controllers' ones).
    pub(crate) approach: Option<(ApproachSettings, JointLimits<N>)>,
    /// Every `[controller.<name>]`, in file order, with the terminal set it
    /// needs designed, if any.
    pub(crate) controllers: Vec<(ControllerConfig<N>, Option<TerminalRequest<N>>)>,
}

impl ScenarioSpec {
    /// The scenario's components for `N` joints, checked; `default_limits`
    /// (a URDF file's efforts) stand in for a missing torque limit.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the first bad field.
    pub(crate) fn components<const N: usize>(&self, arm: &ArmLimits) -> Result<Components<N>, ScenarioError> {
        let plant = self.plant_settings::<N>(arm.torque.as_deref())?;
        plant.validate().map_err(|e| field_error("plant", e))?;
        let (limits, kept) = arm.resolve::<N>(&self.limits, plant.torque_limit)?;
        let steps = self.run.steps();
        if let Some(s) = &self.plant.sensors
            && s.delay >= steps
        {
            return Err(ScenarioError::invalid("plant.sensors.delay", s.delay, "must be shorter than the run"));
        }
        if let Some(n) = &self.plant.noise
            && n.velocity_std > 0.0
            && plant.sensors.velocity == VelocityReading::Differenced
        {
            return Err(ScenarioError::invalid(
                "plant.noise.velocity_std",
                n.velocity_std,
                "velocities are not measured ([plant.sensors] velocity = \"none\"): set it to 0",
            ));
        }
        let metrics = self.metric_settings();
        metrics.validate().map_err(|e| field_error("", e))?;
        let controllers = (self.controller.0.iter())
            .map(|(name, spec)| {
                let table = FieldPath::parse("controller").key(name);
                ControllerConfig::resolve(name, &table, spec, (&plant, &kept), steps)
            })
            .collect::<Result<_, _>>()?;
        let faults = self
            .fault
            .iter()
            .enumerate()
            .map(|(i, f)| f.to_fault(&FieldPath::parse("fault").index(i)))
            .collect::<Result<_, _>>()?;
        let guard = (self.guard.is_some() || !self.fault.is_empty())
            .then(|| GuardConfig::new(self.guard.unwrap_or_default(), &plant));
        let initial_error = per_joint::<N>("run.initial_error", &self.run.initial_error)?;
        let approach = self.approach.map(|a| (a.settings(), kept));
        Ok(Components {
            plant,
            limits,
            kept,
            metrics,
            faults,
            guard: guard.transpose()?,
            initial_error,
            approach,
            controllers,
        })
    }
}

/// The guard of `[guard]`: its settings and its backup law.
#[derive(Debug, Clone)]
pub(crate) struct GuardConfig<const N: usize> {
    pub(crate) settings: GuardSettings<N>,
    backup: Backup<N>,
}

/// The law the guard falls back to.
#[derive(Debug, Clone, Copy)]
enum Backup<const N: usize> {
    /// Hold the last torque.
    Hold,
    /// Computed-torque control with these gains, 1/s² and 1/s.
    Ctc { kp: Vector<N>, kd: Vector<N> },
}

impl<const N: usize> GuardConfig<N> {
    /// The guard table `g` (`[guard]`, or a controller recipe's `guard`)
    /// for the plant's period, limits and encoders: a repeated count of a
    /// slow joint is not a stale reading.
    pub(crate) fn new(g: GuardSpec, plant: &PlantSettings<N>) -> Result<Self, ScenarioError> {
        let settings = GuardSettings {
            max_jump: g.max_jump,
            resolution: plant.sensors.resolution(),
            ..GuardSettings::new(plant.period, plant.torque_limit)
        };
        settings.validate().map_err(|e| field_error("", e))?;
        let backup = match g.backup {
            BackupSpec::Hold => Backup::Hold,
            BackupSpec::Ctc => Backup::Ctc { kp: Vector::repeat(g.backup_kp), kd: Vector::repeat(g.backup_kd) },
        };
        Ok(Self { settings, backup })
    }

    /// `inner` inside the guard, which predicts with and falls back on the
    /// controllers' `model`.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] at `guard` if a part refuses its settings.
    pub(crate) fn wrap<R: Robot<N, D>, const D: usize>(
        &self,
        inner: BoxedController<N, D>,
        model: &R,
    ) -> Result<BoxedController<N, D>, ScenarioError> {
        let at = |e: InvalidParameter| ScenarioError::build_at("guard", e);
        let backup: BoxedController<N, D> = match self.backup {
            Backup::Hold => Box::new(HoldTorque),
            Backup::Ctc { kp, kd } => Box::new(ComputedTorque::new(model.clone(), kp, kd).map_err(at)?),
        };
        let guarded = Guarded::with_parts(inner, self.settings, ModelPrediction(model.clone()), backup).map_err(at)?;
        Ok(Box::new(guarded))
    }
}

/// A resolved `[controller.<name>]` table: the law with its library
/// parameters and the estimator in front of it.
#[derive(Debug, Clone)]
pub(crate) struct ControllerConfig<const N: usize> {
    /// The name in reports.
    name: String,
    /// Where its fields are (`controller.<name>`), for errors.
    table: FieldPath,
    law: Law<N>,
    estimator: Option<EstimatorSettings<N>>,
}

/// The terminal-set design a CES-MPC in the dual or terminal mode needs,
/// and the policy it runs it with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TerminalRequest<const N: usize> {
    pub(crate) key: TerminalKey<N>,
    policy: TerminalPolicy,
}

impl<const N: usize> ControllerConfig<N> {
    /// The controller `name` of the table at `table` for the plant's period,
    /// torque limits and sensors (an estimator's defaults derive from them),
    /// the arm's limits (which the predictive controllers keep) and a run
    /// of `steps` control steps, with the terminal set a dual or terminal
    /// mode needs designed (and [applied](TerminalRequest::apply) before
    /// the controller is instantiated).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field.
    pub(crate) fn resolve(
        name: &str,
        table: &FieldPath,
        spec: &ControllerSpec,
        (plant, limits): (&PlantSettings<N>, &JointLimits<N>),
        steps: usize,
    ) -> Result<(Self, Option<TerminalRequest<N>>), ScenarioError> {
        let estimator = match spec.estimator() {
            None => None,
            Some(e) => {
                let settings = estimator_settings::<N>(&table.key("estimator"), e, plant)?;
                let delay = settings.measurement_delay + settings.actuation_delay;
                if delay >= steps {
                    return Err(ScenarioError::invalid(
                        table.key("estimator").key("actuation_delay"),
                        delay,
                        "measurement and actuation delay exceed the run",
                    ));
                }
                Some(settings)
            }
        };
        let (law, terminal) = spec.resolve(&KindContext { table, plant, limits })?;
        Ok((Self { name: name.to_owned(), table: table.clone(), law, estimator }, terminal))
    }

    /// The name in reports.
    pub(crate) fn name(&self) -> &str {
        &self.name
    }

    /// Where its fields are (`controller.<name>`).
    pub(crate) fn table(&self) -> &FieldPath {
        &self.table
    }

    /// The position and speed limits a predictive controller keeps (its
    /// terminal set is designed inside them); `None` for the others.
    pub(crate) fn kept_limits(&self) -> Option<&JointLimits<N>> {
        self.law.kept_limits()
    }

    /// The controller on the controllers' `model` of the arm, behind its
    /// estimator if it has one.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] at the controller's table when a part
    /// refuses (a numerical breakdown: the parameters were checked when
    /// resolved).
    pub(crate) fn instantiate<R: Robot<N, D>, const D: usize>(
        &self,
        model: &R,
    ) -> Result<BoxedController<N, D>, ScenarioError> {
        let law = self.law.instantiate(&self.name, model).map_err(|e| ScenarioError::build_at(&self.table, e))?;
        let Some(settings) = self.estimator else { return Ok(law) };
        let estimated = Estimated::new(law, model.clone(), settings)
            .map_err(|e| ScenarioError::build_at(self.table.key("estimator"), BuildError::from(e)))?;
        Ok(Box::new(estimated))
    }
}

impl<const N: usize> TerminalRequest<N> {
    /// The design `key` (the stage weights Q1, Q2 and the method), run
    /// with `policy` once designed.
    pub(crate) fn new(key: TerminalKey<N>, policy: TerminalPolicy) -> Self {
        Self { key, policy }
    }

    /// Gives `config` (this request's controller) its designed terminal
    /// set (from [`TerminalRequest::design`]), run with the request's
    /// policy.
    pub(crate) fn apply(&self, config: &mut ControllerConfig<N>, set: DualMode) {
        config.law.set_terminal(DualMode { policy: self.policy, ..set });
    }

    /// The terminal set of `config` (this request's controller) for the
    /// plant's sampling period and torque limits and the reference
    /// `samples` `(q, q', q'')` it must hold along
    /// ([`terminal_ingredients`]), inside the position and speed limits the
    /// controller keeps, if any ([`terminal_ingredients_within`]).
    ///
    /// # Errors
    /// [`ScenarioError::Build`] at the controller's table when no
    /// acceleration margin remains, the reference reaches a kept limit, or
    /// the SDP cannot be solved and certified.
    pub(crate) fn design<R: TorqueBounds<N> + Sync>(
        &self,
        model: &R,
        config: &ControllerConfig<N>,
        plant: &PlantSettings<N>,
        samples: &[(Vector<N>, Vector<N>, Vector<N>)],
    ) -> Result<DualMode, ScenarioError> {
        let (q1, q2, method) = self.key;
        let (period, torque_limit) = (plant.period, plant.torque_limit);
        let design = TerminalDesign { period, q1, q2, torque_limit, reference: samples, method };
        let set = match config.kept_limits() {
            Some(limits) => terminal_ingredients_within(model, &design, limits),
            None => terminal_ingredients(model, &design),
        }
        .map_err(|e| ScenarioError::build_at(config.table(), e))?;
        Ok(DualMode { p: set.p, h: set.h, penalty: TERMINAL_PENALTY, policy: self.policy })
    }
}

impl<const N: usize> TerminalRequest<N> {
    /// The dual-mode ingredients of a set designed before, for this
    /// design, the sampling period (s) and the torque limits (N m).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] at `terminal_set.<field>` for a set
    /// designed for something else, or with malformed matrices.
    pub(crate) fn take(
        &self,
        set: &TerminalSet,
        period: f64,
        torque_limit: &Vector<N>,
    ) -> Result<DualMode, ScenarioError> {
        set.dual_mode_for(&self.key, period, torque_limit, self.policy, TERMINAL_PENALTY)
    }
}

#[cfg(test)]
mod tests {
    use cesmpc_model::{TwoLinkArm, TwoLinkParams};

    use super::*;

    fn plant() -> PlantSettings<2> {
        let torque_limit = Vector::<2>::new(10.0, 1.0);
        PlantSettings::new(0.002, 1, torque_limit)
    }

    fn limits() -> JointLimits<2> {
        JointLimits::torque_only(plant().torque_limit)
    }

    fn resolved(table: &str) -> (ControllerConfig<2>, Option<TerminalRequest<2>>) {
        let spec: ControllerSpec = toml::from_str(table).expect("a controller table");
        ControllerConfig::resolve("c", &FieldPath::parse("controller.c"), &spec, (&plant(), &limits()), 100)
            .expect("valid")
    }

    /// The policy of the terminal set `config` runs with, if it has one.
    fn policy(config: &ControllerConfig<2>) -> Option<TerminalPolicy> {
        match &config.law {
            Law::CesMpc(law) => law.problem.dual_mode.as_ref().map(|d| d.policy),
            _ => None,
        }
    }

    /// A dual- or terminal-mode controller asks for its terminal set, which
    /// its request gives it with the mode's policy (whatever the designed
    /// set's); the single mode asks for none.
    #[test]
    fn the_terminal_modes_ask_for_their_set() {
        let params = TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 };
        let arm = TwoLinkArm::new(params).expect("the paper's arm");
        let designed = || DualMode {
            p: nalgebra::DMatrix::identity(4, 4),
            h: nalgebra::DMatrix::zeros(2, 4),
            penalty: 1e4,
            policy: TerminalPolicy::default(),
        };
        for (mode, expected) in [("terminal", TerminalPolicy::EveryStep), ("dual", TerminalPolicy::Switching)] {
            let (mut config, request) = resolved(&format!("kind = \"ces-mpc\"\nmode = \"{mode}\""));
            let request = request.unwrap_or_else(|| panic!("{mode} asks for a terminal set"));
            assert_eq!(policy(&config), None, "{mode}: no set before it is designed");
            request.apply(&mut config, DualMode { policy: TerminalPolicy::EveryStep, ..designed() });
            request.apply(&mut config, DualMode { policy: TerminalPolicy::Switching, ..designed() });
            assert_eq!(policy(&config), Some(expected), "{mode}");
            assert!(config.instantiate::<_, 2>(&arm).is_ok(), "{mode}");
        }
        let (single, request) = resolved("kind = \"ces-mpc\"\nmode = \"single\"");
        assert!(request.is_none());
        assert_eq!(policy(&single), None);
        assert!(single.instantiate::<_, 2>(&arm).is_ok());
    }

    /// A bad value is refused when the table is resolved, at its field.
    #[test]
    fn resolving_names_the_bad_field() {
        for (table, expected, expected_value) in [
            ("kind = \"ctc\"\nkp = [300, -1]\nkd = 20", "controller.c.kp[1]", "-1"),
            ("kind = \"mpc\"\nmax_iterations = 0", "controller.c.max_iterations", "0"),
            ("kind = \"ces-mpc\"\nmax_iterations = 0", "controller.c.max_iterations", "0"),
            ("kind = \"mpc\"\nbudget = 0", "controller.c.budget", "0"),
            ("kind = \"mpc\"\ndeadline = 0.0", "controller.c.deadline", "0"),
            ("kind = \"ces-mpc\"\ndeadline = -1e-4", "controller.c.deadline", "-0.0001"),
            ("kind = \"mpc\"\nbackend = \"clarabel\"\ndeadline = 1e-3", "controller.c.deadline", "0.001"),
        ] {
            let spec: ControllerSpec = toml::from_str(table).expect("a table");
            match ControllerConfig::resolve("c", &FieldPath::parse("controller.c"), &spec, (&plant(), &limits()), 100) {
                Err(ScenarioError::Invalid { field, value, .. }) => {
                    assert_eq!(field.to_string(), expected);
                    assert_eq!(value, expected_value, "{expected}");
                }
                other => panic!("expected the field {expected}, got {other:?}"),
            }
        }
    }
}
