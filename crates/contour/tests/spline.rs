//! The spline through waypoints against its definition and independent
//! checks: it interpolates, it is twice continuously differentiable at
//! every knot (and across the wrap of a closed one), its derivatives match
//! finite differences, open ends are natural, and through points of a
//! circle it converges to the circle at fourth order.

use cesmpc_contour::{ContourDistance, MAX_WAYPOINTS, Path, Spline};
use nalgebra::{SVector, Vector2, Vector3};
use proptest::prelude::*;

fn circle_points(n: usize, r: f64) -> Vec<Vector2<f64>> {
    (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            Vector2::new(0.25 + r * a.cos(), 0.05 + r * a.sin())
        })
        .collect()
}

/// The knots, recomputed: cumulative chord lengths over the total.
fn knots<const D: usize>(points: &[SVector<f64, D>], closed: bool) -> Vec<f64> {
    let mut p = points.to_vec();
    if closed {
        p.push(points[0]);
    }
    let chords: Vec<f64> = p.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
    let total: f64 = chords.iter().sum();
    let mut at = 0.0;
    std::iter::once(0.0)
        .chain(chords.iter().map(|c| {
            at += c;
            at / total
        }))
        .collect()
}

fn check_spline<const D: usize>(points: &[SVector<f64, D>], closed: bool) -> Result<(), TestCaseError> {
    let spline = Spline::through(points, closed).unwrap();
    let s = knots(points, closed);
    let scale = points.iter().map(|p| p.norm()).fold(1.0, f64::max);
    for (i, p) in points.iter().enumerate() {
        prop_assert!((spline.point(s[i]) - p).norm() <= 1e-12 * scale, "waypoint {i}");
    }
    // Continuity of d, d', d'' at every knot (closed: also at s = 0 = 1).
    let e = 1e-9;
    let last = if closed { s.len() - 1 } else { s.len() - 2 };
    for &k in &s[1..=last] {
        let (before, after) = (k - e, k + e);
        let t = spline.tangent_vector(k).norm();
        prop_assert!((spline.point(before) - spline.point(after)).norm() <= 1e-7 * scale);
        prop_assert!((spline.tangent_vector(before) - spline.tangent_vector(after)).norm() <= 1e-5 * (t + scale));
        let c = spline.curvature_vector(k).norm();
        prop_assert!(
            (spline.curvature_vector(before) - spline.curvature_vector(after)).norm() <= 1e-4 * (c + t + scale),
            "curvature jumps at s = {k}"
        );
    }
    // Derivatives against central differences inside segments.
    let h = 1e-6;
    for j in 0..40 {
        let x = (j as f64 + 0.37) / 40.0;
        let d1 = (spline.point(x + h) - spline.point(x - h)) / (2.0 * h);
        let d2 = (spline.tangent_vector(x + h) - spline.tangent_vector(x - h)) / (2.0 * h);
        let t = spline.tangent_vector(x);
        prop_assert!((d1 - t).norm() <= 1e-6 * (1.0 + t.norm()));
        let c = spline.curvature_vector(x);
        prop_assert!((d2 - c).norm() <= 1e-4 * (1.0 + c.norm()));
    }
    if !closed {
        prop_assert!(
            spline.curvature_vector(0.0).norm() <= 1e-9 * scale && spline.curvature_vector(1.0).norm() <= 1e-9 * scale
        );
        prop_assert!((spline.point(1.5) - points[points.len() - 1]).norm() <= 1e-12 * scale, "held at the end");
    } else {
        prop_assert!((spline.point(1.25) - spline.point(0.25)).norm() <= 1e-12 * scale, "periodic");
    }
    Ok(())
}

#[test]
fn a_closed_spline_through_a_circle_converges_to_it_at_fourth_order() {
    let errors: Vec<f64> = [12usize, 24, 48]
        .iter()
        .map(|&n| {
            let spline = Spline::through(&circle_points(n, 0.1), true).unwrap();
            (0..2000)
                .map(|k| ((spline.point(k as f64 / 2000.0) - Vector2::new(0.25, 0.05)).norm() - 0.1).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    eprintln!("largest radial error with 12, 24, 48 waypoints: {errors:?} m");
    assert!(errors[2] < 1e-6, "{errors:?}");
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!((3.5..4.5).contains(&order), "convergence order {order} ({errors:?})");
    }
    // The exact contour distance works on it like on any path.
    let spline = Spline::through(&circle_points(48, 0.1), true).unwrap();
    let distance = ContourDistance::new(&spline, 4096);
    assert!((distance.distance(&Vector2::new(0.25, 0.05)) - 0.1).abs() < 1e-6);
}

#[test]
fn open_and_spatial_splines_hold_their_definition() {
    let open = [Vector2::new(0.0, 0.0), Vector2::new(0.1, 0.05), Vector2::new(0.15, -0.02), Vector2::new(0.3, 0.0)];
    check_spline(&open, false).unwrap();
    check_spline(&open[..2], false).unwrap();
    let space = [
        Vector3::new(0.5, 0.0, 0.2),
        Vector3::new(0.55, 0.1, 0.25),
        Vector3::new(0.5, 0.15, 0.35),
        Vector3::new(0.45, 0.05, 0.3),
    ];
    check_spline(&space, true).unwrap();
    check_spline(&space, false).unwrap();
    // Two waypoints make a straight segment.
    let line = Spline::through(&open[..2], false).unwrap();
    assert!((line.point(0.5) - (open[0] + open[1]) * 0.5).norm() < 1e-15);
}

#[test]
fn bad_waypoints_are_refused_naming_them() {
    let p = |x: f64, y: f64| Vector2::new(x, y);
    let cases: [(Vec<Vector2<f64>>, bool, &str); 5] = [
        (vec![p(0.0, 0.0)], false, "2 to 1000"),
        (vec![p(0.0, 0.0), p(1.0, 0.0)], true, "3 to 1000"),
        (vec![p(0.0, 0.0), p(1.0, 0.0), p(1.0, 0.0)], false, "waypoints[2]"),
        (vec![p(0.0, 0.0), p(1.0, 0.0), p(0.0, 1.0), p(0.0, 0.0)], true, "waypoints[0]"),
        (vec![p(0.0, 0.0), p(f64::NAN, 0.0)], false, "finite"),
    ];
    for (points, closed, needle) in cases {
        let e = Spline::through(&points, closed).unwrap_err().to_string();
        assert!(e.contains(needle), "{needle}: {e}");
    }
}

#[test]
fn a_spline_takes_at_most_max_waypoints() {
    for closed in [false, true] {
        assert!(Spline::through(&circle_points(MAX_WAYPOINTS, 0.1), closed).is_ok());
        let e = Spline::through(&circle_points(MAX_WAYPOINTS + 1, 0.1), closed).unwrap_err().to_string();
        assert!(e.contains("to 1000 waypoints"), "{e}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Random closed and open splines (waypoints at least 1 cm apart)
    /// interpolate and are C² everywhere.
    #[test]
    fn random_splines_interpolate_and_are_twice_continuously_differentiable(
        raw in prop::collection::vec(prop::array::uniform3(-0.3..0.3f64), 3..12), closed in any::<bool>(),
    ) {
        let points: Vec<Vector3<f64>> = raw.iter().map(|a| Vector3::from(*a)).collect();
        let spaced = points.windows(2).all(|w| (w[1] - w[0]).norm() > 0.01) && (points[0] - points[points.len() - 1]).norm() > 0.01;
        prop_assume!(spaced);
        match Spline::through(&points, closed) {
            Ok(_) => check_spline(&points, closed)?,
            // A cusp is possible for wild waypoints; then it must say so.
            Err(e) => prop_assert!(e.to_string().contains("cusp"), "{e}"),
        }
    }
}

#[test]
fn a_spline_that_turns_back_on_itself_is_refused() {
    // Turning back at a waypoint, just before one (a shorter way back) and
    // inside the next segment (a longer way back: it stops between samples).
    let p = |x: f64| Vector2::new(x, 0.0);
    let cases = [
        vec![p(0.0), p(1.0), p(0.0)],
        vec![p(0.0), p(2.0), p(1.0)],
        vec![p(0.0), p(1.0), p(-1.0)],
        vec![p(0.0), p(1.0), p(0.3), p(0.6)],
    ];
    for points in cases {
        let e = Spline::through(&points, false).unwrap_err().to_string();
        assert!(e.contains("cusp"), "{points:?}: {e}");
    }
}

/// A chord of at most 1e-9 of the path's length joins two waypoints that
/// coincide; a longer one does not (relative, so alike for any unit).
#[test]
fn coincidence_is_relative_to_the_path_length() {
    for scale in [1e-3, 1.0, 1e3] {
        let p = |x: f64, y: f64| Vector2::new(x, y) * scale;
        let near = [p(0.0, 0.0), p(5.0, 0.0), p(5.0, 5.0), p(5.0, 5.0 + 5e-9)];
        let e = Spline::through(&near, false).unwrap_err().to_string();
        assert!(e.contains("waypoints[3]") && e.contains("coincides"), "{scale}: {e}");
        let apart = [p(0.0, 0.0), p(5.0, 0.0), p(5.0, 5.0), p(5.0, 5.0 + 2e-8)];
        if let Err(e) = Spline::through(&apart, false) {
            assert!(!e.to_string().contains("coincides"), "{scale}: {e}");
        }
    }
    let open = Spline::through(&circle_points(5, 0.1), false).unwrap();
    let closed = Spline::through(&circle_points(5, 0.1), true).unwrap();
    assert!(!open.is_closed() && closed.is_closed());
}
