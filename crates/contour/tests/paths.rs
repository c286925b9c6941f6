//! Paths, time laws and the exact contour distance against finite
//! differences, closed forms and an independent solve.

use approx::assert_relative_eq;
use cesmpc_contour::{ContourDistance, Path, PlanarPath, Timing};
use nalgebra::Vector2;
use proptest::prelude::*;

fn shapes() -> Vec<PlanarPath> {
    vec![
        PlanarPath::Circle { center: Vector2::new(0.25, 0.05), radius: 0.1, start_angle: 0.3 },
        PlanarPath::Ellipse {
            center: Vector2::new(0.2, 0.1),
            semi_major: 0.1,
            semi_minor: 0.05,
            rotation: 0.4,
            start_angle: -0.2,
        },
        PlanarPath::Lemniscate { center: Vector2::new(0.25, 0.0), half_width: 0.08, half_height: 0.04 },
        PlanarPath::Line { start: Vector2::new(0.1, 0.2), end: Vector2::new(0.3, -0.1) },
    ]
}

#[test]
fn path_derivatives_match_finite_differences() {
    let h = 1e-6;
    for path in shapes() {
        for i in 0..50 {
            let s = 0.02 * i as f64 + 0.005;
            let d1 = (path.point(s + h) - path.point(s - h)) / (2.0 * h);
            let d2 = (path.tangent_vector(s + h) - path.tangent_vector(s - h)) / (2.0 * h);
            assert_relative_eq!(d1, path.tangent_vector(s), epsilon = 1e-7);
            assert_relative_eq!(d2, path.curvature_vector(s), epsilon = 1e-5);
            assert!(path.tangent_vector(s).norm() > 1e-3, "regular curve");
        }
        if path.is_closed() {
            assert_relative_eq!(path.point(0.0), path.point(1.0), epsilon = 1e-14);
        }
    }
}

#[test]
fn timing_derivatives_are_consistent_and_bounded() {
    let h = 1e-6;
    for timing in [Timing::Cruise { ramp: 0.5, rate: 0.2 }, Timing::RestToRest { ramp: 0.4, duration: 2.0 }] {
        timing.validate().unwrap();
        let (rate, ramp) = match timing {
            Timing::Cruise { ramp, rate } => (rate, ramp),
            Timing::RestToRest { ramp, duration } => (1.0 / (duration - ramp), ramp),
        };
        for i in 0..300 {
            let t = 0.01 * i as f64 + 0.0037;
            let (s_p, sd_p, _) = timing.eval(t + h);
            let (s_m, sd_m, _) = timing.eval(t - h);
            let (_, sd, sdd) = timing.eval(t);
            assert_relative_eq!((s_p - s_m) / (2.0 * h), sd, epsilon = 1e-8);
            assert_relative_eq!((sd_p - sd_m) / (2.0 * h), sdd, epsilon = 1e-6);
            assert!(sdd.abs() <= 1.5 * rate / ramp + 1e-12);
        }
        assert_eq!(timing.eval(0.0), (0.0, 0.0, 0.0));
    }
    let (s, sd, sdd) = Timing::RestToRest { ramp: 0.4, duration: 2.0 }.eval(2.0);
    assert_relative_eq!(s, 1.0);
    assert_relative_eq!(sd, 0.0);
    assert_relative_eq!(sdd, 0.0);
    assert!(Timing::RestToRest { ramp: 1.5, duration: 2.0 }.validate().is_err());
    assert!(Timing::Cruise { ramp: -1.0, rate: 1.0 }.validate().is_err());
    assert!(Timing::Cruise { ramp: 0.5, rate: 0.0 }.validate().is_err());
}

/// Reference distance by an independent method: a 20 000-point scan, then
/// Newton's method on the stationarity condition `(d(s) - p) · d'(s) = 0`
/// with the analytic derivatives.
fn scan_and_newton(path: &PlanarPath, p: &Vector2<f64>) -> f64 {
    let n = 20_000;
    let mut s = (0..n)
        .map(|i| i as f64 / n as f64)
        .min_by(|a, b| (path.point(*a) - p).norm().total_cmp(&(path.point(*b) - p).norm()))
        .unwrap();
    for _ in 0..30 {
        let (r, d1, d2) = (path.point(s) - p, path.tangent_vector(s), path.curvature_vector(s));
        let g = r.dot(&d1);
        let dg = d1.dot(&d1) + r.dot(&d2);
        if dg <= 0.0 {
            break;
        }
        s -= g / dg;
    }
    (path.point(s) - p).norm()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn contour_distance_matches_closed_forms(x in 0.0..0.5f64, y in -0.2..0.3f64) {
        let p = Vector2::new(x, y);
        let circle = shapes()[0];
        let d = ContourDistance::new(&circle, 1024).distance(&p);
        prop_assert!((d - ((p - Vector2::new(0.25, 0.05)).norm() - 0.1).abs()).abs() < 1e-12);

        let (a, b) = (Vector2::new(0.1, 0.2), Vector2::new(0.3, -0.1));
        let line = PlanarPath::Line { start: a, end: b };
        let u = ((p - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
        let exact = (a + (b - a) * u - p).norm();
        prop_assert!((ContourDistance::new(&line, 64).distance(&p) - exact).abs() < 1e-12);
    }

    #[test]
    fn contour_distance_matches_an_independent_newton_solve(x in 0.05..0.45f64, y in -0.1..0.2f64) {
        let p = Vector2::new(x, y);
        for path in &shapes()[1..3] {
            let d = ContourDistance::new(path, 4096).distance(&p);
            let reference = scan_and_newton(path, &p);
            prop_assert!((d - reference).abs() < 1e-12, "fast {d}, reference {reference}");
        }
    }
}
