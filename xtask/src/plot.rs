//! Figures of a scenario run, each written as SVG and PNG.

use std::sync::Once;

use anyhow::{Result, anyhow};
use cesmpc_control::DualModeReport;
use cesmpc_scenario::{ControllerRun, Setup};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::output::OutputFolder;

/// DejaVu Sans (Bitstream Vera licence, see assets/DejaVuSans-LICENSE.txt),
/// bundled so that text renders without system fonts.
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
];
/// Floor of the logarithmic contour-error axis, mm.
const LOG_FLOOR_MM: f64 = 1e-6;

pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bundled bytes are a valid TTF; a failure would only lose text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

pub(crate) type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

pub(crate) trait Figure {
    fn name(&self) -> &str;
    fn size(&self) -> (u32, u32) {
        (1000, 700)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// Writes `<name>.svg` and `<name>.png` into the folder.
pub(crate) fn save(fig: &impl Figure, out: &mut OutputFolder) -> Result<()> {
    out.write(&format!("{}.svg", fig.name()), |svg| {
        let root = SVGBackend::new(svg, fig.size()).into_drawing_area();
        fig.draw(&root).map_err(|e| anyhow!("drawing: {e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))
    })?;
    out.write(&format!("{}.png", fig.name()), |png| {
        let root = BitMapBackend::new(png, fig.size()).into_drawing_area();
        fig.draw(&root).map_err(|e| anyhow!("drawing: {e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))
    })
}

/// Writes every figure; returns how many.
pub fn all<R, const N: usize, const D: usize>(
    setup: &Setup<R, N, D>,
    runs: &[ControllerRun<N, D>],
    out: &mut OutputFolder,
) -> Result<usize> {
    register_font();
    save(&TaskPath { setup, runs }, out)?;
    save(&ContourError { setup, runs }, out)?;
    save(&JointPanels { setup, runs, quantity: JointQuantity::TrackingError }, out)?;
    save(&JointPanels { setup, runs, quantity: JointQuantity::Torque }, out)?;
    let dual: Vec<&ControllerRun<N, D>> = runs.iter().filter(|r| r.log.report_fields.dual_mode).collect();
    if dual.is_empty() {
        return Ok(4);
    }
    save(&Mode { setup, runs: &dual }, out)?;
    Ok(5)
}

pub(crate) fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

pub(crate) fn legend_entry(c: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
}

pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
}

fn time_range<R, const N: usize, const D: usize>(setup: &Setup<R, N, D>) -> std::ops::Range<f64> {
    0.0..setup.steps as f64 * setup.reference.period()
}

/// Symmetric-ish range with a margin around the values.
pub(crate) fn padded(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return -1.0..1.0;
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad)..(hi + pad)
}

struct TaskPath<'a, R, const N: usize, const D: usize> {
    setup: &'a Setup<R, N, D>,
    runs: &'a [ControllerRun<N, D>],
}

impl<R, const N: usize, const D: usize> Figure for TaskPath<'_, R, N, D> {
    fn name(&self) -> &str {
        "path"
    }
    fn size(&self) -> (u32, u32) {
        (900, 900)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let points: Vec<_> = (0..=2000).map(|i| self.setup.path.point(i as f64 / 2000.0)).collect();
        // The two task coordinates along which the desired path spreads
        // most (a path in space is drawn projected on them).
        let spread = |a: usize| {
            let (lo, hi) =
                points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| (l.min(p[a]), h.max(p[a])));
            hi - lo
        };
        let mut axes: Vec<usize> = (0..D).collect();
        axes.sort_by(|&a, &b| spread(b).total_cmp(&spread(a)).then(a.cmp(&b)));
        let (ax, ay) = (axes[0].min(axes[1]), axes[0].max(axes[1]));
        let name = |a: usize| ["x", "y", "z"].get(a).copied().unwrap_or("?");
        let desired: Vec<(f64, f64)> = points.iter().map(|p| (p[ax], p[ay])).collect();
        let all = || {
            desired
                .iter()
                .copied()
                .chain(self.runs.iter().flat_map(|r| r.log.rows.iter().map(|row| (row.position[ax], row.position[ay]))))
        };
        let xs = padded(all().map(|p| p.0));
        let ys = padded(all().map(|p| p.1));
        // Equal scale on both axes.
        let span = (xs.end - xs.start).max(ys.end - ys.start) / 2.0;
        let (cx, cy) = ((xs.start + xs.end) / 2.0, (ys.start + ys.end) / 2.0);
        let mut chart = ChartBuilder::on(root)
            .caption(format!("{}: end-effector path", self.setup.name), ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d((cx - span)..(cx + span), (cy - span)..(cy + span))?;
        chart.configure_mesh().x_desc(format!("{} [m]", name(ax))).y_desc(format!("{} [m]", name(ay))).draw()?;
        chart
            .draw_series(LineSeries::new(desired.iter().copied(), BLACK.mix(0.35).stroke_width(6)))?
            .label("desired path")
            .legend(legend_entry(RGBColor(160, 160, 160)));
        for (i, run) in self.runs.iter().enumerate().rev() {
            let c = color(i);
            chart
                .draw_series(LineSeries::new(
                    run.log.rows.iter().map(|r| (r.position[ax], r.position[ay])),
                    c.stroke_width(2),
                ))?
                .label(&run.name)
                .legend(legend_entry(c));
            if let Some(first) = run.log.rows.first() {
                chart.draw_series([Circle::new((first.position[ax], first.position[ay]), 5, c.filled())])?;
            }
        }
        legend(&mut chart)?;
        Ok(())
    }
}

struct ContourError<'a, R, const N: usize, const D: usize> {
    setup: &'a Setup<R, N, D>,
    runs: &'a [ControllerRun<N, D>],
}

impl<R, const N: usize, const D: usize> Figure for ContourError<'_, R, N, D> {
    fn name(&self) -> &str {
        "contour_error"
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let max = self
            .runs
            .iter()
            .flat_map(|r| r.metrics.contour_error.iter())
            .fold(LOG_FLOOR_MM * 10.0, |a, &e| a.max(e * 1e3));
        let mut chart = ChartBuilder::on(root)
            .caption(format!("{}: exact contour error", self.setup.name), ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(75)
            .build_cartesian_2d(time_range(self.setup), ((LOG_FLOOR_MM * 0.5)..max * 2.0).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("contour error [mm] (log)")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        for (i, run) in self.runs.iter().enumerate().rev() {
            let c = color(i);
            let points =
                run.log.rows.iter().zip(&run.metrics.contour_error).map(|(r, e)| (r.t, (e * 1e3).max(LOG_FLOOR_MM)));
            chart.draw_series(LineSeries::new(points, c.stroke_width(2)))?.label(&run.name).legend(legend_entry(c));
        }
        let tol = self.setup.metric_settings.contour_tolerance * 1e3;
        let t = time_range(self.setup);
        chart
            .draw_series(LineSeries::new([(t.start, tol), (t.end, tol)], BLACK.mix(0.5).stroke_width(1)))?
            .label("settle tolerance")
            .legend(legend_entry(RGBColor(128, 128, 128)));
        legend(&mut chart)?;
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

/// One panel per joint of a per-joint quantity over time.
struct JointPanels<'a, R, const N: usize, const D: usize> {
    setup: &'a Setup<R, N, D>,
    runs: &'a [ControllerRun<N, D>],
    quantity: JointQuantity,
}

impl<R, const N: usize, const D: usize> JointPanels<'_, R, N, D> {
    fn series(&self, run: &ControllerRun<N, D>, j: usize) -> Vec<(f64, f64)> {
        let rows = run.log.rows.iter();
        match self.quantity {
            JointQuantity::TrackingError => {
                rows.enumerate().map(|(k, r)| (r.t, (r.q[j] - self.setup.reference.at(k).q[j]).to_degrees())).collect()
            }
            JointQuantity::Torque => rows.map(|r| (r.t, r.tau[j])).collect(),
        }
    }
}

impl<R, const N: usize, const D: usize> Figure for JointPanels<'_, R, N, D> {
    fn name(&self) -> &str {
        match self.quantity {
            JointQuantity::TrackingError => "joint_error",
            JointQuantity::Torque => "torque",
        }
    }
    fn size(&self) -> (u32, u32) {
        (1000, 450 * N as u32)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let panels = root.split_evenly((N, 1));
        for (j, area) in panels.iter().enumerate() {
            let data: Vec<Vec<(f64, f64)>> = self.runs.iter().map(|r| self.series(r, j)).collect();
            let (title, y_desc, limits, width) = match self.quantity {
                JointQuantity::TrackingError => ("tracking error", format!("q{0} - q{0}_ref [deg]", j + 1), vec![], 2),
                JointQuantity::Torque => {
                    let l = self.setup.plant_settings.torque_limit[j];
                    ("applied torque", format!("tau{} [N m]", j + 1), vec![-l, l], 1)
                }
            };
            let ys = padded(data.iter().flatten().map(|p| p.1).chain(limits.iter().copied()));
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{}: joint {} {title}", self.setup.name, j + 1), ("sans-serif", 22))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(time_range(self.setup), ys)?;
            chart.configure_mesh().x_desc("t [s]").y_desc(y_desc).draw()?;
            for (i, (run, points)) in self.runs.iter().zip(data).enumerate().rev() {
                let c = color(i);
                chart
                    .draw_series(LineSeries::new(points, c.stroke_width(width)))?
                    .label(&run.name)
                    .legend(legend_entry(c));
            }
            let t = time_range(self.setup);
            for l in limits {
                chart.draw_series(LineSeries::new([(t.start, l), (t.end, l)], BLACK.mix(0.5).stroke_width(1)))?;
            }
            legend(&mut chart)?;
        }
        Ok(())
    }
}

/// Mode (local law or MPC) and the terminal value `δᵀPδ` over time for the
/// dual-mode controllers.
struct Mode<'a, R, const N: usize, const D: usize> {
    setup: &'a Setup<R, N, D>,
    runs: &'a [&'a ControllerRun<N, D>],
}

impl<R, const N: usize, const D: usize> Figure for Mode<'_, R, N, D> {
    fn name(&self) -> &str {
        "mode"
    }
    fn size(&self) -> (u32, u32) {
        (1000, 800)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 1));
        let series = |run: &ControllerRun<N, D>, value: fn(&DualModeReport) -> f64| -> Vec<(f64, f64)> {
            run.log.rows.iter().map(|r| (r.t, r.report.dual_mode.as_ref().map_or(f64::NAN, value))).collect()
        };
        let mode = |d: &DualModeReport| if d.mode == cesmpc_control::Mode::LocalLaw { 1.0 } else { 0.0 };
        let mut chart = ChartBuilder::on(&panels[0])
            .caption(
                format!("{}: mode (1 = local law inside the terminal set, 0 = MPC)", self.setup.name),
                ("sans-serif", 22),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(time_range(self.setup), -0.1..1.1)?;
        chart.configure_mesh().x_desc("t [s]").y_desc("mode").draw()?;
        for (i, run) in self.runs.iter().enumerate() {
            let c = color(i + 4);
            let offset = 0.02 * i as f64;
            let points = series(run, mode).into_iter().map(|(t, m)| (t, m + offset));
            chart.draw_series(LineSeries::new(points, c.stroke_width(2)))?.label(&run.name).legend(legend_entry(c));
        }
        legend(&mut chart)?;
        let values: Vec<Vec<(f64, f64)>> = self.runs.iter().map(|r| series(r, |d| d.terminal_value)).collect();
        let max = values.iter().flatten().map(|p| p.1).filter(|v| v.is_finite()).fold(10.0, f64::max);
        let mut chart = ChartBuilder::on(&panels[1])
            .caption("terminal value δᵀPδ (terminal set: <= 1)", ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(time_range(self.setup), (1e-6..max * 2.0).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("δᵀPδ (log)")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        for (i, (run, points)) in self.runs.iter().zip(values).enumerate() {
            let c = color(i + 4);
            let points = points.into_iter().filter(|p| p.1.is_finite()).map(|(t, v)| (t, v.max(1e-6)));
            chart.draw_series(LineSeries::new(points, c.stroke_width(2)))?.label(&run.name).legend(legend_entry(c));
        }
        let t = time_range(self.setup);
        chart
            .draw_series(LineSeries::new([(t.start, 1.0), (t.end, 1.0)], BLACK.mix(0.5).stroke_width(1)))?
            .label("boundary of the terminal set")
            .legend(legend_entry(RGBColor(128, 128, 128)));
        legend(&mut chart)?;
        Ok(())
    }
}
