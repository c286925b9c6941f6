//! The `cesmpc` Python package's native module (`cesmpc._cesmpc`): scenarios
//! loaded from TOML files, text or dicts, run with the GIL released, their
//! logs as numpy arrays named as the CSV columns and their metrics as dicts
//! (the numbers of `cargo xtask run`); a built scenario's controllers,
//! stepped from the user's own loop with numpy arrays; sweeps. Every error
//! of the Rust API becomes a Python exception: `ValueError` for bad input
//! (the same message), and `cesmpc.CesmpcError` for what fails later (a
//! build, a run or a step).

use std::path::Path;
use std::sync::Arc;

use cesmpc_control::{ControllerError, JointState, Reference};
use cesmpc_model::Vector;
use cesmpc_scenario::{
    BoxedController, ControllerVisitor, JointSamples, Robot, RobotSetup, ScenarioError, Setup, SetupVisitor,
};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

create_exception!(cesmpc, CesmpcError, PyException, "A scenario that cannot be built or run.");

/// Bad input (unreadable, unparsable or invalid scenarios) is a
/// `ValueError`; a scenario that is valid but cannot be built is a
/// `CesmpcError`. The message is the Rust error's.
fn to_py(e: ScenarioError) -> PyErr {
    match e {
        ScenarioError::Build { .. } => CesmpcError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A Python value of a scenario dict as TOML.
fn to_toml(value: &Bound<'_, PyAny>, at: &str) -> PyResult<toml::Value> {
    if value.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(value.extract()?));
    }
    if value.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(value.extract()?));
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(value.extract()?));
    }
    if value.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(value.extract()?));
    }
    if let Ok(dict) = value.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in dict.iter() {
            let key: String =
                k.extract().map_err(|_| PyValueError::new_err(format!("{at}: keys must be strings, not {k}")))?;
            let inner = if at.is_empty() { key.clone() } else { format!("{at}.{key}") };
            table.insert(key, to_toml(&v, &inner)?);
        }
        return Ok(toml::Value::Table(table));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = value.try_iter()?.collect::<PyResult<_>>()?;
        return items
            .iter()
            .enumerate()
            .map(|(i, v)| to_toml(v, &format!("{at}[{i}]")))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array);
    }
    // numpy scalars and arrays: as floats or lists of them.
    if let Ok(list) = value.call_method0("tolist") {
        return to_toml(&list, at);
    }
    Err(PyValueError::new_err(format!(
        "{at}: a scenario value must be a bool, number, string, list or dict, not {}",
        value.get_type()
    )))
}

/// One controller's run: name, the log's columns, the metrics.
type RunOutput = (String, Vec<cesmpc_sim::LogColumn>, Vec<(String, f64)>);

/// Why a run stopped: the scenario's error, or the progress callback's.
enum RunError {
    Scenario(ScenarioError),
    Callback(PyErr),
}

/// Runs every controller of a setup (any robot), one after the other,
/// calling `progress(done, total, name)` after each.
struct RunAll<'a> {
    progress: Option<&'a Py<PyAny>>,
}

impl SetupVisitor for RunAll<'_> {
    type Output = Result<Vec<RunOutput>, RunError>;
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
        let mut out = Vec::new();
        setup.run_each(|done, total, run| {
            if let Some(callback) = self.progress {
                Python::attach(|py| callback.call1(py, (done, total, run.name.as_str())))
                    .map_err(RunError::Callback)?;
            }
            let columns = cesmpc_sim::log_columns(&run.log, &setup.reference, &run.metrics);
            out.push((run.name, columns, run.metrics.named_values()));
            Ok::<(), RunError>(())
        })?;
        Ok(out)
    }
}

impl From<ScenarioError> for RunError {
    fn from(e: ScenarioError) -> Self {
        Self::Scenario(e)
    }
}

/// A controller of a built scenario with its own copy of the scenario's
/// reference, its joint count and task dimension erased.
trait ErasedController: Send {
    fn name(&self) -> &str;
    fn joints(&self) -> usize;
    fn samples(&self) -> usize;
    fn window_len(&self) -> usize;
    /// The torque and the report's `(column, value)` pairs for sample `k`,
    /// with the window of the scenario's reference at `k`, or `window`.
    fn step(
        &mut self,
        k: usize,
        q: &[f64],
        qd: &[f64],
        window: Option<&WindowArrays<'_>>,
    ) -> Result<StepOutput, StepError>;
}

/// A reference window given from Python: `L` rows of `q`, `qd`, `qdd`
/// (`L x N`) and `position`, `tangent` (`L x D`).
struct WindowArrays<'a> {
    q: numpy::ndarray::ArrayView2<'a, f64>,
    qd: numpy::ndarray::ArrayView2<'a, f64>,
    qdd: numpy::ndarray::ArrayView2<'a, f64>,
    position: numpy::ndarray::ArrayView2<'a, f64>,
    tangent: numpy::ndarray::ArrayView2<'a, f64>,
}

/// A step's torque (N m) and its report as `(column, value)` pairs.
type StepOutput = (Vec<f64>, Vec<(&'static str, f64)>);

/// Why a step gave no torque.
enum StepError {
    /// Bad input from Python (a `ValueError`).
    Input(String),
    /// The controller failed (a `CesmpcError`).
    Controller(ControllerError),
}

struct Typed<const N: usize, const D: usize> {
    controller: BoxedController<N, D>,
    /// The scenario's reference; `None` for a controller built from a
    /// recipe, whose windows the user gives.
    reference: Option<Arc<Reference<N, D>>>,
    window_len: usize,
    /// The samples of a window given from Python (reused: no allocation
    /// once it has held a full window).
    scratch: Vec<cesmpc_control::ReferenceSample<N, D>>,
}

impl<const N: usize, const D: usize> Typed<N, D> {
    /// Fills `scratch` from a window given from Python, checking shapes.
    fn fill(&mut self, w: &WindowArrays<'_>) -> Result<(), StepError> {
        let rows = w.q.nrows();
        if rows == 0 {
            return Err(StepError::Input("the window needs at least one sample".into()));
        }
        for (what, a, cols) in [
            ("q", &w.q, N),
            ("qd", &w.qd, N),
            ("qdd", &w.qdd, N),
            ("position", &w.position, D),
            ("tangent", &w.tangent, D),
        ] {
            if a.dim() != (rows, cols) {
                return Err(StepError::Input(format!(
                    "window {what} has shape {:?}; it needs ({rows}, {cols}) ({rows} samples of the window's q)",
                    a.dim()
                )));
            }
        }
        self.scratch.clear();
        for r in 0..rows {
            self.scratch.push(cesmpc_control::ReferenceSample {
                q: Vector::<N>::from_fn(|i, _| w.q[[r, i]]),
                qd: Vector::<N>::from_fn(|i, _| w.qd[[r, i]]),
                qdd: Vector::<N>::from_fn(|i, _| w.qdd[[r, i]]),
                position: nalgebra::SVector::<f64, D>::from_fn(|i, _| w.position[[r, i]]),
                tangent: nalgebra::SVector::<f64, D>::from_fn(|i, _| w.tangent[[r, i]]),
            });
        }
        Ok(())
    }
}

impl<const N: usize, const D: usize> ErasedController for Typed<N, D> {
    fn name(&self) -> &str {
        self.controller.name()
    }
    fn joints(&self) -> usize {
        N
    }
    fn samples(&self) -> usize {
        self.reference.as_ref().map_or(0, |r| r.len())
    }
    fn window_len(&self) -> usize {
        self.window_len
    }
    fn step(
        &mut self,
        k: usize,
        q: &[f64],
        qd: &[f64],
        given: Option<&WindowArrays<'_>>,
    ) -> Result<StepOutput, StepError> {
        // Non-finite readings are the controller's to judge: a plain
        // controller refuses them (a ValueError), a guarded one replaces them.
        for (what, v) in [("q", q), ("qd", qd)] {
            if v.len() != N {
                return Err(StepError::Input(format!("{what} has {} entries; the arm has {N} joints", v.len())));
            }
        }
        let state = JointState { q: Vector::<N>::from_column_slice(q), qd: Vector::<N>::from_column_slice(qd) };
        let step = match given {
            Some(w) => {
                self.fill(w)?;
                let window = cesmpc_control::ReferenceWindow::new(&self.scratch)
                    .map_err(|e| StepError::Input(format!("window: {e}")))?;
                self.controller.step(k, &state, &window)
            }
            None => {
                let Some(reference) = &self.reference else {
                    return Err(StepError::Input(
                        "a controller built without a scenario has no reference of its own: give `window`".into(),
                    ));
                };
                if k >= reference.len() {
                    return Err(StepError::Input(format!(
                        "sample {k} is past the reference's {} samples",
                        reference.len()
                    )));
                }
                self.controller.step(k, &state, &reference.window(k, self.window_len))
            }
        }
        .map_err(|e| match e {
            ControllerError::InvalidInput(e) => StepError::Input(e.to_string()),
            other => StepError::Controller(other),
        })?;
        let report = step.report.record(self.controller.report_fields());
        Ok((step.torque.as_slice().to_vec(), report))
    }
}

/// Builds one controller of a setup by name, with the setup's reference.
struct BuildController<'a> {
    name: &'a str,
}

impl SetupVisitor for BuildController<'_> {
    type Output = Result<Option<Box<dyn ErasedController>>, ScenarioError>;
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
        let reference = Arc::new(setup.reference.clone());
        Ok(setup.controllers()?.into_iter().find(|c| c.name() == self.name).map(|c| erased(c, Some(reference))))
    }
}

/// A typed controller behind the erased interface.
fn erased<const N: usize, const D: usize>(
    controller: BoxedController<N, D>,
    reference: Option<Arc<Reference<N, D>>>,
) -> Box<dyn ErasedController> {
    let window_len = controller.window_len();
    let scratch = Vec::with_capacity(window_len);
    Box::new(Typed { controller, reference, window_len, scratch })
}

/// Erases a controller built from a recipe (it has no reference).
struct FromRecipe;

impl ControllerVisitor for FromRecipe {
    type Output = Box<dyn ErasedController>;
    fn visit<const N: usize, const D: usize>(self, controller: BoxedController<N, D>) -> Self::Output {
        erased::<N, D>(controller, None)
    }
}

/// The reference of a setup as arrays: `(q, qd, qdd, position, tangent)`,
/// one row per sample.
struct ReferenceArrays;

impl SetupVisitor for ReferenceArrays {
    type Output = [Vec<Vec<f64>>; 5];
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
        let rows = |f: &dyn Fn(&cesmpc_control::ReferenceSample<N, D>) -> Vec<f64>| {
            setup.reference.samples().iter().map(f).collect::<Vec<_>>()
        };
        [
            rows(&|s| s.q.as_slice().to_vec()),
            rows(&|s| s.qd.as_slice().to_vec()),
            rows(&|s| s.qdd.as_slice().to_vec()),
            rows(&|s| s.position.as_slice().to_vec()),
            rows(&|s| s.tangent.as_slice().to_vec()),
        ]
    }
}

/// A built scenario (`cesmpc.Setup`): the robot's models, the plant
/// settings, the reference and the controllers, ready to step from Python.
#[pyclass(name = "Setup", module = "cesmpc", frozen)]
struct PySetup {
    inner: Arc<RobotSetup>,
}

#[pymethods]
impl PySetup {
    /// The reference the controllers follow, as numpy arrays (one row per
    /// sample of the sampling period): `q`, `qd`, `qdd` (rad, rad/s,
    /// rad/s²), `position` and `tangent` (the desired task-space point, m,
    /// and the path's unit tangent).
    fn reference<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let arrays = self.inner.visit(ReferenceArrays);
        let out = PyDict::new(py);
        for (key, rows) in ["q", "qd", "qdd", "position", "tangent"].into_iter().zip(arrays) {
            out.set_item(key, PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))?)?;
        }
        Ok(out)
    }

    /// A fresh controller of the scenario by name, for the user's own loop.
    fn controller(&self, name: &str) -> PyResult<Controller> {
        match self.inner.visit(BuildController { name }).map_err(to_py)? {
            Some(inner) => Ok(Controller { inner: std::sync::Mutex::new(inner) }),
            None => Err(PyValueError::new_err(format!("the scenario has no controller `{name}`"))),
        }
    }
}

/// One controller of a built scenario, stepped from the user's loop.
#[pyclass(module = "cesmpc", frozen)]
struct Controller {
    /// Locked per call (Python objects may be shared between threads).
    inner: std::sync::Mutex<Box<dyn ErasedController>>,
}

impl Controller {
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
    /// of `L x N` arrays `q`, `qd`, `qdd` (rad, rad/s, rad/s²).
    #[staticmethod]
    #[pyo3(signature = (arm, controller, *, name = None, sample_period = None, torque_limit = None, plane = None, reference = None))]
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
    ) -> PyResult<Self> {
        let mut table = toml::Table::new();
        table.insert("arm".into(), to_toml(arm.as_any(), "arm")?);
        table.insert("controller".into(), to_toml(controller.as_any(), "controller")?);
        if let Some(name) = name {
            table.insert("name".into(), toml::Value::String(name));
        }
        if let Some(period) = sample_period {
            table.insert("sample_period".into(), toml::Value::Float(period));
        }
        if let Some(limit) = torque_limit {
            table.insert("torque_limit".into(), to_toml(limit, "torque_limit")?);
        }
        if let Some(plane) = plane {
            table.insert("plane".into(), to_toml(plane.as_any(), "plane")?);
        }
        let recipe = cesmpc_scenario::ControllerRecipe::from_table(table, "<controller>").map_err(to_py)?;
        let joints = reference.map(joint_reference).transpose()?;
        let samples = joints.as_ref().map(|(columns, [q, qd, qdd])| JointSamples { columns: *columns, q, qd, qdd });
        let inner = py.detach(|| recipe.build(samples, FromRecipe)).map_err(to_py)?;
        Ok(Self { inner: std::sync::Mutex::new(inner) })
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
    /// (`L x D`; m, unit), row 0 at time `k T` (a window shorter than
    /// `window_len` holds its last row). Call it once per sample, in
    /// order: a predictive controller warm-starts from its last step.
    /// A non-finite reading is a `ValueError` from a plain controller; a
    /// guarded one (a scenario with `[guard]`) replaces it and says so in
    /// the report.
    #[pyo3(signature = (k, q, qd, window = None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        k: usize,
        q: PyReadonlyArray1<'py, f64>,
        qd: PyReadonlyArray1<'py, f64>,
        window: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let arrays = window.map(window_arrays).transpose()?;
        let views = arrays.as_ref().map(|a| WindowArrays {
            q: a[0].as_array(),
            qd: a[1].as_array(),
            qdd: a[2].as_array(),
            position: a[3].as_array(),
            tangent: a[4].as_array(),
        });
        let (torque, report) = match self.inner().step(k, q.as_slice()?, qd.as_slice()?, views.as_ref()) {
            Ok(out) => out,
            Err(StepError::Input(message)) => return Err(PyValueError::new_err(message)),
            Err(StepError::Controller(e)) => return Err(CesmpcError::new_err(e.to_string())),
        };
        let dict = PyDict::new(py);
        for (k, v) in report {
            dict.set_item(k, v)?;
        }
        Ok((PyArray1::from_vec(py, torque), dict))
    }
}

/// The `q`, `qd`, `qdd` arrays of a joint-reference dict, each laid out
/// row after row, and their column count.
fn joint_reference(reference: &Bound<'_, PyDict>) -> PyResult<(usize, [Vec<f64>; 3])> {
    let get = |key| dict_array(reference, "reference", key, "q, qd, qdd");
    let [q, qd, qdd] = [get("q")?, get("qd")?, get("qdd")?];
    let (q, qd, qdd) = (q.as_array(), qd.as_array(), qdd.as_array());
    for (key, a) in [("qd", &qd), ("qdd", &qdd)] {
        if a.dim() != q.dim() {
            return Err(PyValueError::new_err(format!(
                "reference `{key}` has shape {:?}; it needs the shape of `q`, {:?}",
                a.dim(),
                q.dim()
            )));
        }
    }
    let flat = |a: &numpy::ndarray::ArrayView2<'_, f64>| a.iter().copied().collect::<Vec<f64>>();
    Ok((q.ncols(), [flat(&q), flat(&qd), flat(&qdd)]))
}

/// The five arrays of a window dict, by key.
fn window_arrays<'py>(window: &Bound<'py, PyDict>) -> PyResult<[numpy::PyReadonlyArray2<'py, f64>; 5]> {
    let get = |key| dict_array(window, "window", key, "q, qd, qdd, position, tangent");
    Ok([get("q")?, get("qd")?, get("qdd")?, get("position")?, get("tangent")?])
}

/// The 2-D float64 array under `key` of the dict `what` (which `needs`
/// these keys), or a `ValueError` that says which is missing or wrong.
fn dict_array<'py>(
    dict: &Bound<'py, PyDict>,
    what: &str,
    key: &str,
    needs: &str,
) -> PyResult<numpy::PyReadonlyArray2<'py, f64>> {
    let value = dict
        .get_item(key)?
        .ok_or_else(|| PyValueError::new_err(format!("the {what} has no `{key}` (it needs {needs})")))?;
    value.extract().map_err(|_| PyValueError::new_err(format!("{what} `{key}` must be a 2-D float64 array")))
}

/// A parsed and validated scenario (the TOML schema of docs/scenarios.md).
#[pyclass(module = "cesmpc", frozen)]
struct Scenario {
    inner: cesmpc_scenario::Scenario,
}

#[pymethods]
impl Scenario {
    /// Reads, parses and validates a scenario file.
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        cesmpc_scenario::Scenario::load(Path::new(&path)).map(|inner| Self { inner }).map_err(to_py)
    }

    /// Parses and validates scenario text; `source` names it in errors.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_toml(text: &str, source: &str) -> PyResult<Self> {
        cesmpc_scenario::Scenario::from_toml(text, source).map(|inner| Self { inner }).map_err(to_py)
    }

    /// A scenario given as a dict with the TOML schema (nested dicts for
    /// tables, lists for arrays).
    #[staticmethod]
    #[pyo3(signature = (scenario, source = "<dict>"))]
    fn from_dict(scenario: &Bound<'_, PyDict>, source: &str) -> PyResult<Self> {
        let toml::Value::Table(table) = to_toml(scenario.as_any(), "")? else {
            return Err(PyValueError::new_err("a scenario is a dict"));
        };
        cesmpc_scenario::Scenario::from_table(table, source).map(|inner| Self { inner }).map_err(to_py)
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.spec.name
    }

    /// The controllers' names, in run order.
    #[getter]
    fn controller_names(&self) -> Vec<String> {
        self.inner.spec.controller.0.iter().map(|(name, _)| name.clone()).collect()
    }

    /// Builds and runs every controller (with the GIL released): a dict
    /// from controller name to `{"log": {column: numpy array}, "metrics":
    /// {name: float}}`. Columns and metrics are named as in the CSV logs
    /// and `metrics.csv` of `cargo xtask run`, with their SI units in
    /// brackets (step times in µs in the log, in s in the metrics).
    /// `progress(done, total, name)` is called after each controller; an
    /// exception it raises stops the run and is raised here.
    #[pyo3(signature = (progress = None))]
    fn run<'py>(&self, py: Python<'py>, progress: Option<Py<PyAny>>) -> PyResult<Bound<'py, PyDict>> {
        let inner = self.inner.clone();
        let runs = py.detach(move || -> Result<Vec<RunOutput>, RunError> {
            let setup: RobotSetup = inner.build().map_err(RunError::Scenario)?;
            setup.visit(RunAll { progress: progress.as_ref() })
        });
        let runs = match runs {
            Ok(runs) => runs,
            Err(RunError::Scenario(e)) => return Err(to_py(e)),
            Err(RunError::Callback(e)) => return Err(e),
        };
        let out = PyDict::new(py);
        for (name, columns, metrics) in runs {
            let log = PyDict::new(py);
            for column in columns {
                log.set_item(column.name, PyArray1::from_vec(py, column.values))?;
            }
            let values = PyDict::new(py);
            for (k, v) in metrics {
                values.set_item(k, v)?;
            }
            let run = PyDict::new(py);
            run.set_item("log", log)?;
            run.set_item("metrics", values)?;
            out.set_item(name, run)?;
        }
        Ok(out)
    }

    /// Builds the scenario (models, reference, terminal sets, every
    /// controller once): for `reference()` and `controller(name)`.
    fn build(&self, py: Python<'_>) -> PyResult<PySetup> {
        let inner = self.inner.clone();
        let setup = py.detach(move || inner.build()).map_err(to_py)?;
        Ok(PySetup { inner: Arc::new(setup) })
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?} from {:?})", self.inner.spec.name, self.inner.source)
    }
}

/// Runs a sweep file (docs/sweeps.md) on `threads` worker threads (all
/// cores when `None`) with the GIL released, and returns its results as
/// records: one dict per row of `results.csv` (`cargo xtask sweep`), with
/// the same keys, in point order; `point` is an int, the controller,
/// status and message strings, every other value a float (NaN where the
/// CSV is empty). `progress(done, total)` is called after each point, from a
/// worker thread (with the GIL); an exception it raises stops the sweep and
/// is raised here.
#[pyfunction]
#[pyo3(signature = (path, threads = None, progress = None))]
fn sweep<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    threads: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    use rayon::prelude::*;
    let sweep = cesmpc_sweep::Sweep::load(&path).map_err(|e| PyValueError::new_err(e.to_string()))?;
    if threads == Some(0) {
        return Err(PyValueError::new_err("threads must be at least 1"));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| CesmpcError::new_err(format!("cannot start the thread pool: {e}")))?;
    let total = sweep.points.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let rows: Result<Vec<Vec<Vec<String>>>, PyErr> = py.detach(|| {
        pool.install(|| {
            sweep
                .points
                .par_iter()
                .map(|point| {
                    let rows = cesmpc_sweep::run_point(&sweep, point);
                    let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    if let Some(callback) = &progress {
                        Python::attach(|py| callback.call1(py, (n, total)))?;
                    }
                    Ok(rows)
                })
                .collect()
        })
    });
    let header = cesmpc_sweep::header(&sweep);
    let text_columns = ["controller", "status", "message"];
    let mut records = Vec::new();
    for row in rows?.into_iter().flatten() {
        let record = PyDict::new(py);
        for (key, value) in header.iter().zip(&row) {
            if text_columns.contains(&key.as_str()) {
                record.set_item(key, value)?;
            } else if key == "point" {
                record.set_item(key, value.parse::<usize>().map_err(|e| CesmpcError::new_err(e.to_string()))?)?;
            } else {
                record.set_item(key, value.parse::<f64>().unwrap_or(f64::NAN))?;
            }
        }
        records.push(record);
    }
    Ok(records)
}

/// The native module.
#[pymodule]
fn _cesmpc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scenario>()?;
    m.add_class::<PySetup>()?;
    m.add_class::<Controller>()?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add("CesmpcError", m.py().get_type::<CesmpcError>())?;
    Ok(())
}
