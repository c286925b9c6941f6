use cesmpc_control::{ControllerError, ReferenceError};
use cesmpc_lmi::LmiError;
use cesmpc_model::{InvalidParameter, ModelError};
use thiserror::Error;

use crate::field::{FieldPath, Segment};

/// Why a valid scenario could not be built: the typed error of the component
/// that refused, the source of [`ScenarioError::Build`].
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BuildError {
    /// A parameter was refused (e.g. metric settings, or a controller's
    /// gains and weights).
    #[error(transparent)]
    Parameter(#[from] InvalidParameter),
    /// The arm model or the plant refused its parameters.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The joint reference cannot be built (unreachable path, singularity).
    #[error(transparent)]
    Reference(#[from] ReferenceError),
    /// The terminal set of a dual-mode controller cannot be synthesised and certified.
    #[error("terminal set")]
    TerminalSet(#[from] LmiError),
    /// The URDF file of the arm cannot be read or its chain is refused
    /// (boxed: the error carries the file and the element).
    #[error(transparent)]
    Urdf(Box<cesmpc_urdf::UrdfError>),
    /// A controller refused to be put together (e.g. an estimator in front
    /// of a law that takes no disturbance estimate; boxed: the error is
    /// large).
    #[error(transparent)]
    Controller(Box<ControllerError>),
}

impl From<ControllerError> for BuildError {
    fn from(e: ControllerError) -> Self {
        Self::Controller(Box::new(e))
    }
}

impl From<cesmpc_urdf::UrdfError> for BuildError {
    fn from(e: cesmpc_urdf::UrdfError) -> Self {
        Self::Urdf(Box::new(e))
    }
}

/// The parser's refusal of a scenario, a recipe or a terminal set.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SyntaxError {
    /// Malformed TOML, an unknown key, a wrongly typed or missing value
    /// (with the line and column when read from text).
    #[error(transparent)]
    Toml(Box<toml::de::Error>),
    /// Malformed JSON or a wrongly typed value (a terminal set).
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A terminal set written in another format version.
    #[error("terminal set format {found} (this version reads {expected})")]
    Format {
        /// The file's format.
        found: u32,
        /// The format this version reads.
        expected: u32,
    },
}

impl From<toml::de::Error> for SyntaxError {
    fn from(e: toml::de::Error) -> Self {
        Self::Toml(Box::new(e))
    }
}

/// `": context (line L, column C)"`, or nothing for an empty context.
fn within(context: &FieldPath, location: &Option<Location>) -> String {
    if context.is_empty() { String::new() } else { format!(": {context}{}", at(location)) }
}

/// `" (line L, column C)"`, or nothing.
fn at(location: &Option<Location>) -> String {
    location.map_or_else(String::new, |l| format!(" ({l})"))
}

/// Where something is written in a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Location {
    /// Line, from 1.
    pub line: u32,
    /// Column (characters), from 1.
    pub column: u32,
}

impl Location {
    /// Where `path` is written in the scenario (or sweep) text `text`: the
    /// value, or the nearest enclosing key or table that is written
    /// ([`crate::locate`]); `None` when nothing of it is.
    pub fn of(text: &str, path: &FieldPath) -> Option<Self> {
        let (line, column) = crate::locate::position(text, path)?;
        let clamp = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
        Some(Self { line: clamp(line), column: clamp(column) })
    }
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {}, column {}", self.line, self.column)
    }
}

/// Errors of scenario loading, validation and building. Every message names
/// the scenario source; an error of the parser or of a component is the
/// [`std::error::Error::source`], which the message does not repeat (print
/// the chain with [`cesmpc_model::ErrorChain`] or anyhow's `{:#}`).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario `{source_name}`")]
    Io {
        /// File name.
        source_name: String,
        /// The operating system's error.
        #[source]
        cause: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key or a wrongly typed value.
    #[error("scenario `{source_name}` does not parse{}", within(context, location))]
    Parse {
        /// File name.
        source_name: String,
        /// Where the key or table at fault is in the file, when the
        /// parser's error does not say it (in a controller table, or for a
        /// scenario given as a table).
        location: Option<Location>,
        /// The key or table at fault, when the parser's error does not name
        /// it; empty otherwise.
        context: FieldPath,
        /// The parser's error.
        #[source]
        cause: SyntaxError,
    },
    /// A value is out of range.
    #[error("scenario `{source_name}`: invalid `{field}` = {value}{}: {reason}", at(location))]
    Invalid {
        /// File name.
        source_name: String,
        /// Where the field (or its table, when the field is not written) is
        /// in the file, when known.
        location: Option<Location>,
        /// The field, e.g. `arm.m1`.
        field: FieldPath,
        /// The value as written.
        value: String,
        /// Why it is invalid.
        reason: String,
    },
    /// The scenario is well formed but cannot be built (e.g. unreachable path).
    #[error("scenario `{source_name}` cannot be built{}", within(context, location))]
    Build {
        /// File name.
        source_name: String,
        /// Where the context is in the file; `None` when not known or for
        /// the scenario as a whole.
        location: Option<Location>,
        /// Where in the scenario (e.g. `controller.ces-mpc`); empty for the
        /// scenario as a whole.
        context: FieldPath,
        /// The component's typed error.
        #[source]
        cause: BuildError,
    },
}

impl ScenarioError {
    /// A validation error without a source yet.
    pub(crate) fn invalid(
        field: impl Into<FieldPath>,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        Self::Invalid {
            source_name: String::new(),
            location: None,
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// A parse error at `context` (empty when the parser's error locates
    /// itself), without a source yet.
    pub(crate) fn parse(context: FieldPath, cause: impl Into<SyntaxError>) -> Self {
        Self::Parse { source_name: String::new(), location: None, context, cause: cause.into() }
    }

    /// A build error of the scenario as a whole, without a source yet.
    pub(crate) fn build(cause: impl Into<BuildError>) -> Self {
        Self::Build { source_name: String::new(), location: None, context: FieldPath::root(), cause: cause.into() }
    }

    /// A build error at `context` (a field path), without a source yet.
    pub(crate) fn build_at(context: impl Into<FieldPath>, cause: impl Into<BuildError>) -> Self {
        Self::Build { source_name: String::new(), location: None, context: context.into(), cause: cause.into() }
    }

    /// Locates the error's field (or build context) in the scenario text
    /// `text`: line and column of the value, or of the nearest enclosing
    /// key or table that is written.
    pub(crate) fn located(mut self, text: &str) -> Self {
        if let Self::Invalid { field: path, location, .. }
        | Self::Build { context: path, location, .. }
        | Self::Parse { context: path, location, .. } = &mut self
            && let Some(found) = Location::of(text, path)
        {
            *location = Some(found);
        }
        self
    }

    /// Sets the source name.
    pub(crate) fn in_source(mut self, source: &str) -> Self {
        match &mut self {
            Self::Io { source_name, .. }
            | Self::Parse { source_name, .. }
            | Self::Invalid { source_name, .. }
            | Self::Build { source_name, .. } => *source_name = source.to_owned(),
        }
        self
    }
}

/// The parameters the components take from the run and the plant rather
/// than from their own table, by their name in the components (bare, or
/// under the component's prefix: `guard.period`), and the field of the file
/// that gives them: the sampling period, and the torque limits of the
/// controllers, estimators and guard.
const SHARED_FIELDS: [(&str, &str); 2] = [("period", "run.sample_period"), ("torque_limit", "plant.torque_limit")];

/// A component's refusal of parameter `e.name` under `table` (such as
/// `plant` or `controller.ces-mpc`; the root when the name is already the
/// field's path) as a validation error naming the field: a parameter of
/// [`SHARED_FIELDS`] is named where the file gives it, with its index.
pub(crate) fn field_error(table: impl Into<FieldPath>, e: InvalidParameter) -> ScenarioError {
    let name = FieldPath::parse(&e.name);
    let segments = name.segments();
    let last_key = segments.iter().rposition(|s| matches!(s, Segment::Key(_)));
    let shared = last_key.and_then(|k| {
        let Segment::Key(key) = &segments[k] else { return None };
        let (_, file_field) = SHARED_FIELDS.iter().find(|(shared, _)| shared == key)?;
        // Only indices follow the last key.
        let indices = segments[k + 1..].iter().filter_map(|s| match s {
            Segment::Index(i) => Some(*i),
            Segment::Key(_) => None,
        });
        Some(indices.fold(FieldPath::parse(file_field), |path, i| path.index(i)))
    });
    let field = shared.unwrap_or_else(|| table.into().join(&e.name));
    ScenarioError::invalid(field, e.value, e.reason)
}

/// A model's refusal of its parameters under `prefix`: a refused parameter
/// names its field; any other model error is kept, typed, as a build error
/// there.
pub(crate) fn model_error(prefix: impl Into<FieldPath>, e: ModelError) -> ScenarioError {
    match e {
        ModelError::InvalidParameter(e) => field_error(prefix, e),
        other => ScenarioError::build_at(prefix, other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(table: &str, name: &str) -> String {
        match field_error(table, InvalidParameter::new(name, -1.0, "must be > 0")) {
            ScenarioError::Invalid { field, .. } => field.to_string(),
            other => panic!("{other:?}"),
        }
    }

    /// A component's own parameters are named under its table; the period
    /// and torque limits it takes from the run and the plant are named
    /// there, with their index, whatever the component's prefix.
    #[test]
    fn parameters_are_named_where_the_file_gives_them() {
        assert_eq!(field("controller.c", "q1[1]"), "controller.c.q1[1]");
        assert_eq!(field("plant", "friction.smoothing_velocity"), "plant.friction.smoothing_velocity");
        assert_eq!(field("", "guard.max_jump"), "guard.max_jump");
        assert_eq!(field("", "metrics.contour_tolerance"), "metrics.contour_tolerance");
        assert_eq!(field("plant", "period"), "run.sample_period");
        assert_eq!(field("controller.c", "period"), "run.sample_period");
        assert_eq!(field("", "guard.period"), "run.sample_period");
        assert_eq!(field("controller.c", "torque_limit[1]"), "plant.torque_limit[1]");
        assert_eq!(field("", "guard.torque_limit[0]"), "plant.torque_limit[0]");
        assert_eq!(field("plant", "torque_limit[0]"), "plant.torque_limit[0]");
        assert_eq!(
            field("controller.c", "max_torque_limit"),
            "controller.c.max_torque_limit",
            "a name that only ends so"
        );
    }
}
