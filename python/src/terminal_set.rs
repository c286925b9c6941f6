//! `cesmpc.TerminalSet`: a dual- or terminal-mode CES-MPC's terminal set,
//! designed once, given to several controllers, saved and loaded.

use cesmpc_scenario::JointSamples;
use numpy::PyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{RecipeParts, joint_reference, matrix};
use crate::to_py;

/// A terminal set `Ω = {δ : δᵀPδ <= 1}` with its local gain `H`, and what
/// it was designed for (period, weights, design, torque limits, reference).
#[pyclass(module = "cesmpc", frozen)]
pub(crate) struct TerminalSet {
    inner: cesmpc_scenario::TerminalSet,
}

impl TerminalSet {
    /// The Rust value.
    pub(crate) fn inner(&self) -> &cesmpc_scenario::TerminalSet {
        &self.inner
    }
}

/// Rows of the file's matrices as a 2-D numpy array (`columns` = `2N`).
fn rows<'py>(py: Python<'py>, rows: &[Vec<f64>], columns: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    matrix(py, rows.concat(), columns)
}

#[pymethods]
impl TerminalSet {
    /// The terminal set the controller of `arm` and `controller` (a dual- or
    /// terminal-mode CES-MPC table) designs over `reference` (a dict of
    /// `L x N` arrays `q`, `qd`, `qdd`): the arguments of `Controller.new`.
    /// Give it to `Controller.new(..., terminal_set=...)` of any controller
    /// with the same weights, design, period and limits, either mode. The
    /// GIL is released while the SDP runs.
    #[staticmethod]
    #[pyo3(signature = (arm, controller, *, reference, sample_period = None, torque_limit = None, plane = None, limits = None))]
    #[allow(clippy::too_many_arguments, reason = "Python's keyword arguments")]
    fn design(
        py: Python<'_>,
        arm: &Bound<'_, PyDict>,
        controller: &Bound<'_, PyDict>,
        reference: &Bound<'_, PyDict>,
        sample_period: Option<f64>,
        torque_limit: Option<&Bound<'_, PyAny>>,
        plane: Option<&Bound<'_, PyDict>>,
        limits: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let parts =
            RecipeParts { arm, controller, name: None, sample_period, torque_limit, plane, guard: None, limits };
        let recipe = parts.recipe()?;
        let (columns, [q, qd, qdd]) = joint_reference(reference)?;
        let samples = JointSamples { columns, q: &q, qd: &qd, qdd: &qdd };
        let inner = py.detach(|| recipe.design_terminal_set(samples)).map_err(to_py)?;
        Ok(Self { inner })
    }

    /// A set from the JSON text of `to_json` (ValueError if it is malformed).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        Ok(Self { inner: cesmpc_scenario::TerminalSet::from_json(text, "<json>").map_err(to_py)? })
    }

    /// A set saved by `save` (ValueError if the file cannot be read or is
    /// malformed).
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| PyValueError::new_err(format!("cannot read {}: {e}", path.display())))?;
        let source = path.display().to_string();
        Ok(Self { inner: cesmpc_scenario::TerminalSet::from_json(&text, &source).map_err(to_py)? })
    }

    /// The set as JSON text (numbers that read back to the same bits).
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// Writes the set to `path` as JSON.
    fn save(&self, path: std::path::PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.inner.to_json())
            .map_err(|e| PyValueError::new_err(format!("cannot write {}: {e}", path.display())))
    }

    /// `P`, `2N x 2N`.
    #[getter]
    fn p<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.inner.p, 2 * self.inner.joints)
    }

    /// `H`, `N x 2N`, rad/s² per unit of `δ`.
    #[getter]
    fn h<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.inner.h, 2 * self.inner.joints)
    }

    /// Number of joints.
    #[getter]
    fn joints(&self) -> usize {
        self.inner.joints
    }

    /// The sampling period it was designed for, s.
    #[getter]
    fn sample_period(&self) -> f64 {
        self.inner.sample_period
    }

    /// The torque limits it holds within, N m.
    #[getter]
    fn torque_limit(&self) -> Vec<f64> {
        self.inner.torque_limit.clone()
    }

    /// Samples of the reference it was designed over.
    #[getter]
    fn reference_samples(&self) -> usize {
        self.inner.reference_samples
    }

    /// A digest of that reference's values (hex).
    #[getter]
    fn reference_digest(&self) -> String {
        self.inner.reference_digest.clone()
    }
}
