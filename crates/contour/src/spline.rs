//! A smooth path through waypoints: the interpolating cubic spline with
//! chord-length parameter, closed (periodic) or open (natural ends).

use cesmpc_model::InvalidParameter;
use nalgebra::{DMatrix, SVector};

use crate::golden::golden_section;
use crate::path::Path;

/// Most waypoints of a [`Spline`] (its construction solves a dense system).
pub const MAX_WAYPOINTS: usize = 1000;

/// The cubic spline `d(s)` through waypoints `P_0 .. P_{n-1}`, twice
/// continuously differentiable, with knots at the normalised cumulative
/// chord lengths `s_i = Σ_{j<i} |P_{j+1} - P_j| / L` (so `s` runs roughly
/// proportional to arc length, which keeps the time law's speed nearly
/// uniform).
///
/// On segment `i` (`h = s_{i+1} - s_i`, `a = s_{i+1} - s`, `b = s - s_i`)
///
/// ```text
/// d(s) = M_i a³/(6h) + M_{i+1} b³/(6h) + (P_i/h - M_i h/6) a + (P_{i+1}/h - M_{i+1} h/6) b
/// ```
///
/// with the second derivatives `M_i = d''(s_i)` solving
/// `h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (Δ_i - Δ_{i-1})`,
/// `Δ_i = (P_{i+1} - P_i)/h_i`: cyclically for a closed spline (segment
/// `n-1` runs from `P_{n-1}` back to `P_0`, period 1 in `s`), and with
/// `M_0 = M_{n-1} = 0` (natural ends) for an open one, whose `s` is held in
/// `[0, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline<const D: usize> {
    /// Knots `s_0 = 0 < s_1 < .. < s_n = 1` (n + 1 for closed: the last is
    /// the return to `P_0`).
    knots: Vec<f64>,
    /// Waypoints, `P_0` repeated at the end when closed.
    points: Vec<SVector<f64, D>>,
    /// `M_i`, like `points`.
    second: Vec<SVector<f64, D>>,
    closed: bool,
}

impl<const D: usize> Spline<D> {
    /// The spline through `waypoints`; `closed` returns to the first.
    ///
    /// # Errors
    /// [`InvalidParameter`] for fewer than 2 waypoints (3 when closed) or
    /// more than [`MAX_WAYPOINTS`], a non-finite coordinate, two consecutive
    /// waypoints that coincide (also the last and the first of a closed
    /// spline), or a spline whose tangent (nearly) vanishes somewhere (a
    /// cusp: the path would not be regular).
    pub fn through(waypoints: &[SVector<f64, D>], closed: bool) -> Result<Self, InvalidParameter> {
        let n = waypoints.len();
        let fewest = if closed { 3 } else { 2 };
        if n < fewest || n > MAX_WAYPOINTS {
            return Err(InvalidParameter::new(
                "waypoints",
                n as f64,
                if closed {
                    "a closed spline needs 3 to 1000 waypoints"
                } else {
                    "an open spline needs 2 to 1000 waypoints"
                },
            ));
        }
        if let Some(x) = waypoints.iter().flat_map(|p| p.iter()).find(|x| !x.is_finite()) {
            return Err(InvalidParameter::new("waypoints", *x, "must be finite"));
        }
        let mut points = waypoints.to_vec();
        if closed {
            points.push(waypoints[0]);
        }
        let chords: Vec<f64> = points.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
        let length: f64 = chords.iter().sum();
        if let Some(k) = chords.iter().position(|&c| c <= 1e-9 * length.max(1e-300)) {
            return Err(InvalidParameter::new(
                format!("waypoints[{}]", (k + 1) % n),
                chords[k],
                "coincides with the waypoint before it",
            ));
        }
        let mut knots = Vec::with_capacity(points.len());
        let mut at = 0.0;
        knots.push(0.0);
        for c in &chords {
            at += c / length;
            knots.push(at);
        }
        *knots.last_mut().expect("at least two knots") = 1.0;
        let second = second_derivatives(&points, &knots, closed);
        let spline = Self { knots, points, second, closed };
        spline.check_regular(length)?;
        Ok(spline)
    }

    /// Refuses a tangent shorter than 1e-6 of the chord length anywhere: on
    /// every segment the slowest of 33 samples, refined by golden-section
    /// search between its neighbours (a spline that turns back on itself
    /// stops between samples, not at one).
    fn check_regular(&self, length: f64) -> Result<(), InvalidParameter> {
        for i in 0..self.knots.len() - 1 {
            let (s0, s1) = (self.knots[i], self.knots[i + 1]);
            let speed = |s: f64| self.evaluate(i, s).1.norm();
            let at = |k: usize| s0 + (s1 - s0) * k as f64 / 32.0;
            let slowest = (0..=32).min_by(|&a, &b| speed(at(a)).total_cmp(&speed(at(b)))).expect("33 samples");
            let (_, refined) = golden_section(speed, at(slowest.saturating_sub(1)), at((slowest + 1).min(32)), 40);
            let least = refined.min(speed(at(slowest)));
            if least <= 1e-6 * length {
                return Err(InvalidParameter::new(
                    format!("waypoints[{i}]"),
                    least,
                    "the spline has a cusp after this waypoint: spread the waypoints more evenly",
                ));
            }
        }
        Ok(())
    }

    /// Segment index and `s` within `[0, 1]` for a parameter value.
    fn locate(&self, s: f64) -> (usize, f64) {
        let s = if self.closed { s.rem_euclid(1.0) } else { s.clamp(0.0, 1.0) };
        let i = self.knots.partition_point(|&k| k <= s).saturating_sub(1).min(self.knots.len() - 2);
        (i, s)
    }

    /// `(d, d', d'')` on segment `i` at `s`.
    fn evaluate(&self, i: usize, s: f64) -> (SVector<f64, D>, SVector<f64, D>, SVector<f64, D>) {
        let h = self.knots[i + 1] - self.knots[i];
        let (a, b) = (self.knots[i + 1] - s, s - self.knots[i]);
        let (m0, m1) = (self.second[i], self.second[i + 1]);
        let c0 = self.points[i] / h - m0 * (h / 6.0);
        let c1 = self.points[i + 1] / h - m1 * (h / 6.0);
        let point = m0 * (a * a * a / (6.0 * h)) + m1 * (b * b * b / (6.0 * h)) + c0 * a + c1 * b;
        let tangent = m1 * (b * b / (2.0 * h)) - m0 * (a * a / (2.0 * h)) + c1 - c0;
        let curvature = m0 * (a / h) + m1 * (b / h);
        (point, tangent, curvature)
    }
}

/// `M_i` of the spline (see [`Spline`]), by a dense solve of the (cyclic)
/// tridiagonal system, one right-hand side per coordinate.
fn second_derivatives<const D: usize>(points: &[SVector<f64, D>], knots: &[f64], closed: bool) -> Vec<SVector<f64, D>> {
    let segments = points.len() - 1;
    let h = |i: usize| knots[i + 1] - knots[i];
    let delta = |i: usize| (points[i + 1] - points[i]) / h(i);
    // Unknowns: M_0 .. M_{segments-1} (closed: M_segments = M_0), or
    // M_0 .. M_segments (open).
    let unknowns = if closed { segments } else { segments + 1 };
    let mut a = DMatrix::<f64>::zeros(unknowns, unknowns);
    let mut rhs = DMatrix::<f64>::zeros(unknowns, D);
    for i in 0..unknowns {
        let interior = closed || (i > 0 && i < segments);
        if !interior {
            a[(i, i)] = 1.0;
            continue;
        }
        let before = (i + segments - 1) % segments;
        let after = (i + 1) % unknowns;
        let (hb, ha) = (h(before), h(i % segments));
        a[(i, before % unknowns)] += hb;
        a[(i, i)] += 2.0 * (hb + ha);
        a[(i, after)] += ha;
        let r = (delta(i % segments) - delta(before)) * 6.0;
        for c in 0..D {
            rhs[(i, c)] = r[c];
        }
    }
    let solution = a.lu().solve(&rhs).expect("the spline system is diagonally dominant");
    let mut second: Vec<SVector<f64, D>> =
        (0..unknowns).map(|i| SVector::<f64, D>::from_fn(|c, _| solution[(i, c)])).collect();
    if closed {
        second.push(second[0]);
    }
    second
}

impl<const D: usize> Path<D> for Spline<D> {
    fn point(&self, s: f64) -> SVector<f64, D> {
        let (i, s) = self.locate(s);
        self.evaluate(i, s).0
    }
    fn tangent_vector(&self, s: f64) -> SVector<f64, D> {
        let (i, s) = self.locate(s);
        self.evaluate(i, s).1
    }
    fn curvature_vector(&self, s: f64) -> SVector<f64, D> {
        let (i, s) = self.locate(s);
        self.evaluate(i, s).2
    }
    fn is_closed(&self) -> bool {
        self.closed
    }
}
