//! The replay's data, as the JSON its script reads: the decimated frames of
//! every run, in integer units so that the page stays small.

use std::fmt::Write as _;

use crate::{ReplayError, Run, Scene, Shape, Solid};

/// At most this many frames per run: a 6-joint, 5-controller run then adds
/// about 0.3 MB to the page.
pub const MAX_FRAMES: usize = 400;

/// The first steps are kept one by one (the transients where a wrist whips
/// are in them), the rest decimated evenly.
pub const FIRST_STEPS: usize = 25;

/// Metres per unit of the coordinates in the page: 0.1 mm.
const UNIT: f64 = 1e-4;

/// Units of a quaternion's components in the page.
const QUATERNION_UNITS: f64 = 1e4;

/// The contour error a frame shows for a non-finite one, µm (1 km).
const DIVERGED_UM: i64 = 1_000_000_000;

/// At most this many points of the desired path.
const PATH_POINTS: usize = 600;

/// The logged steps a replay of `len` steps shows: every one of the first
/// [`FIRST_STEPS`], then evenly spaced ones up to the last, at most
/// [`MAX_FRAMES`] in all, increasing.
#[must_use]
pub fn frames(len: usize) -> Vec<usize> {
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

/// Checks that a run has one value (one row) per step and finite times
/// that never decrease (the playback's clock follows them).
fn check(run: &Run, joints: usize) -> Result<(), ReplayError> {
    let steps = run.t.len();
    let columns = [
        ("q", run.q.len(), steps * joints),
        ("qd", run.qd.len(), steps * joints),
        ("contour_error", run.contour_error.as_ref().map_or(steps, Vec::len), steps),
    ];
    for (column, found, expected) in columns {
        if found != expected {
            return Err(ReplayError::Length { run: run.name.clone(), column, found, steps, joints, expected });
        }
    }
    if let Some(step) = run.t.iter().position(|t| !t.is_finite()) {
        return Err(ReplayError::Time { run: run.name.clone(), step });
    }
    match run.t.windows(2).position(|w| w[1] < w[0]) {
        Some(k) => Err(ReplayError::TimeBack { run: run.name.clone(), step: k + 1 }),
        None => Ok(()),
    }
}

/// The replay's data as JSON: coordinates in units of [`UNIT`], times in
/// ms, contour errors in µm, and per run the joints at or beyond a limit
/// as flat triples `frame, joint, code` ([`crate::AtLimit::code`]), only
/// where there is one (any number of joints fits).
pub(crate) fn json(scene: &dyn Scene, runs: &[Run]) -> Result<String, ReplayError> {
    let n = scene.joints();
    if runs.is_empty() {
        return Err(ReplayError::NoRuns);
    }
    for run in runs {
        check(run, n)?;
    }
    let mut path = Vec::new();
    let points = scene.path();
    let stride = points.len().div_ceil(PATH_POINTS).max(1);
    for point in points.iter().step_by(stride).chain(points.last()) {
        path.extend(point.iter().map(|v| unit(*v)));
    }
    let longest = runs.iter().map(|r| r.t.len()).max().unwrap_or(0);
    let kept = frames(longest);
    // A shape on a body the arm does not have is left out.
    let shapes: Vec<Shape> = scene.shapes().into_iter().filter(|s| s.body.is_none_or(|b| b < n)).collect();
    // The moving bodies that carry a shape: their rotations go with each frame.
    let mut bodies: Vec<usize> = shapes.iter().filter_map(|s| s.body).collect();
    bodies.sort_unstable();
    bodies.dedup();
    let mut out = format!(
        "{{\"joints\":{n},\"unit\":{UNIT},\"normal\":{},\"tolerance_um\":{},\"path\":{},\"shapes\":{},\"bodies\":{},\"runs\":[",
        scene.plane_normal().map_or_else(|| "null".to_owned(), |n| format!("[{},{},{}]", n[0], n[1], n[2])),
        (scene.tolerance() * 1e6).round(),
        list(&path),
        shapes_json(&shapes),
        list(&bodies.iter().map(|&b| b as i64).collect::<Vec<_>>())
    );
    for (i, run) in runs.iter().enumerate() {
        let shown: Vec<usize> = kept.iter().copied().filter(|&k| k < run.t.len()).collect();
        let row = |k: usize| &run.q[k * n..(k + 1) * n];
        let errors = match &run.contour_error {
            Some(e) => shown.iter().map(|&k| e[k]).collect(),
            None => scene.contour_errors(&shown.iter().flat_map(|&k| row(k).iter().copied()).collect::<Vec<_>>()),
        };
        let (mut points, mut t, mut error, mut limits) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut rotations, mut lost) = (Vec::new(), Vec::new());
        for (f, (&k, e)) in shown.iter().zip(errors).enumerate() {
            // A pose that is not finite (a diverged run) is not drawn: its
            // points are written as 0 and the frame is listed as lost.
            let skeleton = scene.skeleton(row(k));
            let finite = skeleton.iter().flatten().all(|v| v.is_finite());
            if !finite {
                lost.push(f as i64);
            }
            points.extend(skeleton.iter().flat_map(|p| p.iter().map(|v| if finite { unit(*v) } else { 0 })));
            if !bodies.is_empty() {
                let turned = scene.body_rotations(row(k));
                for &b in &bodies {
                    let r = turned.get(b).copied().unwrap_or([1.0, 0.0, 0.0, 0.0]);
                    let finite = finite && r.iter().all(|c| c.is_finite());
                    rotations.extend(r.iter().map(|c| if finite { (c * QUATERNION_UNITS).round() as i64 } else { 0 }));
                }
            }
            t.push((run.t[k] * 1e3).round() as i64);
            // A non-finite error (a diverged run) is drawn as far beyond the
            // tolerance, not as 0.
            let e = e * 1e6;
            error.push(if e.is_finite() { e.round() as i64 } else { DIVERGED_UM });
            for j in 0..n {
                let code = scene.at_limit(j, run.q[k * n + j], run.qd[k * n + j]).code();
                if code != 0 {
                    limits.extend([f as i64, j as i64, code]);
                }
            }
        }
        let [r, g, b] = run.color;
        let _ = write!(
            out,
            "{}{{\"name\":{},\"color\":\"#{r:02x}{g:02x}{b:02x}\",\"t\":{},\"points\":{},\"error_um\":{},\"limits\":{},\"rotations\":{},\"lost\":{}}}",
            if i > 0 { "," } else { "" },
            json_string(&run.name),
            list(&t),
            list(&points),
            list(&error),
            list(&limits),
            list(&rotations),
            list(&lost)
        );
    }
    out.push_str("]}");
    Ok(out)
}

/// The shapes as JSON: per shape its body (-1 for the base), its kind, its
/// points in the body's frame and its radius, in units of [`UNIT`].
fn shapes_json(shapes: &[Shape]) -> String {
    let mut out = String::from("[");
    for shape in shapes {
        let (kind, points, radius): (&str, Vec<[f64; 3]>, f64) = match shape.solid {
            Solid::Box { corners } => ("box", corners.to_vec(), 0.0),
            Solid::Cylinder { ends, radius } => ("cylinder", ends.to_vec(), radius),
            Solid::Sphere { centre, radius } => ("sphere", vec![centre], radius),
        };
        let flat: Vec<i64> = points.iter().flat_map(|p| p.iter().map(|v| unit(*v))).collect();
        let _ = write!(
            out,
            "{}{{\"body\":{},\"kind\":\"{kind}\",\"points\":{},\"radius\":{}}}",
            if out.len() > 1 { "," } else { "" },
            shape.body.map_or(-1, |b| b as i64),
            list(&flat),
            unit(radius)
        );
    }
    out.push(']');
    out
}

/// A length in the page's units ([`UNIT`]).
fn unit(v: f64) -> i64 {
    (v / UNIT).round() as i64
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
