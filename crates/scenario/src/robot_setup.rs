//! A built scenario of any robot, and code written once for every robot
//! type (`SetupVisitor`).

use crate::build::{ControllerRun, Setup};
use crate::erased::{ErasedController, erase};
use crate::erased_plant::{ErasedPlant, erase_plant};
use crate::error::ScenarioError;
use crate::robot::Robot;
use cesmpc_model::{InPlane, SerialChain, TwoLinkArm};

/// A built scenario, for whichever robot its `[arm]` describes. The robot
/// fixes the number of joints `N` and the task dimension `D` at compile time;
/// [`RobotSetup::visit`] hands the typed [`Setup`] to code written once for
/// any `N` and `D`.
/// Every variant is boxed: the setups are large and of different sizes.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub enum RobotSetup {
    /// `model = "two-link"`: the paper's planar arm (N = D = 2).
    TwoLink(Box<Setup<TwoLinkArm, 2, 2>>),
    /// `model = "urdf"` with two moving joints: a planar task (D = 2), the
    /// tip's coordinates in `[path.plane]`.
    Chain2(Box<Setup<InPlane<SerialChain<2>>, 2, 2>>),
    /// ... three (D = 3 from here on).
    Chain3(Box<Setup<SerialChain<3>, 3, 3>>),
    /// ... four.
    Chain4(Box<Setup<SerialChain<4>, 4, 3>>),
    /// ... five.
    Chain5(Box<Setup<SerialChain<5>, 5, 3>>),
    /// ... six (e.g. the UR5).
    Chain6(Box<Setup<SerialChain<6>, 6, 3>>),
    /// ... seven (e.g. the Panda).
    Chain7(Box<Setup<SerialChain<7>, 7, 3>>),
}

/// Code that runs on a [`Setup`] of any robot.
pub trait SetupVisitor {
    /// What the visit returns.
    type Output;
    /// Called with the typed setup.
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output;
}

/// Code that runs on a [`Setup`] of any robot and the runs of all its
/// controllers ([`RobotSetup::run_all_visit`]).
pub trait RunsVisitor {
    /// What the visit returns.
    type Output;
    /// Called with the typed setup and its runs, in file order.
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
        self,
        setup: &Setup<R, N, D>,
        runs: &[ControllerRun<N, D>],
    ) -> Self::Output;
}

/// [`Setup::run_all`] of one robot type, compiled once, in this crate: the
/// method of a trait implemented for a concrete type is not generic, so
/// the crates that call it (through [`RobotSetup::run_all_visit`]) do not
/// compile the simulation again.
trait RunAllCompiled<const N: usize, const D: usize> {
    fn run_all_compiled(&self) -> Result<Vec<ControllerRun<N, D>>, ScenarioError>;
}

/// [`RunAllCompiled`] for the setup of each robot type of [`RobotSetup`].
macro_rules! run_all_compiled {
    ($($robot:ty, $n:literal, $d:literal;)*) => {$(
        impl RunAllCompiled<$n, $d> for Setup<$robot, $n, $d> {
            fn run_all_compiled(&self) -> Result<Vec<ControllerRun<$n, $d>>, ScenarioError> {
                self.run_all()
            }
        }
    )*};
}

run_all_compiled! {
    TwoLinkArm, 2, 2;
    InPlane<SerialChain<2>>, 2, 2;
    SerialChain<3>, 3, 3;
    SerialChain<4>, 4, 3;
    SerialChain<5>, 5, 3;
    SerialChain<6>, 6, 3;
    SerialChain<7>, 7, 3;
}

/// `$body` with `$s` bound to the typed setup of every variant.
macro_rules! each_setup {
    ($value:expr, $s:ident => $body:expr) => {
        each_setup!(@match $value, $s => $body; TwoLink Chain2 Chain3 Chain4 Chain5 Chain6 Chain7)
    };
    (@match $value:expr, $s:ident => $body:expr; $($variant:ident)*) => {
        match $value {
            $(RobotSetup::$variant(boxed) => {
                let $s = &**boxed;
                $body
            })*
        }
    };
}

impl RobotSetup {
    /// Runs `visitor` on the typed setup.
    pub fn visit<V: SetupVisitor>(&self, visitor: V) -> V::Output {
        each_setup!(self, setup => visitor.visit(setup))
    }

    /// Runs every controller of the scenario, one after the other (as
    /// [`Setup::run_all`]), and hands the typed setup and the runs to
    /// `visitor`. The simulation is compiled here, once per robot type,
    /// whatever the visitor: only the visitor's own code is compiled where it
    /// is written.
    ///
    /// # Errors
    /// As [`Setup::run_all`].
    pub fn run_all_visit<V: RunsVisitor>(&self, visitor: V) -> Result<V::Output, ScenarioError> {
        each_setup!(self, setup => Ok(visitor.visit(setup, &setup.run_all_compiled()?)))
    }

    /// The scenario's controller `name` with its joint count and task
    /// dimension erased, following the scenario's reference (a copy of
    /// it); `None` when the scenario has no controller of that name.
    ///
    /// # Errors
    /// As [`Setup::controllers`].
    pub fn erased_controller(&self, name: &str) -> Result<Option<Box<dyn ErasedController>>, ScenarioError> {
        each_setup!(self, setup => {
            let reference = std::sync::Arc::new(setup.reference.clone());
            Ok(setup.controller(name)?.map(|c| erase(c, Some(reference))))
        })
    }

    /// A fresh plant of the scenario at its initial state, with its number
    /// of joints erased (the project's simulation of the arm, as a stand-in
    /// for the robot in a binding's own loop).
    ///
    /// # Errors
    /// As [`Setup::plant`].
    pub fn erased_plant(&self) -> Result<Box<dyn ErasedPlant>, ScenarioError> {
        each_setup!(self, setup => Ok(erase_plant(setup.plant()?)))
    }

    /// Control steps of the scenario's run.
    pub fn steps(&self) -> usize {
        each_setup!(self, setup => setup.steps)
    }

    /// The scenario name.
    pub fn name(&self) -> &str {
        each_setup!(self, setup => &setup.name)
    }

    /// Runs every controller; per controller its name and its metrics by
    /// column name (as in `metrics.csv`, SI units).
    ///
    /// # Errors
    /// As [`Setup::run_all`].
    pub fn run_all_metrics(&self) -> Result<Vec<NamedMetrics>, ScenarioError> {
        struct Metrics;
        impl SetupVisitor for Metrics {
            type Output = Result<Vec<NamedMetrics>, ScenarioError>;
            fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
                Ok(setup.run_all()?.into_iter().map(|run| (run.name, run.metrics.named_values())).collect())
            }
        }
        self.visit(Metrics)
    }
}

/// A controller's name and its metrics by column name.
pub type NamedMetrics = (String, Vec<(String, f64)>);
