//! Paths, references and metrics from Python: `cesmpc.Path` (a `[path]`
//! table: points, tangents, the exact contour error), `cesmpc.reference`
//! (the joint reference along a path, by the project's inverse kinematics)
//! and `cesmpc.metrics` (the metrics of `cargo xtask run` on any log).

use cesmpc_scenario::{ErasedPath, LogArrays, ReferenceArrays, ReferenceRecipe, log_metrics};
use cesmpc_sim::MetricSettings;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{matrix, put_reference, sample_arrays, short_key, to_toml};
use crate::to_py;

/// A desired path of the scenario schema (docs/scenarios.md, `[path]`).
#[pyclass(module = "cesmpc", frozen)]
pub(crate) struct Path {
    inner: ErasedPath,
}

/// `(distance, s)` of `Path.nearest`, one value per point each.
type DistanceAndParameter<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// The values of a number, a list of numbers or a 1-D array of parameters.
fn parameters(s: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    if let Ok(x) = s.extract::<f64>() {
        return Ok(vec![x]);
    }
    if let Ok(array) = s.extract::<PyReadonlyArray1<'_, f64>>() {
        return Ok(array.as_array().iter().copied().collect());
    }
    s.extract::<Vec<f64>>()
        .map_err(|_| PyValueError::new_err("`s` must be a number, a list of numbers or a 1-D float64 array"))
}

/// The rows of a 2-D float64 array, row after row (any memory layout).
fn rows_of(array: &PyReadonlyArray2<'_, f64>) -> Vec<f64> {
    array.as_array().iter().copied().collect()
}

#[pymethods]
impl Path {
    /// The path of `path`, a `[path]` table as a dict (`shape` and its
    /// keys): planar without `plane`, in space when it is spatial or placed
    /// by `plane`. A two-joint URDF chain's tip is in the plane's
    /// coordinates: give its shape without `plane`.
    #[staticmethod]
    fn new(path: &Bound<'_, PyDict>) -> PyResult<Self> {
        let toml::Value::Table(table) = to_toml(path.as_any(), "path")? else {
            return Err(PyValueError::new_err("path must be a dict"));
        };
        Ok(Self { inner: ErasedPath::from_table(table, "<path>").map_err(to_py)? })
    }

    /// Task dimension: 2 or 3.
    #[getter]
    fn dimension(&self) -> usize {
        self.inner.dimension()
    }

    /// Whether the path is closed (one lap for `s` in `[0, 1]`).
    #[getter]
    fn closed(&self) -> bool {
        self.inner.is_closed()
    }

    /// The points `d(s)`, m, one row per parameter `s` (in `[0, 1]`).
    fn point<'py>(&self, py: Python<'py>, s: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, self.inner.points(&parameters(s)?), self.inner.dimension())
    }

    /// The unit tangents at the parameters `s`, one row each.
    fn tangent<'py>(&self, py: Python<'py>, s: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix(py, self.inner.unit_tangents(&parameters(s)?), self.inner.dimension())
    }

    /// The exact contour error of each row of `points` (`L x D`, m): the
    /// distance to the nearest point of the whole path, m.
    #[pyo3(signature = (points, *, resolution = 4096))]
    fn contour_error<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
        resolution: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(self.nearest(py, points, resolution)?.0)
    }

    /// `(distance, s)` of each row of `points`: the exact contour error (m)
    /// and the parameter of the nearest point of the path. The path is
    /// sampled at `resolution` points first (as `[metrics]
    /// path_resolution`).
    #[pyo3(signature = (points, *, resolution = 4096))]
    fn nearest<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
        resolution: usize,
    ) -> PyResult<DistanceAndParameter<'py>> {
        let d = self.inner.dimension();
        let columns = points.as_array().ncols();
        if columns != d {
            return Err(PyValueError::new_err(format!("points has {columns} columns; the path has {d} coordinates")));
        }
        let values = rows_of(&points);
        let (distance, s) = py.detach(|| self.inner.nearest(&values, resolution)).map_err(to_py)?;
        Ok((PyArray1::from_vec(py, distance), PyArray1::from_vec(py, s)))
    }
}

/// The path of `path`: a `cesmpc.Path` or a `[path]` dict.
fn path_of(path: &Bound<'_, PyAny>) -> PyResult<ErasedPath> {
    if let Ok(path) = path.cast::<Path>() {
        return Ok(path.get().inner.clone());
    }
    let dict = path.cast::<PyDict>().map_err(|_| PyValueError::new_err("path must be a cesmpc.Path or a dict"))?;
    Ok(Path::new(dict)?.inner)
}

/// The joint reference of `arm` along `path` with the time law `timing`
/// (the scenario schema's `[arm]`, `[path]` and `[timing]` tables as
/// dicts), sampled every `sample_period` s over `duration` s and
/// `look_ahead` samples beyond (a controller's `window_len - 1`): a dict of
/// arrays `t` (s), `q`, `qd`, `qdd` (`L x N`: rad, rad/s, rad/s²),
/// `position` and `tangent` (`L x D`: m, unit). The inverse kinematics is a
/// scenario's (the paper's arm on its elbow branch; a URDF chain by damped
/// least squares with the posture term toward `arm["initial"]`, within its
/// joint limits). With `start` (rad per joint) the reference begins with
/// an approach from that posture, at rest, to the path (`approach`: the
/// `[approach]` table's `speed_fraction` and `acceleration`), within the
/// arm's limits and the default margins; then `approach_steps` (an int, the
/// only key that is not an array) tells the path's first row. The GIL is released while it runs.
#[pyfunction]
#[pyo3(signature = (arm, path, timing, *, duration, sample_period = 0.002, look_ahead = 0, singularity_margin = 0.1, start = None, approach = None))]
#[allow(clippy::too_many_arguments, reason = "Python's keyword arguments")]
pub(crate) fn reference<'py>(
    py: Python<'py>,
    arm: &Bound<'py, PyDict>,
    path: &Bound<'py, PyDict>,
    timing: &Bound<'py, PyDict>,
    duration: f64,
    sample_period: f64,
    look_ahead: usize,
    singularity_margin: f64,
    start: Option<&Bound<'py, PyAny>>,
    approach: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut table = toml::Table::new();
    for (key, value) in [("arm", arm), ("path", path), ("timing", timing)] {
        table.insert(key.into(), to_toml(value.as_any(), key)?);
    }
    table.insert("duration".into(), toml::Value::Float(duration));
    table.insert("sample_period".into(), toml::Value::Float(sample_period));
    let look_ahead = i64::try_from(look_ahead).map_err(|_| PyValueError::new_err("look_ahead is too large"))?;
    table.insert("look_ahead".into(), toml::Value::Integer(look_ahead));
    table.insert("singularity_margin".into(), toml::Value::Float(singularity_margin));
    if let Some(start) = start {
        table.insert("start".into(), to_toml(start, "start")?);
    }
    if let Some(approach) = approach {
        table.insert("approach".into(), to_toml(approach.as_any(), "approach")?);
    }
    let recipe = ReferenceRecipe::from_table(table, "<reference>").map_err(to_py)?;
    let arrays = py.detach(|| recipe.build()).map_err(to_py)?;
    let out = PyDict::new(py);
    let times: Vec<f64> = (0..arrays.rows()).map(|k| k as f64 * arrays.period).collect();
    out.set_item("t", PyArray1::from_vec(py, times))?;
    if start.is_some() {
        out.set_item("approach_steps", arrays.approach_steps)?;
    }
    put_reference(&out, arrays)?;
    Ok(out)
}

/// An optional 1-D or 2-D array of `log` as values row after row.
fn optional<T: numpy::Element + Copy>(log: &Bound<'_, PyDict>, key: &str) -> PyResult<Option<Vec<T>>> {
    let Some(value) = log.get_item(key)? else { return Ok(None) };
    let array = value
        .cast_into::<numpy::PyUntypedArray>()
        .map_err(|_| PyValueError::new_err(format!("log `{key}` must be a numpy array")))?;
    let typed = array
        .cast_into::<numpy::PyArrayDyn<T>>()
        .map_err(|_| PyValueError::new_err(format!("log `{key}` has the wrong dtype")))?;
    Ok(Some(typed.readonly().as_array().iter().copied().collect()))
}

/// The metrics of a log recorded anywhere, by name (the columns of `cargo
/// xtask run`'s metrics.csv, units in brackets): `log` a dict of arrays,
/// one row per control step at `t = k sample_period`: `q` (`L x N`, rad)
/// and `position` (`L x D`, the tip, m), and optionally `tau` (`L x N`, the
/// applied torque, N m), `saturated` (`L` bools) and `step_time` (`L`, s);
/// what is missing gives NaN metrics (or no saturation). `reference` is the
/// dict of `cesmpc.reference` (or `Setup.reference()`), at least as long as
/// the log, row `k` at the log's row `k`; `path` a `cesmpc.Path` or a
/// `[path]` dict. `settling_window` (s), `contour_tolerance` (m) and
/// `path_resolution` are those of `[metrics]`. With `short_keys`, the
/// names are without their units (`contour_rms`, not `contour_rms [m]`).
#[pyfunction]
#[pyo3(signature = (log, reference, path, *, sample_period = 0.002, settling_window = 1.0, contour_tolerance = 1e-3, path_resolution = 4096, short_keys = false))]
#[allow(clippy::too_many_arguments, reason = "Python's keyword arguments")]
pub(crate) fn metrics<'py>(
    py: Python<'py>,
    log: &Bound<'py, PyDict>,
    reference: &Bound<'py, PyDict>,
    path: &Bound<'py, PyAny>,
    sample_period: f64,
    settling_window: f64,
    contour_tolerance: f64,
    path_resolution: usize,
    short_keys: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let path = path_of(path)?;
    let [q, qd, qdd, position, tangent] = sample_arrays(reference, "reference")?;
    for (key, array, like) in [("qd", &qd, &q), ("qdd", &qdd, &q), ("tangent", &tangent, &position)] {
        let (shape, expected) = (array.as_array().dim(), like.as_array().dim());
        if shape != expected {
            return Err(PyValueError::new_err(format!("reference `{key}` has shape {shape:?}; it needs {expected:?}")));
        }
    }
    let arrays = ReferenceArrays {
        period: sample_period,
        joints: q.as_array().ncols(),
        task_dimension: position.as_array().ncols(),
        q: rows_of(&q),
        qd: rows_of(&qd),
        qdd: rows_of(&qdd),
        position: rows_of(&position),
        tangent: rows_of(&tangent),
        approach_steps: 0,
    };
    let required = |key: &str| -> PyResult<Vec<f64>> {
        let missing = || PyValueError::new_err(format!("the log has no `{key}` (it needs q and position)"));
        optional::<f64>(log, key)?.ok_or_else(missing)
    };
    let (log_q, log_position) = (required("q")?, required("position")?);
    let (tau, step_time) = (optional::<f64>(log, "tau")?, optional::<f64>(log, "step_time")?);
    let saturated = optional::<bool>(log, "saturated")?;
    let arrays_log = LogArrays {
        q: &log_q,
        position: &log_position,
        tau: tau.as_deref(),
        saturated: saturated.as_deref(),
        step_time: step_time.as_deref(),
    };
    let settings = MetricSettings { settling_window, contour_tolerance, path_resolution };
    let named = py.detach(|| log_metrics(&arrays_log, &arrays, &path, &settings)).map_err(to_py)?;
    let out = PyDict::new(py);
    for (name, value) in &named {
        out.set_item(if short_keys { short_key(name) } else { name }, value)?;
    }
    Ok(out)
}
