//! The errors of sweeps. Every message names the file; the error it wraps
//! (a system's, the parser's, the scenario's) is its
//! [`std::error::Error::source`], which the message does not repeat (print
//! the chain with [`cesmpc_scenario::ErrorChain`] or anyhow's `{:#}`).

use cesmpc_scenario::{Location, ScenarioError};
use thiserror::Error;

use crate::spec::FieldError;

/// `" (line L, column C)"`, or nothing.
fn at(location: &Option<Location>) -> String {
    location.map_or_else(String::new, |l| format!(" ({l})"))
}

/// Errors of sweeps.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SweepError {
    /// A file cannot be read.
    #[error("cannot read `{file}`")]
    Io {
        /// File.
        file: String,
        /// The system's error.
        #[source]
        cause: std::io::Error,
    },
    /// The sweep file does not parse, or its own keys are wrong.
    #[error("sweep `{file}` does not parse{}", at(location))]
    Parse {
        /// File.
        file: String,
        /// Where the key at fault is (`name`, `controllers`, `base`), when
        /// the parser's error does not say it.
        location: Option<Location>,
        /// What is wrong.
        #[source]
        cause: SweepFileError,
    },
    /// An axis is malformed.
    #[error("sweep `{file}`: axis `{field}`{}: {reason}", at(location))]
    Axis {
        /// File.
        file: String,
        /// Where the axis is in the file.
        location: Option<Location>,
        /// The axis's field.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// A point's scenario is invalid.
    #[error("sweep `{file}`: point {point} ({values}){}", at(location))]
    Point {
        /// File.
        file: String,
        /// Where the axis that made the point invalid is, when one did.
        location: Option<Location>,
        /// Point index.
        point: usize,
        /// The point's values.
        values: String,
        /// The axis that made the point invalid, when one did: the one
        /// whose field the error names, or else the first whose value alone
        /// the base scenario refuses.
        axis: Option<String>,
        /// Why.
        #[source]
        cause: PointError,
    },
    /// A scenario could not be built.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A results file's content is not this sweep's, or shards do not
    /// merge (a header, a point index, a missing or duplicated point).
    #[error("results `{file}`")]
    Results {
        /// File.
        file: String,
        /// What is wrong.
        #[source]
        problem: ResultsProblem,
    },
    /// A results file cannot be read or written.
    #[error("results `{file}`")]
    ResultsFile {
        /// File.
        file: String,
        /// The system's or the CSV reader's error.
        #[source]
        cause: FileError,
    },
}

/// What is wrong in a sweep file's own keys.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SweepFileError {
    /// The parser's error (with its line and column).
    #[error(transparent)]
    Toml(Box<toml::de::Error>),
    /// The base scenario cannot be read.
    #[error("cannot read its base scenario `{path}`")]
    BaseUnreadable {
        /// The base scenario's file.
        path: String,
        /// The system's error.
        #[source]
        cause: std::io::Error,
    },
    /// The base scenario is not TOML.
    #[error("its base scenario `{path}` does not parse")]
    BaseSyntax {
        /// The base scenario's file.
        path: String,
        /// The parser's error.
        #[source]
        cause: Box<toml::de::Error>,
    },
    /// Neither or both of `base` and `[scenario]`.
    #[error("give exactly one of `base` (a scenario file) and `[scenario]` (inline)")]
    NoScenario,
    /// No `[[axis]]`.
    #[error("a sweep needs at least one [[axis]]")]
    NoAxis,
    /// `name` cannot name a folder.
    #[error(
        "`name` = {0:?}: must be letters, digits, '-', '_' or '.', start with a letter or digit (it names the output folder)"
    )]
    Name(String),
    /// `controllers` names one the base scenario does not have.
    #[error("controller `{0}` is not in the base scenario")]
    UnknownController(String),
}

impl From<toml::de::Error> for SweepFileError {
    fn from(e: toml::de::Error) -> Self {
        Self::Toml(Box::new(e))
    }
}

impl SweepFileError {
    /// The sweep file's key at fault, when it is one of its own keys.
    pub(crate) fn key(&self) -> Option<&'static str> {
        match self {
            Self::Name(_) => Some("name"),
            Self::UnknownController(_) => Some("controllers"),
            Self::BaseUnreadable { .. } | Self::BaseSyntax { .. } => Some("base"),
            Self::Toml(_) | Self::NoScenario | Self::NoAxis => None,
        }
    }
}

/// Why a point's scenario is refused.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum PointError {
    /// An axis's field cannot be set in the base scenario (the axis is
    /// [`SweepError::Point`]'s).
    #[error(transparent)]
    Field(Box<FieldError>),
    /// The scenario with the point's values is refused.
    #[error(transparent)]
    Scenario(Box<ScenarioError>),
}

/// What is wrong in a results file or a set of shards.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum ResultsProblem {
    /// The header is another sweep's.
    #[error("its header does not match this sweep (different axes or version)")]
    OtherSweep,
    /// Two shards have different headers.
    #[error("{0} has a different header")]
    DifferentHeader(String),
    /// A row's point index is not a number.
    #[error("bad point index `{0}`")]
    BadPointIndex(String),
    /// A point is in two shards.
    #[error("point {0} appears in more than one input")]
    Duplicated(usize),
    /// A point index past the sweep.
    #[error("point {point} is beyond the sweep's {total} points")]
    Beyond {
        /// The index.
        point: usize,
        /// The sweep's point count.
        total: usize,
    },
    /// Points are in no shard.
    #[error("{}", missing_message(.missing, *.present, *.total, .absent))]
    Missing {
        /// The missing points, sorted.
        missing: Vec<usize>,
        /// The points present.
        present: usize,
        /// The sweep's point count.
        total: usize,
        /// The shard files that do not exist (the shard has not run).
        absent: Vec<String>,
    },
    /// A thread writing results panicked.
    #[error("writer poisoned")]
    Poisoned,
}

fn missing_message(missing: &[usize], present: usize, total: usize, absent: &[String]) -> String {
    let (n, ranges) = (missing.len(), ranges(missing));
    let what = if n == 1 { format!("point {ranges} is") } else { format!("{n} points are") };
    let list = if n == 1 { String::new() } else { format!(": {ranges}") };
    let never = if absent.is_empty() {
        String::new()
    } else {
        format!("; no results file (the shard has not run) at {}", absent.join(", "))
    };
    format!("{what} missing ({present} of {total} present){list}{never}")
}

/// Why a results file cannot be read or written.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FileError {
    /// The system's error.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The CSV reader's or writer's error.
    #[error(transparent)]
    Csv(#[from] csv::Error),
}

/// Sorted indices as ranges: `3, 7-9, 12`.
fn ranges(sorted: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < sorted.len() {
        let mut j = i;
        while j + 1 < sorted.len() && sorted[j + 1] == sorted[j] + 1 {
            j += 1;
        }
        parts.push(if i == j { sorted[i].to_string() } else { format!("{}-{}", sorted[i], sorted[j]) });
        i = j + 1;
    }
    parts.join(", ")
}
