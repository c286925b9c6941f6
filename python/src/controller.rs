//! `cesmpc.Controller`: one controller, from a scenario or a recipe,
//! stepped from the user's own loop.

use std::borrow::Cow;

use cesmpc_scenario::{ErasedController, ErasedStepError, JointSamples, WindowSlices};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{RecipeParts, contiguous, joint_reference, short_key, window_arrays};
use crate::terminal_set::TerminalSet;
use crate::{CesmpcError, to_py};

/// One controller of a built scenario, stepped from the user's loop.
#[pyclass(module = "cesmpc", frozen)]
pub(crate) struct Controller {
    /// Locked per call (Python objects may be shared between threads).
    inner: std::sync::Mutex<Box<dyn ErasedController>>,
}

impl Controller {
    /// The Python object of an erased controller.
    pub(crate) fn of(inner: Box<dyn ErasedController>) -> Self {
        Self { inner: std::sync::Mutex::new(inner) }
    }

    fn inner(&self) -> std::sync::MutexGuard<'_, Box<dyn ErasedController>> {
        // A panic cannot leave the controller half-stepped in a way that
        // matters more than the panic itself; keep using it.
        self.inner.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

#[pymethods]
impl Controller {
    /// A controller for a robot without a scenario, for the user's own loop
    /// (which gives the reference `window` at every step). `arm` is an
    /// `[arm]` table and `controller` a controller table of the scenario
    /// schema (docs/scenarios.md), as dicts; `sample_period` in s,
    /// `torque_limit` in N m (one value or one per joint; a URDF file's
    /// efforts by default), `plane` as `[path.plane]` for a two-joint URDF
    /// chain. The dual and terminal modes design their terminal set over
    /// `reference`, the joint reference the controller will follow: a dict
    /// of `L x N` arrays `q`, `qd`, `qdd` (rad, rad/s, rad/s²). `guard`, a
    /// `[guard]` table as a dict, runs the controller in the guard (a bad
    /// reading or a failed step is replaced, and reported). `terminal_set`,
    /// a `cesmpc.TerminalSet` designed before (or loaded), replaces
    /// `reference`: no SDP runs. `limits`, a `[limits]` table as a dict,
    /// replaces the arm's position and speed limits (and margins, and adds
    /// acceleration and torque-rate limits) the controller keeps (default: the URDF file's, or the two-link arm's
    /// stated ones, with the default margins).
    #[staticmethod]
    #[pyo3(signature = (arm, controller, *, name = None, sample_period = None, torque_limit = None, plane = None, reference = None, guard = None, terminal_set = None, limits = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        arm: &Bound<'_, PyDict>,
        controller: &Bound<'_, PyDict>,
        name: Option<String>,
        sample_period: Option<f64>,
        torque_limit: Option<&Bound<'_, PyAny>>,
        plane: Option<&Bound<'_, PyDict>>,
        reference: Option<&Bound<'_, PyDict>>,
        guard: Option<&Bound<'_, PyDict>>,
        terminal_set: Option<PyRef<'_, TerminalSet>>,
        limits: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let parts = RecipeParts { arm, controller, name, sample_period, torque_limit, plane, guard, limits };
        let recipe = parts.recipe()?;
        if reference.is_some() && terminal_set.is_some() {
            return Err(PyValueError::new_err(
                "give `reference` (to design the terminal set) or `terminal_set` (designed before), not both",
            ));
        }
        let joints = reference.map(joint_reference).transpose()?;
        let samples = joints.as_ref().map(|(columns, [q, qd, qdd])| JointSamples { columns: *columns, q, qd, qdd });
        let set = terminal_set.as_ref().map(|s| s.inner());
        let inner = py.detach(|| recipe.build_erased(samples, set)).map_err(to_py)?;
        Ok(Self::of(inner))
    }

    /// The controller's name.
    #[getter]
    fn name(&self) -> String {
        self.inner().name().to_owned()
    }

    /// Number of joints.
    #[getter]
    fn joints(&self) -> usize {
        self.inner().joints()
    }

    /// Samples of the scenario's reference it follows (its run plus the
    /// horizon); 0 for a controller built by `new`.
    #[getter]
    fn samples(&self) -> usize {
        self.inner().samples()
    }

    /// Reference samples a step reads (`Z + 1` for a horizon `Z`).
    #[getter]
    fn window_len(&self) -> usize {
        self.inner().window_len()
    }

    /// The torque for sample `k` (time `k T`) from the measured joint
    /// position `q` (rad) and velocity `qd` (rad/s), as
    /// `(torque, report)`: a numpy array in N m and the step report as a
    /// dict named as the CSV log's report columns. The reference window is
    /// the scenario's at `k`, or `window`: a dict of arrays `q`, `qd`,
    /// `qdd` (`L x N`; rad, rad/s, rad/s²), `position` and `tangent`
    /// (`L x D`; m, unit), row 0 at time `k T`, `window_len` rows; fewer
    /// rows are a `ValueError` unless `hold_last` is true (the trajectory
    /// stops at the last row, which is repeated). Call it once per sample, in
    /// order: a predictive controller warm-starts from its last step.
    /// A non-finite reading is a `ValueError` from a plain controller; a
    /// guarded one (a scenario with `[guard]`) replaces it and says so in
    /// the report. With `short_keys`, the report's keys are the names
    /// without their units (`qp_status`, not `qp_status [0 optimal, ...]`).
    #[pyo3(signature = (k, q, qd, window = None, *, hold_last = false, short_keys = false))]
    #[allow(clippy::too_many_arguments, reason = "Python's keyword arguments")]
    fn step<'py>(
        &self,
        py: Python<'py>,
        k: usize,
        q: PyReadonlyArray1<'py, f64>,
        qd: PyReadonlyArray1<'py, f64>,
        window: Option<&Bound<'py, PyDict>>,
        hold_last: bool,
        short_keys: bool,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let mut inner = self.inner();
        let arrays = window.map(window_arrays).transpose()?;
        // Copied row after row only where numpy's layout is another.
        let rows = arrays.as_ref().map(|a| {
            a.each_ref().map(|array| {
                // ndarray's `to_slice` is row after row or `None`
                // (numpy's also takes a column-major array as it lies).
                let view = array.as_array();
                match view.to_slice() {
                    Some(values) => Cow::Borrowed(values),
                    None => Cow::Owned(view.iter().copied().collect()),
                }
            })
        });
        let window = match (&arrays, &rows) {
            (Some(arrays), Some(rows)) => Some(window_slices(&**inner, arrays, rows, hold_last)?),
            _ => None,
        };
        let mut torque = vec![0.0; inner.joints()];
        let (q, qd) = (contiguous(&q), contiguous(&qd));
        let report = match inner.step(k, &q, &qd, window.as_ref(), &mut torque) {
            Ok(report) => report.record(inner.report_fields()),
            Err(ErasedStepError::Input(e)) => return Err(PyValueError::new_err(crate::message(&e))),
            Err(ErasedStepError::Controller(e)) => return Err(CesmpcError::new_err(crate::message(&e))),
        };
        let dict = PyDict::new(py);
        for (k, v) in report {
            dict.set_item(if short_keys { short_key(k) } else { k }, v)?;
        }
        Ok((PyArray1::from_vec(py, torque), dict))
    }
}

/// The window of `arrays` (`q`, `qd`, `qdd`, `position`, `tangent`) and
/// their row-major values `rows` as slices, its shapes checked against the
/// controller's joints and task dimension.
fn window_slices<'a>(
    controller: &dyn ErasedController,
    arrays: &[numpy::PyReadonlyArray2<'_, f64>; 5],
    rows: &'a [Cow<'_, [f64]>; 5],
    hold_last: bool,
) -> PyResult<WindowSlices<'a>> {
    let (n, d) = (controller.joints(), controller.task_dimension());
    let samples = arrays[0].as_array().nrows();
    for ((what, array), cols) in ["q", "qd", "qdd", "position", "tangent"].iter().zip(arrays).zip([n, n, n, d, d]) {
        let shape = array.as_array().dim();
        if samples > 0 && shape != (samples, cols) {
            return Err(PyValueError::new_err(format!(
                "window {what} has shape {shape:?}; it needs ({samples}, {cols}) ({samples} samples of the window's q)"
            )));
        }
    }
    let [q, qd, qdd, position, tangent] = rows;
    Ok(WindowSlices { rows: samples, q, qd, qdd, position, tangent, hold_last })
}
