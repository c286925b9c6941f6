//! Figures of a scenario run, each written as SVG and PNG.

use anyhow::Result;
use cesmpc_scenario::{ControllerRun, Setup};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figure::{DrawResult, Drawn, Figure, drawn, register_font};
use crate::output::OutputFolder;
use crate::scene::{RunData, Scene};
use crate::style::{controller_color, grid_shape, legend, legend_entry, padded, panels};

/// Floor of the logarithmic contour-error axis, mm.
const LOG_FLOOR_MM: f64 = 1e-6;

/// Writes every figure; returns them. Only [`Scene::of`] is generic in the
/// robot: the drawing code is compiled once, not per robot type.
pub fn all<R, const N: usize, const D: usize>(
    setup: &Setup<R, N, D>,
    runs: &[ControllerRun<N, D>],
    out: &mut OutputFolder,
) -> Result<Vec<Drawn>> {
    register_font();
    let scene = Scene::of(setup, runs);
    let mut figures = vec![
        drawn(&TaskPath { scene: &scene }, out)?,
        drawn(&ContourError { scene: &scene }, out)?,
        drawn(&JointPanels { scene: &scene, quantity: JointQuantity::TrackingError }, out)?,
        drawn(&JointPanels { scene: &scene, quantity: JointQuantity::Torque }, out)?,
    ];
    let dual: Vec<&RunData> = scene.runs.iter().filter(|r| r.dual.is_some()).collect();
    if !dual.is_empty() {
        figures.push(drawn(&Mode { scene: &scene, runs: &dual }, out)?);
    }
    if scene.runs.iter().any(|r| r.limit_use.is_some()) {
        figures.push(drawn(&LimitUse { scene: &scene }, out)?);
    }
    Ok(figures)
}

/// Buckets of the grey context series of a small panel: about one per
/// pixel column.
const CONTEXT_BUCKETS: usize = 400;

/// A time series thinned for drawing: split into `buckets` runs of equal
/// length, each kept as its lowest and highest point, in time order. Drawn
/// as a line at one bucket per pixel it looks the same as the whole series.
fn envelope(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    let chunk = points.len().div_ceil(buckets.max(1)).max(1);
    let mut out = Vec::with_capacity(2 * buckets);
    for run in points.chunks(chunk) {
        let (lo, hi) = run
            .iter()
            .fold((run[0], run[0]), |(lo, hi), &p| (if p.1 < lo.1 { p } else { lo }, if p.1 > hi.1 { p } else { hi }));
        if lo.0 <= hi.0 {
            out.extend([lo, hi]);
        } else {
            out.extend([hi, lo]);
        }
    }
    out
}

/// The end-effector path: a first panel with every controller's start at
/// true scale (the transient from the initial error), then one panel per
/// controller of the settled run (after the settling window) with the
/// deviation from the nearest path point magnified by one stated factor;
/// the diverging controllers at true scale over the whole run.
struct TaskPath<'a> {
    scene: &'a Scene,
}

/// Equal-scale axis ranges around `points`.
fn square(points: impl Iterator<Item = (f64, f64)> + Clone) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let xs = padded(points.clone().map(|p| p.0));
    let ys = padded(points.map(|p| p.1));
    let span = (xs.end - xs.start).max(ys.end - ys.start) / 2.0;
    let (cx, cy) = ((xs.start + xs.end) / 2.0, (ys.start + ys.end) / 2.0);
    ((cx - span)..(cx + span), (cy - span)..(cy + span))
}

/// The pixel size of a figure of `n` panels of 480 x 300 in a
/// [`grid_shape`] under its title.
fn panel_grid_size(n: usize) -> (u32, u32) {
    let (rows, cols) = grid_shape(n);
    (cols as u32 * 480, rows as u32 * 300 + 50)
}

/// A dashed horizontal line at `y` over the time span `t`: a tolerance or
/// a limit.
fn level_line(t: &std::ops::Range<f64>, y: f64) -> DashedLineSeries<std::array::IntoIter<(f64, f64), 2>, i32> {
    DashedLineSeries::new([(t.start, y), (t.end, y)], 6, 4, BLACK.mix(0.6).stroke_width(1))
}

/// Axis labels of a small panel.
fn small_mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    x_desc: &str,
    y_desc: &str,
) -> DrawResult<DB> {
    chart
        .configure_mesh()
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .x_labels(5)
        .y_labels(5)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
}

impl Figure for TaskPath<'_> {
    fn name(&self) -> &str {
        "path"
    }
    fn size(&self) -> (u32, u32) {
        let (rows, cols) = grid_shape(self.scene.runs.len() + 1);
        (cols as u32 * 420, rows as u32 * 430 + 50)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let scene = self.scene;
        let (k, settle, axes) = (scene.magnification, scene.settle, scene.axes);
        let title = format!("{}: end-effector path", scene.name);
        let areas = panels(root, &title, grid_shape(scene.runs.len() + 1))?;
        let name = |a: usize| ["x", "y", "z"].get(a).copied().unwrap_or("?");
        let (x_desc, y_desc) = (format!("{} [m]", name(axes.0)), format!("{} [m]", name(axes.1)));
        let desired = &scene.desired;

        // The start: every controller that does not diverge, true scale,
        // until the last of them settles in the tolerance tube (within the
        // settling window).
        let kept = || scene.runs.iter().filter(|r| !r.diverged);
        let until = kept().filter_map(|r| r.settle_time).fold(0.05, f64::max).min(settle);
        let starts: Vec<(&RunData, Vec<(f64, f64)>)> = kept()
            .map(|r| {
                let rows = r.t.iter().zip(&r.position).filter(|(t, _)| **t <= until);
                (r, rows.map(|(_, p)| *p).collect())
            })
            .collect();
        let (xs, ys) = square(starts.iter().flat_map(|(_, p)| p.iter().copied()));
        let mut chart = ChartBuilder::on(&areas[0])
            .caption(format!("start: first {until:.2} s, true scale (colours as titled)"), ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(38)
            .y_label_area_size(62)
            .build_cartesian_2d(xs.clone(), ys.clone())?;
        small_mesh(&mut chart, &x_desc, &y_desc)?;
        // The desired path inside the panel, piece by piece.
        let inside = |p: &&(f64, f64)| xs.contains(&p.0) && ys.contains(&p.1);
        for piece in
            desired.chunk_by(|a, b| inside(&a) == inside(&b)).filter(|piece| piece.first().is_some_and(|p| inside(&p)))
        {
            chart.draw_series(LineSeries::new(piece.iter().copied(), BLACK.mix(0.25).stroke_width(5)))?;
        }
        for (run, points) in &starts {
            let c = controller_color(&run.name);
            chart.draw_series(LineSeries::new(points.iter().copied(), c.stroke_width(2)))?;
            if let Some(&first) = points.first() {
                chart.draw_series([Circle::new(first, 4, c.filled())])?;
            }
        }

        for (run, area) in scene.runs.iter().zip(&areas[1..]) {
            let drawn = &run.magnified;
            let (xs, ys) = square(desired.iter().chain(drawn).copied());
            let c = controller_color(&run.name);
            let tag = if run.diverged {
                " (diverges; whole run, true scale)".to_owned()
            } else {
                format!(" (after {settle} s, deviation x{k})")
            };
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{}{tag}", run.name), ("sans-serif", 16).into_font().color(&c))
                .margin(8)
                .x_label_area_size(38)
                .y_label_area_size(62)
                .build_cartesian_2d(xs, ys)?;
            small_mesh(&mut chart, &x_desc, &y_desc)?;
            chart.draw_series(LineSeries::new(desired.iter().copied(), BLACK.mix(0.25).stroke_width(5)))?;
            chart.draw_series(LineSeries::new(drawn.iter().copied(), c.stroke_width(2)))?;
        }
        Ok(())
    }
}

/// The exact contour error over time, one panel per controller on shared
/// axes, the other controllers in grey behind it.
struct ContourError<'a> {
    scene: &'a Scene,
}

impl Figure for ContourError<'_> {
    fn name(&self) -> &str {
        "contour_error"
    }
    fn size(&self) -> (u32, u32) {
        panel_grid_size(self.scene.runs.len())
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let scene = self.scene;
        let tol = scene.tolerance_mm;
        let title = format!("{}: exact contour error [mm] (grey: the others; dashed: {tol} mm tolerance)", scene.name);
        let areas = panels(root, &title, grid_shape(scene.runs.len()))?;
        let max =
            scene.runs.iter().flat_map(|r| r.contour_error.iter()).fold(LOG_FLOOR_MM * 10.0, |a, &e| a.max(e * 1e3));
        let series = |run: &RunData| -> Vec<(f64, f64)> {
            run.t.iter().zip(&run.contour_error).map(|(t, e)| (*t, (e * 1e3).max(LOG_FLOOR_MM))).collect()
        };
        let all: Vec<Vec<(f64, f64)>> = scene.runs.iter().map(series).collect();
        let t = scene.time.clone();
        for (i, (run, area)) in scene.runs.iter().zip(&areas).enumerate() {
            let c = controller_color(&run.name);
            let settled = run.contour_max_settled * 1e3;
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{}: settled max {} mm", run.name, crate::table::significant(settled)),
                    ("sans-serif", 17).into_font().color(&c),
                )
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(60)
                .build_cartesian_2d(t.clone(), ((LOG_FLOOR_MM * 0.5)..max * 2.0).log_scale())?;
            chart
                .configure_mesh()
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 14))
                .x_desc("t [s]")
                .y_desc("contour error [mm]")
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .draw()?;
            for (_, other) in all.iter().enumerate().filter(|(j, _)| *j != i) {
                let context = envelope(other, CONTEXT_BUCKETS);
                chart.draw_series(LineSeries::new(context, RGBColor(215, 215, 215).stroke_width(1)))?;
            }
            chart.draw_series(LineSeries::new(all[i].iter().copied(), c.stroke_width(2)))?;
            chart.draw_series(level_line(&t, tol))?;
        }
        Ok(())
    }
}

/// The use of the position and speed limits over time, on the true state:
/// one panel per controller on shared axes, the largest speed use over the
/// joints (solid) and the largest position use (light), a dashed line at
/// the limit.
struct LimitUse<'a> {
    scene: &'a Scene,
}

impl Figure for LimitUse<'_> {
    fn name(&self) -> &str {
        "limit_use"
    }
    fn size(&self) -> (u32, u32) {
        panel_grid_size(self.scene.runs.len())
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let scene = self.scene;
        let title = format!("{}: limit use, true state (solid: speed, light: position; dashed: the limit)", scene.name);
        let areas = panels(root, &title, grid_shape(scene.runs.len()))?;
        let top =
            scene.runs.iter().flat_map(|r| r.limit_use.iter().flatten()).fold(1.0, |a: f64, &(p, v)| a.max(p).max(v))
                * 1.1;
        let t = scene.time.clone();
        for (run, area) in scene.runs.iter().zip(&areas) {
            let c = controller_color(&run.name);
            let Some(uses) = &run.limit_use else { continue };
            let worst = uses.iter().fold(0.0, |a: f64, &(p, v)| a.max(p).max(v));
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("{}: at most {}", run.name, crate::table::significant(worst)),
                    ("sans-serif", 17).into_font().color(&c),
                )
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(60)
                .build_cartesian_2d(t.clone(), 0.0..top)?;
            small_mesh(&mut chart, "t [s]", "use [-]")?;
            let series = |pick: fn(&(f64, f64)) -> f64| -> Vec<(f64, f64)> {
                let points: Vec<(f64, f64)> = run.t.iter().zip(uses).map(|(t, u)| (*t, pick(u))).collect();
                envelope(&points, CONTEXT_BUCKETS)
            };
            // Width 1: a wider stroke draws a spike past a sample where the
            // use jumps within a step (the miter of a very sharp corner).
            chart.draw_series(LineSeries::new(series(|u| u.0), c.mix(0.35).stroke_width(1)))?;
            chart.draw_series(LineSeries::new(series(|u| u.1), c.stroke_width(1)))?;
            chart.draw_series(level_line(&t, 1.0))?;
        }
        Ok(())
    }
}

/// What a per-joint time figure shows.
#[derive(Clone, Copy)]
enum JointQuantity {
    /// `q - q_ref` in degrees.
    TrackingError,
    /// Applied torque in N m, with the limits.
    Torque,
}

/// A per-joint quantity over time in small multiples: a row per
/// controller, a column per joint; the joint's column shares one axis,
/// except for the diverging controllers (their own axis, marked).
struct JointPanels<'a> {
    scene: &'a Scene,
    quantity: JointQuantity,
}

impl JointPanels<'_> {
    fn series(&self, run: &RunData, j: usize) -> Vec<(f64, f64)> {
        let values = match self.quantity {
            JointQuantity::TrackingError => &run.joint_error[j],
            JointQuantity::Torque => &run.torque[j],
        };
        run.t.iter().copied().zip(values.iter().copied()).collect()
    }

    /// Panel size: the columns share about 1200 px.
    fn cell(&self) -> (u32, u32) {
        ((1200 / self.scene.joints as u32).clamp(300, 520), 190)
    }
}

impl Figure for JointPanels<'_> {
    fn name(&self) -> &str {
        match self.quantity {
            JointQuantity::TrackingError => "joint_error",
            JointQuantity::Torque => "torque",
        }
    }
    fn size(&self) -> (u32, u32) {
        let (w, h) = self.cell();
        (w * self.scene.joints as u32, h * self.scene.runs.len().max(1) as u32 + 50)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let (scene, n) = (self.scene, self.scene.joints);
        let (what, limits_note) = match self.quantity {
            JointQuantity::TrackingError => ("joint tracking error q - q_ref [deg]", ""),
            JointQuantity::Torque => ("applied torque [N m]", " (dashed: the limits)"),
        };
        let title = format!("{}: {what}{limits_note}", scene.name);
        let areas = panels(root, &title, (scene.runs.len().max(1), n))?;
        let data: Vec<Vec<Vec<(f64, f64)>>> =
            scene.runs.iter().map(|r| (0..n).map(|j| self.series(r, j)).collect()).collect();
        let limit = |j: usize| match self.quantity {
            JointQuantity::TrackingError => vec![],
            JointQuantity::Torque => {
                let l = scene.torque_limit[j];
                vec![-l, l]
            }
        };
        // Each joint's axis, shared by the controllers that do not diverge.
        let shared: Vec<std::ops::Range<f64>> = (0..n)
            .map(|j| {
                let kept = data.iter().zip(&scene.runs).filter(|(_, r)| !r.diverged);
                padded(kept.flat_map(|(d, _)| d[j].iter().map(|p| p.1)).chain(limit(j)))
            })
            .collect();
        let t = scene.time.clone();
        for (i, run) in scene.runs.iter().enumerate() {
            let c = controller_color(&run.name);
            for j in 0..n {
                let points = &data[i][j];
                let ys =
                    if run.diverged { padded(points.iter().map(|p| p.1).chain(limit(j))) } else { shared[j].clone() };
                let tag = if run.diverged { " (diverges, own axis)" } else { "" };
                let symbol = match self.quantity {
                    JointQuantity::TrackingError => format!("e{} [deg]", j + 1),
                    JointQuantity::Torque => format!("tau{} [N m]", j + 1),
                };
                let mut chart = ChartBuilder::on(&areas[i * n + j])
                    .caption(format!("{}, joint {}{tag}", run.name, j + 1), ("sans-serif", 15).into_font().color(&c))
                    .margin(6)
                    .x_label_area_size(30)
                    .y_label_area_size(62)
                    .build_cartesian_2d(t.clone(), ys)?;
                chart
                    .configure_mesh()
                    .label_style(("sans-serif", 12))
                    .axis_desc_style(("sans-serif", 13))
                    .x_labels(6)
                    .y_labels(4)
                    .x_desc("t [s]")
                    .y_desc(symbol)
                    .draw()?;
                for l in limit(j) {
                    chart.draw_series(level_line(&t, l))?;
                }
                chart.draw_series(LineSeries::new(points.iter().copied(), c.stroke_width(1)))?;
            }
        }
        Ok(())
    }
}

/// Mode (local law or MPC) and the terminal value `δᵀPδ` over time for the
/// dual-mode controllers.
struct Mode<'a> {
    scene: &'a Scene,
    runs: &'a [&'a RunData],
}

impl Figure for Mode<'_> {
    fn name(&self) -> &str {
        "mode"
    }
    fn size(&self) -> (u32, u32) {
        (1000, 800)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 1));
        let series = |run: &RunData, value: fn(&(f64, f64)) -> f64| -> Vec<(f64, f64)> {
            run.t.iter().zip(run.dual.iter().flatten()).map(|(t, d)| (*t, value(d))).collect()
        };
        let time = || self.scene.time.clone();
        let mut chart = ChartBuilder::on(&panels[0])
            .caption(
                format!("{}: mode (1 = local law inside the terminal set, 0 = MPC)", self.scene.name),
                ("sans-serif", 22),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(time(), -0.1..1.1)?;
        chart.configure_mesh().x_desc("t [s]").y_desc("mode").draw()?;
        for (i, run) in self.runs.iter().enumerate() {
            let c = controller_color(&run.name);
            let offset = 0.02 * i as f64;
            let points = series(run, |d| d.0).into_iter().map(|(t, m)| (t, m + offset));
            chart.draw_series(LineSeries::new(points, c.stroke_width(2)))?.label(&run.name).legend(legend_entry(c));
        }
        legend(&mut chart)?;
        let values: Vec<Vec<(f64, f64)>> = self.runs.iter().map(|r| series(r, |d| d.1)).collect();
        let max = values.iter().flatten().map(|p| p.1).filter(|v| v.is_finite()).fold(10.0, f64::max);
        let mut chart = ChartBuilder::on(&panels[1])
            .caption("terminal value δᵀPδ (terminal set: <= 1)", ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(time(), (1e-6..max * 2.0).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("δᵀPδ (log)")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        for (run, points) in self.runs.iter().zip(values) {
            let c = controller_color(&run.name);
            let points = points.into_iter().filter(|p| p.1.is_finite()).map(|(t, v)| (t, v.max(1e-6)));
            chart.draw_series(LineSeries::new(points, c.stroke_width(2)))?.label(&run.name).legend(legend_entry(c));
        }
        let t = time();
        chart
            .draw_series(LineSeries::new([(t.start, 1.0), (t.end, 1.0)], BLACK.mix(0.5).stroke_width(1)))?
            .label("boundary of the terminal set")
            .legend(legend_entry(RGBColor(128, 128, 128)));
        legend(&mut chart)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_envelope_keeps_every_bucket_extreme_in_time_order() {
        let points: Vec<(f64, f64)> = (0..2750).map(|k| (k as f64 * 0.002, ((k * 37) % 101) as f64)).collect();
        let thin = envelope(&points, 400);
        assert!(thin.len() <= 800 && thin.windows(2).all(|w| w[0].0 <= w[1].0));
        for run in points.chunks(7) {
            let (lo, hi) = run.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p.1), h.max(p.1)));
            let kept: Vec<f64> =
                thin.iter().filter(|p| run[0].0 <= p.0 && p.0 <= run[run.len() - 1].0).map(|p| p.1).collect();
            assert!(kept.contains(&lo) && kept.contains(&hi));
        }
    }
}
