//! The `cesmpc` Python package's native module (`cesmpc._cesmpc`): scenarios
//! loaded from TOML files, text or dicts, run with the GIL released, their
//! logs as numpy arrays named as the CSV columns and their metrics as dicts
//! (the numbers of `cargo xtask run`); a built scenario's controllers,
//! stepped from the user's own loop with numpy arrays; robot models (their
//! dynamics and kinematics); paths, joint references along them and the
//! metrics of any log; sweeps; the 3-D replay of runs. Every error
//! of the Rust API becomes a Python exception: `ValueError` for bad input
//! (the same message), and `cesmpc.CesmpcError` for what fails later (a
//! build, a run or a step).

mod controller;
mod convert;
mod plan;
mod replay;
mod robot;
mod scenario;
mod statistics;
mod sweep;
mod terminal_set;
mod window;

use cesmpc_scenario::{BuildError, ScenarioError};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

use controller::Controller;
use plan::Path;
use robot::Robot;
use scenario::{PySetup, Scenario};
use terminal_set::TerminalSet;

create_exception!(cesmpc, CesmpcError, PyException, "A scenario that cannot be built or run.");

/// Bad input (unreadable, unparsable or invalid scenarios, and a URDF file
/// that cannot be read or parsed or whose chain is refused, e.g. an unknown
/// link) is a `ValueError`; a scenario that is valid but cannot be built is
/// a `CesmpcError`. The message is the Rust error's with its causes.
pub(crate) fn to_py(e: ScenarioError) -> PyErr {
    match e {
        ScenarioError::Build { cause: BuildError::Urdf(_), .. } => PyValueError::new_err(message(&e)),
        ScenarioError::Build { .. } => CesmpcError::new_err(message(&e)),
        _ => PyValueError::new_err(message(&e)),
    }
}

/// A Rust error as an exception's message: it and its causes.
pub(crate) fn message(e: &(dyn std::error::Error + 'static)) -> String {
    cesmpc_scenario::ErrorChain(e).to_string()
}

/// The native module.
#[pymodule]
fn _cesmpc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scenario>()?;
    m.add_class::<PySetup>()?;
    m.add_class::<Controller>()?;
    m.add_class::<Robot>()?;
    m.add_class::<Path>()?;
    m.add_class::<TerminalSet>()?;
    m.add_class::<window::WindowArrays>()?;
    m.add_function(wrap_pyfunction!(plan::reference, m)?)?;
    m.add_function(wrap_pyfunction!(plan::metrics, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(statistics::step_time_tails, m)?)?;
    m.add_function(wrap_pyfunction!(replay::replay_page, m)?)?;
    m.add("CesmpcError", m.py().get_type::<CesmpcError>())?;
    Ok(())
}
