//! The `cesmpc` Python package's native module (`cesmpc._cesmpc`): scenarios
//! loaded from TOML files, text or dicts, run with the GIL released, their
//! logs as numpy arrays named as the CSV columns and their metrics as dicts
//! (the numbers of `cargo xtask run`). Every error of the Rust API becomes a
//! Python exception: `ValueError` for bad input (the same message), and
//! `cesmpc.CesmpcError` for what fails later (a build or a run).

use std::path::Path;

use cesmpc_scenario::{Robot, RobotSetup, ScenarioError, Setup, SetupVisitor};
use numpy::PyArray1;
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

/// Runs every controller of a setup (any robot).
struct RunAll;

impl SetupVisitor for RunAll {
    type Output = Result<Vec<RunOutput>, ScenarioError>;
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
        Ok(setup
            .run_all()?
            .into_iter()
            .map(|run| {
                let columns = cesmpc_sim::log_columns(&run.log, &setup.reference, &run.metrics);
                (run.name, columns, run.metrics.named_values())
            })
            .collect())
    }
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
    fn run<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let inner = self.inner.clone();
        let runs = py.detach(move || -> Result<Vec<RunOutput>, ScenarioError> {
            let setup: RobotSetup = inner.build()?;
            setup.visit(RunAll)
        });
        let runs = runs.map_err(to_py)?;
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

    fn __repr__(&self) -> String {
        format!("Scenario({:?} from {:?})", self.inner.spec.name, self.inner.source)
    }
}

/// The native module.
#[pymodule]
fn _cesmpc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scenario>()?;
    m.add("CesmpcError", m.py().get_type::<CesmpcError>())?;
    Ok(())
}
