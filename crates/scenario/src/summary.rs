//! A controller's run summarised without its log (what a sweep records),
//! computed in this crate for every robot, so that callers need not be
//! generic in the robot (and do not compile the simulation again).

use std::time::Instant;

use cesmpc_sim::{FaultSummary, Outcome};

use crate::build::{ControllerRun, Setup};
use crate::error::ScenarioError;
use crate::robot::Robot;
use crate::robot_setup::{RobotSetup, SetupVisitor};

/// One controller's run without its log.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Controller name.
    pub name: String,
    /// Whether the run completed, or why and when it stopped.
    pub outcome: Outcome,
    /// Wall-clock time of the run (simulation and metrics), s.
    pub wall_time: f64,
    /// The metrics by column name, as in `metrics.csv` (SI units).
    pub metrics: Vec<(String, f64)>,
    /// Largest number of QP iterations of a step (0 without a QP).
    pub qp_iterations_max: usize,
    /// Share of steps in the dual mode's local law; NaN for a controller
    /// without a dual mode.
    pub local_law_fraction: f64,
    /// What the guard and the solvers did (faults, fallbacks, relaxations).
    pub faults: FaultSummary,
}

impl RunSummary {
    /// The summary of `run` of `setup`, which took `wall_time` seconds.
    fn of<R, const N: usize, const D: usize>(
        setup: &Setup<R, N, D>,
        run: &ControllerRun<N, D>,
        wall_time: f64,
    ) -> Self {
        let reports = || run.log.rows.iter().map(|r| &r.report);
        let local_law_fraction = match run.log.local_law_steps() {
            Some(local) if !run.log.rows.is_empty() => local as f64 / run.log.rows.len() as f64,
            _ => f64::NAN,
        };
        Self {
            name: run.name.clone(),
            outcome: run.log.outcome.clone(),
            wall_time,
            metrics: run.metrics.named_values(),
            qp_iterations_max: reports().filter_map(|r| r.qp).map(|qp| qp.iterations).max().unwrap_or(0),
            local_law_fraction,
            faults: FaultSummary::evaluate(&run.log, &setup.faults, &setup.plant_settings.torque_limit),
        }
    }
}

impl RobotSetup {
    /// Runs every controller, one after the other, and summarises each run.
    ///
    /// # Errors
    /// As [`Setup::run_all`].
    pub fn run_summaries(&self) -> Result<Vec<RunSummary>, ScenarioError> {
        struct Summaries;
        impl SetupVisitor for Summaries {
            type Output = Result<Vec<RunSummary>, ScenarioError>;
            fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
                let mut summaries = Vec::new();
                for mut controller in setup.controllers()? {
                    let start = Instant::now();
                    let run = setup.run(controller.as_mut())?;
                    summaries.push(RunSummary::of(setup, &run, start.elapsed().as_secs_f64()));
                }
                Ok(summaries)
            }
        }
        self.visit(Summaries)
    }
}
