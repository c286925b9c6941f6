//! Paths in 3-D: a planar shape placed in a plane in space.

use cesmpc_model::{InvalidParameter, Plane};
use nalgebra::{Vector2, Vector3};

use crate::path::{Path, PlanarPath};

/// A [`PlanarPath`] placed in a plane in space:
/// `d(s) = o + u x(s) + v y(s)`, where `(x, y)` is the planar shape and
/// `u`, `v` are orthonormal in-plane axes (`u × v` the plane's normal).
/// A circle of radius `r` about `c` in any plane starting in direction `e`
/// is the planar circle about the origin placed at `o = c` with `u = e`
/// ([`SpatialPath::circle`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialPath {
    shape: PlanarPath,
    plane: Plane,
}

impl SpatialPath {
    /// `shape` in the plane through `origin` with unit normal along `normal`;
    /// the shape's x axis is `x_direction` projected into the plane
    /// ([`Plane::new`]).
    ///
    /// # Errors
    /// [`InvalidParameter`] for a non-finite origin, a zero or non-finite
    /// normal, or an `x_direction` (nearly) along the normal.
    pub fn in_plane(
        shape: PlanarPath,
        origin: Vector3<f64>,
        normal: Vector3<f64>,
        x_direction: Vector3<f64>,
    ) -> Result<Self, InvalidParameter> {
        Ok(Self::placed(shape, Plane::new(origin, normal, x_direction)?))
    }

    /// `shape` placed in `plane`.
    pub fn placed(shape: PlanarPath, plane: Plane) -> Self {
        Self { shape, plane }
    }

    /// The circle of `radius` about `center` in the plane with `normal`,
    /// starting at `center + radius e` (`e` = `start_direction` projected
    /// into the plane) and running counter-clockwise about the normal.
    ///
    /// # Errors
    /// As [`SpatialPath::in_plane`], and a non-positive radius.
    pub fn circle(
        center: Vector3<f64>,
        normal: Vector3<f64>,
        radius: f64,
        start_direction: Vector3<f64>,
    ) -> Result<Self, InvalidParameter> {
        InvalidParameter::positive("radius", radius)?;
        let shape = PlanarPath::Circle { center: Vector2::zeros(), radius, start_angle: 0.0 };
        Self::in_plane(shape, center, normal, start_direction)
    }

    /// The unit normal `u × v` of the plane.
    pub fn normal(&self) -> Vector3<f64> {
        self.plane.normal()
    }

    /// The plane the shape lies in.
    pub fn plane(&self) -> &Plane {
        &self.plane
    }
}

impl Path<3> for SpatialPath {
    fn point(&self, s: f64) -> Vector3<f64> {
        self.plane.point(&self.shape.point(s))
    }
    fn tangent_vector(&self, s: f64) -> Vector3<f64> {
        self.plane.direction(&self.shape.tangent_vector(s))
    }
    fn curvature_vector(&self, s: f64) -> Vector3<f64> {
        self.plane.direction(&self.shape.curvature_vector(s))
    }
    fn is_closed(&self) -> bool {
        self.shape.is_closed()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ContourDistance;

    fn tilted() -> SpatialPath {
        SpatialPath::circle(Vector3::new(0.4, 0.1, 0.3), Vector3::new(1.0, -1.0, 2.0), 0.1, Vector3::new(0.0, 0.0, 1.0))
            .unwrap()
    }

    #[test]
    fn a_tilted_circle_lies_in_its_plane_at_its_radius_and_starts_where_asked() {
        let c = tilted();
        let n = Vector3::new(1.0, -1.0, 2.0).normalize();
        let center = Vector3::new(0.4, 0.1, 0.3);
        for k in 0..50 {
            let p = c.point(k as f64 / 50.0);
            assert!(((p - center).norm() - 0.1).abs() < 1e-15);
            assert!((p - center).dot(&n).abs() < 1e-15);
        }
        let start = (c.point(0.0) - center).normalize();
        let wanted = (Vector3::z() - n * n.z).normalize();
        assert!((start - wanted).amax() < 1e-15);
        assert!((c.normal() - n).amax() < 1e-15, "counter-clockwise about the normal");
        assert!((c.point(0.0) - c.point(1.0)).amax() < 1e-15 && c.is_closed());
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let c = tilted();
        let h = 1e-6;
        for s in [0.0, 0.13, 0.5, 0.77] {
            let t = (c.point(s + h) - c.point(s - h)) / (2.0 * h);
            assert!((t - c.tangent_vector(s)).amax() < 1e-8);
            let k = (c.tangent_vector(s + h) - c.tangent_vector(s - h)) / (2.0 * h);
            assert!((k - c.curvature_vector(s)).amax() < 1e-6);
        }
    }

    #[test]
    fn the_exact_contour_distance_works_in_3d() {
        let c = tilted();
        let d = ContourDistance::new(&c, 4096);
        let center = Vector3::new(0.4, 0.1, 0.3);
        // A point 2 cm off the circle along the normal, above a point of it.
        let on = c.point(0.3);
        let off = on + c.normal() * 0.02;
        assert!((d.distance(&off) - 0.02).abs() < 1e-6, "{}", d.distance(&off));
        // The centre is one radius from every point.
        assert!((d.distance(&center) - 0.1).abs() < 1e-9);
    }

    #[test]
    fn bad_planes_are_refused() {
        let z = Vector3::z();
        assert!(SpatialPath::circle(Vector3::zeros(), Vector3::zeros(), 0.1, Vector3::x()).is_err());
        assert!(SpatialPath::circle(Vector3::zeros(), z, 0.1, z * 3.0).is_err());
        assert!(SpatialPath::circle(Vector3::zeros(), z, -0.1, Vector3::x()).is_err());
        assert!(SpatialPath::circle(Vector3::repeat(f64::NAN), z, 0.1, Vector3::x()).is_err());
    }
}
