//! Paths, time laws and the exact contour distance against finite
//! differences, closed forms and an independent solve.

use approx::assert_relative_eq;
use cesmpc_contour::{ContourDistance, Path, PlanarPath, SpatialPath, Timing, Trajectory};
use nalgebra::{Vector2, Vector3};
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

#[test]
fn a_shared_or_placed_path_is_the_path() {
    let closed: Vec<bool> = shapes().iter().map(|p| p.is_closed()).collect();
    assert_eq!(closed, [true, true, true, false], "circle, ellipse, lemniscate, line");
    let same = |a: Vector2<f64>, b: Vector2<f64>| a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits());
    for path in shapes() {
        let shared: std::sync::Arc<dyn Path<2>> = std::sync::Arc::new(path);
        assert_eq!(shared.is_closed(), path.is_closed());
        let placed =
            SpatialPath::in_plane(path, Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.3, -0.2, 1.0), Vector3::x())
                .unwrap();
        assert_eq!(placed.is_closed(), path.is_closed());
        for i in 0..10 {
            let s = 0.1 * i as f64 + 0.03;
            assert!(same(shared.point(s), path.point(s)));
            assert!(same(shared.tangent_vector(s), path.tangent_vector(s)));
            assert!(same(shared.curvature_vector(s), path.curvature_vector(s)));
            assert!(same(shared.unit_tangent(s), path.unit_tangent(s)));
        }
    }
}

/// A piece of a [`Pieces`] path, `t` in `[0, 1]` along it.
enum Piece {
    /// From the first point to the second.
    Segment(Vector2<f64>, Vector2<f64>),
    /// About `center` of `radius` from angle `from` to `to` (rad, either
    /// direction, less than a full turn).
    Arc { center: Vector2<f64>, radius: f64, from: f64, to: f64 },
}

impl Piece {
    /// Point, `d/dt` and `d²/dt²`.
    fn eval(&self, t: f64) -> [Vector2<f64>; 3] {
        match *self {
            Piece::Segment(a, b) => [a + (b - a) * t, b - a, Vector2::zeros()],
            Piece::Arc { center, radius, from, to } => {
                let (w, th) = (to - from, from + (to - from) * t);
                let (sn, cs) = th.sin_cos();
                let radial = Vector2::new(cs, sn);
                [center + radial * radius, Vector2::new(-sn, cs) * (radius * w), -radial * (radius * w * w)]
            }
        }
    }

    /// The exact distance from `p`: the clamped projection on a segment; on
    /// an arc the radial distance where the ray from the centre through `p`
    /// crosses the arc, else the nearer end.
    fn distance(&self, p: &Vector2<f64>) -> f64 {
        match *self {
            Piece::Segment(a, b) => {
                let u = ((p - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
                (a + (b - a) * u - p).norm()
            }
            Piece::Arc { center, radius, from, to } => {
                let r = p - center;
                let (lo, hi) = (from.min(to), from.max(to));
                let angle = lo + (r.y.atan2(r.x) - lo).rem_euclid(std::f64::consts::TAU);
                let end = |a: f64| (center + Vector2::new(a.cos(), a.sin()) * radius - p).norm();
                if angle <= hi { (r.norm() - radius).abs() } else { end(lo).min(end(hi)) }
            }
        }
    }
}

/// A path of pieces joined end to end, each an equal share of `s`; closed
/// when the last ends where the first starts.
struct Pieces {
    pieces: Vec<Piece>,
    closed: bool,
}

impl Pieces {
    fn at(&self, s: f64) -> [Vector2<f64>; 3] {
        let n = self.pieces.len() as f64;
        let s = if self.closed { s.rem_euclid(1.0) } else { s.clamp(0.0, 1.0) };
        let k = ((s * n) as usize).min(self.pieces.len() - 1);
        let [point, d1, d2] = self.pieces[k].eval(s * n - k as f64);
        [point, d1 * n, d2 * (n * n)]
    }

    fn exact_distance(&self, p: &Vector2<f64>) -> f64 {
        self.pieces.iter().map(|piece| piece.distance(p)).fold(f64::INFINITY, f64::min)
    }
}

impl Path<2> for Pieces {
    fn point(&self, s: f64) -> Vector2<f64> {
        self.at(s)[0]
    }
    fn tangent_vector(&self, s: f64) -> Vector2<f64> {
        self.at(s)[1]
    }
    fn curvature_vector(&self, s: f64) -> Vector2<f64> {
        self.at(s)[2]
    }
    fn is_closed(&self) -> bool {
        self.closed
    }
}

/// A point 2 mm from the centre of an arc of 10 cm (its nearest point on the
/// arc at 98 mm, the distance flat around it), and a segment 0.1 mm nearer
/// whose nearest sample is 6.4 mm from the foot of the perpendicular: the
/// three nearest samples all lie on the arc, yet the nearest point is on the
/// segment. Only the local minima of the sampled distance, one per branch,
/// find it.
#[test]
fn the_nearest_branch_is_found_where_another_has_the_nearest_samples() {
    let y0 = 0.0979;
    let alpha = (y0 / 0.1f64).asin();
    let (top, arc) =
        (Vector2::new(-0.5, y0), Piece::Arc { center: Vector2::zeros(), radius: 0.1, from: alpha, to: -alpha });
    let path = Pieces { pieces: vec![Piece::Segment(top, arc.eval(0.0)[0]), arc], closed: false };
    let p = Vector2::new(0.002, 0.0);
    assert_relative_eq!(path.exact_distance(&p), y0, epsilon = 1e-15);
    let distance = ContourDistance::new(&path, 64);
    let nearest = (0..64).map(|i| (path.point(i as f64 / 63.0) - p).norm()).fold(f64::INFINITY, f64::min);
    assert!(nearest > 0.098 && nearest < 0.09801, "the nearest sample is on the arc: {nearest}");
    let (s, d) = distance.nearest(&p);
    assert!((d - y0).abs() < 1e-12, "{d}");
    assert!(s < 0.5 && (path.point(s) - Vector2::new(0.002, y0)).norm() < 1e-9);
}

/// The same arc and point on a closed path, between two segments 0.1 mm
/// nearer than the arc (above and below the point) and a segment that
/// closes it: the neighbours of a sample wrap around the path's ends.
#[test]
fn the_nearest_branch_is_found_on_a_closed_path() {
    let (y0, r) = (0.0979, 0.1f64);
    let alpha = (y0 / r).asin();
    let arc = Piece::Arc { center: Vector2::zeros(), radius: r, from: alpha, to: -alpha };
    let (start, end) = (arc.eval(0.0)[0], arc.eval(1.0)[0]);
    let (top, bottom) = (Vector2::new(-0.5, y0), Vector2::new(-0.5, -y0));
    let pieces = vec![Piece::Segment(top, start), arc, Piece::Segment(end, bottom), Piece::Segment(bottom, top)];
    let path = Pieces { pieces, closed: true };
    assert!((path.point(0.0) - path.point(1.0)).norm() < 1e-15);
    let p = Vector2::new(0.002, 0.0);
    assert_relative_eq!(path.exact_distance(&p), y0, epsilon = 1e-15);
    for resolution in [80, 160] {
        let (s, d) = ContourDistance::new(&path, resolution).nearest(&p);
        assert!((d - y0).abs() < 1e-12, "{resolution}: {d}");
        assert!((path.point(s) - p).norm() < y0 + 1e-12 && (0.0..1.0).contains(&s), "{resolution}: {s}");
    }
}

/// Around a point, an arc of 30 cm over three quarters of a turn, whose
/// block of samples has the smallest lower bound (its circle holds the
/// point), and in the gap a segment 21 cm away in a block of its own: the
/// search must not skip the segment's block on the arc's bound.
#[test]
fn a_block_is_skipped_only_when_its_bound_exceeds_the_best_distance() {
    use std::f64::consts::{FRAC_PI_2, PI};
    let arc = Piece::Arc { center: Vector2::zeros(), radius: 0.3, from: -FRAC_PI_2, to: PI };
    let path = Pieces { pieces: vec![Piece::Segment(Vector2::new(-0.2, -0.1), arc.eval(0.0)[0]), arc], closed: false };
    for p in [Vector2::new(0.001, 0.001), Vector2::new(-0.03, 0.02), Vector2::new(0.05, -0.04)] {
        let exact = path.exact_distance(&p);
        assert!(exact < 0.25, "the segment is nearer than the arc");
        for resolution in [128, 256, 1024] {
            let d = ContourDistance::new(&path, resolution).distance(&p);
            assert!((d - exact).abs() < 1e-12, "{resolution}: {d} against {exact}");
        }
    }
}

/// The smoothstep ramp `σ(u) = 3u² - 2u³` by hand: at mid-ramp `σ = 1/2`,
/// `∫σ = 3/32`, `σ' = 3/2`; the cruise starts at `s = ρ t_r / 2`; a
/// rest-to-rest law is at `s = 1/2` at mid-time and mirrors its start.
#[test]
fn the_time_laws_take_their_values_known_by_hand() {
    let close = |(s, sd, sdd): (f64, f64, f64), (es, esd, esdd): (f64, f64, f64)| {
        assert!((s - es).abs() < 1e-15 && (sd - esd).abs() < 1e-15 && (sdd - esdd).abs() < 1e-14, "{s} {sd} {sdd}");
    };
    let cruise = Timing::Cruise { ramp: 0.5, rate: 0.2 };
    close(cruise.eval(0.25), (0.2 * 0.5 * 3.0 / 32.0, 0.1, 0.2 * 1.5 / 0.5));
    close(cruise.eval(0.5), (0.05, 0.2, 0.0));
    let (s, sd, _) = cruise.eval(0.5 - 1e-9);
    assert!((s - 0.05).abs() < 1e-9 && (sd - 0.2).abs() < 1e-9, "continuous at the end of the ramp");
    close(cruise.eval(1.5), (0.05 + 0.2, 0.2, 0.0));
    let rest = Timing::RestToRest { ramp: 0.4, duration: 2.0 };
    let rate = 1.0 / 1.6;
    close(rest.eval(1.0), (0.5, rate, 0.0));
    let start = (rate * 0.4 * 3.0 / 32.0, rate * 0.5, rate * 1.5 / 0.4);
    close(rest.eval(0.2), start);
    // Late in the first ramp, u = 3/4: ∫σ = 135/512, σ = 27/32, σ' = 9/8.
    close(rest.eval(0.3), (rate * 0.4 * 135.0 / 512.0, rate * 27.0 / 32.0, rate * 9.0 / 8.0 / 0.4));
    close(rest.eval(1.8), (1.0 - start.0, start.1, -start.2));
    close(rest.eval(3.0), (1.0, 0.0, 0.0));
    // Twice the ramp is the shortest duration.
    assert!(Timing::RestToRest { ramp: 1.0, duration: 2.0 }.validate().is_ok());
    assert!(Timing::RestToRest { ramp: 1.0, duration: 2.0 - 1e-12 }.validate().is_err());
}

/// `d' = d_s s'` and `d'' = d_ss s'² + d_s s''` against central differences
/// of the sampled position and velocity in time, in the ramp (where `s''`
/// is not zero) and at cruise, on every shape; the tangent is the unit
/// velocity while the path moves.
#[test]
fn a_trajectorys_velocity_and_acceleration_are_its_positions_derivatives() {
    let h = 1e-6;
    for path in shapes() {
        let trajectory = Trajectory { path, timing: Timing::Cruise { ramp: 0.5, rate: 0.2 } };
        for t in [0.13, 0.31, 0.47, 0.9] {
            let (now, ahead, behind) = (trajectory.sample(t), trajectory.sample(t + h), trajectory.sample(t - h));
            assert_relative_eq!((ahead.position - behind.position) / (2.0 * h), now.velocity, epsilon = 1e-9);
            assert_relative_eq!((ahead.velocity - behind.velocity) / (2.0 * h), now.acceleration, epsilon = 1e-7);
            assert_relative_eq!(now.tangent, now.velocity.normalize(), epsilon = 1e-12);
            assert!(now.t.to_bits() == t.to_bits() && now.s.to_bits() == trajectory.timing.eval(t).0.to_bits());
        }
    }
}
