use cesmpc_contour::{ContourDistance, Path, contour_projection};
use cesmpc_control::Reference;
use cesmpc_model::{InvalidParameter, JointLimits, Vector};

use crate::engine::{Outcome, RunLog};
use crate::statistics::quantile;

/// Settings of the metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricSettings {
    /// Time after which the "settled" metrics are taken, s. A run that starts
    /// with an error has its maximum at the start; this window excludes it.
    pub settling_window: f64,
    /// Contour tolerance that defines the settle time, m.
    pub contour_tolerance: f64,
    /// Samples of the path for the exact contour error (e.g. 4096).
    pub path_resolution: usize,
}

impl MetricSettings {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`InvalidParameter`] for a negative window, a non-positive
    /// tolerance or a resolution below 16.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        InvalidParameter::non_negative("metrics.settling_window", self.settling_window)?;
        InvalidParameter::positive("metrics.contour_tolerance", self.contour_tolerance)?;
        if self.path_resolution < 16 {
            return Err(InvalidParameter::new(
                "metrics.path_resolution",
                self.path_resolution as f64,
                "must be at least 16",
            ));
        }
        Ok(())
    }
}

/// Smallest and largest value of a series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
}

impl Range {
    fn of(values: impl Iterator<Item = f64>) -> Self {
        values.fold(Range { min: f64::NAN, max: f64::NAN }, |r, v| Range { min: v.min(r.min), max: v.max(r.max) })
    }
}

/// How much of the arm's position and speed limits a run used, on the
/// true state of every logged step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitUse {
    /// Steps with some joint beyond a position limit.
    pub position_steps: usize,
    /// Steps with some joint beyond its speed limit.
    pub velocity_steps: usize,
    /// Largest [`JointLimits::position_use`] over joints and steps (1 at a
    /// limit, above 1 beyond it; 0 without position limits).
    pub position_worst: f64,
    /// Largest `|q'| / limit` over joints and steps (0 without speed limits).
    pub velocity_worst: f64,
}

impl LimitUse {
    /// The limit use of `log`'s true states against `limits`.
    pub fn of<const N: usize, const D: usize>(log: &RunLog<N, D>, limits: &JointLimits<N>) -> Self {
        let mut out = LimitUse { position_steps: 0, velocity_steps: 0, position_worst: 0.0, velocity_worst: 0.0 };
        for row in &log.rows {
            let mut beyond = (false, false);
            for j in 0..N {
                beyond.0 |= !limits.position_within(j, row.q[j]);
                beyond.1 |= row.qd[j].abs() > limits.velocity[j];
                out.position_worst = out.position_worst.max(limits.position_use(j, row.q[j]));
                out.velocity_worst = out.velocity_worst.max(limits.velocity_use(j, row.qd[j]));
            }
            out.position_steps += usize::from(beyond.0);
            out.velocity_steps += usize::from(beyond.1);
        }
        out
    }

    /// Whether the run stayed within every position and speed limit.
    pub fn within(&self) -> bool {
        self.position_steps == 0 && self.velocity_steps == 0
    }
}

/// The numbers that summarise one run. Lengths in m, angles in degrees,
/// torques in N m, times in s.
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics<const N: usize> {
    /// Exact contour error per row, m.
    pub contour_error: Vec<f64>,
    /// Tangent estimate `|T_c (p - d)|` of eq. (9) per row, m.
    pub contour_estimate: Vec<f64>,
    /// RMS of the exact contour error over the run, m.
    pub contour_rms: f64,
    /// Maximum exact contour error over the run, m.
    pub contour_max: f64,
    /// RMS exact contour error after the settling window, m.
    pub contour_rms_settled: f64,
    /// Maximum exact contour error after the settling window, m.
    pub contour_max_settled: f64,
    /// RMS of the tangent estimate over the run, m.
    pub estimate_rms: f64,
    /// Maximum of the tangent estimate over the run, m.
    pub estimate_max: f64,
    /// First time after which the exact contour error stays within the
    /// tolerance; `None` if it is outside at the end.
    pub settle_time: Option<f64>,
    /// Mean of `|q - q_r|` per joint, deg.
    pub joint_error_mean_abs: Vector<N>,
    /// Signed mean of `q - q_r` per joint (as the paper reports it), deg.
    pub joint_error_mean: Vector<N>,
    /// Maximum of `|q - q_r|` per joint, deg.
    pub joint_error_max: Vector<N>,
    /// Applied-torque range per joint over the first second, N m.
    pub torque_first_second: [Range; N],
    /// Applied-torque range per joint over the run, N m.
    pub torque_range: [Range; N],
    /// Total variation `sum |tau(k+1) - tau(k)|` per joint (chatter), N m.
    pub torque_variation: Vector<N>,
    /// Fraction of steps where the drives clamped some torque to its limit.
    pub saturated_fraction: f64,
    /// Mean controller step wall time, s.
    pub step_time_mean: f64,
    /// Median controller step wall time, s.
    pub step_time_p50: f64,
    /// 99th percentile of the controller step wall time, s.
    pub step_time_p99: f64,
    /// Largest controller step wall time, s.
    pub step_time_max: f64,
    /// Use of the position and speed limits (`None`: no limits were given;
    /// its columns are NaN).
    pub limit_use: Option<LimitUse>,
    /// Steps whose torque is not a QP's optimum: out of iterations (the
    /// local law, the shifted plan, the clamped local law or the iterate
    /// made feasible) or a failed
    /// solve ([`cesmpc_control::QpStatus::is_fallback`]); 0 for a law
    /// without a QP.
    pub qp_fallback_steps: usize,
    /// Whether all steps ran.
    pub completed: bool,
}

fn rms(v: &[f64]) -> f64 {
    if v.is_empty() { f64::NAN } else { (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt() }
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

impl<const N: usize> Metrics<N> {
    /// Evaluates a run against its reference, desired path and the arm's
    /// limits (if known).
    pub fn evaluate<P: Path<D> + ?Sized, const D: usize>(
        log: &RunLog<N, D>,
        reference: &Reference<N, D>,
        path: &P,
        limits: Option<&JointLimits<N>>,
        settings: &MetricSettings,
    ) -> Self {
        let rows = &log.rows;
        let nearest = ContourDistance::new(path, settings.path_resolution);
        let contour_error: Vec<f64> = rows.iter().map(|r| nearest.distance(&r.position)).collect();
        let contour_estimate: Vec<f64> = rows
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let sample = reference.at(k);
                (contour_projection(&sample.tangent) * (r.position - sample.position)).norm()
            })
            .collect();
        let settled = rows.iter().position(|r| r.t >= settings.settling_window).unwrap_or(rows.len());
        let settle_time = match contour_error.iter().rposition(|&e| e > settings.contour_tolerance) {
            None => Some(0.0),
            Some(k) if k + 1 < rows.len() => Some(rows[k + 1].t),
            Some(_) => None,
        };
        let errors: Vec<Vector<N>> =
            rows.iter().enumerate().map(|(k, r)| (r.q - reference.at(k).q).map(f64::to_degrees)).collect();
        let count = rows.len().max(1) as f64;
        let joint_error_mean_abs = errors.iter().fold(Vector::<N>::zeros(), |a, e| a + e.abs()) / count;
        let joint_error_mean = errors.iter().fold(Vector::<N>::zeros(), |a, e| a + e) / count;
        let joint_error_max = errors.iter().fold(Vector::<N>::zeros(), |a, e| a.sup(&e.abs()));
        let first_second = rows.iter().take_while(|r| r.t < 1.0);
        let torque_first_second = std::array::from_fn(|j| Range::of(first_second.clone().map(|r| r.tau[j])));
        let torque_range = std::array::from_fn(|j| Range::of(rows.iter().map(|r| r.tau[j])));
        let torque_variation = rows.windows(2).fold(Vector::<N>::zeros(), |a, w| a + (w[1].tau - w[0].tau).abs());
        let saturated = rows.iter().filter(|r| r.saturated).count();
        let times: Vec<f64> = rows.iter().map(|r| r.step_time).collect();
        Self {
            contour_rms: rms(&contour_error),
            contour_max: max(&contour_error),
            contour_rms_settled: rms(&contour_error[settled..]),
            contour_max_settled: max(&contour_error[settled..]),
            estimate_rms: rms(&contour_estimate),
            estimate_max: max(&contour_estimate),
            settle_time,
            joint_error_mean_abs,
            joint_error_mean,
            joint_error_max,
            torque_first_second,
            torque_range,
            torque_variation,
            saturated_fraction: saturated as f64 / count,
            step_time_mean: times.iter().sum::<f64>() / count,
            step_time_p50: quantile(&times, 0.5),
            step_time_p99: quantile(&times, 0.99),
            step_time_max: max(&times),
            limit_use: limits.map(|l| LimitUse::of(log, l)),
            qp_fallback_steps: rows.iter().filter(|r| r.report.qp.is_some_and(|qp| qp.status.is_fallback())).count(),
            completed: log.outcome == Outcome::Completed,
            contour_error,
            contour_estimate,
        }
    }
}

impl<const N: usize> Metrics<N> {
    /// Every scalar metric with its column name (unit in brackets), in a
    /// fixed order: the one source for summary tables, CSV files and sweeps.
    /// A missing settle time is NaN.
    pub fn named_values(&self) -> Vec<(String, f64)> {
        metric_columns(N).into_iter().zip(self.values()).collect()
    }

    fn values(&self) -> Vec<f64> {
        let mut v = vec![
            if self.completed { 1.0 } else { 0.0 },
            self.contour_rms,
            self.contour_max,
            self.contour_rms_settled,
            self.contour_max_settled,
            self.settle_time.unwrap_or(f64::NAN),
            self.estimate_rms,
            self.estimate_max,
        ];
        for j in 0..N {
            v.extend([self.joint_error_mean_abs[j], self.joint_error_mean[j], self.joint_error_max[j]]);
            v.extend([
                self.torque_first_second[j].min,
                self.torque_first_second[j].max,
                self.torque_range[j].min,
                self.torque_range[j].max,
                self.torque_variation[j],
            ]);
        }
        v.extend([
            self.saturated_fraction,
            self.step_time_mean,
            self.step_time_p50,
            self.step_time_p99,
            self.step_time_max,
        ]);
        v.extend(match &self.limit_use {
            Some(u) => [u.position_steps as f64, u.position_worst, u.velocity_steps as f64, u.velocity_worst],
            None => [f64::NAN; 4],
        });
        v.push(self.qp_fallback_steps as f64);
        v
    }
}

/// One metric as `metrics.csv` and the sweeps' rows write it: a count (a
/// column `*_steps [-]` or `completed [0/1]`) as an integer, every other
/// value in the shortest exponent form that reads back to the same `f64`
/// (`NaN` for "not measured").
pub fn format_metric(name: &str, value: f64) -> String {
    let count = name.ends_with("_steps [-]") || name == "completed [0/1]";
    if count && value.is_finite() && value.fract() == 0.0 && value.abs() < 1e15 {
        format!("{value:.0}")
    } else {
        format!("{value:e}")
    }
}

/// The names (unit in brackets) of [`Metrics::named_values`] for an arm of
/// `joints` joints, without a run: the one source for summary tables, CSV
/// files and sweeps.
pub fn metric_columns(joints: usize) -> Vec<String> {
    let mut names: Vec<String> = [
        "completed [0/1]",
        "contour_rms [m]",
        "contour_max [m]",
        "contour_rms_settled [m]",
        "contour_max_settled [m]",
        "settle_time [s]",
        "estimate_rms [m]",
        "estimate_max [m]",
    ]
    .map(String::from)
    .to_vec();
    for k in 1..=joints {
        for (name, unit) in [("mean_abs", "deg"), ("mean", "deg"), ("max", "deg")] {
            names.push(format!("e{k}_{name} [{unit}]"));
        }
        for name in ["min_1s", "max_1s", "min", "max", "variation"] {
            names.push(format!("tau{k}_{name} [N m]"));
        }
    }
    names.extend(
        [
            "saturated_fraction [-]",
            "step_time_mean [s]",
            "step_time_p50 [s]",
            "step_time_p99 [s]",
            "step_time_max [s]",
            "position_limit_steps [-]",
            "position_limit_use [-]",
            "velocity_limit_steps [-]",
            "velocity_limit_use [-]",
            "qp_fallback_steps [-]",
        ]
        .map(String::from),
    );
    names
}

#[cfg(test)]
mod tests {
    use super::{MetricSettings, rms};

    /// The root mean square of known arrays; NaN when empty.
    #[test]
    fn the_rms_of_a_known_array_is_known() {
        assert!((rms(&[3.0, -4.0]) - 12.5_f64.sqrt()).abs() < 1e-15);
        assert!((rms(&[1.0, 2.0, 3.0, 4.0]) - 7.5_f64.sqrt()).abs() < 1e-15);
        assert!(rms(&[]).is_nan());
    }

    /// Each setting is checked at its edge: a window may be 0 but not
    /// negative, the tolerance must be positive, the resolution at least 16.
    #[test]
    fn the_metric_settings_are_checked_at_each_edge() {
        let good = MetricSettings { settling_window: 0.0, contour_tolerance: 1e-9, path_resolution: 16 };
        assert!(good.validate().is_ok());
        for bad in [
            MetricSettings { settling_window: -1e-9, ..good },
            MetricSettings { settling_window: f64::NAN, ..good },
            MetricSettings { contour_tolerance: 0.0, ..good },
            MetricSettings { path_resolution: 15, ..good },
        ] {
            assert!(bad.validate().is_err(), "{bad:?} accepted");
        }
    }
}
