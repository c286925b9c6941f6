//! Parameter sweeps over scenario fields.
//!
//! A sweep file names a base scenario and axes: numeric scenario fields by
//! their dotted path (`controller.ces-mpc.lambda`, `plant.mismatch.m2`, ...)
//! with a list, a linear or log range, or seeded random samples. The points
//! are the Cartesian product of the axes (axes with the same `zip` group
//! advance together), indexed in a fixed order, so that a resumed or sharded
//! sweep runs exactly the same points. Every point's scenario is parsed and
//! validated before anything runs. Results stream to a CSV file, one row per
//! point and controller, each point written and flushed as it finishes.
//!
//! In math: axes `A_1, ..., A_n` (value lists) span the points
//! `A_1 × ... × A_n`, the axes of one zip group counted as one axis of
//! paired values; point `i` is the `i`-th in row-major order of the axes as
//! written.
//!
//! # Example
//!
//! Two axes give the Cartesian product of their values; every point is a
//! validated scenario.
//!
//! ```
//! use cesmpc_sweep::Sweep;
//! use std::path::Path;
//!
//! // The base scenario is found next to the sweep file.
//! let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/sweeps/example.toml");
//! let text = r#"
//! name = "example"
//! base = "../paper-circle.toml"
//! controllers = ["ces-mpc"]
//! [[axis]]
//! field = "controller.ces-mpc.lambda"
//! values = [0.0, 1.0, 5.0]
//! [[axis]]
//! field = "controller.ces-mpc.horizon"
//! values = [5, 10]
//! "#;
//! let sweep = Sweep::from_toml(text, &file)?;
//! assert_eq!(sweep.points.len(), 3 * 2);
//! let scenario = sweep.scenario(&sweep.points[5])?; // λ = 5, Z = 10
//! assert_eq!(scenario.spec.name, "paper-circle");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod run;
mod spec;

pub use run::{Totals, check_shards, header, merge, resume, run_point, run_points};
pub use spec::{Axis, FieldError, Point, Sweep, as_f64, set_field, value_text};

use cesmpc_scenario::ScenarioError;
use thiserror::Error;

/// Errors of sweeps.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SweepError {
    /// A file cannot be read.
    #[error("cannot read `{file}`: {cause}")]
    Io {
        /// File.
        file: String,
        /// The system's error.
        cause: std::io::Error,
    },
    /// The sweep file does not parse.
    #[error("sweep `{file}` does not parse: {message}")]
    Parse {
        /// File.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// An axis is malformed.
    #[error("sweep `{file}`: axis `{field}`{location}: {reason}")]
    Axis {
        /// File.
        file: String,
        /// `" (line L, column C)"` of the axis in the file, or empty.
        location: String,
        /// The axis's field.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// A point's scenario is invalid.
    #[error("sweep `{file}`: point {point} ({values}){location}: {reason}")]
    Point {
        /// File.
        file: String,
        /// `" (line L, column C)"` of the axis that made the point invalid,
        /// when one did, or empty.
        location: String,
        /// Point index.
        point: usize,
        /// The point's values.
        values: String,
        /// Why.
        reason: String,
        /// The scenario's typed error, when the scenario refused the point
        /// (its message is the reason).
        scenario: Option<Box<ScenarioError>>,
    },
    /// A scenario could not be built.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A results file's content is not this sweep's, or shards do not
    /// merge (a header, a point index, a missing or duplicated point).
    #[error("results `{file}`: {message}")]
    Results {
        /// File.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A results file cannot be read or written.
    #[error("results `{file}`: {cause}")]
    ResultsFile {
        /// File.
        file: String,
        /// The system's or the CSV reader's error.
        cause: FileError,
    },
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
