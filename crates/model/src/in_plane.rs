//! A robot whose tip is followed in a plane: the task coordinates of a
//! planar contour for an arm built in 3-D (e.g. a two-joint chain from URDF
//! that moves in a vertical plane).

use nalgebra::{SMatrix, SVector, Vector2, Vector3};

use crate::{Dynamics, InvalidParameter, Kinematics, Matrix, Vector};

/// A plane in space with orthonormal in-plane axes `u`, `v` through an
/// origin `o`: planar coordinates `(x, y)` are the point `o + x u + y v`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    origin: Vector3<f64>,
    u: Vector3<f64>,
    v: Vector3<f64>,
}

impl Plane {
    /// The plane through `origin` with normal along `normal`; its first
    /// axis `u` is `x_direction` projected into the plane, its second
    /// `v = n × u`, so that `u × v = n` and a counter-clockwise planar shape
    /// runs counter-clockwise about the normal.
    ///
    /// # Errors
    /// [`InvalidParameter`] for a non-finite origin, a zero or non-finite
    /// normal, or an `x_direction` (nearly) along the normal.
    pub fn new(
        origin: Vector3<f64>,
        normal: Vector3<f64>,
        x_direction: Vector3<f64>,
    ) -> Result<Self, InvalidParameter> {
        if !origin.iter().all(|v| v.is_finite()) {
            return Err(InvalidParameter::new("plane origin", f64::NAN, "must be finite"));
        }
        let n_norm = normal.norm();
        if !(n_norm.is_finite() && n_norm > 0.0) {
            return Err(InvalidParameter::new("plane normal", n_norm, "must be a finite non-zero vector"));
        }
        let n = normal / n_norm;
        let in_plane = x_direction - n * n.dot(&x_direction);
        let size = in_plane.norm();
        if !(size.is_finite() && size > 1e-9 * (1.0 + x_direction.norm())) {
            return Err(InvalidParameter::new("plane x direction", size, "must not be along the normal"));
        }
        let u = in_plane / size;
        Ok(Self { origin, u, v: n.cross(&u) })
    }

    /// The origin `o`, m.
    pub fn origin(&self) -> Vector3<f64> {
        self.origin
    }

    /// The unit normal `u × v`.
    pub fn normal(&self) -> Vector3<f64> {
        self.u.cross(&self.v)
    }

    /// The point with planar coordinates `p`: `o + p.x u + p.y v`.
    pub fn point(&self, p: &Vector2<f64>) -> Vector3<f64> {
        self.origin + self.direction(p)
    }

    /// The vector with planar components `d`: `d.x u + d.y v`.
    pub fn direction(&self, d: &Vector2<f64>) -> Vector3<f64> {
        self.u * d.x + self.v * d.y
    }

    /// The planar components `(uᵀd, vᵀd)` of a vector.
    pub fn components(&self, d: &Vector3<f64>) -> Vector2<f64> {
        Vector2::new(self.u.dot(d), self.v.dot(d))
    }

    /// The planar coordinates of a point's projection onto the plane.
    pub fn coordinates(&self, p: &Vector3<f64>) -> Vector2<f64> {
        self.components(&(p - self.origin))
    }

    /// Signed distance of a point from the plane, along the normal, m.
    pub fn height(&self, p: &Vector3<f64>) -> f64 {
        self.normal().dot(&(p - self.origin))
    }
}

/// `robot` with its tip's position `p` seen in a [`Plane`]: the task
/// position is `(uᵀ(p - o), vᵀ(p - o))`, the Jacobian `[uᵀ; vᵀ] J` and the
/// velocity product `[uᵀ; vᵀ] J'q'`. The dynamics are the robot's. Motion
/// along the normal is not part of the task: this is for arms that move in
/// that plane (e.g. a two-joint chain from URDF in a vertical plane).
#[derive(Debug, Clone, PartialEq)]
pub struct InPlane<R> {
    robot: R,
    plane: Plane,
}

impl<R> InPlane<R> {
    /// `robot` seen in `plane`.
    pub fn new(robot: R, plane: Plane) -> Self {
        Self { robot, plane }
    }

    /// The robot.
    pub fn robot(&self) -> &R {
        &self.robot
    }

    /// The plane.
    pub fn plane(&self) -> &Plane {
        &self.plane
    }
}

impl<R: Dynamics<N>, const N: usize> Dynamics<N> for InPlane<R> {
    fn mass_matrix(&self, q: &Vector<N>) -> Matrix<N> {
        self.robot.mass_matrix(q)
    }
    fn coriolis_matrix(&self, q: &Vector<N>, qd: &Vector<N>) -> Matrix<N> {
        self.robot.coriolis_matrix(q, qd)
    }
    fn gravity(&self, q: &Vector<N>) -> Vector<N> {
        self.robot.gravity(q)
    }
    fn potential_energy(&self, q: &Vector<N>) -> f64 {
        self.robot.potential_energy(q)
    }
    fn inverse_dynamics(&self, q: &Vector<N>, qd: &Vector<N>, qdd: &Vector<N>) -> Vector<N> {
        self.robot.inverse_dynamics(q, qd, qdd)
    }
    fn bias_torque(&self, q: &Vector<N>, qd: &Vector<N>) -> Vector<N> {
        self.robot.bias_torque(q, qd)
    }
}

impl<R: Kinematics<N, 3>, const N: usize> Kinematics<N, 2> for InPlane<R> {
    fn position(&self, q: &Vector<N>) -> SVector<f64, 2> {
        self.plane.coordinates(&self.robot.position(q))
    }
    fn jacobian(&self, q: &Vector<N>) -> SMatrix<f64, 2, N> {
        let j = self.robot.jacobian(q);
        let (u, v) = (self.plane.u, self.plane.v);
        SMatrix::<f64, 2, N>::from_fn(|r, c| if r == 0 { u.dot(&j.column(c)) } else { v.dot(&j.column(c)) })
    }
    fn jacobian_dot_qd(&self, q: &Vector<N>, qd: &Vector<N>) -> SVector<f64, 2> {
        self.plane.components(&self.robot.jacobian_dot_qd(q, qd))
    }
}
