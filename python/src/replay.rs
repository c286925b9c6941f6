//! `cesmpc._cesmpc._replay_page`: the 3-D replay of runs logged in memory, as one
//! self-contained HTML page (the replay of report.html).

use cesmpc_scenario::{Robot, Setup, SetupVisitor};
use numpy::PyReadonlyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::contiguous;
use crate::scenario::PySetup;

/// A run as Python hands it over: name, `t` (s), `q` and `qd` flattened row
/// by row (rad, rad/s), and the exact contour error (m) if the log has it.
type RunArrays<'py> = (
    String,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    PyReadonlyArray1<'py, f64>,
    Option<PyReadonlyArray1<'py, f64>>,
);

/// The page of a setup (any robot) and its runs.
struct Page<'a> {
    title: &'a str,
    runs: &'a [cesmpc_replay::Run],
}

impl SetupVisitor for Page<'_> {
    type Output = Result<String, cesmpc_replay::ReplayError>;
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
        cesmpc_replay::page(self.title, setup, self.runs)
    }
}

/// The replay page of `runs` on `setup`'s arm, path and limits, each run in
/// its controller's colour; a run without contour errors is measured
/// against the setup's path (the exact error of the metrics). Built with
/// the GIL released.
#[pyfunction]
#[pyo3(name = "_replay_page")]
pub(crate) fn replay_page(py: Python<'_>, setup: &PySetup, runs: Vec<RunArrays<'_>>, title: &str) -> PyResult<String> {
    let runs: Vec<cesmpc_replay::Run> = runs
        .iter()
        .map(|(name, t, q, qd, error)| cesmpc_replay::Run {
            name: name.clone(),
            color: cesmpc_replay::controller_color(name),
            t: contiguous(t).into_owned(),
            q: contiguous(q).into_owned(),
            qd: contiguous(qd).into_owned(),
            contour_error: error.as_ref().map(|e| contiguous(e).into_owned()),
        })
        .collect();
    let setup = setup.inner.clone();
    py.detach(|| setup.visit(Page { title, runs: &runs })).map_err(|e| PyValueError::new_err(crate::message(&e)))
}
