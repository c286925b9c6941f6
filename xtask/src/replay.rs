//! The replay of a run in report.html: the arm as its skeleton
//! ([`Skeleton`]) at decimated frames of every controller's run, the
//! desired path, and the tip's trace coloured by the exact contour error
//! (the run's metrics have it per logged step),
//! drawn on a canvas by a script embedded in the page (nothing is fetched;
//! the page stays one file). Only [`section`] is generic in the robot.

use std::fmt::Write as _;

use cesmpc_model::Skeleton;
use cesmpc_scenario::{ControllerRun, Setup};

use crate::style::controller_color;

/// At most this many frames per run: a 6-joint, 5-controller run then adds
/// about 0.3 MB to the page.
pub(crate) const MAX_FRAMES: usize = 400;

/// The first steps are kept one by one (the transients where a wrist whips
/// are in them), the rest decimated evenly.
pub(crate) const FIRST_STEPS: usize = 25;

/// Metres per unit of the coordinates in the page: 0.1 mm.
const UNIT: f64 = 1e-4;

/// The contour error a frame shows for a non-finite one, µm (1 km).
const DIVERGED_UM: i64 = 1_000_000_000;

/// At most this many points of the desired path.
const PATH_POINTS: usize = 600;

/// The logged steps a replay of `len` steps shows: every one of the first
/// [`FIRST_STEPS`], then evenly spaced ones up to the last, at most
/// [`MAX_FRAMES`] in all, increasing.
pub(crate) fn frames(len: usize) -> Vec<usize> {
    if len <= MAX_FRAMES {
        return (0..len).collect();
    }
    let rest = MAX_FRAMES - FIRST_STEPS;
    let mut kept: Vec<usize> = (0..FIRST_STEPS).collect();
    // Evenly spaced from the last of the first steps to the last step.
    let (from, last) = (FIRST_STEPS - 1, len - 1);
    kept.extend((1..=rest).map(|i| from + (i * (last - from)).div_ceil(rest)));
    kept.dedup();
    kept
}

/// The replay's section of report.html: its canvas, its controls, its data
/// (JSON) and its script.
pub(crate) fn section<R: Skeleton<N>, const N: usize, const D: usize>(
    setup: &Setup<R, N, D>,
    runs: &[ControllerRun<N, D>],
) -> String {
    let json = data(setup, runs);
    format!(
        "<section id=\"replay\">\n<p>The arm's joints and links (forward kinematics of the logged joint positions), \
         the desired path (grey) and the tip's trace coloured by its contour error (green below the tolerance, red at \
         ten times it and beyond); a joint at or beyond a position or speed limit is ringed in red; the base frame's \
         axes x, y, z in red, green and blue. Drag to turn, wheel to zoom.</p>\n<canvas id=\"replay-canvas\" width=\"720\" height=\"540\" \
         style=\"border:1px solid #ccc;touch-action:none\"></canvas>\n<div>\
         <button id=\"replay-play\" type=\"button\">Play</button> \
         <input id=\"replay-frame\" type=\"range\" min=\"0\" value=\"0\" style=\"width:420px\"> \
         <label>speed <select id=\"replay-speed\"><option>0.1</option><option>0.25</option>\
         <option selected>1</option><option>2</option></select></label> \
         <span id=\"replay-time\"></span></div>\n<div id=\"replay-runs\"></div>\n\
         <script type=\"application/json\" id=\"replay-data\">{json}</script>\n<script>{}</script>\n</section>\n",
        SCRIPT
    )
}

/// The replay's data as JSON: coordinates in units of [`UNIT`], times in
/// ms, contour errors in µm, and per frame a bit per joint at or beyond a
/// limit.
fn data<R: Skeleton<N>, const N: usize, const D: usize>(
    setup: &Setup<R, N, D>,
    runs: &[ControllerRun<N, D>],
) -> String {
    let unit = |v: f64| (v / UNIT).round() as i64;
    let mut path = Vec::new();
    let samples = setup.reference.samples();
    let stride = samples.len().div_ceil(PATH_POINTS).max(1);
    for sample in samples.iter().step_by(stride).chain(samples.last()) {
        let tip = *setup.model.skeleton(&sample.q).last().expect("a skeleton has its tip");
        path.extend(tip.iter().map(|v| unit(*v)));
    }
    let longest = runs.iter().map(|r| r.log.rows.len()).max().unwrap_or(0);
    let kept = frames(longest);
    let mut out = format!(
        "{{\"joints\":{N},\"unit\":{UNIT},\"planar\":{},\"tolerance_um\":{},\"path\":{},\"runs\":[",
        D == 2,
        (setup.metric_settings.contour_tolerance * 1e6).round(),
        list(&path)
    );
    for (i, run) in runs.iter().enumerate() {
        let rows = &run.log.rows;
        let shown: Vec<usize> = kept.iter().copied().filter(|&k| k < rows.len()).collect();
        let (mut points, mut t, mut error, mut beyond) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for &k in &shown {
            let row = &rows[k];
            points.extend(setup.model.skeleton(&row.q).iter().flat_map(|p| p.iter().map(|v| unit(*v))));
            t.push((row.t * 1e3).round() as i64);
            // A non-finite error (a diverged run) is drawn as far beyond the
            // tolerance, not as 0.
            let e = run.metrics.contour_error[k] * 1e6;
            error.push(if e.is_finite() { e.round() as i64 } else { DIVERGED_UM });
            let mask = (0..N)
                .filter(|&j| {
                    setup.limits.position_use(j, row.q[j]) >= 1.0 || setup.limits.velocity_use(j, row.qd[j]) >= 1.0
                })
                .fold(0_i64, |m, j| m | 1 << j);
            beyond.push(mask);
        }
        let c = controller_color(&run.name);
        let _ = write!(
            out,
            "{}{{\"name\":{},\"color\":\"#{:02x}{:02x}{:02x}\",\"t\":{},\"points\":{},\"error_um\":{},\"beyond\":{}}}",
            if i > 0 { "," } else { "" },
            json_string(&run.name),
            c.0,
            c.1,
            c.2,
            list(&t),
            list(&points),
            list(&error),
            list(&beyond)
        );
    }
    out.push_str("]}");
    out
}

/// `[a,b,...]`.
fn list(values: &[i64]) -> String {
    let mut s = String::with_capacity(values.len() * 6 + 2);
    s.push('[');
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        let _ = write!(s, "{v}");
    }
    s.push(']');
    s
}

/// A controller name as a JSON string within a script element, whose text
/// the page does not unescape: `<` written as `\u003c`, so that no
/// `</script>` can end it.
fn json_string(name: &str) -> String {
    serde_json::to_string(name).unwrap_or_else(|_| "\"\"".into()).replace('<', "\\u003c")
}

/// The drawing script: reads the data, draws a frame, and drives the
/// controls.
const SCRIPT: &str = include_str!("replay.js");

#[cfg(test)]
mod tests {
    use super::*;

    /// Every one of the first steps, then evenly spaced ones to the last, at
    /// most `MAX_FRAMES`, increasing; a short run whole.
    #[test]
    fn the_frames_keep_the_first_steps_and_the_last() {
        assert_eq!(frames(0), Vec::<usize>::new());
        assert_eq!(frames(7), (0..7).collect::<Vec<_>>());
        assert_eq!(frames(MAX_FRAMES), (0..MAX_FRAMES).collect::<Vec<_>>());
        for len in [MAX_FRAMES + 1, 1500, 2750, 100_000] {
            let kept = frames(len);
            assert!(kept.len() <= MAX_FRAMES && kept.len() > MAX_FRAMES - 5, "{len}: {}", kept.len());
            assert_eq!(kept[..FIRST_STEPS], (0..FIRST_STEPS).collect::<Vec<_>>()[..]);
            assert_eq!(*kept.last().unwrap(), len - 1);
            assert!(kept.windows(2).all(|w| w[0] < w[1]), "{len}");
            // Evenly spaced after the first steps: no gap more than one
            // step wider than another.
            let gaps: Vec<usize> = kept[FIRST_STEPS - 1..].windows(2).map(|w| w[1] - w[0]).collect();
            let (lo, hi) = (gaps.iter().min().unwrap(), gaps.iter().max().unwrap());
            assert!(hi - lo <= 1, "{len}: gaps {lo} to {hi}");
        }
    }

    /// A name cannot end the data's script element, and stays the name.
    #[test]
    fn a_name_is_a_json_string_that_cannot_close_the_script() {
        let name = json_string("a</script>\"b");
        assert!(!name.contains("</"), "{name}");
        assert_eq!(serde_json::from_str::<String>(&name).unwrap(), "a</script>\"b");
    }
}
