//! `cesmpc.sweep`: a sweep file run on worker threads, its rows as records.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::CesmpcError;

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
pub(crate) fn sweep<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    threads: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    use rayon::prelude::*;
    let sweep = cesmpc_sweep::Sweep::load(&path).map_err(|e| PyValueError::new_err(crate::message(&e)))?;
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
