//! Run statistics for C: the step-time tails a real-time loop is judged by,
//! the library's own (`cesmpc_sim::StepTimeTails`), so that a C loop reports
//! the figures `cargo xtask latency` and Python report.

use cesmpc_sim::StepTimeTails;

use crate::ffi::{live_mut, numbers};
use crate::status::{CesmpcStatus, guard};

/// Nearest-rank quantiles and the maximum of `count` values (step times in
/// s, or any values in their unit): the smallest value with at least a
/// fraction p of the values at or below it. NaN for no values.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CesmpcStepTimeTails {
    /// Number of values.
    pub count: usize,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// 99.99th percentile.
    pub p9999: f64,
    /// Largest value.
    pub max: f64,
}

impl From<StepTimeTails> for CesmpcStepTimeTails {
    fn from(t: StepTimeTails) -> Self {
        Self { count: t.count, p50: t.p50, p99: t.p99, p999: t.p999, p9999: t.p9999, max: t.max }
    }
}

/// Writes the tails of the `count` values at `values` (any order; not
/// changed) to `out`. Allocates a sorted copy.
///
/// # Safety
/// `values` points to `count` numbers; `out` is valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn cesmpc_step_time_tails(
    values: *const f64,
    count: usize,
    out: *mut CesmpcStepTimeTails,
) -> CesmpcStatus {
    guard(|| {
        // SAFETY: null or valid for a write by contract.
        let out = unsafe { live_mut(out, "out")? };
        // SAFETY: null or `count` values by contract.
        let values = unsafe { numbers(values, count, "values")? };
        *out = StepTimeTails::of(values).into();
        Ok(())
    })
}
