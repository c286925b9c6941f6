//! The metrics of `cargo xtask run` on a log recorded anywhere (a user's
//! own loop, another simulator): arrays in, the named metrics out.

use cesmpc_control::{Reference, ReportFields, StepReport};
use cesmpc_model::Vector;
use cesmpc_sim::{LogRow, MetricSettings, Metrics, Outcome, RunLog};

use crate::FieldPath;
use crate::erased::{row, sample_row};
use crate::error::ScenarioError;
use crate::plan::{ErasedPath, ReferenceArrays};
use crate::robot_setup::{MAX_JOINTS, MIN_JOINTS, chain_joints, robots};

/// A log as arrays, one row per control step at `t = k T`, row after row.
#[derive(Debug, Clone, Copy)]
pub struct LogArrays<'a> {
    /// Joint positions, rad (`rows x joints`).
    pub q: &'a [f64],
    /// Tip positions, m (`rows x task dimension`).
    pub position: &'a [f64],
    /// Applied torques, N m (`rows x joints`); `None`: the torque metrics
    /// are NaN.
    pub tau: Option<&'a [f64]>,
    /// Whether the drives clamped the torque at the row; `None`: never.
    pub saturated: Option<&'a [bool]>,
    /// Wall time of each controller step, s; `None`: the step-time metrics
    /// are NaN.
    pub step_time: Option<&'a [f64]>,
}

/// The metrics of `log` (row `k` at time `k T`, `T` the reference's
/// period) against `reference` (its row `k` the desired motion at the same
/// time; at least as many rows) and the desired `path`, by column name (as
/// `metrics.csv`, units in brackets): the numbers `cargo xtask run`
/// reports. A run recorded elsewhere counts as completed.
///
/// # Errors
/// [`ScenarioError::Invalid`] naming the array (`log.q`, ...) of a wrong
/// length or with a non-finite value, a reference shorter than the log or
/// of another task dimension than the path, or bad settings.
pub fn log_metrics(
    log: &LogArrays<'_>,
    reference: &ReferenceArrays,
    path: &ErasedPath,
    settings: &MetricSettings,
) -> Result<Vec<(String, f64)>, ScenarioError> {
    settings.validate().map_err(|e| ScenarioError::invalid(e.name.as_str(), e.value, e.reason))?;
    let (n, d) = (reference.joints, path.dimension());
    if reference.task_dimension != d {
        return Err(ScenarioError::invalid(
            "reference.position",
            format!("{} columns", reference.task_dimension),
            format!("the path has {d} coordinates"),
        ));
    }
    let rows = log.q.len().checked_div(n).unwrap_or(0);
    if rows == 0 || rows > reference.rows() {
        return Err(ScenarioError::invalid(
            "log.q",
            format!("{rows} rows"),
            format!("needs 1 to {} rows (the reference's) of {n} joints", reference.rows()),
        ));
    }
    let arrays: [(&str, Option<usize>, usize); 5] = [
        ("q", Some(log.q.len()), n),
        ("position", Some(log.position.len()), d),
        ("tau", log.tau.map(<[f64]>::len), n),
        ("saturated", log.saturated.map(<[bool]>::len), 1),
        ("step_time", log.step_time.map(<[f64]>::len), 1),
    ];
    for (key, len, columns) in arrays {
        if let Some(len) = len.filter(|&len| len != rows * columns) {
            return Err(ScenarioError::invalid(
                log_field(key),
                format!("{len} values"),
                format!("needs {rows} rows of {columns} (as many rows as log.q)"),
            ));
        }
    }
    for (key, values) in [("q", Some(log.q)), ("position", Some(log.position)), ("tau", log.tau)] {
        if let Some(x) = values.and_then(|v| v.iter().find(|x| !x.is_finite())) {
            return Err(ScenarioError::invalid(log_field(key), x, "must be finite"));
        }
    }
    // Over the joint counts of the URDF chains of `robots!`.
    macro_rules! dispatch {
        ($($(#[doc = $doc:expr])* $variant:ident: $robot:ty, $n:literal, $d:literal $(, $chain:ident)?;)*) => {
            match (n, path) {
                $($(
                    (chain_joints!($chain $n), ErasedPath::Planar(p)) => typed::<$n, 2>(log, rows, reference, &**p, settings),
                    (chain_joints!($chain $n), ErasedPath::Spatial(p)) => typed::<$n, 3>(log, rows, reference, &**p, settings),
                )?)*
                _ => Err(ScenarioError::invalid(
                    "reference.q",
                    format!("{n} columns"),
                    format!("needs {MIN_JOINTS}..={MAX_JOINTS} joints"),
                )),
            }
        };
    }
    robots!(dispatch)
}

fn log_field(key: &str) -> FieldPath {
    FieldPath::parse("log").key(key)
}

/// [`log_metrics`] with the joints `N` and the dimension `D` typed.
fn typed<const N: usize, const D: usize>(
    log: &LogArrays<'_>,
    rows: usize,
    arrays: &ReferenceArrays,
    path: &dyn cesmpc_contour::Path<D>,
    settings: &MetricSettings,
) -> Result<Vec<(String, f64)>, ScenarioError> {
    let parts = [&arrays.q[..], &arrays.qd, &arrays.qdd, &arrays.position, &arrays.tangent];
    let samples = (0..arrays.rows()).map(|k| sample_row(parts, k)).collect();
    let reference = Reference::from_samples(arrays.period, samples).map_err(|e| {
        ScenarioError::invalid(FieldPath::parse("reference"), e.value, format!("{}: {}", e.name, e.reason))
    })?;
    let nan = Vector::<N>::repeat(f64::NAN);
    let rows = (0..rows)
        .map(|k| {
            let q = row::<N>(log.q, k);
            let tau = log.tau.map_or(nan, |tau| row(tau, k));
            LogRow {
                t: k as f64 * arrays.period,
                q,
                qd: nan,
                q_measured: q,
                tau_command: tau,
                tau,
                saturated: log.saturated.is_some_and(|s| s[k]),
                position: row(log.position, k),
                step_time: log.step_time.map_or(f64::NAN, |t| t[k]),
                report: StepReport::default(),
            }
        })
        .collect();
    let log =
        RunLog { controller: String::new(), report_fields: ReportFields::NONE, rows, outcome: Outcome::Completed };
    // A log given as arrays has no speeds and no limits: its limit use is NaN.
    Ok(Metrics::evaluate(&log, &reference, path, None, settings).named_values())
}
