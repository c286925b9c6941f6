use cesmpc_control::{ControllerError, ReferenceError};
use cesmpc_lmi::LmiError;
use cesmpc_model::{InvalidParameter, ModelError};
use thiserror::Error;

/// Why a valid scenario could not be built: the typed error of the component
/// that refused, kept as the `cause` of [`ScenarioError::Build`] (its
/// message is part of that error's message, so it is not repeated as the
/// error's `source`).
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
    #[error("terminal set: {0}")]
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
    /// The scenario's parts do not fit together.
    #[error("{0}")]
    Inconsistent(&'static str),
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

/// `"context (line L, column C): "`, or nothing for an empty context.
fn prefix(context: &str, location: &Option<Location>) -> String {
    if context.is_empty() { String::new() } else { format!("{context}{}: ", at(location)) }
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

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {}, column {}", self.line, self.column)
    }
}

/// Errors of scenario loading, validation and building. Every message names
/// the scenario source.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario `{source_name}`: {cause}")]
    Io {
        /// File name.
        source_name: String,
        /// The operating system's error.
        cause: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key or a wrongly typed value.
    #[error("scenario `{source_name}` does not parse: {message}")]
    Parse {
        /// File name.
        source_name: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A value is out of range.
    #[error("scenario `{source_name}`: invalid `{field}` = {value}{}: {reason}", at(location))]
    Invalid {
        /// File name.
        source_name: String,
        /// Where the field (or its table, when the field is not written) is
        /// in the file, when known.
        location: Option<Location>,
        /// Field path, e.g. `arm.m1`.
        field: String,
        /// The value as written.
        value: String,
        /// Why it is invalid.
        reason: String,
    },
    /// The scenario is well formed but cannot be built (e.g. unreachable path).
    #[error("scenario `{source_name}` cannot be built: {}{cause}", prefix(context, location))]
    Build {
        /// File name.
        source_name: String,
        /// Where the context is in the file; `None` when not known or for
        /// the scenario as a whole.
        location: Option<Location>,
        /// Where in the scenario (e.g. `controller.ces-mpc`); empty for the
        /// scenario as a whole.
        context: String,
        /// The component's typed error.
        cause: BuildError,
    },
}

impl ScenarioError {
    /// A validation error without a source yet.
    pub(crate) fn invalid(field: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        Self::Invalid {
            source_name: String::new(),
            location: None,
            field: field.to_owned(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// A build error of the scenario as a whole, without a source yet.
    pub(crate) fn build(cause: impl Into<BuildError>) -> Self {
        Self::Build { source_name: String::new(), location: None, context: String::new(), cause: cause.into() }
    }

    /// A build error at `context` (a field path), without a source yet.
    pub(crate) fn build_at(context: &str, cause: impl Into<BuildError>) -> Self {
        Self::Build { source_name: String::new(), location: None, context: context.to_owned(), cause: cause.into() }
    }

    /// Locates the error's field (or build context) in the scenario text
    /// `text`: line and column of the value, or of the nearest enclosing
    /// key or table that is written.
    pub(crate) fn located(mut self, text: &str) -> Self {
        if let Self::Invalid { field: path, location, .. } | Self::Build { context: path, location, .. } = &mut self
            && let Some((line, column)) = crate::locate::position(text, path)
        {
            let clamp = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
            *location = Some(Location { line: clamp(line), column: clamp(column) });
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

/// A component's refusal of parameter `e.name` under `prefix` (a table such
/// as `plant` or `controller.ces-mpc`) as a validation error naming the
/// field.
pub(crate) fn field_error(prefix: &str, e: InvalidParameter) -> ScenarioError {
    let field = match (prefix, e.name.as_str()) {
        // The plant's and the controllers' period is the run's sampling period.
        (_, "period") => "run.sample_period".to_owned(),
        ("", name) => name.to_owned(),
        (prefix, name) => format!("{prefix}.{name}"),
    };
    ScenarioError::invalid(&field, e.value, e.reason)
}

/// A model's refusal of its parameters under `prefix`.
pub(crate) fn model_error(prefix: &str, e: ModelError) -> ScenarioError {
    match e {
        ModelError::InvalidParameter(e) => field_error(prefix, e),
        other => ScenarioError::invalid(prefix, "", other.to_string()),
    }
}
