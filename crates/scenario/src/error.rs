use thiserror::Error;

/// Errors of scenario loading, validation and building. Every message names
/// the scenario source.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario `{source_name}`: {message}")]
    Io {
        /// File name.
        source_name: String,
        /// The operating system's message.
        message: String,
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
    #[error("scenario `{source_name}`: invalid `{field}` = {value}: {reason}")]
    Invalid {
        /// File name.
        source_name: String,
        /// Field path, e.g. `arm.m1`.
        field: String,
        /// The value as written.
        value: String,
        /// Why it is invalid.
        reason: String,
    },
    /// The scenario is well formed but cannot be built (e.g. unreachable path).
    #[error("scenario `{source_name}` cannot be built: {message}")]
    Build {
        /// File name.
        source_name: String,
        /// What failed.
        message: String,
    },
}

impl ScenarioError {
    /// A validation error without a source yet.
    pub(crate) fn invalid(field: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        Self::Invalid {
            source_name: String::new(),
            field: field.to_owned(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    /// A build error without a source yet.
    pub(crate) fn build(message: impl std::fmt::Display) -> Self {
        Self::Build { source_name: String::new(), message: message.to_string() }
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
