//! A step through the C ABI allocates nothing once warm: counted with a
//! global allocator over 1000 steps of a scenario's CES-MPC (its own
//! reference, single and dual mode) and of a URDF arm's controller given a
//! window every step.
#![allow(unsafe_code, reason = "a counting global allocator, and the C ABI called as C does")]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::CString;
use std::path::PathBuf;
use std::ptr::{null, null_mut};

use cesmpc::*;

struct Counting;

thread_local! {
    /// Allocations made by this thread (tests run in parallel threads).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    ALLOCATIONS.with(|c| c.set(c.get() + 1));
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

// SAFETY: only counts and forwards to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn repo(path: &str) -> CString {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(path);
    CString::new(p.display().to_string()).unwrap()
}

/// Allocations of steps `10..1010` (the first ten warm the handle up).
fn allocations_of_steps(handle: *mut CesmpcController, window: Option<&CesmpcWindow>) -> usize {
    // SAFETY: a live handle.
    let n = unsafe { cesmpc_controller_joints(handle) };
    let (q, qd) = (vec![0.3; n], vec![0.0; n]);
    let mut torque = vec![0.0; n];
    let mut report = std::mem::MaybeUninit::<CesmpcStepReport>::uninit();
    let window = window.map_or(null(), |w| w as *const CesmpcWindow);
    let mut counted = 0;
    for k in 0..1010 {
        let before = allocations();
        // SAFETY: n-value arrays for an n-joint handle; window null or valid.
        let status = unsafe {
            cesmpc_controller_step(handle, k, q.as_ptr(), qd.as_ptr(), window, torque.as_mut_ptr(), report.as_mut_ptr())
        };
        assert_eq!(status, CesmpcStatus::Ok, "step {k}");
        if k >= 10 {
            counted += allocations() - before;
        }
    }
    // SAFETY: made by the library, freed once.
    unsafe { cesmpc_controller_free(handle) };
    counted
}

#[test]
fn a_step_allocates_nothing() {
    let scenario = repo("scenarios/paper-circle.toml");
    for name in ["ces-mpc", "ces-mpc-dual", "ctc"] {
        let name = CString::new(name).unwrap();
        let mut handle = null_mut();
        // SAFETY: NUL-terminated strings and a valid out pointer.
        let status = unsafe { cesmpc_controller_from_scenario(scenario.as_ptr(), name.as_ptr(), &mut handle) };
        assert_eq!(status, CesmpcStatus::Ok);
        assert_eq!(allocations_of_steps(handle, None), 0, "{name:?}");
    }
    let (urdf, base, tip) = (repo("scenarios/robots/ur5_robot.urdf"), c"world", c"tool0");
    let table = c"kind = \"mpc\"\nhorizon = 10";
    let mut handle = null_mut();
    // SAFETY: NUL-terminated strings and a valid out pointer.
    let status = unsafe {
        cesmpc_controller_from_urdf(urdf.as_ptr(), base.as_ptr(), tip.as_ptr(), table.as_ptr(), null(), &mut handle)
    };
    assert_eq!(status, CesmpcStatus::Ok);
    let rows = 11;
    let (q, zeros) = (vec![0.3; rows * 6], vec![0.0; rows * 6]);
    let position: Vec<f64> = (0..rows).flat_map(|_| [0.4, 0.1, 0.3]).collect();
    let tangent: Vec<f64> = (0..rows).flat_map(|_| [1.0, 0.0, 0.0]).collect();
    let window = CesmpcWindow {
        rows,
        q: q.as_ptr(),
        qd: zeros.as_ptr(),
        qdd: zeros.as_ptr(),
        position: position.as_ptr(),
        tangent: tangent.as_ptr(),
        hold_last: false,
    };
    assert_eq!(allocations_of_steps(handle, Some(&window)), 0, "UR5 MPC with a window");

    // The streaming buffer: a push and a window per step.
    let mut buffer = null_mut();
    // SAFETY: a valid out pointer.
    assert_eq!(unsafe { cesmpc_window_buffer_new(6, 3, rows, &mut buffer) }, CesmpcStatus::Ok);
    let mut streamed = window;
    let mut counted = 0;
    for k in 0..1010 {
        let before = allocations();
        // SAFETY: a live buffer, 6- and 3-value rows, a valid window to write.
        unsafe {
            let status = cesmpc_window_buffer_push(
                buffer,
                q.as_ptr(),
                zeros.as_ptr(),
                zeros.as_ptr(),
                position.as_ptr(),
                tangent.as_ptr(),
            );
            assert_eq!(status, CesmpcStatus::Ok);
            assert_eq!(cesmpc_window_buffer_window(buffer, &mut streamed), CesmpcStatus::Ok);
        }
        if k >= 10 {
            counted += allocations() - before;
        }
    }
    // SAFETY: made by the library, freed once.
    unsafe { cesmpc_window_buffer_free(buffer) };
    assert_eq!(counted, 0, "window buffer pushes");
}
