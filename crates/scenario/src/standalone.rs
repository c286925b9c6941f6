//! One controller for a robot on its own: no path, no plant, no run. The
//! scenario schema's `[arm]` and one controller table, built for a user's
//! own loop, which hands it the reference window at every step (the Python
//! package's `Controller.new`).

use serde::Deserialize;

use cesmpc_model::{PlantSettings, Vector};

use crate::FieldPath;
use crate::config::{BoxedController, ControllerConfig, GuardConfig, TerminalRequest};
use crate::erased::{ErasedController, erase, row};
use crate::erased_robot::{ErasedRobot, erase_robot};
use crate::error::ScenarioError;
use crate::families::{ArmVisitor, ResolvedArm, TypedArm};
use crate::robot::Robot;
use crate::settings::torque_limits;
use crate::spec::{ArmSpec, ControllerSpec, GuardSpec, LimitsSpec, PerJoint, PlaneSpec};
use crate::terminal_set::TerminalSet;

/// A controller and the robot it is for, with the scenario schema's
/// tables: `arm` as `[arm]` and `controller` as a `[controller.<name>]`
/// table (docs/scenarios.md).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerRecipe {
    /// Where it came from, named in errors (e.g. `<dict>`).
    #[serde(skip)]
    pub source: String,
    /// The controller's name in its reports (default: its `kind`).
    #[serde(default)]
    pub name: Option<String>,
    /// The controllers' model of the arm.
    pub arm: ArmSpec,
    /// The plane a two-joint URDF chain moves in: its task coordinates are
    /// the tip's in this plane (as `[path.plane]`). Only for such chains.
    #[serde(default)]
    pub plane: Option<PlaneSpec>,
    /// Sampling period T, s (default 0.002, the paper's).
    #[serde(default = "default_sample_period")]
    pub sample_period: f64,
    /// Symmetric torque limits, N m, one for all joints or one per joint
    /// (default: a URDF file's `<limit effort>`; required for the two-link
    /// arm).
    #[serde(default)]
    pub torque_limit: Option<PerJoint>,
    /// The position and speed limits the predictive controllers keep, as a
    /// scenario's `[limits]` (default: the URDF file's `<limit>`, the
    /// two-link arm's stated ones, with the default margins).
    #[serde(default)]
    pub limits: LimitsSpec,
    /// The controller, chosen by `kind`.
    pub controller: ControllerSpec,
    /// The supervisor the controller runs in, as a scenario's `[guard]`
    /// (none when absent): readings checked, a failed step replaced by the
    /// backup law, the torque clamped to the limits.
    #[serde(default)]
    pub guard: Option<GuardSpec>,
}

pub(crate) fn default_sample_period() -> f64 {
    0.002
}

/// The joint reference a dual- or terminal-mode controller's terminal set is
/// designed over (its acceleration margin must hold along it): `L` samples
/// of `q`, `q'`, `q''` (rad, rad/s, rad/s²), row after row (`L x N` values
/// each).
#[derive(Debug, Clone, Copy)]
pub struct JointSamples<'a> {
    /// Values per row as laid out (it must be the arm's joints).
    pub columns: usize,
    /// Positions, rad.
    pub q: &'a [f64],
    /// Velocities, rad/s.
    pub qd: &'a [f64],
    /// Accelerations, rad/s².
    pub qdd: &'a [f64],
}

/// Code that takes a built controller of any number of joints `N` and task
/// dimension `D`.
pub trait ControllerVisitor {
    /// What the visit returns.
    type Output;
    /// Called with the controller.
    fn visit<const N: usize, const D: usize>(self, controller: BoxedController<N, D>) -> Self::Output;
}

impl ControllerRecipe {
    /// Parses a recipe from a TOML table (keys `name`, `arm`, `plane`,
    /// `sample_period`, `torque_limit`, `controller`, `guard`); `source`
    /// names it in errors.
    ///
    /// # Errors
    /// [`ScenarioError::Parse`] for unknown keys or wrong types.
    pub fn from_table(table: toml::Table, source: &str) -> Result<Self, ScenarioError> {
        let recipe = Self::deserialize(toml::Value::Table(table))
            .map_err(|e| ScenarioError::parse(FieldPath::root(), e).in_source(source))?;
        Ok(Self { source: source.to_owned(), ..recipe })
    }

    /// The controller's name.
    pub fn controller_name(&self) -> &str {
        self.name.as_deref().unwrap_or_else(|| self.controller.kind())
    }

    /// Validates the recipe and builds its controller, which `visitor`
    /// receives typed by the arm's joints and task dimension. A CES-MPC in
    /// the dual or terminal mode designs its terminal set over `reference`,
    /// which it then needs; the other controllers ignore it.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] for a value out of range (naming the
    /// field), a missing or misshapen `reference`, or a `plane` where none
    /// belongs; [`ScenarioError::Build`] when the URDF file cannot be read or
    /// the terminal set cannot be designed.
    pub fn build<V: ControllerVisitor>(
        &self,
        reference: Option<JointSamples<'_>>,
        visitor: V,
    ) -> Result<V::Output, ScenarioError> {
        self.build_typed(Terminal::Design(reference), visitor).map_err(|e| e.in_source(&self.source))
    }

    /// [`ControllerRecipe::build`] with a terminal set designed before
    /// ([`ControllerRecipe::design_terminal_set`], or loaded with
    /// [`TerminalSet::from_json`]) instead of a reference to design one over:
    /// no SDP runs.
    ///
    /// # Errors
    /// As [`ControllerRecipe::build`]; [`ScenarioError::Invalid`] at
    /// `terminal_set` for a controller that takes none (not a dual- or
    /// terminal-mode CES-MPC) or a set designed for other joints, period,
    /// weights, design or torque limits (the field named).
    pub fn build_with_terminal_set<V: ControllerVisitor>(
        &self,
        terminal_set: &TerminalSet,
        visitor: V,
    ) -> Result<V::Output, ScenarioError> {
        self.build_typed(Terminal::Given(terminal_set), visitor).map_err(|e| e.in_source(&self.source))
    }

    /// The terminal set the recipe's dual- or terminal-mode CES-MPC designs
    /// over `reference`, as a value: to give to several controllers of the
    /// same weights, period and limits (whatever their mode), or to save.
    ///
    /// # Errors
    /// As [`ControllerRecipe::build`]; [`ScenarioError::Invalid`] at
    /// `controller.mode` for a controller without a terminal set.
    pub fn design_terminal_set(&self, reference: JointSamples<'_>) -> Result<TerminalSet, ScenarioError> {
        struct Design<'a>(&'a ControllerRecipe, JointSamples<'a>);
        impl ModelVisitor for Design<'_> {
            type Output = TerminalSet;
            fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
                self,
                model: R,
                arm: &ResolvedArm,
            ) -> Result<TerminalSet, ScenarioError> {
                let (config, request, plant) = self.0.config_for::<N>(arm)?;
                let Some(request) = request else {
                    return Err(ScenarioError::invalid(
                        "controller.mode",
                        "single",
                        "only a dual- or terminal-mode CES-MPC has a terminal set",
                    ));
                };
                let samples = joint_samples::<N>(Some(self.1))?;
                let set = request.design(&model, &config, &plant, &samples)?;
                Ok(TerminalSet::new(&request.key, plant.period, &plant.torque_limit, &samples, &set))
            }
        }
        visit_model(&self.arm, self.plane.as_ref(), Design(self, reference)).map_err(|e| e.in_source(&self.source))
    }

    /// [`ControllerRecipe::build`] with the controller's joint count and task
    /// dimension erased ([`ErasedController`]); it has no reference of its
    /// own, so every step is given its window. With `terminal_set`, a dual-
    /// or terminal-mode CES-MPC takes it instead of designing one over
    /// `reference` ([`ControllerRecipe::build_with_terminal_set`]).
    ///
    /// # Errors
    /// As [`ControllerRecipe::build`] and
    /// [`ControllerRecipe::build_with_terminal_set`].
    pub fn build_erased(
        &self,
        reference: Option<JointSamples<'_>>,
        terminal_set: Option<&TerminalSet>,
    ) -> Result<Box<dyn ErasedController>, ScenarioError> {
        struct Erase;
        impl ControllerVisitor for Erase {
            type Output = Box<dyn ErasedController>;
            fn visit<const N: usize, const D: usize>(self, controller: BoxedController<N, D>) -> Self::Output {
                erase(controller, None)
            }
        }
        match terminal_set {
            Some(set) => self.build_with_terminal_set(set, Erase),
            None => self.build(reference, Erase),
        }
    }

    fn build_typed<V: ControllerVisitor>(
        &self,
        terminal: Terminal<'_>,
        visitor: V,
    ) -> Result<V::Output, ScenarioError> {
        /// The recipe's controller on the typed model.
        struct Build<'a, V> {
            recipe: &'a ControllerRecipe,
            terminal: Terminal<'a>,
            visitor: V,
        }
        impl<V: ControllerVisitor> ModelVisitor for Build<'_, V> {
            type Output = V::Output;
            fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
                self,
                model: R,
                arm: &ResolvedArm,
            ) -> Result<V::Output, ScenarioError> {
                let controller = self.recipe.controller_for::<_, N, D>(&model, arm, self.terminal)?;
                Ok(self.visitor.visit(controller))
            }
        }
        visit_model(&self.arm, self.plane.as_ref(), Build { recipe: self, terminal, visitor })
    }

    /// The recipe's controller configuration for `N` joints, the terminal
    /// set it needs designed (if any) and the plant settings it was
    /// resolved for, validated first: the limits the `arm` states (a URDF
    /// file's efforts) stand in for a missing torque limit, and its
    /// position and speed limits, with `limits` and its margins, are what a
    /// predictive controller keeps.
    fn config_for<const N: usize>(
        &self,
        arm: &ResolvedArm,
    ) -> Result<(ControllerConfig<N>, Option<TerminalRequest<N>>, PlantSettings<N>), ScenarioError> {
        let arm = arm.limits();
        let default_limits = arm.torque.as_deref();
        let period = self.sample_period;
        if !(period.is_finite() && period > 0.0) {
            return Err(ScenarioError::invalid("sample_period", period, "must be finite and > 0"));
        }
        let torque_limit = torque_limits::<N>("torque_limit", self.torque_limit.as_ref(), default_limits)?;
        if let Some((j, x)) = torque_limit.iter().enumerate().find(|(_, x)| !(x.is_finite() && **x > 0.0)) {
            return Err(ScenarioError::invalid(FieldPath::parse("torque_limit").index(j), x, "must be finite and > 0"));
        }
        let name = self.controller_name();
        self.controller.check_sizes(&FieldPath::parse("controller"))?;
        // No plant: the sensors are the user's, so an estimator's noise
        // levels are given in its table (ideal sensors give no defaults).
        let plant = PlantSettings::new(period, 1, torque_limit);
        // The arm's position and speed limits (the URDF file's, the two-link
        // arm's stated ones) with `[limits]` in their place, tightened by its
        // margins, as a scenario keeps them.
        let (_, limits) = arm.resolve::<N>(&self.limits, torque_limit)?;
        let (config, request) = ControllerConfig::resolve(
            name,
            &FieldPath::parse("controller"),
            &self.controller,
            (&plant, &limits),
            usize::MAX,
        )?;
        Ok((config, request, plant))
    }

    /// The controller for the typed model `arm`, its terminal set (if it has
    /// one) designed over the reference or given.
    fn controller_for<R: Robot<N, D>, const N: usize, const D: usize>(
        &self,
        model: &R,
        arm: &ResolvedArm,
        terminal: Terminal<'_>,
    ) -> Result<BoxedController<N, D>, ScenarioError> {
        let (mut config, request, plant) = self.config_for::<N>(arm)?;
        match (request, terminal) {
            (Some(request), Terminal::Design(reference)) => {
                let samples = joint_samples::<N>(reference)?;
                let set = request.design(model, &config, &plant, &samples)?;
                request.apply(&mut config, set);
            }
            (Some(request), Terminal::Given(given)) => {
                let set = request.take(given, plant.period, &plant.torque_limit)?;
                request.apply(&mut config, set);
            }
            (None, Terminal::Given(_)) => {
                return Err(ScenarioError::invalid(
                    "terminal_set",
                    "given",
                    "only a dual- or terminal-mode CES-MPC takes a terminal set",
                ));
            }
            (None, Terminal::Design(_)) => {}
        }
        let controller = config.instantiate(model)?;
        match self.guard {
            Some(g) => GuardConfig::new(g, &plant)?.wrap(controller, model),
            None => Ok(controller),
        }
    }
}

/// Where a recipe's dual- or terminal-mode controller gets its terminal set.
#[derive(Debug, Clone, Copy)]
enum Terminal<'a> {
    /// Designed over this joint reference (required for those modes).
    Design(Option<JointSamples<'a>>),
    /// Designed before.
    Given(&'a TerminalSet),
}

/// Code that takes the typed model of an `[arm]`.
trait ModelVisitor {
    /// What the visit returns.
    type Output;
    /// Called with the model and the arm it was made from.
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
        self,
        model: R,
        arm: &ResolvedArm,
    ) -> Result<Self::Output, ScenarioError>;
}

/// The typed model of `arm`, handed to `visitor`: the paper's two-link arm,
/// or the URDF chain (two joints: planar, in `plane`, which only such a
/// chain takes).
fn visit_model<V: ModelVisitor>(
    arm: &ArmSpec,
    plane: Option<&PlaneSpec>,
    visitor: V,
) -> Result<V::Output, ScenarioError> {
    let resolved = arm.read(None)?;
    if plane.is_some() && !resolved.takes_plane() {
        return Err(ScenarioError::invalid(
            "plane",
            "given",
            "only a two-joint URDF chain takes a plane (its task coordinates); the others move in their own task space",
        ));
    }
    /// The arm's model, typed.
    struct Model<'a, V>(&'a ResolvedArm, V);
    impl<V: ModelVisitor> ArmVisitor for Model<'_, V> {
        type Output = V::Output;
        fn visit<A: TypedArm<R, N, D>, R: Robot<N, D>, const N: usize, const D: usize>(
            self,
            arm: &A,
        ) -> Result<V::Output, ScenarioError> {
            self.1.visit(arm.model()?, self.0)
        }
    }
    let plane = || {
        let missing = || ScenarioError::invalid("plane", "missing", "a two-joint chain moves in a plane: give `plane`");
        plane.ok_or_else(missing)?.plane()
    };
    resolved.visit(plane, Model(&resolved, visitor))
}

/// The robot model of `arm` (the scenario schema's `[arm]`: the paper's
/// arm, or a URDF chain, planar in `plane` for two joints) with its joint
/// count and task dimension erased; `source` names it in errors. The
/// paper's arm has joints `joint1`, `joint2` and no limits.
///
/// # Errors
/// [`ScenarioError::Invalid`] for a value out of range or a `plane` where
/// none belongs; [`ScenarioError::Build`] when the URDF file cannot be read
/// or its chain is refused.
pub fn erased_robot(
    arm: &ArmSpec,
    plane: Option<&PlaneSpec>,
    source: &str,
) -> Result<Box<dyn ErasedRobot>, ScenarioError> {
    struct Erase;
    impl ModelVisitor for Erase {
        type Output = Box<dyn ErasedRobot>;
        fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
            self,
            model: R,
            arm: &ResolvedArm,
        ) -> Result<Box<dyn ErasedRobot>, ScenarioError> {
            Ok(erase_robot(model, arm.joint_names(), arm.stated_limits()))
        }
    }
    visit_model(arm, plane, Erase).map_err(|e| e.in_source(source))
}

/// The samples of `reference` as vectors of `N` joints, checked.
fn joint_samples<const N: usize>(
    reference: Option<JointSamples<'_>>,
) -> Result<Vec<(Vector<N>, Vector<N>, Vector<N>)>, ScenarioError> {
    let Some(r) = reference else {
        return Err(ScenarioError::invalid(
            "reference",
            "missing",
            "the dual and terminal modes design their terminal set over the joint reference the controller will \
             follow: give its q, qd and qdd",
        ));
    };
    let rows = r.q.len() / N;
    for (what, values) in [("q", r.q), ("qd", r.qd), ("qdd", r.qdd)] {
        if r.columns != N || values.is_empty() || values.len() != rows * N || r.q.len() % N != 0 {
            return Err(ScenarioError::invalid(
                FieldPath::parse("reference").key(what),
                format!("{} values", values.len()),
                format!("needs L x {N} values (L samples of {N} joints), as many samples as q"),
            ));
        }
        if let Some(x) = values.iter().find(|x| !x.is_finite()) {
            return Err(ScenarioError::invalid(FieldPath::parse("reference").key(what), x, "must be finite"));
        }
    }
    Ok((0..rows).map(|k| (row(r.q, k), row(r.qd, k), row(r.qdd, k))).collect())
}
