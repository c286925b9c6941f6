use nalgebra::{DMatrix, DVector};

use crate::{Dynamics, Matrix, ModelError, Vector};

/// The Taylor discretisation of eq. (4)-(5) at one state:
///
/// $$ x(h+1) = A x(h) + B \tau(h) + G_p, \quad
///    A = \begin{bmatrix} I & T I \\ 0 & I \end{bmatrix},\;
///    B = \bar B M^{-1},\; G_p = \bar B f,\;
///    \bar B = \begin{bmatrix} T^2/2\, I \\ T I \end{bmatrix}, $$
///
/// with `f = -M⁻¹(C q' + G)`. `B` and `G_p` are evaluated at `x(h)` and held
/// (frozen) over a prediction horizon (ERRATA 2). The state is `x = [q; q']`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaylorStep<const N: usize> {
    /// Sampling period `T`, s.
    pub period: f64,
    /// `M(q)⁻¹` at the linearisation state, 1/(kg m²).
    pub mass_inverse: Matrix<N>,
    /// Drift `f(x) = -M⁻¹(C q' + G)`, rad/s².
    pub drift: Vector<N>,
}

impl<const N: usize> TaylorStep<N> {
    /// Evaluates `M⁻¹` and `f` of `robot` at `(q, q')`.
    ///
    /// # Errors
    /// [`ModelError::InvalidParameter`] for a period that is not finite and
    /// positive, [`ModelError::SingularMassMatrix`] when `M(q)` is not SPD.
    pub fn at<R: Dynamics<N> + ?Sized>(
        robot: &R,
        q: &Vector<N>,
        qd: &Vector<N>,
        period: f64,
    ) -> Result<Self, ModelError> {
        crate::error::positive("period", period)?;
        let mass_inverse = robot
            .mass_matrix(q)
            .cholesky()
            .ok_or_else(|| ModelError::SingularMassMatrix { q: q.iter().copied().collect() })?
            .inverse();
        let drift = -(mass_inverse * robot.bias_torque(q, qd));
        Ok(Self { period, mass_inverse, drift })
    }

    /// One prediction step `x(h+1) = A x + B tau + G_p` (eq. 5), returning
    /// `(q(h+1), q'(h+1))`.
    pub fn predict(&self, q: &Vector<N>, qd: &Vector<N>, tau: &Vector<N>) -> (Vector<N>, Vector<N>) {
        let t = self.period;
        let acc = self.drift + self.mass_inverse * tau;
        (q + qd * t + acc * (0.5 * t * t), qd + acc * t)
    }

    /// The constant state matrix `A` (`2N x 2N`).
    pub fn a(&self) -> DMatrix<f64> {
        let mut a = DMatrix::identity(2 * N, 2 * N);
        for i in 0..N {
            a[(i, N + i)] = self.period;
        }
        a
    }

    /// `B = B̄ M⁻¹` (`2N x N`).
    pub fn b(&self) -> DMatrix<f64> {
        let t = self.period;
        let mut b = DMatrix::zeros(2 * N, N);
        for i in 0..N {
            for j in 0..N {
                b[(i, j)] = 0.5 * t * t * self.mass_inverse[(i, j)];
                b[(N + i, j)] = t * self.mass_inverse[(i, j)];
            }
        }
        b
    }

    /// `G_p = B̄ f` (`2N`).
    pub fn gp(&self) -> DVector<f64> {
        let t = self.period;
        DVector::from_fn(2 * N, |i, _| if i < N { 0.5 * t * t * self.drift[i] } else { t * self.drift[i - N] })
    }
}
