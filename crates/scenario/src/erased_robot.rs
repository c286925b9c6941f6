//! A robot model with its number of joints `N` and task dimension `D`
//! erased, evaluated on slices: what a binding's robot object holds (the
//! Python package's `cesmpc.Robot`). Not for the control loop: each call
//! returns a new vector.

use cesmpc_model::{ModelError, Vector};
use thiserror::Error;

use crate::input_error::{InputError, joint_lengths};
use crate::robot::Robot;

/// Why an erased model call gave no value.
#[derive(Debug, Error)]
pub enum ErasedRobotError {
    /// A slice of the wrong length or a non-finite entry.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The model refused (a singular mass matrix in the forward dynamics).
    #[error(transparent)]
    Model(ModelError),
}

/// A robot model with `N` and `D` erased. Joint values are `N` numbers
/// (rad, rad/s, rad/s², N m); matrices come row after row.
pub trait ErasedRobot: Send + Sync {
    /// Number of joints `N`.
    fn joints(&self) -> usize;
    /// Task dimension `D` (2: a planar tip position, 3: spatial).
    fn task_dimension(&self) -> usize;
    /// Names of the moving joints, from the base.
    fn joint_names(&self) -> &[String];
    /// Torque limits of the joints, N m (a URDF file's `<limit effort>`);
    /// `None` for a model without them (the paper's arm).
    fn torque_limits(&self) -> Option<&[f64]>;
    /// `(lower, upper)` position limits, rad (infinite for a continuous
    /// joint); `None` for a model without them.
    fn position_limits(&self) -> Option<&[(f64, f64)]>;
    /// `M(q)`, `N x N`.
    ///
    /// # Errors
    /// [`ErasedRobotError::Input`] for a wrong length or a non-finite entry
    /// (every method).
    fn mass_matrix(&self, q: &[f64]) -> Result<Vec<f64>, ErasedRobotError>;
    /// `C(q, q')` with `M' - 2C` skew-symmetric, `N x N`.
    fn coriolis_matrix(&self, q: &[f64], qd: &[f64]) -> Result<Vec<f64>, ErasedRobotError>;
    /// `G(q)`, N m.
    fn gravity(&self, q: &[f64]) -> Result<Vec<f64>, ErasedRobotError>;
    /// `τ = M(q) q'' + C(q, q') q' + G(q)`, N m.
    fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> Result<Vec<f64>, ErasedRobotError>;
    /// `q'' = M(q)⁻¹ (τ - C(q, q') q' - G(q))`, rad/s².
    ///
    /// # Errors
    /// Also [`ErasedRobotError::Model`] for a singular mass matrix.
    fn forward_dynamics(&self, q: &[f64], qd: &[f64], tau: &[f64]) -> Result<Vec<f64>, ErasedRobotError>;
    /// The tip position (in the task plane for a planar task), m, `D`.
    fn position(&self, q: &[f64]) -> Result<Vec<f64>, ErasedRobotError>;
    /// The position Jacobian `J(q)`, `D x N`.
    fn jacobian(&self, q: &[f64]) -> Result<Vec<f64>, ErasedRobotError>;
    /// `J'(q, q') q'`, m/s², `D`.
    fn jacobian_dot_qd(&self, q: &[f64], qd: &[f64]) -> Result<Vec<f64>, ErasedRobotError>;
}

/// A model's joint limits.
pub(crate) struct Limits {
    /// Torque limits, N m.
    pub(crate) torque: Vec<f64>,
    /// `(lower, upper)` positions, rad.
    pub(crate) position: Vec<(f64, f64)>,
}

/// `model` behind the erased interface, with its joint names and limits.
pub(crate) fn erase_robot<R: Robot<N, D>, const N: usize, const D: usize>(
    model: R,
    joint_names: Vec<String>,
    limits: Option<Limits>,
) -> Box<dyn ErasedRobot> {
    Box::new(TypedRobot::<R, N, D> { model, joint_names, limits })
}

struct TypedRobot<R, const N: usize, const D: usize> {
    model: R,
    joint_names: Vec<String>,
    limits: Option<Limits>,
}

/// `v` as a vector of `N` finite numbers.
fn joint_vector<const N: usize>(what: &'static str, v: &[f64]) -> Result<Vector<N>, ErasedRobotError> {
    joint_lengths::<N>(&[(what, v.len())])?;
    if let Some(&value) = v.iter().find(|x| !x.is_finite()) {
        return Err(InputError::NotFinite { what, value }.into());
    }
    Ok(Vector::<N>::from_column_slice(v))
}

/// A matrix's entries row after row.
fn rows<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}

impl<R: Robot<N, D>, const N: usize, const D: usize> ErasedRobot for TypedRobot<R, N, D> {
    fn joints(&self) -> usize {
        N
    }
    fn task_dimension(&self) -> usize {
        D
    }
    fn joint_names(&self) -> &[String] {
        &self.joint_names
    }
    fn torque_limits(&self) -> Option<&[f64]> {
        self.limits.as_ref().map(|l| l.torque.as_slice())
    }
    fn position_limits(&self) -> Option<&[(f64, f64)]> {
        self.limits.as_ref().map(|l| l.position.as_slice())
    }
    fn mass_matrix(&self, q: &[f64]) -> Result<Vec<f64>, ErasedRobotError> {
        Ok(rows(&self.model.mass_matrix(&joint_vector::<N>("q", q)?)))
    }
    fn coriolis_matrix(&self, q: &[f64], qd: &[f64]) -> Result<Vec<f64>, ErasedRobotError> {
        let (q, qd) = (joint_vector::<N>("q", q)?, joint_vector::<N>("qd", qd)?);
        Ok(rows(&self.model.coriolis_matrix(&q, &qd)))
    }
    fn gravity(&self, q: &[f64]) -> Result<Vec<f64>, ErasedRobotError> {
        Ok(self.model.gravity(&joint_vector::<N>("q", q)?).as_slice().to_vec())
    }
    fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> Result<Vec<f64>, ErasedRobotError> {
        let (q, qd, qdd) = (joint_vector::<N>("q", q)?, joint_vector::<N>("qd", qd)?, joint_vector::<N>("qdd", qdd)?);
        Ok(self.model.inverse_dynamics(&q, &qd, &qdd).as_slice().to_vec())
    }
    fn forward_dynamics(&self, q: &[f64], qd: &[f64], tau: &[f64]) -> Result<Vec<f64>, ErasedRobotError> {
        let (q, qd, tau) = (joint_vector::<N>("q", q)?, joint_vector::<N>("qd", qd)?, joint_vector::<N>("tau", tau)?);
        let qdd = self.model.forward_dynamics(&q, &qd, &tau).map_err(ErasedRobotError::Model)?;
        Ok(qdd.as_slice().to_vec())
    }
    fn position(&self, q: &[f64]) -> Result<Vec<f64>, ErasedRobotError> {
        Ok(self.model.position(&joint_vector::<N>("q", q)?).as_slice().to_vec())
    }
    fn jacobian(&self, q: &[f64]) -> Result<Vec<f64>, ErasedRobotError> {
        Ok(rows(&self.model.jacobian(&joint_vector::<N>("q", q)?)))
    }
    fn jacobian_dot_qd(&self, q: &[f64], qd: &[f64]) -> Result<Vec<f64>, ErasedRobotError> {
        let (q, qd) = (joint_vector::<N>("q", q)?, joint_vector::<N>("qd", qd)?);
        Ok(self.model.jacobian_dot_qd(&q, &qd).as_slice().to_vec())
    }
}
