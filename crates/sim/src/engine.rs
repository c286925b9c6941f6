use std::time::Instant;

use cesmpc_model::{Dynamics, Kinematics, Plant, Vector};
use nalgebra::SVector;

use crate::controller::{Controller, JointState};
use crate::reference::Reference;

/// One sampling instant of a closed-loop run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogRow<const N: usize, const D: usize> {
    /// Time `k T`, s.
    pub t: f64,
    /// True joint positions, rad.
    pub q: Vector<N>,
    /// True joint velocities, rad/s.
    pub qd: Vector<N>,
    /// Measured joint positions (what the controller saw), rad.
    pub q_measured: Vector<N>,
    /// Commanded torque, N m.
    pub tau_command: Vector<N>,
    /// Applied (saturated) torque, held over `[t, t + T)`, N m.
    pub tau: Vector<N>,
    /// True end-effector position (plant kinematics), m.
    pub position: SVector<f64, D>,
    /// Wall-clock time of the controller step, s.
    pub step_time: f64,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// All steps ran.
    Completed,
    /// The run stopped early at time `t`.
    Failed {
        /// Time of the failure, s.
        t: f64,
        /// What went wrong.
        reason: String,
    },
}

/// The record of one closed-loop run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunLog<const N: usize, const D: usize> {
    /// Controller name.
    pub controller: String,
    /// One row per completed control step.
    pub rows: Vec<LogRow<N, D>>,
    /// Names of the per-step diagnostics.
    pub diagnostic_names: Vec<&'static str>,
    /// Diagnostics, row-major: `diagnostics[k * names.len() + j]`.
    pub diagnostics: Vec<f64>,
    /// How the run ended.
    pub outcome: Outcome,
}

impl<const N: usize, const D: usize> RunLog<N, D> {
    /// Diagnostics of row `k`.
    pub fn diagnostics_of(&self, k: usize) -> &[f64] {
        let m = self.diagnostic_names.len();
        &self.diagnostics[k * m..(k + 1) * m]
    }
}

/// Runs `steps` control periods of `controller` on `plant` (sample and hold:
/// measure at `k T`, compute, apply the saturated torque over one period).
///
/// The reference must hold at least `steps` samples. A controller error, a
/// non-finite torque or a diverging plant stops the run; the log then ends
/// with [`Outcome::Failed`].
pub fn simulate<R, C, const N: usize, const D: usize>(
    plant: &mut Plant<R, N>,
    controller: &mut C,
    reference: &Reference<N, D>,
    steps: usize,
) -> RunLog<N, D>
where
    R: Dynamics<N> + Kinematics<N, D>,
    C: Controller<N, D> + ?Sized,
{
    let names = controller.diagnostic_names().to_vec();
    let mut log = RunLog {
        controller: controller.name().to_owned(),
        rows: Vec::with_capacity(steps),
        diagnostic_names: names.clone(),
        diagnostics: Vec::with_capacity(steps * names.len()),
        outcome: Outcome::Completed,
    };
    let mut diag = vec![f64::NAN; names.len()];
    for k in 0..steps.min(reference.len()) {
        let t = k as f64 * reference.period();
        let (q, qd) = plant.state();
        let (q_measured, qd_measured) = plant.measure();
        diag.fill(f64::NAN);
        let start = Instant::now();
        let result = controller.step(k, &JointState { q: q_measured, qd: qd_measured }, reference, &mut diag);
        let step_time = start.elapsed().as_secs_f64();
        let tau_command = match result {
            Ok(tau) => tau,
            Err(e) => {
                log.outcome = Outcome::Failed { t, reason: format!("controller error: {e}") };
                break;
            }
        };
        let tau = match plant.step(&tau_command) {
            Ok(tau) => tau,
            Err(e) => {
                log.outcome = Outcome::Failed { t, reason: format!("plant: {e}") };
                break;
            }
        };
        log.rows.push(LogRow {
            t,
            q,
            qd,
            q_measured,
            tau_command,
            tau,
            position: plant.robot().position(&q),
            step_time,
        });
        log.diagnostics.extend_from_slice(&diag);
    }
    if steps > reference.len() && log.outcome == Outcome::Completed {
        log.outcome = Outcome::Failed {
            t: reference.len() as f64 * reference.period(),
            reason: format!("reference has {} samples, {steps} steps requested", reference.len()),
        };
    }
    log
}
