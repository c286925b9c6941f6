//! Run statistics for Python: the library's step-time tails
//! (`cesmpc_sim::StepTimeTails`).

use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::contiguous;

/// The nearest-rank quantiles `p50`, `p99`, `p999` (99.9 %), `p9999`
/// (99.99 %), the `max` and the `count` of `values` (step times in s, or
/// any values in their unit), as `cargo xtask latency` and the C ABI's
/// `cesmpc_step_time_tails` compute them; NaN for no values.
#[pyfunction]
pub(crate) fn step_time_tails<'py>(
    py: Python<'py>,
    values: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let tails = cesmpc_sim::StepTimeTails::of(&contiguous(&values));
    let out = PyDict::new(py);
    out.set_item("count", tails.count)?;
    for (key, value) in ["p50", "p99", "p999", "p9999", "max"].into_iter().zip(tails.values()) {
        out.set_item(key, value)?;
    }
    Ok(out)
}
