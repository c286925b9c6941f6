//! A built scenario of any robot, and code written once for every robot
//! type (`SetupVisitor`).

use crate::build::{ControllerRun, Setup};
use crate::erased::{ErasedController, erase};
use crate::erased_plant::{ErasedPlant, erase_plant};
use crate::error::ScenarioError;
use crate::robot::Robot;
use crate::robots::Checked;
use crate::spec::ScenarioSpec;
use cesmpc_model::{InPlane, SerialChain, TwoLinkArm};

/// The robot types this build supports, the one list of them: per variant
/// of [`RobotSetup`], its robot type, joints `N` and task dimension `D`,
/// and `chain` where it is a URDF chain of `N` moving joints. `$then!` is
/// called with the list: [`RobotSetup`] and its dispatch come from it here,
/// the dispatch on a URDF chain's joint count in `joints`, and the one on a
/// log's in `log_metrics`.
macro_rules! robots {
    ($then:ident) => {
        $then! {
            /// `model = "two-link"`: the paper's planar arm (N = D = 2).
            TwoLink: TwoLinkArm, 2, 2;
            /// `model = "urdf"` with two moving joints: a planar task (D = 2), the
            /// tip's coordinates in `[path.plane]`.
            Chain2: InPlane<SerialChain<2>>, 2, 2, chain;
            /// ... three (D = 3 from here on).
            Chain3: SerialChain<3>, 3, 3, chain;
            /// ... four.
            Chain4: SerialChain<4>, 4, 3, chain;
            /// ... five.
            Chain5: SerialChain<5>, 5, 3, chain;
            /// ... six (e.g. the UR5).
            Chain6: SerialChain<6>, 6, 3, chain;
            /// ... seven (e.g. the Panda).
            Chain7: SerialChain<7>, 7, 3, chain;
        }
    };
}
pub(crate) use robots;

/// [`RobotSetup`], its dispatch and the joint counts of a URDF chain, from
/// the list of [`robots!`].
macro_rules! robot_setup {
    ($($(#[doc = $doc:expr])* $variant:ident: $robot:ty, $n:literal, $d:literal $(, $chain:ident)?;)*) => {
        /// A built scenario, for whichever robot its `[arm]` describes. The
        /// robot fixes the number of joints `N` and the task dimension `D`
        /// at compile time; [`RobotSetup::visit`] hands the typed [`Setup`]
        /// to code written once for any `N` and `D`.
        /// Every variant is boxed: the setups are large and of different
        /// sizes.
        #[derive(Debug, Clone)]
        #[non_exhaustive]
        pub enum RobotSetup {
            $($(#[doc = $doc])* $variant(Box<Setup<$robot, $n, $d>>),)*
        }

        /// A validated scenario, resolved for whichever robot its `[arm]`
        /// describes, one variant per [`RobotSetup`] variant.
        #[derive(Debug, Clone)]
        pub(crate) enum CheckedArm {
            $($variant(Box<Checked<$robot, $n, $d>>),)*
        }

        impl CheckedArm {
            /// The setup of `spec` (the scenario this was checked from), in
            /// its variant.
            pub(crate) fn build(&self, spec: &ScenarioSpec) -> Result<RobotSetup, ScenarioError> {
                match self { $(Self::$variant(checked) => Ok(RobotSetup::$variant(Box::new(checked.build(spec)?))),)* }
            }
        }

        $(impl RunAllCompiled<$n, $d> for Setup<$robot, $n, $d> {
            fn run_all_compiled(&self) -> Result<Vec<ControllerRun<$n, $d>>, ScenarioError> {
                self.run_all()
            }
        })*

        /// The joint counts a URDF chain may have, in increasing order.
        const CHAIN_JOINTS: &[usize] = &[$($(chain_joints!($chain $n),)?)*];

        impl RobotSetup {
            /// Runs `visitor` on the typed setup.
            pub fn visit<V: SetupVisitor>(&self, visitor: V) -> V::Output {
                match self { $(Self::$variant(setup) => visitor.visit(&**setup),)* }
            }

            /// Runs every controller of the scenario, one after the other
            /// (as [`Setup::run_all`]), and hands the typed setup and the
            /// runs to `visitor`. The simulation is compiled here, once per
            /// robot type, whatever the visitor: only the visitor's own code
            /// is compiled where it is written.
            ///
            /// # Errors
            /// As [`Setup::run_all`].
            pub fn run_all_visit<V: RunsVisitor>(&self, visitor: V) -> Result<V::Output, ScenarioError> {
                match self { $(Self::$variant(setup) => Ok(visitor.visit(&**setup, &setup.run_all_compiled()?)),)* }
            }

            /// Control steps of the scenario's run.
            pub fn steps(&self) -> usize {
                match self { $(Self::$variant(setup) => setup.steps,)* }
            }

            /// The scenario name.
            pub fn name(&self) -> &str {
                match self { $(Self::$variant(setup) => &setup.name,)* }
            }
        }
    };
}

/// `$n` (a chain's joint count), for a `chain` entry of [`robots!`].
macro_rules! chain_joints {
    (chain $n:literal) => {
        $n
    };
}
pub(crate) use chain_joints;

robots!(robot_setup);

/// Largest number of joints of a URDF chain.
pub const MAX_JOINTS: usize = CHAIN_JOINTS[CHAIN_JOINTS.len() - 1];

/// Fewest joints of a URDF chain: a contour needs two task coordinates.
pub const MIN_JOINTS: usize = CHAIN_JOINTS[0];

/// The list of a URDF chain's joint counts has no gap.
const _: () = assert!(CHAIN_JOINTS.len() == MAX_JOINTS - MIN_JOINTS + 1);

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

impl RobotSetup {
    /// The scenario's controller `name` with its joint count and task
    /// dimension erased, following the scenario's reference (a copy of
    /// it); `None` when the scenario has no controller of that name.
    ///
    /// # Errors
    /// As [`Setup::controllers`].
    pub fn erased_controller(&self, name: &str) -> Result<Option<Box<dyn ErasedController>>, ScenarioError> {
        struct Controller<'a>(&'a str);
        impl SetupVisitor for Controller<'_> {
            type Output = Result<Option<Box<dyn ErasedController>>, ScenarioError>;
            fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
                let reference = std::sync::Arc::new(setup.reference.clone());
                Ok(setup.controller(self.0)?.map(|c| erase(c, Some(reference))))
            }
        }
        self.visit(Controller(name))
    }

    /// A fresh plant of the scenario at its initial state, with its number
    /// of joints erased (the project's simulation of the arm, as a stand-in
    /// for the robot in a binding's own loop).
    ///
    /// # Errors
    /// As [`Setup::plant`].
    pub fn erased_plant(&self) -> Result<Box<dyn ErasedPlant>, ScenarioError> {
        struct Plant;
        impl SetupVisitor for Plant {
            type Output = Result<Box<dyn ErasedPlant>, ScenarioError>;
            fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
                Ok(erase_plant(setup.plant()?))
            }
        }
        self.visit(Plant)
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
