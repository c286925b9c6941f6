//! The C call's overhead over the Rust step it wraps: one step of the same
//! scenario controller through `cesmpc_controller_step` and through
//! `ErasedController::step`, at the same sample and state (the computed-
//! torque law, whose step is short, and the CES-MPC).
#![allow(unsafe_code, reason = "the C ABI called as C does")]

use std::ffi::CString;
use std::path::PathBuf;
use std::ptr::{null, null_mut};

use cesmpc::{
    CesmpcStatus, CesmpcStepReport, cesmpc_controller_free, cesmpc_controller_from_scenario, cesmpc_controller_step,
};
use cesmpc_scenario::Scenario;
use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper-circle.toml");
    let setup = Scenario::load(&path).unwrap().build().unwrap();
    let c_path = CString::new(path.display().to_string()).unwrap();
    let (q, qd) = ([0.5, 1.0], [0.0, 0.0]);
    for name in ["ctc", "ces-mpc"] {
        let mut rust = setup.erased_controller(name).unwrap().unwrap();
        let mut torque = [0.0; 2];
        c.bench_function(&format!("capi/{name}/rust"), |b| {
            b.iter(|| rust.step(100, &q, &qd, None, &mut torque).unwrap())
        });
        let c_name = CString::new(name).unwrap();
        let mut handle = null_mut();
        // SAFETY: NUL-terminated strings and a valid out pointer.
        let status = unsafe { cesmpc_controller_from_scenario(c_path.as_ptr(), c_name.as_ptr(), &mut handle) };
        assert_eq!(status, CesmpcStatus::Ok);
        let mut report = std::mem::MaybeUninit::<CesmpcStepReport>::uninit();
        c.bench_function(&format!("capi/{name}/c"), |b| {
            b.iter(|| {
                // SAFETY: a live handle, 2-value arrays for the 2-joint arm.
                let status = unsafe {
                    cesmpc_controller_step(
                        handle,
                        100,
                        q.as_ptr(),
                        qd.as_ptr(),
                        null(),
                        torque.as_mut_ptr(),
                        report.as_mut_ptr(),
                    )
                };
                assert_eq!(status, CesmpcStatus::Ok);
            })
        });
        // SAFETY: made by the library, freed once.
        unsafe { cesmpc_controller_free(handle) };
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
