//! Scenario files: what to simulate, with which controllers.
//!
//! A scenario is a TOML file, parsed strictly (an unknown key is an error
//! that names the key and the file) and validated (every number finite and
//! in range, with errors that name the field, the value and the reason).
//! [`Scenario::build`] turns it into a [`RobotSetup`], which holds the typed
//! [`Setup`] of the robot that `[arm]` describes (the paper's two-link arm
//! or a URDF chain of 2 to 7 moving joints): the controllers' model, the
//! plant (with its mismatch, friction and noise), the sampled reference and
//! the controllers' resolved configuration; [`Setup::controllers`] makes
//! the controllers and [`Setup::run`] runs one on a fresh plant. Code
//! written once for any number of joints reaches the typed setup through
//! [`RobotSetup::visit`]; bindings hold an [`ErasedController`].
//!
//! The schema is documented field by field on [`spec::ScenarioSpec`] and in
//! `docs/scenarios.md`.
//!
//! In math, a scenario fixes the model `(M, C, G)` of the controllers and
//! the plant's (with its mismatch), the path `c(s)` and its time law `s(t)`,
//! the joint reference `r_k` sampled from them at `t = kT` by inverse
//! kinematics, the initial state `q(0) = q_r(0) + e_0`, and the controllers
//! `κ`; a run is `K = duration / T` steps of the closed loop.
//!
//! # Example
//!
//! A scenario as text: the paper's arm on a circle, with CTC and CES-MPC;
//! every controller runs on a fresh plant, and the metrics come by name (SI
//! units).
//!
//! ```
//! use cesmpc_scenario::Scenario;
//!
//! let text = r#"
//! name = "example"
//! [arm]
//! model = "two-link"
//! m1 = 1.0
//! m2 = 0.25
//! l1 = 0.2
//! l2 = 0.2
//! g = 9.8
//! [plant]
//! torque_limit = [10.0, 1.0]
//! [path]
//! shape = "circle"
//! center = [0.25, 0.05]
//! radius = 0.1
//! [timing]
//! ramp = 0.5
//! period = 5.0
//! [run]
//! sample_period = 0.002
//! duration = 1.5
//! initial_error = [0.03, -0.03]
//! [controller.ctc]
//! kp = 300
//! kd = 20
//! [controller.ces-mpc]
//! mode = "single"
//! "#;
//! let runs = Scenario::from_toml(text, "example.toml")?.build()?.run_all_metrics()?;
//! let settled = |name: &str| {
//!     let (_, metrics) = runs.iter().find(|(n, _)| n == name).expect("a controller of the scenario");
//!     metrics.iter().find(|(m, _)| m == "contour_max_settled [m]").map(|(_, v)| *v).expect("a metric")
//! };
//! assert!(settled("ces-mpc") < settled("ctc"));
//! # Ok::<(), cesmpc_scenario::ScenarioError>(())
//! ```

mod build;
mod config;
mod culprit;
mod erased;
mod erased_plant;
mod erased_robot;
mod error;
mod families;
mod field;
mod input_error;
mod joints;
mod kinds;
mod locate;
mod log_metrics;
mod paths;
mod plan;
mod robot;
mod robot_setup;
mod robots;
mod settings;
pub mod spec;
mod standalone;
mod summary;
mod terminal_set;
mod validate;

pub use build::{ControllerRun, Setup};
pub use cesmpc_model::ErrorChain;
pub use config::BoxedController;
pub use erased::{ErasedController, ErasedStepError, WindowSlices, erase};
pub use erased_plant::{ErasedPlant, ErasedPlantError};
pub use erased_robot::{ErasedRobot, ErasedRobotError};
pub use error::{BuildError, Location, ScenarioError, SyntaxError};
pub use families::{ResolvedArm, TwoLink, Urdf};
pub use field::{FieldPath, Segment};
pub use input_error::InputError;
pub use locate::position as locate;
pub use log_metrics::{LogArrays, log_metrics};
pub use plan::{ErasedPath, ReferenceArrays, ReferenceRecipe};
pub use robot::Robot;
use robot_setup::CheckedArm;
pub use robot_setup::{MAX_JOINTS, MIN_JOINTS, NamedMetrics, RobotSetup, RunsVisitor, SetupVisitor};
pub use spec::{ApproachSpec, ScenarioSpec};
pub use standalone::{ControllerRecipe, ControllerVisitor, JointSamples, erased_robot};
pub use summary::RunSummary;
pub use terminal_set::{TERMINAL_SET_FORMAT, TerminalSet};

use serde::Deserialize;
use std::path::Path;

/// A parsed and validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Where it came from (file name, or a label for built-in text).
    pub source: String,
    /// The parsed and validated content (read it with [`Scenario::spec`],
    /// change it with [`Scenario::edited`], which validates again).
    spec: ScenarioSpec,
    /// The text it was parsed from, to locate build errors in it.
    text: Option<String>,
    /// `[arm]` resolved, its file read once.
    files: ResolvedArm,
    /// What validation resolved: the arm typed by its robot type and the
    /// components for its joints, from which [`Scenario::build`] builds.
    checked: CheckedArm,
}

/// Two scenarios are equal when they came from the same place with the
/// same content (what validation resolved follows from it).
impl PartialEq for Scenario {
    fn eq(&self, other: &Self) -> bool {
        (&self.source, &self.spec, &self.text, &self.files) == (&other.source, &other.spec, &other.text, &other.files)
    }
}

impl Scenario {
    /// Parses and validates scenario text; `source` names it in errors.
    ///
    /// # Errors
    /// [`ScenarioError::Parse`] for bad TOML, unknown keys or wrong types,
    /// [`ScenarioError::Invalid`] for values out of range.
    pub fn from_toml(text: &str, source: &str) -> Result<Self, ScenarioError> {
        let mut spec: ScenarioSpec =
            toml::from_str(text).map_err(|e| parse_error(text, e).in_source(source).located(text))?;
        // A URDF file is found next to the scenario file.
        if let (Some(file), Some(folder)) =
            (spec.arm.file_mut(), Path::new(source).parent().filter(|_| Path::new(source).is_file()))
            && Path::new(file.as_str()).is_relative()
        {
            *file = folder.join(file.as_str()).display().to_string();
        }
        let located = |e: ScenarioError| e.in_source(source).located(text);
        let files = spec.arm.read(None).map_err(located)?;
        let checked = spec.check(&files).map_err(located)?;
        Ok(Self { source: source.to_owned(), spec, text: Some(text.to_owned()), files, checked })
    }

    /// Parses and validates a scenario given as a TOML table (e.g. a base
    /// scenario with sweep overrides applied); `source` names it in errors.
    ///
    /// # Errors
    /// As [`Scenario::from_toml`].
    pub fn from_table(table: toml::Table, source: &str) -> Result<Self, ScenarioError> {
        Self::from_table_with(table, source, None)
    }

    /// As [`Scenario::from_table`], taking the files of `known` (e.g. the
    /// first point of a sweep) instead of reading them again where `table`
    /// names the same ones: the URDF chain of the same file, base and tip.
    ///
    /// # Errors
    /// As [`Scenario::from_toml`].
    pub fn from_table_reusing(table: toml::Table, source: &str, known: &Scenario) -> Result<Self, ScenarioError> {
        Self::from_table_with(table, source, Some(&known.files))
    }

    fn from_table_with(table: toml::Table, source: &str, known: Option<&ResolvedArm>) -> Result<Self, ScenarioError> {
        let spec = match ScenarioSpec::deserialize(toml::Value::Table(table.clone())) {
            Ok(spec) => spec,
            Err(e) => {
                let context = culprit::culprit(&table, None).unwrap_or_default();
                return Err(ScenarioError::parse(context, e).in_source(source));
            }
        };
        let files = spec.arm.read(known).map_err(|e| e.in_source(source))?;
        let checked = spec.check(&files).map_err(|e| e.in_source(source))?;
        Ok(Self { source: source.to_owned(), spec, text: None, files, checked })
    }

    /// Reads, parses and validates a scenario file.
    ///
    /// # Errors
    /// [`ScenarioError::Io`] if the file cannot be read, otherwise as
    /// [`Scenario::from_toml`].
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let source = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|cause| ScenarioError::Io { source_name: source.clone(), cause })?;
        Self::from_toml(&text, &source)
    }

    /// The scenario's `name` (its output folder is `out/<name>/`).
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// What the scenario is for.
    pub fn description(&self) -> &str {
        &self.spec.description
    }

    /// The names of its controllers, in file order.
    pub fn controller_names(&self) -> Vec<&str> {
        self.spec.controller.0.iter().map(|(name, _)| name.as_str()).collect()
    }

    /// The schema as parsed and validated, to read; [`Scenario::edited`]
    /// changes it.
    pub fn spec(&self) -> &ScenarioSpec {
        &self.spec
    }

    /// The scenario with `edit` applied to its schema, validated again (a
    /// URDF file is read again only when `[arm]` names another file, base
    /// or tip). The edited scenario has no text: its errors name fields
    /// without their line.
    ///
    /// # Errors
    /// As [`Scenario::from_toml`] for the edited content.
    pub fn edited(&self, edit: impl FnOnce(&mut ScenarioSpec)) -> Result<Self, ScenarioError> {
        let mut spec = self.spec.clone();
        edit(&mut spec);
        let files = spec.arm.read(Some(&self.files)).map_err(|e| e.in_source(&self.source))?;
        let checked = spec.check(&files).map_err(|e| e.in_source(&self.source))?;
        Ok(Self { source: self.source.clone(), spec, text: None, files, checked })
    }

    /// `[arm]` resolved, its file read when the scenario was loaded.
    pub fn arm(&self) -> &ResolvedArm {
        &self.files
    }

    /// The text it was parsed from (`None` when it was given as a table).
    pub fn text(&self) -> Option<&str> {
        self.text.as_deref()
    }

    /// Builds the arm models, plant settings, reference and terminal sets,
    /// and keeps the controllers' resolved configuration, from which
    /// [`Setup::controllers`] and [`Setup::controller`] make them when asked.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] when the path is unreachable or passes too
    /// close to a singularity, or a component rejects its parameters.
    pub fn build(&self) -> Result<RobotSetup, ScenarioError> {
        self.checked.build(&self.spec).map_err(|e| {
            let e = e.in_source(&self.source);
            match &self.text {
                Some(text) => e.located(text),
                None => e,
            }
        })
    }
}

/// The parser's refusal of scenario text: as the parser locates it, except
/// in a controller table, which the parser reads whole and can only place
/// at the first one: there, the key or table at fault.
fn parse_error(text: &str, e: toml::de::Error) -> ScenarioError {
    let Ok(table) = toml::from_str::<toml::Table>(text) else { return ScenarioError::parse(FieldPath::root(), e) };
    match culprit::culprit(&table, Some("controller")) {
        Some(context) => {
            let unplaced = ScenarioSpec::deserialize(toml::Value::Table(table)).err().unwrap_or(e);
            ScenarioError::parse(context, unplaced)
        }
        None => ScenarioError::parse(FieldPath::root(), e),
    }
}
