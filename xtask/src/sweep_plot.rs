//! Figures of a sweep: each metric against the first axis (one line per
//! controller and value of the second axis), heatmaps over the first two
//! axes, and the trade-off of settled contour error against torque
//! variation (one curve per controller, in the order of the points).

use std::path::Path;

use anyhow::{Context, Result};
use cesmpc_sweep::Sweep;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figure::{DrawResult, Drawn, Figure, drawn, register_font};
use crate::output::OutputFolder;
use crate::style::{color, controller_color, legend, legend_at, legend_entry, padded};

/// Metrics drawn, with the factor and unit shown.
const METRICS: [(&str, f64, &str); 5] = [
    ("contour_rms [m]", 1e3, "contour error RMS [mm]"),
    ("contour_max_settled [m]", 1e3, "contour error max after settling [mm]"),
    ("settle_time [s]", 1.0, "settle time [s]"),
    ("e1_mean_abs [deg]", 1.0, "joint 1 mean |e| [deg]"),
    ("tau1_variation [N m]", 1.0, "joint 1 torque variation [N m]"),
];

struct Row {
    axes: Vec<f64>,
    controller: String,
    values: Vec<f64>,
    /// Settled contour RMS (m) and the torque variation summed over the
    /// joints (N m).
    trade_off: (f64, f64),
}

fn read(results: &Path, sweep: &Sweep) -> Result<Vec<Row>> {
    let mut reader = csv::Reader::from_path(results).with_context(|| format!("cannot read {}", results.display()))?;
    let head = reader.headers()?.clone();
    let col = |name: &str| head.iter().position(|h| h == name);
    let metric_cols: Vec<Option<usize>> = METRICS.iter().map(|(m, _, _)| col(m)).collect();
    let controller = col("controller").context("no controller column")?;
    let status = col("status").context("no status column")?;
    let settled = col("contour_rms_settled [m]");
    let variations: Vec<usize> = head
        .iter()
        .enumerate()
        .filter(|(_, h)| h.starts_with("tau") && h.ends_with("_variation [N m]"))
        .map(|(i, _)| i)
        .collect();
    let mut rows = Vec::new();
    for r in reader.records() {
        let r = r?;
        if &r[status] != "ok" {
            continue;
        }
        let axes = (0..sweep.axes.len()).map(|i| r[1 + i].parse().unwrap_or(f64::NAN)).collect();
        let values = metric_cols.iter().map(|c| c.and_then(|c| r[c].parse().ok()).unwrap_or(f64::NAN)).collect();
        let number = |c: usize| r[c].parse::<f64>().unwrap_or(f64::NAN);
        let trade_off = (settled.map_or(f64::NAN, number), variations.iter().map(|&c| number(c)).sum());
        rows.push(Row { axes, controller: r[controller].to_owned(), values, trade_off });
    }
    Ok(rows)
}

/// Whether the first two axes span a grid (they are not zipped together).
fn grid_2d(sweep: &Sweep) -> bool {
    sweep.axes.len() >= 2 && (sweep.axes[0].zip.is_none() || sweep.axes[0].zip != sweep.axes[1].zip)
}

/// A log axis when the values are positive and span more than 100x.
fn use_log(xs: &[f64]) -> bool {
    let (lo, hi) = xs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    lo > 0.0 && hi / lo > 100.0
}

fn distinct(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() <= 1e-12 * a.abs().max(1.0));
    v
}

/// A tick label of `v` on an axis spanning `span`: as many digits as tell
/// ticks a fifth of the span apart, in plain notation from 0.01 to 1e4,
/// else scientific.
fn tick_label(v: f64, span: f64) -> String {
    if v == 0.0 || !v.is_finite() || span.is_nan() || span <= 0.0 {
        return format!("{v}");
    }
    let step = (span / 5.0).log10().floor();
    if (0.01..1e4).contains(&v.abs()) {
        format!("{v:.*}", (-step).max(0.0) as usize)
    } else {
        let digits = (v.abs().log10().floor() - step).clamp(0.0, 8.0) as usize;
        format!("{v:.digits$e}")
    }
}

struct Lines<'a> {
    name: String,
    sweep: &'a Sweep,
    rows: &'a [Row],
    metric: usize,
}

impl Figure for Lines<'_> {
    fn name(&self) -> &str {
        &self.name
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let (_, scale, label) = METRICS[self.metric];
        let xs: Vec<f64> = self.rows.iter().map(|r| r.axes[0]).collect();
        let log = use_log(&xs);
        let tx = |x: f64| if log { x.log10() } else { x };
        let second: Vec<f64> =
            if grid_2d(self.sweep) { distinct(self.rows.iter().map(|r| r.axes[1]).collect()) } else { vec![f64::NAN] };
        let mut controllers: Vec<&str> = self.rows.iter().map(|r| r.controller.as_str()).collect();
        controllers.sort();
        controllers.dedup();
        let xr = padded(xs.iter().map(|&x| tx(x)));
        let yr = padded(self.rows.iter().map(|r| r.values[self.metric] * scale));
        let span = yr.end - yr.start;
        let x_desc =
            if log { format!("log10({})", self.sweep.axes[0].field) } else { self.sweep.axes[0].field.clone() };
        let mut chart = ChartBuilder::on(root)
            .caption(format!("{}: {label}", self.sweep.name), ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(75)
            .build_cartesian_2d(xr, yr)?;
        chart.configure_mesh().x_desc(x_desc).y_desc(label).y_label_formatter(&|v| tick_label(*v, span)).draw()?;
        let mut i = 0;
        for c in &controllers {
            for s in &second {
                let mut points: Vec<(f64, f64)> = self
                    .rows
                    .iter()
                    .filter(|r| r.controller == *c && (s.is_nan() || (r.axes[1] - s).abs() <= 1e-12 * s.abs().max(1.0)))
                    .map(|r| (tx(r.axes[0]), r.values[self.metric] * scale))
                    .filter(|p| p.1.is_finite())
                    .collect();
                points.sort_by(|a, b| a.0.total_cmp(&b.0));
                let name = if s.is_nan() { c.to_string() } else { format!("{c}, {} = {s}", self.sweep.axes[1].field) };
                // One series per controller: its colour in every figure.
                let col = if second.len() == 1 { controller_color(c) } else { color(i) };
                chart
                    .draw_series(LineSeries::new(points.iter().copied(), col.stroke_width(2)))?
                    .label(name)
                    .legend(legend_entry(col));
                chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, col.filled())))?;
                i += 1;
            }
        }
        legend(&mut chart)
    }
}

struct Heatmap<'a> {
    name: String,
    sweep: &'a Sweep,
    rows: Vec<&'a Row>,
    controller: String,
}

impl Figure for Heatmap<'_> {
    fn name(&self) -> &str {
        &self.name
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let xs = distinct(self.rows.iter().map(|r| r.axes[0]).collect());
        let ys = distinct(self.rows.iter().map(|r| r.axes[1]).collect());
        let values: Vec<f64> = self.rows.iter().map(|r| r.values[0] * 1e3).filter(|v| v.is_finite()).collect();
        let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("{}: {} contour error RMS [mm] ({lo:.4} .. {hi:.4})", self.sweep.name, self.controller),
                ("sans-serif", 20),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(75)
            .build_cartesian_2d(0.0..xs.len() as f64, 0.0..ys.len() as f64)?;
        let (xl, yl) = (xs.clone(), ys.clone());
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&self.sweep.axes[0].field)
            .y_desc(&self.sweep.axes[1].field)
            .x_labels(xs.len().min(12))
            .y_labels(ys.len().min(12))
            .x_label_formatter(&|v| xl.get(*v as usize).map_or(String::new(), |x| format!("{x}")))
            .y_label_formatter(&|v| yl.get(*v as usize).map_or(String::new(), |y| format!("{y}")))
            .draw()?;
        let index =
            |list: &[f64], v: f64| list.iter().position(|x| (x - v).abs() <= 1e-12 * v.abs().max(1.0)).unwrap_or(0);
        chart.draw_series(self.rows.iter().map(|r| {
            let (i, j) = (index(&xs, r.axes[0]), index(&ys, r.axes[1]));
            let v = r.values[0] * 1e3;
            let u = if hi > lo { ((v - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.5 };
            let fill = RGBColor(
                (40.0 + 215.0 * u) as u8,
                (60.0 + 120.0 * (1.0 - (2.0 * u - 1.0).abs())) as u8,
                (255.0 - 215.0 * u) as u8,
            );
            Rectangle::new([(i as f64, j as f64), (i as f64 + 1.0, j as f64 + 1.0)], fill.filled())
        }))?;
        Ok(())
    }
}

/// Settled contour RMS against the total torque variation, log-log, one
/// curve per controller through its points in the order of the axes.
struct TradeOff<'a> {
    sweep: &'a Sweep,
    rows: &'a [Row],
}

impl Figure for TradeOff<'_> {
    fn name(&self) -> &str {
        "trade-off"
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let points: Vec<(f64, f64)> = self
            .rows
            .iter()
            .map(|r| (r.trade_off.1, r.trade_off.0 * 1e3))
            .filter(|(x, y)| x.is_finite() && y.is_finite() && *x > 0.0 && *y > 0.0)
            .collect();
        let span = |v: &mut dyn Iterator<Item = f64>| v.fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
        let (x0, x1) = span(&mut points.iter().map(|p| p.0));
        let (y0, y1) = span(&mut points.iter().map(|p| p.1));
        let (x0, x1) = if x0.is_finite() { (x0 / 1.5, x1 * 1.5) } else { (1.0, 10.0) };
        let (y0, y1) = if y0.is_finite() { (y0 / 1.5, y1 * 1.5) } else { (1e-3, 1.0) };
        let mut chart = ChartBuilder::on(root)
            .caption(format!("{}: contour error against torque variation", self.sweep.name), ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(75)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("torque variation, all joints [N m]")
            .y_desc("contour error RMS after settling [mm]")
            .draw()?;
        let mut controllers: Vec<&str> = self.rows.iter().map(|r| r.controller.as_str()).collect();
        controllers.dedup();
        controllers.sort_unstable();
        controllers.dedup();
        for c in controllers {
            let style = controller_color(c);
            // In the order of the axes' values (results arrive in the
            // order the points finish).
            let mut own: Vec<&Row> = self.rows.iter().filter(|r| r.controller == c).collect();
            own.sort_by(|a, b| {
                a.axes
                    .iter()
                    .zip(&b.axes)
                    .map(|(x, y)| x.total_cmp(y))
                    .find(|o| o.is_ne())
                    .unwrap_or(std::cmp::Ordering::Equal)
            });
            let curve: Vec<(f64, f64)> = own
                .iter()
                .map(|r| (r.trade_off.1, r.trade_off.0 * 1e3))
                .filter(|(x, y)| x.is_finite() && y.is_finite() && *x > 0.0 && *y > 0.0)
                .collect();
            chart.draw_series(LineSeries::new(curve.clone(), style.stroke_width(2)))?;
            chart
                .draw_series(curve.iter().map(|p| Circle::new(*p, 4, style.filled())))?
                .label(c)
                .legend(legend_entry(style));
        }
        // Upper left: the costly, inaccurate corner is the upper right.
        legend_at(&mut chart, SeriesLabelPosition::UpperLeft)
    }
}

/// Writes the figures of a finished sweep; returns them.
pub fn all(sweep: &Sweep, results: &Path, out: &mut OutputFolder) -> Result<Vec<Drawn>> {
    register_font();
    let rows = read(results, sweep)?;
    let mut figures = Vec::new();
    if rows.is_empty() {
        return Ok(figures);
    }
    for (m, (name, _, _)) in METRICS.iter().enumerate() {
        let stem = name.split(' ').next().unwrap_or(name);
        let name = format!("{stem}-vs-{}", sweep.axes[0].field.replace('.', "_"));
        figures.push(drawn(&Lines { name, sweep, rows: &rows, metric: m }, out)?);
    }
    figures.push(drawn(&TradeOff { sweep, rows: &rows }, out)?);
    if grid_2d(sweep) {
        let mut controllers: Vec<String> = rows.iter().map(|r| r.controller.clone()).collect();
        controllers.sort();
        controllers.dedup();
        for c in controllers {
            let selected: Vec<&Row> = rows.iter().filter(|r| r.controller == c).collect();
            let heatmap =
                Heatmap { name: format!("heatmap-{c}-contour_rms"), sweep, rows: selected, controller: c.clone() };
            figures.push(drawn(&heatmap, out)?);
        }
    }
    Ok(figures)
}

#[cfg(test)]
mod tests {
    use super::tick_label;

    #[test]
    fn tick_labels_tell_neighbouring_ticks_apart() {
        // 3e-5 mm with ticks 2e-8 apart (the settled maximum of a λ sweep).
        let span = 1e-7;
        let labels: Vec<String> = (0..5).map(|k| tick_label(2.995e-5 + k as f64 * 2e-8, span)).collect();
        let mut distinct = labels.clone();
        distinct.dedup();
        assert_eq!(distinct.len(), 5, "{labels:?}");
        assert_eq!(tick_label(0.1185, 0.002), "0.1185");
        assert_eq!(tick_label(250.0, 400.0), "250");
        assert_eq!(tick_label(0.0, 1.0), "0");
    }
}
