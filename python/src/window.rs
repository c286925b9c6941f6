//! The control crate's streamed reference window (`WindowArrays`) for
//! Python: `cesmpc.WindowBuffer` (python/cesmpc/window.py) wraps it.

use numpy::{PyArray2, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::{contiguous, matrix};

/// The last `rows` reference samples pushed, oldest first, as five arrays
/// (`cesmpc_control::WindowArrays`).
#[pyclass(module = "cesmpc._cesmpc")]
pub(crate) struct WindowArrays(cesmpc_control::WindowArrays);

#[pymethods]
impl WindowArrays {
    #[new]
    fn new(rows: usize, joints: usize, task_dimension: usize) -> PyResult<Self> {
        cesmpc_control::WindowArrays::new(rows, joints, task_dimension)
            .map(Self)
            .map_err(|e| PyValueError::new_err(crate::message(&e)))
    }

    /// Appends one sample; ValueError naming a part of the wrong length or
    /// a non-finite value (the buffer is unchanged).
    fn push(
        &mut self,
        q: PyReadonlyArray1<'_, f64>,
        qd: PyReadonlyArray1<'_, f64>,
        qdd: PyReadonlyArray1<'_, f64>,
        position: PyReadonlyArray1<'_, f64>,
        tangent: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<()> {
        let parts = [&q, &qd, &qdd, &position, &tangent].map(contiguous);
        let [q, qd, qdd, position, tangent] = parts.each_ref().map(|p| &**p);
        self.0.push([q, qd, qdd, position, tangent]).map_err(|e| PyValueError::new_err(crate::message(&e)))
    }

    /// The samples held, oldest first: `q`, `qd`, `qdd` (`len x joints`),
    /// `position`, `tangent` (`len x task_dimension`), as new arrays.
    fn arrays<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyArray2<f64>>>> {
        let (n, d) = (self.0.joints(), self.0.task_dimension());
        let widths = [n, n, n, d, d];
        self.0.arrays().iter().zip(widths).map(|(values, width)| matrix(py, values.to_vec(), width)).collect()
    }

    fn __len__(&self) -> usize {
        self.0.len()
    }

    #[getter]
    fn rows(&self) -> usize {
        self.0.rows()
    }

    #[getter]
    fn full(&self) -> bool {
        self.0.is_full()
    }
}
