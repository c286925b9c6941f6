//! The figures' style: the palette, the colour of each controller, legends,
//! axis ranges and the grid of small multiples.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figure::DrawResult;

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
