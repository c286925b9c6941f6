//! `cesmpc.Scenario` and `cesmpc.Setup`: scenarios loaded, run with the GIL
//! released, and built for stepping their controllers from Python.

use std::path::Path;
use std::sync::Arc;

use cesmpc_scenario::{Robot, RobotSetup, ScenarioError, Setup, SetupVisitor};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::controller::Controller;
use crate::convert::{put_reference, to_toml};
use crate::to_py;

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

/// The reference of a setup as arrays, one row per sample.
struct ReferenceOf;

impl SetupVisitor for ReferenceOf {
    type Output = cesmpc_scenario::ReferenceArrays;
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
        cesmpc_scenario::ReferenceArrays::of(&setup.reference)
    }
}

/// A parsed and validated scenario (the TOML schema of docs/scenarios.md).
#[pyclass(module = "cesmpc", frozen)]
pub(crate) struct Scenario {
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
        self.inner.name()
    }

    /// The controllers' names, in run order.
    #[getter]
    fn controller_names(&self) -> Vec<String> {
        self.inner.controller_names().into_iter().map(str::to_owned).collect()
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

    /// Builds the scenario (models, reference, terminal sets; each
    /// controller is made when `controller(name)` asks for it): for
    /// `reference()` and `controller(name)`.
    fn build(&self, py: Python<'_>) -> PyResult<PySetup> {
        let inner = self.inner.clone();
        let setup = py.detach(move || inner.build()).map_err(to_py)?;
        Ok(PySetup { inner: Arc::new(setup) })
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?} from {:?})", self.inner.name(), self.inner.source)
    }
}

/// A built scenario (`cesmpc.Setup`): the robot's models, the plant
/// settings, the reference and the controllers, ready to step from Python.
#[pyclass(name = "Setup", module = "cesmpc", frozen)]
pub(crate) struct PySetup {
    pub(crate) inner: Arc<RobotSetup>,
}

#[pymethods]
impl PySetup {
    /// The reference the controllers follow, as numpy arrays (one row per
    /// sample of the sampling period): `q`, `qd`, `qdd` (rad, rad/s,
    /// rad/s²), `position` and `tangent` (the desired task-space point, m,
    /// and the path's unit tangent).
    fn reference<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        put_reference(&out, self.inner.visit(ReferenceOf))?;
        Ok(out)
    }

    /// A fresh controller of the scenario by name, for the user's own loop.
    fn controller(&self, name: &str) -> PyResult<Controller> {
        match self.inner.erased_controller(name).map_err(to_py)? {
            Some(inner) => Ok(Controller::of(inner)),
            None => Err(PyValueError::new_err(format!("the scenario has no controller `{name}`"))),
        }
    }
}
