//! A streaming reference window for C: the planner pushes one sample per
//! period, the step reads the latest `rows` samples as a `CesmpcWindow`.

use cesmpc_control::WindowArrays;

use crate::controller::CesmpcWindow;
use crate::ffi::{free, hand_out, live, live_mut, null_out, numbers};
use crate::status::{CesmpcStatus, Failure, getter, guard};

/// The last `rows` reference samples pushed (opaque), oldest first: the
/// control crate's `WindowArrays`, whose arrays a `CesmpcWindow` points
/// into. Allocates when made, never when pushed to.
pub struct CesmpcWindowBuffer(WindowArrays);

/// Makes a buffer for `rows` samples (the controller's
/// `cesmpc_controller_window_len()`) of an arm of `joints` joints and a
/// path of `task_dimension` coordinates (2 or 3).
///
/// # Safety
/// `out` is valid for one pointer write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_window_buffer_new(
    joints: usize,
    task_dimension: usize,
    rows: usize,
    out: *mut *mut CesmpcWindowBuffer,
) -> CesmpcStatus {
    guard(|| {
        null_out(out)?;
        let buffer = CesmpcWindowBuffer(
            WindowArrays::new(rows, joints, task_dimension)
                .map_err(|e| Failure::new(CesmpcStatus::InvalidArgument, e))?,
        );
        // SAFETY: `out` checked non-null; valid by contract.
        unsafe { hand_out(out, buffer) }
    })
}

/// Appends the reference sample `q`, `qd`, `qdd` (`joints` values: rad,
/// rad/s, rad/s²), `position` and `tangent` (`task_dimension` values: m,
/// unit); when the buffer holds `rows` samples the oldest is dropped.
/// Allocates nothing.
///
/// # Safety
/// `buffer` is a live buffer handle used by this thread only; each array
/// holds its number of values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_window_buffer_push(
    buffer: *mut CesmpcWindowBuffer,
    q: *const f64,
    qd: *const f64,
    qdd: *const f64,
    position: *const f64,
    tangent: *const f64,
) -> CesmpcStatus {
    guard(|| {
        // SAFETY: null or live, one thread, by contract.
        let b = unsafe { live_mut(buffer, "buffer")? };
        let (n, d) = (b.0.joints(), b.0.task_dimension());
        // SAFETY: each array holds its width of values by contract.
        let parts = unsafe {
            [
                numbers(q, n, "q")?,
                numbers(qd, n, "qd")?,
                numbers(qdd, n, "qdd")?,
                numbers(position, d, "position")?,
                numbers(tangent, d, "tangent")?,
            ]
        };
        b.0.push(parts).map_err(|e| Failure::new(CesmpcStatus::InvalidInput, e))
    })
}

/// Writes the window of the samples held, oldest (the current sample)
/// first, into `window`: its arrays point into the buffer and stay valid
/// until the next push; `hold_last` is false (set it to step with a buffer
/// not yet full). `CESMPC_STATUS_INVALID_INPUT` while the buffer is empty.
///
/// # Safety
/// `buffer` is a live buffer handle; `window` is valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_window_buffer_window(
    buffer: *const CesmpcWindowBuffer,
    window: *mut CesmpcWindow,
) -> CesmpcStatus {
    guard(|| {
        // SAFETY: null or live by contract.
        let b = unsafe { live(buffer, "buffer")? };
        // SAFETY: null or valid for a write by contract.
        let window = unsafe { live_mut(window, "window")? };
        if b.0.is_empty() {
            return Err(Failure::new(CesmpcStatus::InvalidInput, "the buffer holds no sample yet: push one first"));
        }
        let [q, qd, qdd, position, tangent] = b.0.arrays();
        let w = CesmpcWindow {
            rows: b.0.len(),
            q: q.as_ptr(),
            qd: qd.as_ptr(),
            qdd: qdd.as_ptr(),
            position: position.as_ptr(),
            tangent: tangent.as_ptr(),
            hold_last: false,
        };
        *window = w;
        Ok(())
    })
}

/// Samples held (at most the `rows` it was made for); 0 for a null handle.
///
/// # Safety
/// `buffer` is null or a live buffer handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_window_buffer_len(buffer: *const CesmpcWindowBuffer) -> usize {
    // SAFETY: null or live by contract.
    getter(0, || unsafe { buffer.as_ref() }.map(|b| b.0.len()))
}

/// Frees the buffer (null: nothing).
///
/// # Safety
/// `buffer` is null or a live buffer handle, freed once.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_window_buffer_free(buffer: *mut CesmpcWindowBuffer) {
    // SAFETY: null or made by `hand_out`, freed once, by contract.
    unsafe { free(buffer) }
}
