use std::time::Instant;

use cesmpc_control::{Controller, ControllerError, JointState, Mode, Reference, ReportFields, StepReport};
use cesmpc_model::{Dynamics, ErrorChain, Kinematics, Plant, Vector};
use nalgebra::SVector;

use crate::faults::{Fault, Injector};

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
    /// Whether the drives clamped the torque they were asked for to their
    /// limits (that torque is the command, or with an actuation delay the
    /// previous command).
    pub saturated: bool,
    /// True end-effector position (plant kinematics), m.
    pub position: SVector<f64, D>,
    /// Wall-clock time of the controller step, s.
    pub step_time: f64,
    /// What the controller reported of the step.
    pub report: StepReport,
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
    /// Which parts of the step reports the controller fills.
    pub report_fields: ReportFields,
    /// One row per completed control step.
    pub rows: Vec<LogRow<N, D>>,
    /// How the run ended.
    pub outcome: Outcome,
}

impl<const N: usize, const D: usize> RunLog<N, D> {
    /// Steps whose torque is the dual mode's local law; `None` for a
    /// controller without a dual mode.
    pub fn local_law_steps(&self) -> Option<usize> {
        let local = |r: &&LogRow<N, D>| r.report.dual_mode.is_some_and(|d| d.mode == Mode::LocalLaw);
        self.report_fields.dual_mode.then(|| self.rows.iter().filter(local).count())
    }
}

/// Runs `steps` control periods of `controller` on `plant` (sample and hold:
/// measure at `k T`, compute from the window of
/// [`Controller::window_len`] samples from `k`, apply the saturated torque
/// over one period), after [`Controller::prepare`] at the start's true
/// state (not timed, not logged).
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
    simulate_with_faults(plant, controller, reference, steps, &[])
}

/// [`simulate`] with the measurement and actuation faults of `faults`
/// injected (a [`crate::FaultKind::SolverError`] acts through
/// [`crate::FailingSteps`] around the controller, not here). When a
/// [`crate::FaultKind::TorqueLimitDrop`] starts or ends, the plant's limits change
/// and the controller is told before that step.
pub fn simulate_with_faults<R, C, const N: usize, const D: usize>(
    plant: &mut Plant<R, N>,
    controller: &mut C,
    reference: &Reference<N, D>,
    steps: usize,
    faults: &[Fault],
) -> RunLog<N, D>
where
    R: Dynamics<N> + Kinematics<N, D>,
    C: Controller<N, D> + ?Sized,
{
    let mut injector = Injector::new(faults, plant.settings().torque_limit);
    let mut log = RunLog {
        controller: controller.name().to_owned(),
        report_fields: controller.report_fields(),
        rows: Vec::with_capacity(steps),
        outcome: Outcome::Completed,
    };
    let window_len = controller.window_len();
    if steps.min(reference.len()) > 0 {
        // The first step's cold solve, paid before the loop at the start's
        // true state; its error, if any, is the first step's too.
        let (q, qd) = plant.state();
        let _ = controller.prepare(&JointState { q, qd }, &reference.window(0, window_len));
    }
    for k in 0..steps.min(reference.len()) {
        let t = k as f64 * reference.period();
        let (q, qd) = plant.state();
        let (q_measured, qd_measured) = plant.measure();
        let (q_measured, qd_measured) = injector.measure(k, t, q_measured, qd_measured);
        let limit = injector.torque_limit(t);
        if limit != plant.settings().torque_limit {
            let changed = plant.set_torque_limit(&limit).map_err(ControllerError::from);
            if let Err(e) = changed.and_then(|()| controller.set_torque_limit(&limit)) {
                log.outcome = Outcome::Failed { t, reason: format!("torque limit change: {}", ErrorChain(&e)) };
                break;
            }
        }
        let window = reference.window(k, window_len);
        let start = Instant::now();
        let result = controller.step(k, &JointState { q: q_measured, qd: qd_measured }, &window);
        let step_time = start.elapsed().as_secs_f64();
        let (tau_command, report) = match result {
            Ok(step) => (step.torque, step.report),
            Err(e) => {
                log.outcome = Outcome::Failed { t, reason: format!("controller error: {}", ErrorChain(&e)) };
                break;
            }
        };
        let asked = injector.actuate(t, tau_command);
        let tau = match plant.step(&asked) {
            Ok(tau) => tau,
            Err(e) => {
                log.outcome = Outcome::Failed { t, reason: format!("plant: {}", ErrorChain(&e)) };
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
            saturated: tau != asked,
            position: plant.robot().position(&q),
            step_time,
            report,
        });
    }
    if steps > reference.len() && log.outcome == Outcome::Completed {
        log.outcome = Outcome::Failed {
            t: reference.len() as f64 * reference.period(),
            reason: format!("reference has {} samples, {steps} steps requested", reference.len()),
        };
    }
    log
}
