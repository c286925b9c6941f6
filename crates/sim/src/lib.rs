//! Closed-loop simulation of a manipulator following a task-space path.
//!
//! Data flows one way:
//!
//! 1. a geometric [`Path`] `d(s)` and a [`Timing`] `s(t)` give the desired
//!    end-effector motion ([`Trajectory`]);
//! 2. inverse kinematics turn it into a sampled joint [`Reference`]
//!    `q_r, q_r' = J⁻¹ d', q_r'' = J⁻¹ (d'' - J' q_r')` at the sampling
//!    instants;
//! 3. [`simulate`] closes the loop between a [`Controller`] and the
//!    [`cesmpc_model::Plant`] with sample-and-hold at period `T`, and records
//!    a [`RunLog`];
//! 4. [`Metrics::evaluate`] turns the log into numbers, with the exact
//!    contour error (distance to the nearest point of the whole path,
//!    ERRATA 6) as the main one; [`write_csv`] writes every time series.
//!
//! Only this crate owns time: controllers see the sample index and the
//! reference, never a clock.

mod contour_distance;
mod controller;
mod engine;
mod error;
mod log;
mod metrics;
mod path;
mod reference;
mod timing;

pub use contour_distance::ContourDistance;
pub use controller::{Controller, ControllerError, JointState};
pub use engine::{LogRow, Outcome, RunLog, simulate};
pub use error::SimError;
pub use log::write_csv;
pub use metrics::{MetricSettings, Metrics, Range};
pub use path::{Path, PlanarPath};
pub use reference::{JointSample, Reference, ReferenceSample};
pub use timing::{TaskSample, Timing, Trajectory};
