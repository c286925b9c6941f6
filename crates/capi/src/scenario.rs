//! A scenario built once, and its plant: the controllers of a scenario
//! file and the project's simulation of its arm, for a loop in C or C++
//! that stands in for the robot.

use std::ffi::c_char;
use std::path::Path;

use cesmpc_scenario::{ErasedController, ErasedPlant, ErasedPlantError, ErrorChain, RobotSetup, Scenario};

use crate::controller::CesmpcController;
use crate::ffi::{configuration, free, hand_out, live, live_mut, null_out, numbers, numbers_mut, refused, text};
use crate::status::{CesmpcStatus, Failure, getter, guard};

/// A scenario file, built (its reference, models and terminal sets), from
/// which controllers and plants are made (opaque). Freed by
/// `cesmpc_scenario_free`; the controllers and plants made from it live on
/// their own.
pub struct CesmpcScenario {
    path: String,
    names: Vec<String>,
    setup: RobotSetup,
}

/// The project's simulation of a scenario's arm (opaque): the true model
/// with the scenario's mismatch, friction, sensors and noise. Freed by
/// `cesmpc_plant_free`.
pub struct CesmpcPlant {
    inner: Box<dyn ErasedPlant>,
}

/// Loads and builds the scenario file at `path`; with `wanted`, first
/// checks that it has that controller (before the build, which may take
/// seconds).
pub(crate) fn load(path: &str, wanted: Option<&str>) -> Result<CesmpcScenario, Failure> {
    let scenario = Scenario::load(Path::new(path)).map_err(refused)?;
    let names: Vec<String> = scenario.controller_names().into_iter().map(str::to_owned).collect();
    if let Some(name) = wanted
        && !names.iter().any(|n| n == name)
    {
        return Err(no_controller(path, &names, name));
    }
    let setup = scenario.build().map_err(refused)?;
    Ok(CesmpcScenario { path: path.to_owned(), names, setup })
}

/// The failure for a controller `name` the scenario at `path` does not have.
fn no_controller(path: &str, names: &[String], name: &str) -> Failure {
    configuration(format!("scenario `{path}` has no controller `{name}`; it has {}", names.join(", ")))
}

impl CesmpcScenario {
    /// Its controller `name`, following the scenario's reference.
    pub(crate) fn controller(&self, name: &str) -> Result<Box<dyn ErasedController>, Failure> {
        let controller = self.setup.erased_controller(name).map_err(refused)?;
        controller.ok_or_else(|| no_controller(&self.path, &self.names, name))
    }
}

/// Makes the controller `name` of the scenario file at `path` (the
/// scenario schema of docs/scenarios.md), following the scenario's own
/// reference: step it with `window` null and `k` from 0. Builds the
/// scenario (its reference and terminal sets), so it can take a while;
/// do it before the control loop.
///
/// # Safety
/// `path` and `name` are NUL-terminated strings; `out` is valid for one
/// pointer write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_controller_from_scenario(
    path: *const c_char,
    name: *const c_char,
    out: *mut *mut CesmpcController,
) -> CesmpcStatus {
    guard(|| {
        null_out(out)?;
        // SAFETY: by the caller's contract.
        let (path, name) = unsafe { (text(path, "path")?, text(name, "name")?) };
        let controller = load(path, Some(name))?.controller(name)?;
        // SAFETY: `out` checked non-null; valid by contract.
        unsafe { hand_out(out, CesmpcController::new(controller)) }
    })
}

/// Loads and builds the scenario file at `path` (docs/scenarios.md), once:
/// make its controllers and plants from it. Building designs the terminal
/// sets, so it can take a while; do it before the control loop.
///
/// # Safety
/// `path` is a NUL-terminated string; `out` is valid for one pointer write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_scenario_load(path: *const c_char, out: *mut *mut CesmpcScenario) -> CesmpcStatus {
    guard(|| {
        null_out(out)?;
        // SAFETY: by the caller's contract.
        let scenario = load(unsafe { text(path, "path")? }, None)?;
        // SAFETY: `out` checked non-null; valid by contract.
        unsafe { hand_out(out, scenario) }
    })
}

/// The scenario's controller `name`, following the scenario's reference:
/// step it with `window` null and `k` from 0 to `cesmpc_scenario_steps()`.
///
/// # Safety
/// `scenario` is a live scenario handle; `name` a NUL-terminated string;
/// `out` valid for one pointer write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_scenario_controller(
    scenario: *const CesmpcScenario,
    name: *const c_char,
    out: *mut *mut CesmpcController,
) -> CesmpcStatus {
    guard(|| {
        null_out(out)?;
        // SAFETY: null or live by contract.
        let s = unsafe { live(scenario, "scenario")? };
        // SAFETY: by the caller's contract.
        let controller = s.controller(unsafe { text(name, "name")? })?;
        // SAFETY: `out` checked non-null; valid by contract.
        unsafe { hand_out(out, CesmpcController::new(controller)) }
    })
}

/// A fresh plant of the scenario at its initial state.
///
/// # Safety
/// `scenario` is a live scenario handle; `out` valid for one pointer write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_scenario_plant(
    scenario: *const CesmpcScenario,
    out: *mut *mut CesmpcPlant,
) -> CesmpcStatus {
    guard(|| {
        null_out(out)?;
        // SAFETY: null or live by contract.
        let s = unsafe { live(scenario, "scenario")? };
        let inner = s.setup.erased_plant().map_err(refused)?;
        // SAFETY: `out` checked non-null; valid by contract.
        unsafe { hand_out(out, CesmpcPlant { inner }) }
    })
}

/// Control steps of the scenario's run (its duration over the sampling
/// period); 0 for a null handle.
///
/// # Safety
/// `scenario` is null or a live scenario handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_scenario_steps(scenario: *const CesmpcScenario) -> usize {
    // SAFETY: null or live by contract.
    getter(0, || unsafe { scenario.as_ref() }.map(|s| s.setup.steps()))
}

/// Frees the scenario handle (null: nothing).
///
/// # Safety
/// `scenario` is null or a live scenario handle, freed once.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_scenario_free(scenario: *mut CesmpcScenario) {
    // SAFETY: null or made by `hand_out`, freed once, by contract.
    unsafe { free(scenario) }
}

fn plant_failure(e: ErasedPlantError) -> Failure {
    match e {
        ErasedPlantError::Input(e) => Failure::new(CesmpcStatus::InvalidInput, ErrorChain(&e)),
        ErasedPlantError::Model(e) => Failure::new(CesmpcStatus::InvalidInput, ErrorChain(&e)),
    }
}

/// The plant's number of joints; 0 for a null handle.
///
/// # Safety
/// `plant` is null or a live plant handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_plant_joints(plant: *const CesmpcPlant) -> usize {
    // SAFETY: null or live by contract.
    getter(0, || unsafe { plant.as_ref() }.map(|p| p.inner.joints()))
}

/// A plant's state read into `q` and `qd`: true or measured.
type StateRead = fn(&mut dyn ErasedPlant, &mut [f64], &mut [f64]) -> Result<(), ErasedPlantError>;

/// Runs `read` on the live plant with `q` and `qd` as `joints` writable
/// numbers each.
///
/// # Safety
/// As `cesmpc_plant_state`.
unsafe fn read_state(plant: *mut CesmpcPlant, q: *mut f64, qd: *mut f64, read: StateRead) -> CesmpcStatus {
    guard(|| {
        // SAFETY: by the caller's contract.
        let p = unsafe { live_mut(plant, "plant")? };
        let n = p.inner.joints();
        // SAFETY: `joints` writable numbers each, by contract.
        let (q, qd) = unsafe { (numbers_mut(q, n, "q")?, numbers_mut(qd, n, "qd")?) };
        read(&mut *p.inner, q, qd).map_err(plant_failure)
    })
}

/// Writes the plant's true state, `q` (rad) and `qd` (rad/s).
///
/// # Safety
/// `plant` is a live plant handle; `q` and `qd` hold `joints` writable
/// numbers.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_plant_state(plant: *mut CesmpcPlant, q: *mut f64, qd: *mut f64) -> CesmpcStatus {
    // SAFETY: forwarded contract.
    unsafe { read_state(plant, q, qd, |p, q, qd| p.state(q, qd)) }
}

/// Writes what the sensors read at this sample, `q` (rad) and `qd`
/// (rad/s): the true state with the scenario's noise, quantisation and
/// delay. Call it once per sample, before the step.
///
/// # Safety
/// As `cesmpc_plant_state`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_plant_measure(plant: *mut CesmpcPlant, q: *mut f64, qd: *mut f64) -> CesmpcStatus {
    // SAFETY: forwarded contract.
    unsafe { read_state(plant, q, qd, |p, q, qd| p.measure(q, qd)) }
}

/// Applies `torque` (N m) for one sampling period as the drives do
/// (saturated at the torque limits) and writes the torque applied into
/// `applied` (null: not written). `CESMPC_STATUS_INVALID_INPUT` for a
/// non-finite torque or a diverged state.
///
/// # Safety
/// `plant` is a live plant handle; `torque` holds `joints` numbers;
/// `applied` is null or holds `joints` writable numbers.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_plant_step(
    plant: *mut CesmpcPlant,
    torque: *const f64,
    applied: *mut f64,
) -> CesmpcStatus {
    guard(|| {
        // SAFETY: by the caller's contract.
        let p = unsafe { live_mut(plant, "plant")? };
        let n = p.inner.joints();
        // SAFETY: `joints` numbers, by contract.
        let torque = unsafe { numbers(torque, n, "torque")? };
        let mut unused = [0.0; cesmpc_scenario::MAX_JOINTS];
        let applied = match applied.is_null() {
            true => &mut unused[..n],
            // SAFETY: `joints` writable numbers, by contract.
            false => unsafe { numbers_mut(applied, n, "applied")? },
        };
        p.inner.step(torque, applied).map_err(plant_failure)
    })
}

/// Frees the plant handle (null: nothing).
///
/// # Safety
/// `plant` is null or a live plant handle, freed once.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_plant_free(plant: *mut CesmpcPlant) {
    // SAFETY: null or made by `hand_out`, freed once, by contract.
    unsafe { free(plant) }
}
