//! Status codes, the thread-local message of the last failure, and the
//! guard every entry point runs its body in (no panic crosses into C).

use std::cell::RefCell;
use std::ffi::{CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// What a call of the C API ended with. Every call but the getters returns
/// one; on anything but `CESMPC_STATUS_OK`, `cesmpc_last_error()` says why.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CesmpcStatus {
    /// Done.
    Ok = 0,
    /// A null pointer where a value is needed, or a string that is not UTF-8.
    InvalidArgument = 1,
    /// The configuration is refused: a file that cannot be read or parsed,
    /// a value out of range (the message names the field), an unknown
    /// controller, a terminal set that cannot be designed.
    InvalidConfiguration = 2,
    /// The step's input is refused: a window of the wrong shape, a
    /// non-finite reading (a guarded controller replaces it instead), a
    /// sample past the controller's own reference, no window for a
    /// controller without a reference. No torque was written.
    InvalidInput = 3,
    /// The controller failed at this step (a numerical breakdown). No
    /// torque was written: apply your own safe torque.
    ControllerFailed = 4,
    /// A panic inside the library was caught (a bug of the library: please
    /// report it with the message). The handle should not be stepped again.
    Panic = 5,
}

/// A failure of a call: its status and message.
pub(crate) struct Failure {
    pub(crate) status: CesmpcStatus,
    pub(crate) message: String,
}

impl Failure {
    pub(crate) fn new(status: CesmpcStatus, message: impl std::fmt::Display) -> Self {
        Self { status, message: message.to_string() }
    }
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// Keeps `message` as this thread's last error (a NUL inside it ends it).
fn set_last_error(message: &str) {
    let text = message.split('\0').next().unwrap_or_default();
    let text = CString::new(text).unwrap_or_default();
    LAST_ERROR.with(|last| *last.borrow_mut() = text);
}

/// Runs `body`, turning its failure or a panic into a status and this
/// thread's last error.
pub(crate) fn guard(body: impl FnOnce() -> Result<(), Failure>) -> CesmpcStatus {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => CesmpcStatus::Ok,
        Ok(Err(failure)) => {
            set_last_error(&failure.message);
            failure.status
        }
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic without a message".to_owned());
            set_last_error(&format!("internal error (a panic was caught; please report it): {what}"));
            CesmpcStatus::Panic
        }
    }
}

/// A getter's value from `get` (`None`: a null handle), `fallback` for a
/// null handle or a caught panic: a getter returns no status, so neither
/// crosses into C.
pub(crate) fn getter<T>(fallback: T, get: impl FnOnce() -> Option<T>) -> T {
    catch_unwind(AssertUnwindSafe(get)).ok().flatten().unwrap_or(fallback)
}

/// The message of this thread's last failed call (empty before any
/// failure). The text stays valid until the next failing call on this
/// thread; copy it to keep it.
#[unsafe(no_mangle)]
pub extern "C" fn cesmpc_last_error() -> *const c_char {
    LAST_ERROR.with(|last| last.borrow().as_ptr())
}

/// Panics inside the library, under the same guard as every other entry
/// point, and returns `CESMPC_STATUS_PANIC`: lets an embedding test that
/// its error handling sees a caught panic (with `cesmpc_last_error()`).
#[unsafe(no_mangle)]
pub extern "C" fn cesmpc_test_panic() -> CesmpcStatus {
    guard(|| panic!("cesmpc_test_panic was called"))
}
