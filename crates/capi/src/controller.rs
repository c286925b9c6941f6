//! The controller handle: made from a scenario file or a controller table,
//! stepped with plain arrays, freed by the caller.

use std::ffi::{CString, c_char};

use cesmpc_scenario::{ControllerRecipe, ErasedController, ErasedStepError, ErrorChain, JointSamples, WindowSlices};

use crate::ffi::{configuration, free, hand_out, live_mut, null_out, numbers, numbers_mut, refused, text};
use crate::report::CesmpcStepReport;
use crate::status::{CesmpcStatus, Failure, getter, guard};

/// A controller for one arm (opaque). Made by `cesmpc_controller_from_*`,
/// freed by `cesmpc_controller_free`. One handle is stepped by one thread
/// at a time; different handles are independent.
pub struct CesmpcController {
    inner: Box<dyn ErasedController>,
    name: CString,
}

/// A reference window: `rows` samples, row 0 the current one, each array
/// row after row: `q`, `qd`, `qdd` hold `rows x joints` values (rad, rad/s,
/// rad/s²), `position` and `tangent` `rows x task_dimension` (m, unit).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct CesmpcWindow {
    /// Number of samples (at least 1; the controller reads
    /// `cesmpc_controller_window_len()` of them: fewer only with
    /// `hold_last`).
    pub rows: usize,
    /// Joint positions, rad.
    pub q: *const f64,
    /// Joint velocities, rad/s.
    pub qd: *const f64,
    /// Joint accelerations, rad/s².
    pub qdd: *const f64,
    /// Desired task-space points, m.
    pub position: *const f64,
    /// Unit tangents of the path there.
    pub tangent: *const f64,
    /// Whether the trajectory stops at the last row (the hold policy): the
    /// controller repeats it when it reads more rows. False (a brace
    /// initialiser that leaves it out): fewer rows than
    /// `cesmpc_controller_window_len()` are `CESMPC_STATUS_INVALID_INPUT`.
    pub hold_last: bool,
}

/// The joint reference a dual- or terminal-mode CES-MPC designs its
/// terminal set over: `rows` samples of `joints` values each, row after
/// row, of `q`, `qd`, `qdd` (rad, rad/s, rad/s²).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct CesmpcJointSamples {
    /// Number of samples.
    pub rows: usize,
    /// Values per sample: the arm's joints.
    pub joints: usize,
    /// Joint positions, rad.
    pub q: *const f64,
    /// Joint velocities, rad/s.
    pub qd: *const f64,
    /// Joint accelerations, rad/s².
    pub qdd: *const f64,
}

impl CesmpcController {
    /// The handle's value: the controller and its name as a C string.
    pub(crate) fn new(inner: Box<dyn ErasedController>) -> Self {
        let name = CString::new(inner.name().replace('\0', "")).unwrap_or_default();
        Self { inner, name }
    }
}

/// The recipe's reference as [`JointSamples`].
///
/// # Safety
/// `r` is null or valid, with arrays of `rows x joints` numbers.
unsafe fn joint_samples<'a>(r: *const CesmpcJointSamples) -> Result<Option<JointSamples<'a>>, Failure> {
    // SAFETY: null or valid by the caller's contract.
    let Some(r) = (unsafe { r.as_ref() }) else { return Ok(None) };
    let len = r.rows.checked_mul(r.joints).ok_or_else(|| configuration("reference: rows x joints overflows"))?;
    // SAFETY: each array holds `len` numbers by the caller's contract.
    let (q, qd, qdd) = unsafe {
        (numbers(r.q, len, "reference.q")?, numbers(r.qd, len, "reference.qd")?, numbers(r.qdd, len, "reference.qdd")?)
    };
    Ok(Some(JointSamples { columns: r.joints, q, qd, qdd }))
}

fn build_recipe(table: toml::Table, reference: Option<JointSamples<'_>>) -> Result<Box<dyn ErasedController>, Failure> {
    let recipe = ControllerRecipe::from_table(table, "<controller table>").map_err(refused)?;
    recipe.build_erased(reference, None).map_err(refused)
}

/// Makes a controller from a controller recipe in TOML: `arm` (the
/// scenario schema's `[arm]`: the paper's two-link arm, or `model = "urdf"`
/// with `file`, `base`, `tip`), `controller` (a `[controller.<name>]`
/// table: `kind` and its keys, estimator included), and optionally `name`,
/// `sample_period` (s, default 0.002), `torque_limit` (N m, default the
/// URDF's), `plane` (a two-joint URDF chain) and `guard` (a scenario's
/// `[guard]` table: the controller runs in the guard). It has no reference
/// of its own: every step is given its window. A dual- or terminal-mode CES-MPC
/// designs its terminal set over `reference`, which it then needs (null
/// for the others).
///
/// # Safety
/// `recipe` is a NUL-terminated string; `reference` is null or valid (its
/// arrays `rows x joints` numbers long); `out` is valid for one pointer
/// write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_controller_from_toml(
    recipe: *const c_char,
    reference: *const CesmpcJointSamples,
    out: *mut *mut CesmpcController,
) -> CesmpcStatus {
    guard(|| {
        null_out(out)?;
        // SAFETY: by the caller's contract.
        let (recipe, reference) = unsafe { (text(recipe, "recipe")?, joint_samples(reference)?) };
        let table: toml::Table = recipe.parse().map_err(|e| configuration(format!("recipe: {e}")))?;
        let controller = build_recipe(table, reference)?;
        // SAFETY: `out` checked non-null; valid by contract.
        unsafe { hand_out(out, CesmpcController::new(controller)) }
    })
}

/// Makes a controller for the chain of the URDF file `urdf` from link
/// `base` to link `tip`, with the controller table `controller` in TOML
/// (`kind` and its keys, as a `[controller.<name>]` table of
/// docs/scenarios.md), the sampling period 0.002 s and the URDF's torque
/// limits; otherwise as `cesmpc_controller_from_toml`.
///
/// # Safety
/// `urdf`, `base`, `tip` and `controller` are NUL-terminated strings;
/// `reference` is null or valid; `out` is valid for one pointer write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_controller_from_urdf(
    urdf: *const c_char,
    base: *const c_char,
    tip: *const c_char,
    controller: *const c_char,
    reference: *const CesmpcJointSamples,
    out: *mut *mut CesmpcController,
) -> CesmpcStatus {
    guard(|| {
        null_out(out)?;
        // SAFETY: by the caller's contract.
        let (urdf, base, tip, controller, reference) = unsafe {
            (
                text(urdf, "urdf")?,
                text(base, "base")?,
                text(tip, "tip")?,
                text(controller, "controller")?,
                joint_samples(reference)?,
            )
        };
        let controller: toml::Table =
            controller.parse().map_err(|e| configuration(format!("controller table: {e}")))?;
        let mut arm = toml::Table::new();
        for (key, value) in [("model", "urdf"), ("file", urdf), ("base", base), ("tip", tip)] {
            arm.insert(key.into(), toml::Value::String(value.into()));
        }
        let mut table = toml::Table::new();
        table.insert("arm".into(), toml::Value::Table(arm));
        table.insert("controller".into(), toml::Value::Table(controller));
        let controller = build_recipe(table, reference)?;
        // SAFETY: `out` checked non-null; valid by contract.
        unsafe { hand_out(out, CesmpcController::new(controller)) }
    })
}

/// One control step at sample `k`: reads the measured `q` (rad) and `qd`
/// (rad/s), `joints` values each, and the reference `window` (null: the
/// controller's own reference at `k`, for one made from a scenario), and
/// writes the torque (N m, `joints` values) into `torque` and, when
/// `report` is not null, the step report. On a failure nothing is written
/// to `torque`. Does not allocate or lock on success.
///
/// # Safety
/// `controller` is a live handle used by no other thread meanwhile; `q`,
/// `qd` and `torque` hold `joints` numbers; `window` is null or valid with
/// arrays of its `rows` samples; `report` is null or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_controller_step(
    controller: *mut CesmpcController,
    k: usize,
    q: *const f64,
    qd: *const f64,
    window: *const CesmpcWindow,
    torque: *mut f64,
    report: *mut CesmpcStepReport,
) -> CesmpcStatus {
    guard(|| {
        // SAFETY: a live handle, used by this thread only, by contract.
        let c = unsafe { live_mut(controller, "controller")? };
        let (n, d) = (c.inner.joints(), c.inner.task_dimension());
        // SAFETY: `q`, `qd` hold `n` numbers by contract.
        let (q, qd) = unsafe { (numbers(q, n, "q")?, numbers(qd, n, "qd")?) };
        // SAFETY: `torque` holds `n` numbers, written by this call only.
        let torque = unsafe { numbers_mut(torque, n, "torque")? };
        // SAFETY: null or valid by contract.
        let slices = match unsafe { window.as_ref() } {
            None => None,
            Some(w) => {
                let (rn, rd) = (w.rows.saturating_mul(n), w.rows.saturating_mul(d));
                // SAFETY: the window's arrays hold `rows` samples by contract.
                Some(unsafe {
                    WindowSlices {
                        rows: w.rows,
                        q: numbers(w.q, rn, "window.q")?,
                        qd: numbers(w.qd, rn, "window.qd")?,
                        qdd: numbers(w.qdd, rn, "window.qdd")?,
                        position: numbers(w.position, rd, "window.position")?,
                        tangent: numbers(w.tangent, rd, "window.tangent")?,
                        hold_last: w.hold_last,
                    }
                })
            }
        };
        let step = c.inner.step(k, q, qd, slices.as_ref(), torque).map_err(|e| match e {
            ErasedStepError::Input(e) => Failure::new(CesmpcStatus::InvalidInput, ErrorChain(&e)),
            ErasedStepError::Controller(e) => Failure::new(CesmpcStatus::ControllerFailed, ErrorChain(&e)),
        })?;
        // SAFETY: null or valid for a write by contract.
        if let Some(report) = unsafe { report.as_mut() } {
            *report = CesmpcStepReport::from(&step);
        }
        Ok(())
    })
}

/// Runs `get` on the handle; `fallback` for a null one.
///
/// # Safety
/// `controller` is null or a live handle.
unsafe fn read<T>(controller: *const CesmpcController, fallback: T, get: impl FnOnce(&CesmpcController) -> T) -> T {
    // SAFETY: null or live by contract.
    getter(fallback, || unsafe { controller.as_ref() }.map(get))
}

/// The arm's number of joints (the length of `q`, `qd` and `torque`); 0
/// for a null handle.
///
/// # Safety
/// `controller` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_controller_joints(controller: *const CesmpcController) -> usize {
    // SAFETY: by contract.
    unsafe { read(controller, 0, |c| c.inner.joints()) }
}

/// The task dimension (2 for a planar path, 3 for a spatial one): the
/// columns of a window's `position` and `tangent`; 0 for a null handle.
///
/// # Safety
/// `controller` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_controller_task_dimension(controller: *const CesmpcController) -> usize {
    // SAFETY: by contract.
    unsafe { read(controller, 0, |c| c.inner.task_dimension()) }
}

/// The reference samples a step reads (the horizon and one); 0 for a null
/// handle.
///
/// # Safety
/// `controller` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_controller_window_len(controller: *const CesmpcController) -> usize {
    // SAFETY: by contract.
    unsafe { read(controller, 0, |c| c.inner.window_len()) }
}

/// Samples of the controller's own reference (one made from a scenario:
/// the run and its look-ahead); 0 when every step needs a window, or for a
/// null handle.
///
/// # Safety
/// `controller` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_controller_samples(controller: *const CesmpcController) -> usize {
    // SAFETY: by contract.
    unsafe { read(controller, 0, |c| c.inner.samples()) }
}

/// The controller's name in reports, valid as long as the handle; an empty
/// string for a null handle.
///
/// # Safety
/// `controller` is null or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_controller_name(controller: *const CesmpcController) -> *const c_char {
    // SAFETY: by contract.
    unsafe { read(controller, c"".as_ptr(), |c| c.name.as_ptr()) }
}

/// Frees the handle (null: nothing). It must not be used afterwards.
///
/// # Safety
/// `controller` is null or a live handle made by this library, freed once.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_controller_free(controller: *mut CesmpcController) {
    // SAFETY: null or made by `hand_out`, freed once, by contract.
    unsafe { free(controller) }
}
