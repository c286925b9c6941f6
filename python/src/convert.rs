//! Python values as the Rust API takes them: scenario dicts as TOML, the
//! tables of a controller recipe, and the arrays of reference and window
//! dicts.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::to_py;

/// A Python value of a scenario dict as TOML.
pub(crate) fn to_toml(value: &Bound<'_, PyAny>, at: &str) -> PyResult<toml::Value> {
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

/// The `q`, `qd`, `qdd` arrays of a joint-reference dict, each laid out
/// row after row, and their column count.
pub(crate) fn joint_reference(reference: &Bound<'_, PyDict>) -> PyResult<(usize, [Vec<f64>; 3])> {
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
pub(crate) fn window_arrays<'py>(window: &Bound<'py, PyDict>) -> PyResult<[numpy::PyReadonlyArray2<'py, f64>; 5]> {
    sample_arrays(window, "window")
}

/// The five arrays `q`, `qd`, `qdd`, `position`, `tangent` of a dict of
/// reference samples (`what` names it in errors: a window or a reference).
pub(crate) fn sample_arrays<'py>(
    samples: &Bound<'py, PyDict>,
    what: &str,
) -> PyResult<[numpy::PyReadonlyArray2<'py, f64>; 5]> {
    let get = |key| dict_array(samples, what, key, "q, qd, qdd, position, tangent");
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

/// A column or metric name without its unit: the part before ` [`
/// (`contour_rms [m]` is `contour_rms`).
pub(crate) fn short_key(name: &str) -> &str {
    name.split_once(" [").map_or(name, |(short, _)| short)
}

/// A 1-D array's values, borrowed when contiguous, copied otherwise (a
/// strided view such as a column of a 2-D array).
pub(crate) fn contiguous<'a>(v: &'a numpy::PyReadonlyArray1<'_, f64>) -> std::borrow::Cow<'a, [f64]> {
    match v.as_slice() {
        Ok(values) => std::borrow::Cow::Borrowed(values),
        Err(_) => std::borrow::Cow::Owned(v.as_array().iter().copied().collect()),
    }
}

/// The arguments of `Controller.new` and `TerminalSet.design` that make a
/// controller recipe: the scenario schema's tables as dicts.
pub(crate) struct RecipeParts<'a, 'py> {
    pub(crate) arm: &'a Bound<'py, PyDict>,
    pub(crate) controller: &'a Bound<'py, PyDict>,
    pub(crate) name: Option<String>,
    pub(crate) sample_period: Option<f64>,
    pub(crate) torque_limit: Option<&'a Bound<'py, PyAny>>,
    pub(crate) plane: Option<&'a Bound<'py, PyDict>>,
    pub(crate) guard: Option<&'a Bound<'py, PyDict>>,
    pub(crate) limits: Option<&'a Bound<'py, PyDict>>,
}

impl RecipeParts<'_, '_> {
    /// The recipe, parsed (`ValueError` for unknown keys or wrong types).
    pub(crate) fn recipe(self) -> PyResult<cesmpc_scenario::ControllerRecipe> {
        let mut table = toml::Table::new();
        table.insert("arm".into(), to_toml(self.arm.as_any(), "arm")?);
        table.insert("controller".into(), to_toml(self.controller.as_any(), "controller")?);
        if let Some(name) = self.name {
            table.insert("name".into(), toml::Value::String(name));
        }
        if let Some(period) = self.sample_period {
            table.insert("sample_period".into(), toml::Value::Float(period));
        }
        if let Some(limit) = self.torque_limit {
            table.insert("torque_limit".into(), to_toml(limit, "torque_limit")?);
        }
        if let Some(plane) = self.plane {
            table.insert("plane".into(), to_toml(plane.as_any(), "plane")?);
        }
        if let Some(guard) = self.guard {
            table.insert("guard".into(), to_toml(guard.as_any(), "guard")?);
        }
        if let Some(limits) = self.limits {
            table.insert("limits".into(), to_toml(limits.as_any(), "limits")?);
        }
        cesmpc_scenario::ControllerRecipe::from_table(table, "<controller>").map_err(to_py)
    }
}

/// Row-major values as a 2-D numpy array of `columns` columns (the vector
/// handed to numpy, not copied).
pub(crate) fn matrix(py: Python<'_>, values: Vec<f64>, columns: usize) -> PyResult<Bound<'_, numpy::PyArray2<f64>>> {
    use numpy::IntoPyArray;
    let rows = values.len() / columns.max(1);
    let array = numpy::ndarray::Array2::from_shape_vec((rows, columns), values)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(array.into_pyarray(py))
}

/// Puts a reference's arrays into `out` under `q`, `qd`, `qdd` (`L x N`)
/// and `position`, `tangent` (`L x D`): the dict of `Setup.reference()`
/// and `cesmpc.reference`.
pub(crate) fn put_reference(out: &Bound<'_, PyDict>, arrays: cesmpc_scenario::ReferenceArrays) -> PyResult<()> {
    let (n, d) = (arrays.joints, arrays.task_dimension);
    for (key, values, columns) in [
        ("q", arrays.q, n),
        ("qd", arrays.qd, n),
        ("qdd", arrays.qdd, n),
        ("position", arrays.position, d),
        ("tangent", arrays.tangent, d),
    ] {
        out.set_item(key, matrix(out.py(), values, columns)?)?;
    }
    Ok(())
}
