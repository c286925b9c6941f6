//! The one dispatch on the number of joints of a URDF chain.

use std::sync::Arc;

use cesmpc_contour::Path;
use cesmpc_model::{ChainDescription, InPlane, Plane, SerialChain};

use crate::arm::{MAX_JOINTS, MIN_JOINTS};
use crate::build::Setup;
use crate::error::ScenarioError;
use crate::paths::{planar_path, spatial_path};
use crate::robot::Robot;
use crate::robot_setup::RobotSetup;

/// The error for a URDF chain of `n` moving joints outside
/// `MIN_JOINTS..=MAX_JOINTS`.
fn unsupported_joints(n: usize) -> ScenarioError {
    ScenarioError::invalid(
        "arm",
        n,
        format!("the chain has {n} moving joints; {MIN_JOINTS}..={MAX_JOINTS} are supported"),
    )
}

/// What a chain of `N` joints is as a robot with a `D`-dimensional task:
/// the task coordinates of its tip and the paths it can follow.
pub(crate) struct ChainTask<'a, R, const N: usize, const D: usize> {
    /// The chain seen in its task coordinates (itself, or in a plane).
    pub(crate) robot: &'a dyn Fn(SerialChain<N>) -> R,
    /// The path of `[path]` in those coordinates.
    pub(crate) path: fn(&crate::spec::PathSpec) -> Result<Arc<dyn Path<D>>, ScenarioError>,
    /// The variant of [`RobotSetup`] that holds its setup.
    pub(crate) setup: fn(Box<Setup<R, N, D>>) -> RobotSetup,
}

impl<R, const N: usize, const D: usize> ChainTask<'_, R, N, D> {
    /// The chain `description` (of `N` moving joints) as this task's robot.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] at `context` when the model refuses the
    /// description.
    pub(crate) fn model(&self, description: &ChainDescription, context: &str) -> Result<R, ScenarioError> {
        let chain = SerialChain::<N>::new(description).map_err(|e| ScenarioError::build_at(context, e))?;
        Ok((self.robot)(chain))
    }
}

/// Code written once for a URDF chain of any supported number of joints.
pub(crate) trait ChainVisitor {
    /// What the visit returns.
    type Output;
    /// Called with the chain's task for its number of joints `N`.
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
        self,
        task: ChainTask<'_, R, N, D>,
    ) -> Result<Self::Output, ScenarioError>;
}

/// The one dispatch on the number of moving joints of a URDF chain: two
/// joints are a planar task in the plane that `plane` gives (called only
/// then), three to seven a task in 3-D.
///
/// # Errors
/// [`ScenarioError::Invalid`] at `arm` for another number of joints, the
/// error of `plane`, or the visitor's.
pub(crate) fn visit_chain<V: ChainVisitor>(
    joints: usize,
    plane: impl FnOnce() -> Result<Plane, ScenarioError>,
    visitor: V,
) -> Result<V::Output, ScenarioError> {
    macro_rules! spatial {
        ($($n:literal => $variant:ident),*) => {
            match joints {
                2 => {
                    let plane = plane()?;
                    let robot = move |c| InPlane::new(c, plane);
                    visitor.visit(ChainTask { robot: &robot, path: planar_path, setup: RobotSetup::Chain2 })
                }
                $($n => {
                    let robot = |c: SerialChain<$n>| c;
                    visitor.visit(ChainTask { robot: &robot, path: spatial_path, setup: RobotSetup::$variant })
                })*
                n => Err(unsupported_joints(n)),
            }
        };
    }
    spatial!(3 => Chain3, 4 => Chain4, 5 => Chain5, 6 => Chain6, 7 => Chain7)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dispatch takes exactly `MIN_JOINTS..=MAX_JOINTS`, with the task
    /// dimension of the rule (2 joints: planar, more: 3-D), and asks for a
    /// plane only for two joints.
    #[test]
    fn the_dispatch_covers_the_supported_joint_counts() {
        struct Dimensions;
        impl ChainVisitor for Dimensions {
            type Output = (usize, usize);
            fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
                self,
                _: ChainTask<'_, R, N, D>,
            ) -> Result<(usize, usize), ScenarioError> {
                Ok((N, D))
            }
        }
        let x = nalgebra::Vector3::x();
        for n in 0..=MAX_JOINTS + 2 {
            let mut asked = false;
            let plane = || {
                asked = true;
                Ok(Plane::new(nalgebra::Vector3::zeros(), nalgebra::Vector3::z(), x).expect("a plane"))
            };
            let visited = visit_chain(n, plane, Dimensions);
            match n {
                MIN_JOINTS..=MAX_JOINTS => {
                    assert_eq!(visited.expect("supported"), (n, if n == 2 { 2 } else { 3 }));
                }
                _ => assert!(visited.is_err(), "{n} joints"),
            }
            assert_eq!(asked, n == 2, "{n} joints");
        }
    }
}
