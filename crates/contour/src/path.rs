use std::f64::consts::TAU;

use nalgebra::{Rotation2, SVector, Vector2};

/// A regular geometric curve `d(s)` in a `D`-dimensional task space.
///
/// The parameter `s` runs over `[0, 1]`; a closed curve is periodic in `s`
/// with period 1 (one lap). `dd/ds` never vanishes (the curve is regular),
/// so the geometric tangent exists everywhere, also where the path is at
/// rest in time (ERRATA 4).
pub trait Path<const D: usize>: Send + Sync {
    /// Point `d(s)`, m.
    fn point(&self, s: f64) -> SVector<f64, D>;
    /// `dd/ds`, m.
    fn tangent_vector(&self, s: f64) -> SVector<f64, D>;
    /// `d²d/ds²`, m.
    fn curvature_vector(&self, s: f64) -> SVector<f64, D>;
    /// Whether the curve is closed (periodic in `s` with period 1).
    fn is_closed(&self) -> bool;
    /// Unit geometric tangent `(dd/ds) / |dd/ds|`.
    fn unit_tangent(&self, s: f64) -> SVector<f64, D> {
        self.tangent_vector(s).normalize()
    }
}

/// A shared path is the path (e.g. `Arc<dyn Path<D>>`, a path chosen at
/// run time).
impl<P: Path<D> + ?Sized, const D: usize> Path<D> for std::sync::Arc<P> {
    fn point(&self, s: f64) -> SVector<f64, D> {
        (**self).point(s)
    }
    fn tangent_vector(&self, s: f64) -> SVector<f64, D> {
        (**self).tangent_vector(s)
    }
    fn curvature_vector(&self, s: f64) -> SVector<f64, D> {
        (**self).curvature_vector(s)
    }
    fn is_closed(&self) -> bool {
        (**self).is_closed()
    }
    fn unit_tangent(&self, s: f64) -> SVector<f64, D> {
        (**self).unit_tangent(s)
    }
}

/// Planar paths in the arm's plane (m, rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlanarPath {
    /// Circle `c + r (cos θ, sin θ)`, `θ = θ0 + 2π s`, counter-clockwise.
    Circle {
        /// Centre, m.
        center: Vector2<f64>,
        /// Radius, m.
        radius: f64,
        /// Angle of the start point, rad.
        start_angle: f64,
    },
    /// Ellipse `c + R(φ) (a cos θ, b sin θ)`, `θ = θ0 + 2π s`.
    Ellipse {
        /// Centre, m.
        center: Vector2<f64>,
        /// Semi-axis along the rotated x axis, m.
        semi_major: f64,
        /// Semi-axis along the rotated y axis, m.
        semi_minor: f64,
        /// Rotation φ of the axes, rad.
        rotation: f64,
        /// Parameter angle of the start point, rad.
        start_angle: f64,
    },
    /// Lemniscate of Gerono (a figure eight) `c + (a cos θ, b sin 2θ)`,
    /// `θ = 2π s`: width `2a`, height `2b`, starting at its rightmost point.
    Lemniscate {
        /// Centre (the crossing point), m.
        center: Vector2<f64>,
        /// Half width `a`, m.
        half_width: f64,
        /// Half height `b`, m.
        half_height: f64,
    },
    /// Straight segment from `start` to `end`.
    Line {
        /// Start point, m.
        start: Vector2<f64>,
        /// End point, m.
        end: Vector2<f64>,
    },
}

impl PlanarPath {
    /// Position and its first two derivatives with respect to `s`.
    fn eval(&self, s: f64) -> [Vector2<f64>; 3] {
        match *self {
            PlanarPath::Circle { center, radius, start_angle } => {
                let (sn, cs) = (start_angle + TAU * s).sin_cos();
                [
                    center + Vector2::new(cs, sn) * radius,
                    Vector2::new(-sn, cs) * (radius * TAU),
                    Vector2::new(-cs, -sn) * (radius * TAU * TAU),
                ]
            }
            PlanarPath::Ellipse { center, semi_major: a, semi_minor: b, rotation, start_angle } => {
                let rot = Rotation2::new(rotation);
                let (sn, cs) = (start_angle + TAU * s).sin_cos();
                [
                    center + rot * Vector2::new(a * cs, b * sn),
                    rot * Vector2::new(-a * sn, b * cs) * TAU,
                    rot * Vector2::new(-a * cs, -b * sn) * (TAU * TAU),
                ]
            }
            PlanarPath::Lemniscate { center, half_width: a, half_height: b } => {
                let th = TAU * s;
                let (s1, c1) = th.sin_cos();
                let (s2, c2) = (2.0 * th).sin_cos();
                [
                    center + Vector2::new(a * c1, b * s2),
                    Vector2::new(-a * s1, 2.0 * b * c2) * TAU,
                    Vector2::new(-a * c1, -4.0 * b * s2) * (TAU * TAU),
                ]
            }
            PlanarPath::Line { start, end } => [start + (end - start) * s, end - start, Vector2::zeros()],
        }
    }
}

impl Path<2> for PlanarPath {
    fn point(&self, s: f64) -> Vector2<f64> {
        self.eval(s)[0]
    }
    fn tangent_vector(&self, s: f64) -> Vector2<f64> {
        self.eval(s)[1]
    }
    fn curvature_vector(&self, s: f64) -> Vector2<f64> {
        self.eval(s)[2]
    }
    fn is_closed(&self) -> bool {
        !matches!(self, PlanarPath::Line { .. })
    }
}
