use nalgebra::{SMatrix, SVector};

use crate::ModelError;

/// Column vector of `N` joint quantities.
pub type Vector<const N: usize> = SVector<f64, N>;
/// Square `N x N` matrix.
pub type Matrix<const N: usize> = SMatrix<f64, N, N>;

/// Joint-space rigid-body dynamics of an `N`-joint manipulator (eq. 1).
///
/// Implementors provide `M(q)`, `C(q, q')` (the Christoffel form, so that
/// `M' - 2C` is skew symmetric), `G(q)` and the potential energy whose
/// gradient `G` is. Everything else is derived.
pub trait Dynamics<const N: usize> {
    /// Mass (inertia) matrix `M(q)`, symmetric positive definite, kg m².
    fn mass_matrix(&self, q: &Vector<N>) -> Matrix<N>;
    /// Coriolis and centrifugal matrix `C(q, q')`, kg m²/s.
    fn coriolis_matrix(&self, q: &Vector<N>, qd: &Vector<N>) -> Matrix<N>;
    /// Gravity torque vector `G(q)` (a vector, ERRATA 1), N m.
    fn gravity(&self, q: &Vector<N>) -> Vector<N>;
    /// Potential energy `V(q)` with `G = dV/dq`, J.
    fn potential_energy(&self, q: &Vector<N>) -> f64;

    /// Inverse dynamics `M q'' + C q' + G`, N m.
    fn inverse_dynamics(&self, q: &Vector<N>, qd: &Vector<N>, qdd: &Vector<N>) -> Vector<N> {
        self.mass_matrix(q) * qdd + self.coriolis_matrix(q, qd) * qd + self.gravity(q)
    }

    /// Bias torque `C(q, q') q' + G(q)`, N m.
    fn bias_torque(&self, q: &Vector<N>, qd: &Vector<N>) -> Vector<N> {
        self.coriolis_matrix(q, qd) * qd + self.gravity(q)
    }

    /// Forward dynamics: the `q''` that solves `M q'' = tau - C q' - G`.
    ///
    /// # Errors
    /// [`ModelError::SingularMassMatrix`] when `M(q)` is not positive definite.
    fn forward_dynamics(&self, q: &Vector<N>, qd: &Vector<N>, tau: &Vector<N>) -> Result<Vector<N>, ModelError> {
        let chol = self
            .mass_matrix(q)
            .cholesky()
            .ok_or_else(|| ModelError::SingularMassMatrix { q: q.iter().copied().collect() })?;
        Ok(chol.solve(&(tau - self.bias_torque(q, qd))))
    }

    /// Kinetic energy `q'ᵀ M q' / 2`, J.
    fn kinetic_energy(&self, q: &Vector<N>, qd: &Vector<N>) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(q) * qd))
    }
}

/// Forward kinematics of the end-effector position in a `D`-dimensional task
/// space (`D = 2` planar, `D = 3` spatial).
pub trait Kinematics<const N: usize, const D: usize> {
    /// End-effector position `p(q)`, m.
    fn position(&self, q: &Vector<N>) -> SVector<f64, D>;
    /// Position Jacobian `J(q) = dp/dq` (`D x N`, ERRATA 5), m/rad.
    fn jacobian(&self, q: &Vector<N>) -> SMatrix<f64, D, N>;
    /// The velocity-product term `J'(q, q') q'` of the task acceleration
    /// `p'' = J q'' + J' q'`, m/s².
    fn jacobian_dot_qd(&self, q: &Vector<N>, qd: &Vector<N>) -> SVector<f64, D>;
}
