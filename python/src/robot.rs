//! `cesmpc.Robot`: a robot model (the paper's arm or a URDF chain) from
//! Python: its dynamics and kinematics with numpy arrays, the numbers of the
//! Rust model bit for bit.

use cesmpc_scenario::spec::{ArmSpec, PlaneSpec};
use cesmpc_scenario::{ErasedRobot, ErasedRobotError};
use std::borrow::Cow;

use numpy::{PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::Deserialize;

use crate::convert::{contiguous, matrix, to_toml};
use crate::{CesmpcError, to_py};

/// A robot model: mass matrix, Coriolis matrix, gravity, inverse and
/// forward dynamics, tip position, Jacobian, in SI units.
#[pyclass(module = "cesmpc", frozen)]
pub(crate) struct Robot {
    inner: Box<dyn ErasedRobot>,
}

/// A joint array as a slice (borrowed; copied when not contiguous).
fn values<'a>(v: &'a PyReadonlyArray1<'_, f64>) -> Cow<'a, [f64]> {
    contiguous(v)
}

fn to_err(e: ErasedRobotError) -> PyErr {
    match e {
        ErasedRobotError::Input(e) => PyValueError::new_err(crate::message(&e)),
        ErasedRobotError::Model(e) => CesmpcError::new_err(crate::message(&e)),
    }
}

impl Robot {
    /// The values as a numpy array (the vector's memory handed over, not copied).
    fn vector<'py>(py: Python<'py>, v: Result<Vec<f64>, ErasedRobotError>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_vec(py, v.map_err(to_err)?))
    }

    /// Row-major values as a 2-D numpy array of `columns` columns (not copied).
    fn matrix<'py>(
        py: Python<'py>,
        v: Result<Vec<f64>, ErasedRobotError>,
        columns: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, v.map_err(to_err)?, columns)
    }
}

#[pymethods]
impl Robot {
    /// The robot of `arm`, the scenario schema's `[arm]` table as a dict:
    /// the paper's arm (`cesmpc.PAPER_ARM`) or `{"model": "urdf", "file":
    /// ..., "base": ..., "tip": ...}` (and optionally `gravity`). A
    /// two-joint URDF chain moves in `plane` (a `[path.plane]` dict), in
    /// whose coordinates its tip position is given.
    #[staticmethod]
    #[pyo3(signature = (arm, *, plane = None))]
    fn new(arm: &Bound<'_, PyDict>, plane: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let arm = ArmSpec::deserialize(to_toml(arm.as_any(), "arm")?)
            .map_err(|e| PyValueError::new_err(format!("arm: {e}")))?;
        let plane = plane
            .map(|p| {
                let table = to_toml(p.as_any(), "plane")?;
                PlaneSpec::deserialize(table).map_err(|e| PyValueError::new_err(format!("plane: {e}")))
            })
            .transpose()?;
        let inner = cesmpc_scenario::erased_robot(&arm, plane.as_ref(), "<arm>").map_err(to_py)?;
        Ok(Self { inner })
    }

    /// Number of joints.
    #[getter]
    fn joints(&self) -> usize {
        self.inner.joints()
    }

    /// Task dimension: 2 (a planar tip position) or 3.
    #[getter]
    fn task_dimension(&self) -> usize {
        self.inner.task_dimension()
    }

    /// Names of the moving joints, from the base.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner.joint_names().to_vec()
    }

    /// Torque limits, N m (a URDF file's efforts); `None` for the paper's arm.
    #[getter]
    fn torque_limits(&self) -> Option<Vec<f64>> {
        self.inner.torque_limits().map(<[f64]>::to_vec)
    }

    /// `(lower, upper)` position limits per joint, rad (infinite for a
    /// continuous joint); `None` for the paper's arm.
    #[getter]
    fn position_limits(&self) -> Option<Vec<(f64, f64)>> {
        self.inner.position_limits().map(<[(f64, f64)]>::to_vec)
    }

    /// `M(q)`, an `N x N` array.
    fn mass_matrix<'py>(&self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Self::matrix(py, self.inner.mass_matrix(&values(&q)), self.inner.joints())
    }

    /// `C(q, q')`, an `N x N` array (`M' - 2C` skew-symmetric).
    fn coriolis_matrix<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        qd: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Self::matrix(py, self.inner.coriolis_matrix(&values(&q), &values(&qd)), self.inner.joints())
    }

    /// `G(q)`, N m.
    fn gravity<'py>(&self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Self::vector(py, self.inner.gravity(&values(&q)))
    }

    /// `τ = M(q) q'' + C(q, q') q' + G(q)`, N m (recursive Newton-Euler for
    /// a URDF chain).
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        qd: PyReadonlyArray1<'py, f64>,
        qdd: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Self::vector(py, self.inner.inverse_dynamics(&values(&q), &values(&qd), &values(&qdd)))
    }

    /// `q'' = M(q)⁻¹ (τ - C(q, q') q' - G(q))`, rad/s².
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        qd: PyReadonlyArray1<'py, f64>,
        tau: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Self::vector(py, self.inner.forward_dynamics(&values(&q), &values(&qd), &values(&tau)))
    }

    /// The tip position, m (in the plane's coordinates for a planar task).
    fn position<'py>(&self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Self::vector(py, self.inner.position(&values(&q)))
    }

    /// The position Jacobian `J(q)`, a `D x N` array.
    fn jacobian<'py>(&self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Self::matrix(py, self.inner.jacobian(&values(&q)), self.inner.joints())
    }

    /// `J'(q, q') q'`, m/s².
    fn jacobian_dot_qd<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'py, f64>,
        qd: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Self::vector(py, self.inner.jacobian_dot_qd(&values(&q), &values(&qd)))
    }
}
