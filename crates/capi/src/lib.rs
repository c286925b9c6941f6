//! C ABI of cesmpc: a controller behind an opaque handle, for C and C++
//! control loops (ros2_control controllers, vendor SDK loops). The header
//! is `include/cesmpc.h`, generated from this crate by cbindgen (a test
//! fails when it is stale); docs/embedding.md shows the loop in C, C++,
//! Rust and Python side by side.
//!
//! ```c
//! CesmpcController *c = NULL;
//! if (cesmpc_controller_from_scenario("scenarios/paper-circle.toml", "ces-mpc", &c) != CESMPC_STATUS_OK) {
//!     fprintf(stderr, "%s\n", cesmpc_last_error());
//!     return 1;
//! }
//! double q[2], qd[2], torque[2];
//! for (size_t k = 0; k < steps; k++) {
//!     read_encoders(q, qd);
//!     if (cesmpc_controller_step(c, k, q, qd, NULL, torque, NULL) != CESMPC_STATUS_OK) {
//!         safe_stop(cesmpc_last_error());
//!         break;
//!     }
//!     apply(torque);
//! }
//! cesmpc_controller_free(c);
//! ```
//!
//! Every entry point runs under `catch_unwind`: no panic crosses into C
//! (`CESMPC_STATUS_PANIC` instead). A step allocates nothing and takes no
//! lock when it succeeds; a failure stores its message in a thread-local
//! buffer (`cesmpc_last_error`).
#![allow(unsafe_code)] // the C boundary: raw pointers from C, each dereference documented

mod controller;
mod ffi;
mod report;
mod scenario;
mod statistics;
mod status;
mod window;

pub use controller::{
    CesmpcController, CesmpcJointSamples, CesmpcWindow, cesmpc_controller_free, cesmpc_controller_from_toml,
    cesmpc_controller_from_urdf, cesmpc_controller_joints, cesmpc_controller_name, cesmpc_controller_samples,
    cesmpc_controller_step, cesmpc_controller_task_dimension, cesmpc_controller_window_len,
};
pub use report::CesmpcStepReport;
pub use scenario::{
    CesmpcPlant, CesmpcScenario, cesmpc_controller_from_scenario, cesmpc_plant_free, cesmpc_plant_joints,
    cesmpc_plant_measure, cesmpc_plant_state, cesmpc_plant_step, cesmpc_scenario_controller, cesmpc_scenario_free,
    cesmpc_scenario_load, cesmpc_scenario_plant, cesmpc_scenario_steps,
};
pub use statistics::{CesmpcStepTimeTails, cesmpc_step_time_tails};
pub use status::{CesmpcStatus, cesmpc_last_error, cesmpc_test_panic};
pub use window::{
    CesmpcWindowBuffer, cesmpc_window_buffer_free, cesmpc_window_buffer_len, cesmpc_window_buffer_new,
    cesmpc_window_buffer_push, cesmpc_window_buffer_window,
};

/// The library's version (`major.minor.patch`), a static string.
#[unsafe(no_mangle)]
pub extern "C" fn cesmpc_version() -> *const std::ffi::c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}
