//! The one dispatch on the number of joints of a URDF chain.

use std::sync::Arc;

use cesmpc_contour::Path;
use cesmpc_model::{ChainDescription, InPlane, Plane, SerialChain};

use crate::error::ScenarioError;
use crate::paths::{planar_path, spatial_path};
use crate::robot::Robot;
use crate::robot_setup::{CheckedArm, chain_joints, robots};
use crate::robot_setup::{MAX_JOINTS, MIN_JOINTS};
use crate::robots::Checked;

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
pub(crate) struct ChainTask<R, const N: usize, const D: usize> {
    /// The chain seen in its task coordinates (itself, or in a plane).
    robot: Arc<dyn Fn(SerialChain<N>) -> R + Send + Sync>,
    /// The path of `[path]` in those coordinates.
    pub(crate) path: fn(&crate::spec::PathSpec) -> Result<Arc<dyn Path<D>>, ScenarioError>,
    /// The variant of [`CheckedArm`] that holds its checked scenario.
    pub(crate) checked: fn(Box<Checked<R, N, D>>) -> CheckedArm,
}

impl<R, const N: usize, const D: usize> Clone for ChainTask<R, N, D> {
    fn clone(&self) -> Self {
        Self { robot: self.robot.clone(), path: self.path, checked: self.checked }
    }
}

impl<R, const N: usize, const D: usize> ChainTask<R, N, D> {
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
        task: ChainTask<R, N, D>,
    ) -> Result<Self::Output, ScenarioError>;
}

/// A URDF chain of `N` joints as a robot with a `D`-dimensional task: in
/// a plane (`D = 2`) or in space (`D = 3`).
trait ChainRobot<const N: usize, const D: usize>: Robot<N, D> {
    /// The chain in its task coordinates; `plane` gives the plane of a
    /// planar task and is called only then.
    fn robot(
        plane: impl FnOnce() -> Result<Plane, ScenarioError>,
    ) -> Result<impl Fn(SerialChain<N>) -> Self + Send + Sync + 'static, ScenarioError>;

    /// The path of `[path]` in the task coordinates.
    fn path(spec: &crate::spec::PathSpec) -> Result<Arc<dyn Path<D>>, ScenarioError>;
}

impl<const N: usize> ChainRobot<N, 2> for InPlane<SerialChain<N>> {
    fn robot(
        plane: impl FnOnce() -> Result<Plane, ScenarioError>,
    ) -> Result<impl Fn(SerialChain<N>) -> Self + Send + Sync + 'static, ScenarioError> {
        let plane = plane()?;
        Ok(move |c| InPlane::new(c, plane))
    }

    fn path(spec: &crate::spec::PathSpec) -> Result<Arc<dyn Path<2>>, ScenarioError> {
        planar_path(spec)
    }
}

impl<const N: usize> ChainRobot<N, 3> for SerialChain<N> {
    fn robot(
        _: impl FnOnce() -> Result<Plane, ScenarioError>,
    ) -> Result<impl Fn(SerialChain<N>) -> Self + Send + Sync + 'static, ScenarioError> {
        Ok(|c| c)
    }

    fn path(spec: &crate::spec::PathSpec) -> Result<Arc<dyn Path<3>>, ScenarioError> {
        spatial_path(spec)
    }
}

/// The one dispatch on the number of moving joints of a URDF chain, over
/// the chains of [`robots!`]: two joints are a planar task in the plane
/// that `plane` gives (called only then), three to seven a task in 3-D.
///
/// # Errors
/// [`ScenarioError::Invalid`] at `arm` for another number of joints, the
/// error of `plane`, or the visitor's.
pub(crate) fn visit_chain<V: ChainVisitor>(
    joints: usize,
    plane: impl FnOnce() -> Result<Plane, ScenarioError>,
    visitor: V,
) -> Result<V::Output, ScenarioError> {
    macro_rules! dispatch {
        ($($(#[doc = $doc:expr])* $variant:ident: $robot:ty, $n:literal, $d:literal $(, $chain:ident)?;)*) => {
            match joints {
                $($(chain_joints!($chain $n) => {
                    let robot = Arc::new(<$robot as ChainRobot<$n, $d>>::robot(plane)?);
                    let path = <$robot as ChainRobot<$n, $d>>::path;
                    visitor.visit(ChainTask { robot, path, checked: CheckedArm::$variant })
                })?)*
                n => Err(unsupported_joints(n)),
            }
        };
    }
    robots!(dispatch)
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
                _: ChainTask<R, N, D>,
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
