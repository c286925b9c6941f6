//! The step report as a plain C struct.

use cesmpc_control::StepReport;

/// What a controller reports of one step besides the torque. A part the
/// step or the controller does not have is NaN (numbers) or -1 (codes).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CesmpcStepReport {
    /// How the step's QP ended: 0 optimal, 2 failed (the torque is the
    /// fallback); out of iterations (a solve's cap, the step's budget or
    /// deadline), the certified torque taken instead: 1 the iterate made
    /// feasible, 3 the local law inside the terminal set, 4 the last
    /// certified plan shifted, 5 the local law outside the terminal set
    /// clamped to the limits; -1 when no QP was solved (a law without one, the dual mode's local
    /// law).
    pub qp_status: i32,
    /// Iterations of the QP (working-set changes, or interior-point
    /// iterations); 0 without a QP.
    pub qp_iterations: u32,
    /// Torques of the planned sequence on a limit; 0 without a QP.
    pub qp_active_bounds: u32,
    /// Wall time of the step's numerical work, s; NaN when not measured.
    pub solve_time: f64,
    /// Norm of the synchronisation error (eq. 11), rad; NaN without one.
    pub sync_error: f64,
    /// The dual mode's law: 0 the MPC, 1 the local law; -1 without a dual mode.
    pub mode: i32,
    /// `δᵀPδ` at the sample (at most 1: inside the terminal set); NaN
    /// without a dual mode.
    pub terminal_value: f64,
    /// Relaxation of the terminal constraint; NaN without a dual mode.
    pub relaxation: f64,
    /// The guard's finding on this reading: 0 none, 1 non-finite, 2 stale,
    /// 3 jump; -1 without a guard.
    pub measurement_fault: i32,
    /// Why the guard did not use the controller's torque: 0 it did, 1 the
    /// controller failed, 2 a non-finite torque, 3 no usable state yet; -1
    /// without a guard.
    pub fallback: i32,
    /// 1 when the guard held the last torque, 0 when not; -1 without a guard.
    pub held: i32,
    /// 1 when the guard clamped the torque to the limits, 0 when not; -1
    /// without a guard.
    pub clamped: i32,
}

/// `code` (a small non-negative integer as the logs write it) as an `i32`.
fn code(code: f64) -> i32 {
    code as i32
}

impl From<&StepReport> for CesmpcStepReport {
    fn from(r: &StepReport) -> Self {
        let (qp_status, qp_iterations, qp_active_bounds) = r.qp.map_or((-1, 0, 0), |qp| {
            let count = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
            (code(qp.status.code()), count(qp.iterations), count(qp.active_bounds))
        });
        let (mode, terminal_value, relaxation) =
            r.dual_mode.map_or((-1, f64::NAN, f64::NAN), |d| (code(d.mode.code()), d.terminal_value, d.relaxation));
        let (measurement_fault, fallback, held, clamped) = r.faults.map_or((-1, -1, -1, -1), |f| {
            (
                f.measurement.map_or(0, |m| code(m.code())),
                f.fallback.map_or(0, |b| code(b.code())),
                i32::from(f.held),
                i32::from(f.clamped),
            )
        });
        Self {
            qp_status,
            qp_iterations,
            qp_active_bounds,
            solve_time: r.solve_time.unwrap_or(f64::NAN),
            sync_error: r.sync_error.unwrap_or(f64::NAN),
            mode,
            terminal_value,
            relaxation,
            measurement_fault,
            fallback,
            held,
            clamped,
        }
    }
}
