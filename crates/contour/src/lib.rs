//! The contour side of CES-MPC (paper section 3.1).
//!
//! With `t` the unit tangent of the desired path at the current sample
//! (the geometric tangent, defined also at rest; ERRATA 4), the tangent
//! estimate of the contour error of a task-space tracking error `e_o` is
//!
//! $$ \varepsilon_o = T_c\, e_o, \qquad T_c = I - t t^\top \quad (9) $$
//!
//! and, with `e_o ≈ J e_1` (eq. 10; `J` the `D x N` position Jacobian at the
//! measured `q`), its joint-space image, the synchronisation error, is
//!
//! $$ \varepsilon = J^{+} T_c J e_1 \quad (11), \qquad
//!    J^{+} = J^\top (J J^\top + \mu^2 I)^{-1} $$
//!
//! with a damped least-squares inverse (ERRATA 5; `mu = 0` gives `J^{-1}`
//! for a regular square `J`). The corrected reference of eq. (13) (ERRATA 7)
//! is
//!
//! $$ x_{rc1} = \frac{x_{r1} + \lambda (q - \varepsilon)}{1 + \lambda}
//!    = x_{r1} + \frac{\lambda}{1+\lambda}(e_1 - \varepsilon),\qquad
//!    x_{rc2} = x_{r2}, $$
//!
//! so that the coupling error `δ = x - x_rc` has position part
//! `(e_1 + λ ε)/(1 + λ)` and velocity part `e_2`. `e_1 - ε = J⁺ t tᵀ J e_1` is
//! the tangential part of the error: the target slides along the path towards
//! the arm; `λ = 0` is plain tracking, `λ → ∞` pure contouring.
//!
//! The crate also holds what a contour is measured against, usable on any
//! logged data: geometric [`Path`]s ([`PlanarPath`], [`SpatialPath`], the
//! [`Spline`] through waypoints), time laws ([`Timing`])
//! and [`Trajectory`]s, and the exact contour error [`ContourDistance`]
//! (distance to the nearest point of the whole path, ERRATA 6), which is the
//! reported metric; eq. (9) is only its tangent estimate.
//!
//! # Example
//!
//! `T_c` is the projection that removes the tangential part; with `J = I`
//! the synchronisation error is the normal part of the error; the exact
//! contour error of a point is its distance to the nearest point of the path.
//!
//! ```
//! use cesmpc_contour::{ContourDistance, PlanarPath, Synchronisation, contour_projection};
//! use nalgebra::{Matrix2, Vector2};
//!
//! let t = Vector2::new(0.6, 0.8);
//! let tc = contour_projection(&t);
//! assert!((tc * tc - tc).norm() < 1e-15 && (tc * t).norm() < 1e-15);
//! let e1 = Vector2::new(0.01, 0.02);
//! let sync = Synchronisation::new(&e1, &Matrix2::identity(), &t, 0.0).expect("J is regular");
//! assert!((sync.epsilon - tc * e1).norm() < 1e-15);
//! assert!((sync.tangential - t * t.dot(&e1)).norm() < 1e-15);
//! // λ = 1: the target moves half the tangential error towards the arm.
//! assert!((sync.reference_offset(1.0) - sync.tangential / 2.0).norm() < 1e-15);
//!
//! let circle = PlanarPath::Circle { center: Vector2::new(0.25, 0.05), radius: 0.1, start_angle: 0.0 };
//! let nearest = ContourDistance::new(&circle, 1000);
//! assert!((nearest.distance(&Vector2::new(0.25, 0.20)) - 0.05).abs() < 1e-9);
//! ```

mod contour_distance;
mod golden;
mod path;
mod spatial;
mod spline;
mod timing;

pub use contour_distance::ContourDistance;
pub use path::{Path, PlanarPath};
pub use spatial::SpatialPath;
pub use spline::{MAX_WAYPOINTS, Spline};
pub use timing::{TaskSample, Timing, Trajectory};

use nalgebra::{SMatrix, SVector};

/// `T_c = I - t tᵀ` (eq. 9) for a unit tangent `t`.
pub fn contour_projection<const D: usize>(tangent: &SVector<f64, D>) -> SMatrix<f64, D, D> {
    SMatrix::<f64, D, D>::identity() - tangent * tangent.transpose()
}

/// Damped least-squares inverse `Jᵀ (J Jᵀ + μ² I)⁻¹ = (Jᵀ J + μ² I)⁻¹ Jᵀ`
/// (ERRATA 5), evaluated through the smaller Gram matrix (the `N x N` form
/// for a tall `J`); `None` when that matrix is singular (only possible with
/// `μ = 0`).
pub fn damped_pseudo_inverse<const D: usize, const N: usize>(
    jacobian: &SMatrix<f64, D, N>,
    damping: f64,
) -> Option<SMatrix<f64, N, D>> {
    let mu2 = damping * damping;
    if D > N {
        let gram = jacobian.transpose() * jacobian + SMatrix::<f64, N, N>::identity() * mu2;
        gram.cholesky().map(|c| c.solve(&jacobian.transpose()))
    } else {
        let gram = jacobian * jacobian.transpose() + SMatrix::<f64, D, D>::identity() * mu2;
        gram.cholesky().map(|c| c.solve(jacobian).transpose())
    }
}

/// The synchronisation and coupling quantities at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Synchronisation<const N: usize> {
    /// Synchronisation error `ε = J⁺ T_c J e1` (eq. 11), rad.
    pub epsilon: SVector<f64, N>,
    /// Tangential part `e1 - ε`, rad.
    pub tangential: SVector<f64, N>,
}

impl<const N: usize> Synchronisation<N> {
    /// Eq. (11) for joint position error `e1 = q - q_r`, Jacobian `J(q)` and
    /// unit tangent `t`; `None` if the damped inverse does not exist.
    pub fn new<const D: usize>(
        e1: &SVector<f64, N>,
        jacobian: &SMatrix<f64, D, N>,
        tangent: &SVector<f64, D>,
        damping: f64,
    ) -> Option<Self> {
        let j_plus = damped_pseudo_inverse(jacobian, damping)?;
        let epsilon = j_plus * (contour_projection(tangent) * (jacobian * e1));
        Some(Self { epsilon, tangential: e1 - epsilon })
    }

    /// Offset of the corrected position reference, `λ/(1+λ) (e1 - ε)`
    /// (eq. 13): `x_rc1 = x_r1 + offset`.
    pub fn reference_offset(&self, lambda: f64) -> SVector<f64, N> {
        self.tangential * (lambda / (1.0 + lambda))
    }

    /// Corrected position reference `x_rc1 = (x_r1 + λ (q - ε)) / (1 + λ)`
    /// (eq. 13), written literally; `q = q_r + e1`.
    pub fn corrected_position(&self, q_ref: &SVector<f64, N>, q: &SVector<f64, N>, lambda: f64) -> SVector<f64, N> {
        (q_ref + (q - self.epsilon) * lambda) / (1.0 + lambda)
    }
}
