//! A streaming reference window for C: the planner pushes one sample per
//! period, the step reads the latest `rows` samples as a `CesmpcWindow`.

use crate::controller::CesmpcWindow;
use crate::ffi::{free, hand_out, live, live_mut, null_out, numbers};
use crate::status::{CesmpcStatus, Failure, getter, guard};

/// The last `rows` reference samples pushed (opaque), oldest first, kept in
/// arrays laid out as a `CesmpcWindow` reads them. Allocates when made,
/// never when pushed to.
pub struct CesmpcWindowBuffer {
    joints: usize,
    task_dimension: usize,
    rows: usize,
    len: usize,
    /// `q`, `qd`, `qdd` (`rows x joints`), `position`, `tangent`
    /// (`rows x task_dimension`).
    arrays: [Vec<f64>; 5],
}

impl CesmpcWindowBuffer {
    fn widths(&self) -> [usize; 5] {
        let (n, d) = (self.joints, self.task_dimension);
        [n, n, n, d, d]
    }

    /// Appends one sample (its five parts), dropping the oldest when full.
    fn push(&mut self, parts: [&[f64]; 5]) {
        let full = self.len == self.rows;
        let widths = self.widths();
        for ((array, part), width) in self.arrays.iter_mut().zip(parts).zip(widths) {
            if full {
                array.copy_within(width.., 0);
            }
            let row = if full { self.rows - 1 } else { self.len };
            array[row * width..(row + 1) * width].copy_from_slice(part);
        }
        self.len = (self.len + 1).min(self.rows);
    }
}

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
        if joints == 0 || task_dimension == 0 || rows == 0 {
            return Err(Failure::new(
                CesmpcStatus::InvalidArgument,
                format!("joints ({joints}), task_dimension ({task_dimension}) and rows ({rows}) must be at least 1"),
            ));
        }
        let (n, d) = (rows.saturating_mul(joints), rows.saturating_mul(task_dimension));
        let arrays = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; d], vec![0.0; d]];
        let buffer = CesmpcWindowBuffer { joints, task_dimension, rows, len: 0, arrays };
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
        let (n, d) = (b.joints, b.task_dimension);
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
        if parts.iter().any(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(Failure::new(CesmpcStatus::InvalidInput, "a reference sample must be finite"));
        }
        b.push(parts);
        Ok(())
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
        if b.len == 0 {
            return Err(Failure::new(CesmpcStatus::InvalidInput, "the buffer holds no sample yet: push one first"));
        }
        let [q, qd, qdd, position, tangent] = &b.arrays;
        let w = CesmpcWindow {
            rows: b.len,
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
    getter(0, || unsafe { buffer.as_ref() }.map(|b| b.len))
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
