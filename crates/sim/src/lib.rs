//! Closed-loop simulation of a manipulator following a task-space path.
//!
//! Data flows one way:
//!
//! 1. a task-space [`cesmpc_contour::Trajectory`] is sampled into a joint
//!    [`cesmpc_control::Reference`] by inverse kinematics;
//! 2. [`simulate`] closes the loop between a [`cesmpc_control::Controller`]
//!    and the [`cesmpc_model::Plant`] with sample-and-hold at period `T`,
//!    lends the controller its reference window each step, and records a
//!    [`RunLog`] with the typed step reports;
//! 3. [`Metrics::evaluate`] turns the log into numbers, with the exact
//!    contour error (distance to the nearest point of the whole path,
//!    ERRATA 6) as the main one; [`write_csv`] writes every time series, the
//!    step reports as columns ([`report_columns`]).
//!
//! [`simulate_with_faults`] injects faults into the loop ([`Fault`]:
//! measurement, actuation and, through [`FailingSteps`], solver faults).
//!
//! Only this crate owns time: controllers see the sample index and the
//! reference window, never a clock.

mod engine;
mod faults;
mod log;
mod metrics;

pub use engine::{LogRow, Outcome, RunLog, simulate, simulate_with_faults};
pub use faults::{FailingSteps, Fault, FaultKind, FaultSummary, torque_limit_at};
pub use log::{ColumnFormat, LogColumn, log_columns, report_columns, report_record, write_csv};
pub use metrics::{MetricSettings, Metrics, Range, metric_columns};
