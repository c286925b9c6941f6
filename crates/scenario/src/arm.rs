//! `[arm]` resolved: its URDF file read once, and the one dispatch on the
//! number of joints of a chain.

use std::sync::Arc;

use cesmpc_contour::Path;
use cesmpc_model::{InPlane, Plane, SerialChain};
use cesmpc_urdf::UrdfChain;

use crate::ScenarioError;
use crate::build::{Robot, Setup};
use crate::robots::{RobotSetup, planar_path, spatial_path};
use crate::spec::ArmSpec;

/// Largest number of joints of a URDF chain.
pub const MAX_JOINTS: usize = 7;

/// Fewest joints of a URDF chain: a contour needs two task coordinates.
pub const MIN_JOINTS: usize = 2;

/// The files `[arm]` names, read: nothing for the two-link arm, the URDF
/// chain (with the arm's `gravity`) for `model = "urdf"`. A scenario reads
/// them once, when it is loaded; the scenarios derived from it (a sweep's
/// points) share them ([`crate::Scenario::from_table_reusing`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ArmFiles {
    /// `model = "two-link"`: no file.
    TwoLink,
    /// `model = "urdf"`: the chain from `base` to `tip` of `file`.
    Urdf {
        /// The file, base and tip link it was read from.
        key: (String, String, String),
        /// The chain, with the arm's gravity.
        chain: Arc<UrdfChain>,
    },
}

impl ArmFiles {
    /// Reads the files of `arm`, or takes them from `known` when it read the
    /// same file, base and tip (only the gravity may differ).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] at `arm.gravity` for a gravity that is not
    /// finite or beyond 1e6 m/s²; [`ScenarioError::Build`] at `arm.file`
    /// when the file cannot be read or the chain is refused.
    pub(crate) fn read(arm: &ArmSpec, known: Option<&ArmFiles>) -> Result<Self, ScenarioError> {
        let ArmSpec::Urdf { file, base, tip, gravity, .. } = arm else { return Ok(Self::TwoLink) };
        if let Some(g) = gravity.iter().find(|g| !(g.is_finite() && g.abs() <= cesmpc_urdf::MAX_MAGNITUDE)) {
            return Err(ScenarioError::invalid("arm.gravity", *g, "must be finite and within 1e6 m/s²"));
        }
        let key = (file.clone(), base.clone(), tip.clone());
        let gravity = nalgebra::Vector3::from(*gravity);
        let chain = match known {
            Some(Self::Urdf { key: k, chain }) if *k == key => {
                if chain.description.gravity == gravity {
                    chain.clone()
                } else {
                    let mut chain = UrdfChain::clone(chain);
                    chain.description.gravity = gravity;
                    Arc::new(chain)
                }
            }
            _ => {
                let mut chain = cesmpc_urdf::read_chain(std::path::Path::new(file), base, tip)
                    .map_err(|e| ScenarioError::build_at("arm.file", e))?;
                chain.description.gravity = gravity;
                Arc::new(chain)
            }
        };
        Ok(Self::Urdf { key, chain })
    }

    /// The URDF chain, or `None` for the two-link arm.
    pub fn chain(&self) -> Option<&UrdfChain> {
        match self {
            Self::TwoLink => None,
            Self::Urdf { chain, .. } => Some(chain),
        }
    }

    /// Number of joints of the arm.
    pub fn joints(&self) -> usize {
        self.chain().map_or(2, |c| c.joint_names.len())
    }
}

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
