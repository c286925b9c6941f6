//! The figures of `cargo xtask bench-report`: control-step time against the
//! horizon, log-log, with the fitted power law; and against the joint count
//! and the horizon, one line per joint count.

use plotters::coord::Shift;
use plotters::coord::combinators::WithKeyPoints;
use plotters::prelude::*;

use crate::bench_results::Estimate;
use crate::bench_tables::growth_fit;
use crate::figure::{DrawResult, Figure};
use crate::style::{color, legend_entry};

/// Microseconds of nanoseconds.
fn us(ns: f64) -> f64 {
    ns / 1e3
}

/// The chart of the step-time figures: log Z with a tick at each Z, log µs
/// with ticks at 1, 2 and 5 times the powers of ten.
type StepChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<WithKeyPoints<LogCoord<f64>>, WithKeyPoints<LogCoord<f64>>>>;

/// The values 1, 2 and 5 times a power of ten in `[lo, hi]` (`0 < lo`).
fn one_two_five(lo: f64, hi: f64) -> Vec<f64> {
    let mut ticks = Vec::new();
    let mut decade = 10f64.powf(lo.log10().floor());
    while decade <= hi {
        ticks.extend([1.0, 2.0, 5.0].map(|m| m * decade).into_iter().filter(|t| (lo..=hi).contains(t)));
        decade *= 10.0;
    }
    ticks
}

/// The log-log axes of step time (µs) against the horizon Z over all
/// `points`, with a tick at each Z and the mesh drawn.
fn step_chart<'a, 'p, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    caption: &str,
    caption_size: u32,
    points: impl Iterator<Item = &'p (f64, Estimate)> + Clone,
) -> Result<StepChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let z_lo = points.clone().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let z_hi = points.clone().map(|p| p.0).fold(0.0, f64::max);
    let t_lo = points.clone().map(|p| us(p.1.low)).fold(f64::INFINITY, f64::min);
    let t_hi = points.clone().map(|p| us(p.1.high)).fold(0.0, f64::max);
    let mut zs: Vec<f64> = points.map(|p| p.0).collect();
    zs.sort_by(f64::total_cmp);
    zs.dedup();
    let (y_lo, y_hi) = (t_lo * 0.7, t_hi * 1.4);
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", caption_size))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (z_lo * 0.8..z_hi * 1.25).log_scale().with_key_points(zs),
            (y_lo..y_hi).log_scale().with_key_points(one_two_five(y_lo, y_hi)),
        )?;
    chart
        .configure_mesh()
        .x_desc("horizon Z")
        .y_desc("median step time [µs]")
        .x_label_formatter(&|z| format!("{z:.0}"))
        .y_label_formatter(&|t| format!("{t}"))
        .draw()?;
    Ok(chart)
}

/// The legend box, top left.
fn draw_legend<'a, DB: DrawingBackend + 'a>(chart: &mut StepChart<'a, DB>) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
}

/// Median step time (µs, with its 95 % interval) against the horizon Z.
pub(crate) struct StepVsHorizon<'a> {
    pub points: &'a [(f64, Estimate)],
}

impl Figure for StepVsHorizon<'_> {
    fn name(&self) -> &str {
        "step_vs_horizon"
    }
    fn size(&self) -> (u32, u32) {
        (900, 650)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let (z_lo, z_hi) = (self.points[0].0, self.points[self.points.len() - 1].0);
        let mut chart =
            step_chart(root, "CES-MPC control step against the horizon (n = 2, R = 1e-8)", 22, self.points.iter())?;
        let col = color(0);
        chart
            .draw_series(LineSeries::new(self.points.iter().map(|(z, e)| (*z, us(e.median))), col.stroke_width(2)))?
            .label("median (criterion), bars: 95 % CI")
            .legend(legend_entry(col));
        chart.draw_series(self.points.iter().map(|(z, e)| Circle::new((*z, us(e.median)), 4, col.filled())))?;
        chart.draw_series(
            self.points
                .iter()
                .map(|(z, e)| PathElement::new(vec![(*z, us(e.low)), (*z, us(e.high))], col.stroke_width(2))),
        )?;
        let (a, p) = growth_fit(self.points);
        let fit = |z: f64| us((a + p * z.ln()).exp());
        let (z0, e0) = self.points[0];
        let grey = color(8);
        chart
            .draw_series(LineSeries::new([z_lo, z_hi].map(|z| (z, fit(z))), grey.stroke_width(1)))?
            .label(format!("least-squares power law, Z^{p:.2}"))
            .legend(legend_entry(grey));
        let red = color(1);
        chart
            .draw_series(LineSeries::new(
                [z_lo, z_hi].map(|z| (z, us(e0.median) * (z / z0).powi(2))),
                red.stroke_width(1),
            ))?
            .label("Z^2 through the first point")
            .legend(legend_entry(red));
        draw_legend(&mut chart)
    }
}

/// Median step time (µs) against the horizon Z, one line per joint count N.
pub(crate) struct StepVsJoints<'a> {
    pub lines: &'a [(usize, Vec<(f64, Estimate)>)],
}

impl Figure for StepVsJoints<'_> {
    fn name(&self) -> &str {
        "step_vs_joints"
    }
    fn size(&self) -> (u32, u32) {
        (900, 650)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let mut chart = step_chart(
            root,
            "CES-MPC control step against the joint count N and the horizon Z (R = 1e-8)",
            20,
            self.lines.iter().flat_map(|(_, p)| p.iter()),
        )?;
        for (k, (n, points)) in self.lines.iter().enumerate() {
            let col = color(k);
            let exponent = if points.len() >= 2 {
                format!(", ~ Z^{:.2}", crate::bench_tables::growth_exponent(points))
            } else {
                String::new()
            };
            chart
                .draw_series(LineSeries::new(points.iter().map(|(z, e)| (*z, us(e.median))), col.stroke_width(2)))?
                .label(format!("N = {n} joints ({} torque variables at Z = 10){exponent}", n * 10))
                .legend(legend_entry(col));
            chart.draw_series(points.iter().map(|(z, e)| Circle::new((*z, us(e.median)), 4, col.filled())))?;
        }
        draw_legend(&mut chart)
    }
}

#[cfg(test)]
mod tests {
    use super::one_two_five;

    #[test]
    fn log_ticks_are_one_two_five_in_the_range() {
        assert_eq!(one_two_five(0.7, 56.0), vec![1.0, 2.0, 5.0, 10.0, 20.0, 50.0]);
        assert_eq!(one_two_five(1.1, 40.0), vec![2.0, 5.0, 10.0, 20.0]);
        assert_eq!(one_two_five(0.03, 0.3), vec![0.05, 0.1, 0.2]);
    }
}
