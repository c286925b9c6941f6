//! What the figures of a scenario run draw, taken from the typed setup and
//! runs once: only [`Scene::of`] is generic in the robot.

use cesmpc_contour::{ContourDistance, Path};
use cesmpc_control::DualModeReport;
use cesmpc_scenario::{ControllerRun, Setup};

/// A diverging controller is drawn apart (on its own scale) when its run
/// failed or its settled contour error exceeded this fraction of the path's
/// extent.
const DIVERGED_FRACTION: f64 = 0.1;

/// What the figures draw of a scenario's runs, taken from the typed setup
/// and runs once.
pub(crate) struct Scene {
    /// Scenario name.
    pub(crate) name: String,
    /// Time axis of the run, s.
    pub(crate) time: std::ops::Range<f64>,
    /// The settling window, s.
    pub(crate) settle: f64,
    /// The contour tolerance, mm.
    pub(crate) tolerance_mm: f64,
    /// Number of joints.
    pub(crate) joints: usize,
    /// The plant's torque limits, N m.
    pub(crate) torque_limit: Vec<f64>,
    /// The desired path on the drawn task coordinates.
    pub(crate) desired: Vec<(f64, f64)>,
    /// The drawn task coordinates (the two along which the path spreads most).
    pub(crate) axes: (usize, usize),
    /// The magnification of the settled deviation in the path figure.
    pub(crate) magnification: f64,
    pub(crate) runs: Vec<RunData>,
}

/// One run as the figures draw it.
pub(crate) struct RunData {
    pub(crate) name: String,
    /// Drawn apart, on its own scale: the run failed or its settled contour
    /// error exceeded [`DIVERGED_FRACTION`] of the path's extent.
    pub(crate) diverged: bool,
    pub(crate) contour_max_settled: f64,
    pub(crate) settle_time: Option<f64>,
    /// Time of each logged step, s.
    pub(crate) t: Vec<f64>,
    /// The tip's position on the drawn coordinates, m.
    pub(crate) position: Vec<(f64, f64)>,
    /// The path-figure panel: the positions from the settling window on
    /// (the whole run when diverged), their deviation from the nearest path
    /// point magnified (true scale when diverged).
    pub(crate) magnified: Vec<(f64, f64)>,
    /// The exact contour error, m.
    pub(crate) contour_error: Vec<f64>,
    /// `q - q_ref` per joint, deg.
    pub(crate) joint_error: Vec<Vec<f64>>,
    /// The applied torque per joint, N m.
    pub(crate) torque: Vec<Vec<f64>>,
    /// Per step: in the local law, and the terminal value; `None` without
    /// a dual mode (a step without a report: NaN).
    pub(crate) dual: Option<Vec<(f64, f64)>>,
    /// Per step, on the true state: the largest position use and the
    /// largest speed use over the joints (1 at a limit); `None` for an arm
    /// without position or speed limits.
    pub(crate) limit_use: Option<Vec<(f64, f64)>>,
}

impl Scene {
    pub(crate) fn of<R, const N: usize, const D: usize>(setup: &Setup<R, N, D>, runs: &[ControllerRun<N, D>]) -> Self {
        let points: Vec<_> = (0..=2000).map(|i| setup.path.point(i as f64 / 2000.0)).collect();
        let spread = |a: usize| {
            let (lo, hi) =
                points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p[a]), h.max(p[a])));
            hi - lo
        };
        let extent = (0..D).map(spread).fold(0.0, f64::max);
        let mut order: Vec<usize> = (0..D).collect();
        order.sort_by(|&a, &b| spread(b).total_cmp(&spread(a)).then(a.cmp(&b)));
        let axes = (order[0].min(order[1]), order[0].max(order[1]));
        let limit = DIVERGED_FRACTION * extent;
        let diverged: Vec<bool> = runs
            .iter()
            .map(|r| {
                let settled = r.metrics.contour_max_settled;
                !r.metrics.completed || settled.is_nan() || settled > limit
            })
            .collect();
        let kept = runs.iter().zip(&diverged).filter(|(_, d)| !**d);
        let k = magnification(kept.map(|(r, _)| r.metrics.contour_max_settled).fold(0.0, f64::max), extent);
        let settle = setup.metric_settings.settling_window;
        let nearest = ContourDistance::new(&*setup.path, setup.metric_settings.path_resolution);
        let limits = &setup.limits;
        let data = runs
            .iter()
            .zip(&diverged)
            .map(|(run, &diverged)| {
                let rows = &run.log.rows;
                let (from, scale) = if diverged { (0.0, 1.0) } else { (settle, k) };
                let magnified = rows
                    .iter()
                    .filter(|r| r.t >= from)
                    .map(|r| {
                        let c = setup.path.point(nearest.nearest(&r.position).0);
                        let p = c + (r.position - c) * scale;
                        (p[axes.0], p[axes.1])
                    })
                    .collect();
                let dual = run.log.report_fields.dual_mode.then(|| {
                    let local = |d: &DualModeReport| if d.mode == cesmpc_control::Mode::LocalLaw { 1.0 } else { 0.0 };
                    rows.iter()
                        .map(|r| {
                            r.report.dual_mode.as_ref().map_or((f64::NAN, f64::NAN), |d| (local(d), d.terminal_value))
                        })
                        .collect()
                });
                RunData {
                    name: run.name.clone(),
                    diverged,
                    contour_max_settled: run.metrics.contour_max_settled,
                    settle_time: run.metrics.settle_time,
                    t: rows.iter().map(|r| r.t).collect(),
                    position: rows.iter().map(|r| (r.position[axes.0], r.position[axes.1])).collect(),
                    magnified,
                    contour_error: run.metrics.contour_error.clone(),
                    joint_error: (0..N)
                        .map(|j| {
                            rows.iter()
                                .enumerate()
                                .map(|(k, r)| (r.q[j] - setup.reference.at(k).q[j]).to_degrees())
                                .collect()
                        })
                        .collect(),
                    torque: (0..N).map(|j| rows.iter().map(|r| r.tau[j]).collect()).collect(),
                    dual,
                    limit_use: limits.has_state_limits().then(|| {
                        let worst = |f: &dyn Fn(usize) -> f64| (0..N).map(f).fold(0.0, f64::max);
                        rows.iter()
                            .map(|r| {
                                (
                                    worst(&|j| limits.position_use(j, r.q[j])),
                                    worst(&|j| limits.velocity_use(j, r.qd[j])),
                                )
                            })
                            .collect()
                    }),
                }
            })
            .collect();
        Self {
            name: setup.name.clone(),
            time: 0.0..setup.steps as f64 * setup.reference.period(),
            settle,
            tolerance_mm: setup.metric_settings.contour_tolerance * 1e3,
            joints: N,
            torque_limit: setup.plant_settings.torque_limit.iter().copied().collect(),
            desired: points.iter().map(|p| (p[axes.0], p[axes.1])).collect(),
            axes,
            magnification: k,
            runs: data,
        }
    }
}

/// The step magnification of a path figure: a round factor (1, 2 or 5
/// times a power of ten) that draws the largest deviation `max_deviation`
/// (m) at about 8 % of the path's `extent`; at least 1.
fn magnification(max_deviation: f64, extent: f64) -> f64 {
    if !(max_deviation > 0.0 && extent > 0.0) {
        return 1.0;
    }
    let wanted = 0.08 * extent / max_deviation;
    if wanted <= 1.0 {
        return 1.0;
    }
    let decade = 10f64.powf(wanted.log10().floor());
    [5.0, 2.0, 1.0].into_iter().map(|m| m * decade).find(|&k| k <= wanted).unwrap_or(decade)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_magnification_is_a_round_factor_that_draws_the_largest_deviation_at_most_at_8_percent() {
        assert!((magnification(2.9e-5, 0.2) - 500.0).abs() < 1e-9);
        assert!((magnification(1e-3, 0.2) - 10.0).abs() < 1e-9);
        assert!((magnification(0.1, 0.2) - 1.0).abs() < 1e-9);
        assert!((magnification(0.0, 0.2) - 1.0).abs() < 1e-9);
        for dev in [1e-7, 3e-6, 4.4e-5, 1e-3, 0.0159] {
            let k = magnification(dev, 0.2);
            assert!(k * dev <= 0.016 * (1.0 + 1e-12) && k * dev > 0.016 / 2.5, "{dev}: {k}");
        }
    }
}
