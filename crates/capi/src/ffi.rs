//! Reading what C hands over: strings, arrays and out pointers, each
//! checked for null, as failures with a status.

use std::ffi::{CStr, c_char};

use crate::status::{CesmpcStatus, Failure};

/// The string at `p`.
///
/// # Safety
/// `p` is null or a NUL-terminated string that outlives the call.
pub(crate) unsafe fn text<'a>(p: *const c_char, what: &str) -> Result<&'a str, Failure> {
    if p.is_null() {
        return Err(Failure::new(CesmpcStatus::InvalidArgument, format!("`{what}` is null")));
    }
    // SAFETY: non-null and NUL-terminated by the caller's contract.
    unsafe { CStr::from_ptr(p) }
        .to_str()
        .map_err(|_| Failure::new(CesmpcStatus::InvalidArgument, format!("`{what}` is not UTF-8")))
}

/// The `len` numbers at `p`.
///
/// # Safety
/// `p` is null or points to `len` numbers that outlive the call.
pub(crate) unsafe fn numbers<'a>(p: *const f64, len: usize, what: &str) -> Result<&'a [f64], Failure> {
    if p.is_null() {
        return Err(Failure::new(CesmpcStatus::InvalidArgument, format!("`{what}` is null")));
    }
    // SAFETY: non-null and `len` values long by the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts(p, len) })
}

/// The `len` writable numbers at `p`.
///
/// # Safety
/// `p` is null or points to `len` numbers that nothing else reads or
/// writes during the call.
pub(crate) unsafe fn numbers_mut<'a>(p: *mut f64, len: usize, what: &str) -> Result<&'a mut [f64], Failure> {
    if p.is_null() {
        return Err(Failure::new(CesmpcStatus::InvalidArgument, format!("`{what}` is null")));
    }
    // SAFETY: non-null, `len` values long and not aliased by the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, len) })
}

/// The live value at `p`, for reading.
///
/// # Safety
/// `p` is null or points to a live value that nothing writes during the call.
pub(crate) unsafe fn live<'a, T>(p: *const T, what: &str) -> Result<&'a T, Failure> {
    // SAFETY: null or live by the caller's contract.
    unsafe { p.as_ref() }.ok_or_else(|| Failure::new(CesmpcStatus::InvalidArgument, format!("`{what}` is null")))
}

/// The live value at `p`, for writing.
///
/// # Safety
/// `p` is null or points to a live value that nothing else reads or writes
/// during the call (a handle used by one thread at a time).
pub(crate) unsafe fn live_mut<'a, T>(p: *mut T, what: &str) -> Result<&'a mut T, Failure> {
    // SAFETY: null or live and unaliased by the caller's contract.
    unsafe { p.as_mut() }.ok_or_else(|| Failure::new(CesmpcStatus::InvalidArgument, format!("`{what}` is null")))
}

/// Moves `value` to the heap and stores the handle at `out` (returns `Ok`
/// so that it can end an entry point's body). The handle is freed by
/// [`free`].
///
/// # Safety
/// `out` is non-null (the entry points check it with [`null_out`] before
/// their work) and valid for one pointer write.
pub(crate) unsafe fn hand_out<T>(out: *mut *mut T, value: T) -> Result<(), Failure> {
    // SAFETY: non-null and valid for a write by this function's contract.
    unsafe { *out = Box::into_raw(Box::new(value)) };
    Ok(())
}

/// Frees a handle made by [`hand_out`] (null: nothing); a panic while
/// dropping it stays inside.
///
/// # Safety
/// `handle` is null or made by [`hand_out`] and freed once.
pub(crate) unsafe fn free<T>(handle: *mut T) {
    if !handle.is_null() {
        // SAFETY: made by `Box::into_raw` in `hand_out`, freed once by contract.
        let value = unsafe { Box::from_raw(handle) };
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| drop(value)));
    }
}

/// Refuses a null out pointer.
pub(crate) fn null_out<T>(out: *mut *mut T) -> Result<(), Failure> {
    if out.is_null() {
        return Err(Failure::new(CesmpcStatus::InvalidArgument, "`out` is null"));
    }
    Ok(())
}

/// A refused configuration, with the refusal as its message.
pub(crate) fn configuration(e: impl std::fmt::Display) -> Failure {
    Failure::new(CesmpcStatus::InvalidConfiguration, e)
}

/// A configuration refused with error `e`, its message the whole chain of
/// causes.
pub(crate) fn refused(e: impl std::error::Error + 'static) -> Failure {
    configuration(cesmpc_scenario::ErrorChain(&e))
}
