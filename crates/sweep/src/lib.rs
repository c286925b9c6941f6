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
//! assert_eq!(scenario.name(), "paper-circle");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod error;
mod run;
mod spec;

pub use error::{FileError, PointError, ResultsProblem, SweepError, SweepFileError};
pub use run::{Totals, check_shards, header, merge, resume, run_point, run_points};
pub use spec::{Axis, FieldError, Point, Sweep, as_f64, set_field, value_text};
