//! Figures of a scenario run, each written as SVG and PNG.

use std::sync::Once;

use anyhow::{Result, anyhow};
use cesmpc_contour::{ContourDistance, Path};
use cesmpc_control::DualModeReport;
use cesmpc_scenario::{ControllerRun, Setup};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::output::OutputFolder;

/// DejaVu Sans (Bitstream Vera licence, see assets/DejaVuSans-LICENSE.txt),
/// bundled so that text renders without system fonts.
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const PALETTE: [RGBColor; 16] = [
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
    RGBColor(0, 0, 128),
    RGBColor(0, 128, 128),
    RGBColor(204, 153, 0),
    RGBColor(128, 0, 64),
    RGBColor(85, 107, 47),
    RGBColor(60, 60, 60),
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

/// Writes `<name>.svg` and `<name>.png` into the folder; returns the SVG
/// text.
pub(crate) fn save(fig: &impl Figure, out: &mut OutputFolder) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, fig.size()).into_drawing_area();
        fig.draw(&root).map_err(|e| anyhow!("drawing: {e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    out.write_bytes(&format!("{}.svg", fig.name()), svg.as_bytes())?;
    out.write(&format!("{}.png", fig.name()), |png| {
        let root = BitMapBackend::new(png, fig.size()).into_drawing_area();
        fig.draw(&root).map_err(|e| anyhow!("drawing: {e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))
    })?;
    Ok(svg)
}

/// A written figure: its name (the file stem) and its SVG text.
pub(crate) type Drawn = (String, String);

/// Writes `fig` and returns it as [`Drawn`].
pub(crate) fn drawn(fig: &impl Figure, out: &mut OutputFolder) -> Result<Drawn> {
    Ok((fig.name().to_owned(), save(fig, out)?))
}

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
    Ok(figures)
}

pub(crate) fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// The colour of a controller, by its name: fixed for the shipped names,
/// otherwise chosen by a hash of the name, so that a controller has the same
/// colour in every figure of every run.
pub(crate) fn controller_color(name: &str) -> RGBColor {
    let fixed = match name {
        "ctc" => Some(0),
        "ces-mpc" => Some(1),
        "ces-mpc-single" => Some(2),
        "ces-mpc-dual" => Some(3),
        "mpc" => Some(4),
        "mpc33-one-step" => Some(6),
        "mpc33-printed" => Some(8),
        "ces-mpc-terminal" => Some(13),
        "mpc-r1e-8" => Some(5),
        "ces-mpc-r1e-8" => Some(7),
        "ctc-deployable" => Some(9),
        "mpc-deployable" => Some(10),
        "ces-mpc-deployable" => Some(11),
        _ => None,
    };
    // FNV-1a: stable across platforms and releases (unlike std's hasher).
    let hash =
        || name.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3));
    let spare = [9, 10, 11, 12, 14, 15];
    color(fixed.unwrap_or_else(|| spare[(hash() % spare.len() as u64) as usize]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Within every shipped scenario, the controllers have distinct colours.
    #[test]
    fn the_shipped_controllers_have_distinct_colours() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
        files.extend(std::fs::read_dir(dir.join("reproduction")).into_iter().flatten().map(|e| e.unwrap().path()));
        let mut checked = 0;
        for path in files.iter().filter(|p| p.extension().is_some_and(|e| e == "toml")) {
            let scenario = cesmpc_scenario::Scenario::load(path).unwrap();
            let colours: Vec<RGBColor> = scenario.spec.controller.0.iter().map(|(n, _)| controller_color(n)).collect();
            for (i, c) in colours.iter().enumerate() {
                let first = colours.iter().position(|x| x == c).unwrap();
                assert_eq!(
                    first,
                    i,
                    "{}: {:?}",
                    path.display(),
                    scenario.spec.controller.0.iter().map(|(n, _)| n).collect::<Vec<_>>()
                );
            }
            checked += 1;
        }
        assert!(checked >= 10, "{checked}");
    }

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

pub(crate) fn legend_entry(c: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
}

pub(crate) fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> DrawResult<DB> {
    legend_at(chart, SeriesLabelPosition::UpperRight)
}

/// [`legend`] at `position`.
pub(crate) fn legend_at<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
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

/// A diverging controller is drawn apart (on its own scale) when its run
/// failed or its settled contour error exceeded this fraction of the path's
/// extent.
const DIVERGED_FRACTION: f64 = 0.1;

/// What the figures draw of a scenario's runs, taken from the typed setup
/// and runs once.
struct Scene {
    /// Scenario name.
    name: String,
    /// Time axis of the run, s.
    time: std::ops::Range<f64>,
    /// The settling window, s.
    settle: f64,
    /// The contour tolerance, mm.
    tolerance_mm: f64,
    /// Number of joints.
    joints: usize,
    /// The plant's torque limits, N m.
    torque_limit: Vec<f64>,
    /// The desired path on the drawn task coordinates.
    desired: Vec<(f64, f64)>,
    /// The drawn task coordinates (the two along which the path spreads most).
    axes: (usize, usize),
    /// The magnification of the settled deviation in the path figure.
    magnification: f64,
    runs: Vec<RunData>,
}

/// One run as the figures draw it.
struct RunData {
    name: String,
    /// Drawn apart, on its own scale: the run failed or its settled contour
    /// error exceeded [`DIVERGED_FRACTION`] of the path's extent.
    diverged: bool,
    contour_max_settled: f64,
    settle_time: Option<f64>,
    /// Time of each logged step, s.
    t: Vec<f64>,
    /// The tip's position on the drawn coordinates, m.
    position: Vec<(f64, f64)>,
    /// The path-figure panel: the positions from the settling window on
    /// (the whole run when diverged), their deviation from the nearest path
    /// point magnified (true scale when diverged).
    magnified: Vec<(f64, f64)>,
    /// The exact contour error, m.
    contour_error: Vec<f64>,
    /// `q - q_ref` per joint, deg.
    joint_error: Vec<Vec<f64>>,
    /// The applied torque per joint, N m.
    torque: Vec<Vec<f64>>,
    /// Per step: in the local law, and the terminal value; `None` without
    /// a dual mode (a step without a report: NaN).
    dual: Option<Vec<(f64, f64)>>,
}

impl Scene {
    fn of<R, const N: usize, const D: usize>(setup: &Setup<R, N, D>, runs: &[ControllerRun<N, D>]) -> Self {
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

/// Small multiples: `n` panels in a grid of at most three columns.
fn grid_shape(n: usize) -> (usize, usize) {
    let cols = match n {
        0..=3 => n.max(1),
        4 => 2,
        _ => 3,
    };
    (n.div_ceil(cols), cols)
}

/// The panels of a figure under its title, row by row.
fn panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    shape: (usize, usize),
) -> Result<Vec<DrawingArea<DB, Shift>>, DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let body = root.titled(title, ("sans-serif", 24))?;
    Ok(body.split_evenly(shape))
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
        let (rows, cols) = grid_shape(self.scene.runs.len());
        (cols as u32 * 480, rows as u32 * 300 + 50)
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
            chart.draw_series(DashedLineSeries::new(
                [(t.start, tol), (t.end, tol)],
                6,
                4,
                BLACK.mix(0.6).stroke_width(1),
            ))?;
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
                    chart.draw_series(DashedLineSeries::new(
                        [(t.start, l), (t.end, l)],
                        6,
                        4,
                        BLACK.mix(0.6).stroke_width(1),
                    ))?;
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
