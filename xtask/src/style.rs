//! The figures' style: the palette, the colour of each controller, legends,
//! axis ranges and the grid of small multiples.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figure::DrawResult;

/// The palette's colour `i` (cycling), as [`cesmpc_replay::PALETTE`].
pub(crate) fn color(i: usize) -> RGBColor {
    let [r, g, b] = cesmpc_replay::PALETTE[i % cesmpc_replay::PALETTE.len()];
    RGBColor(r, g, b)
}

/// The colour of a controller in every figure and replay
/// ([`cesmpc_replay::controller_color`]).
pub(crate) fn controller_color(name: &str) -> RGBColor {
    let [r, g, b] = cesmpc_replay::controller_color(name);
    RGBColor(r, g, b)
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

/// Small multiples: `n` panels in a grid of at most three columns.
pub(crate) fn grid_shape(n: usize) -> (usize, usize) {
    let cols = match n {
        0..=3 => n.max(1),
        4 => 2,
        _ => 3,
    };
    (n.div_ceil(cols), cols)
}

/// The panels of a figure under its title, row by row.
pub(crate) fn panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    shape: (usize, usize),
) -> Result<Vec<DrawingArea<DB, Shift>>, DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let body = root.titled(title, ("sans-serif", 24))?;
    Ok(body.split_evenly(shape))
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
            let colours: Vec<RGBColor> = scenario.controller_names().into_iter().map(controller_color).collect();
            for (i, c) in colours.iter().enumerate() {
                let first = colours.iter().position(|x| x == c).unwrap();
                assert_eq!(first, i, "{}: {:?}", path.display(), scenario.controller_names());
            }
            checked += 1;
        }
        assert!(checked >= 10, "{checked}");
    }
}
