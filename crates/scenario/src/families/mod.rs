//! The registry of robot families. A family is a module with its `[arm]`
//! table ([`ArmFamily`]: its keys beside `model`, its checks, its files
//! read once), what that table resolves to ([`ResolvedFamily`]: the arm's
//! joint count, limits and names) and its typed parts for the robot type
//! of its joint count ([`TypedArm`]: the models, the path, the joint
//! reference and its [`CheckedArm`] variant). The list at the end of this
//! file is the one place the families are named; from it come the schema's
//! [`ArmSpec`] (one variant per family, chosen by `model`), the resolved
//! [`ResolvedArm`] and their dispatch. The robot types themselves are
//! listed by [`robots!`](crate::robot_setup).

use std::sync::Arc;

use cesmpc_contour::{Path, Trajectory};
use cesmpc_control::Reference;
use cesmpc_model::Plane;
use serde::Deserialize;

use crate::config::Components;
use crate::erased_robot::Limits;
use crate::error::ScenarioError;
use crate::robot::Robot;
use crate::robot_setup::CheckedArm;
use crate::settings::ArmLimits;
use crate::spec::{MismatchSpec, PathSpec};

/// A robot family's `[arm]` table.
pub(crate) trait ArmFamily {
    /// What the table resolves to.
    type Resolved: ResolvedFamily;

    /// Reads the table's files, or takes them from `known` (the resolution
    /// of a table of the same family) when it read the same ones.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field, [`ScenarioError::Build`]
    /// when a file cannot be read or its content is refused.
    fn read(&self, known: Option<&Self::Resolved>) -> Result<Self::Resolved, ScenarioError>;

    /// The checks of the table (of `n` joints) with the `[path]` it follows
    /// and the plant's `[plant.mismatch]`.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field.
    fn check(&self, path: &PathSpec, mismatch: &MismatchSpec, n: usize) -> Result<(), ScenarioError>;

    /// The file the table names, to be found next to the scenario file when
    /// it is relative; `None` for a family without one.
    fn file_mut(&mut self) -> Option<&mut String> {
        None
    }
}

/// A resolved `[arm]`.
pub(crate) trait ResolvedFamily: std::fmt::Debug + Clone + PartialEq {
    /// Number of joints.
    fn joints(&self) -> usize;

    /// The limits the arm states (before `[plant]` and `[limits]`).
    fn limits(&self) -> ArmLimits;

    /// The joints' names.
    fn joint_names(&self) -> Vec<String>;

    /// Whether the arm's task is a plane placed in space, which a plane
    /// (`[path.plane]`, a recipe's `plane`) gives.
    fn takes_plane(&self) -> bool {
        false
    }

    /// Hands the arm, typed by its robot type, to `visitor`; `plane` gives
    /// the plane of a task that [takes one](ResolvedFamily::takes_plane)
    /// and is called only then.
    ///
    /// # Errors
    /// The error of `plane` or the visitor's; [`ScenarioError::Invalid`]
    /// for an arm no robot type of this build takes.
    fn visit<V: ArmVisitor>(
        &self,
        plane: impl FnOnce() -> Result<Plane, ScenarioError>,
        visitor: V,
    ) -> Result<V::Output, ScenarioError>;
}

/// Code written once for an arm of any family and robot type.
pub(crate) trait ArmVisitor {
    /// What the visit returns.
    type Output;
    /// Called with the typed arm.
    fn visit<A: TypedArm<R, N, D>, R: Robot<N, D>, const N: usize, const D: usize>(
        self,
        arm: &A,
    ) -> Result<Self::Output, ScenarioError>;
}

/// A resolved arm as the robot type `R` of `N` joints and a `D`-dimensional
/// task.
pub(crate) trait TypedArm<R, const N: usize, const D: usize> {
    /// The controllers' model of the arm.
    ///
    /// # Errors
    /// [`ScenarioError`] at the field whose values the model refuses.
    fn model(&self) -> Result<R, ScenarioError>;

    /// The plant's arm: the model with `[plant.mismatch]` applied.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] at `plant.mismatch` when the model refuses
    /// the mismatched values.
    fn plant_model(&self, mismatch: &MismatchSpec) -> Result<R, ScenarioError>;

    /// The path of `[path]` in the task coordinates.
    ///
    /// # Errors
    /// [`ScenarioError`] naming the `[path]` field at fault.
    fn path(&self, spec: &PathSpec) -> Result<Arc<dyn Path<D>>, ScenarioError>;

    /// The joint reference along `trajectory`: `count` samples `period` (s)
    /// apart, `margin` away from singularities (`sampling` is `(period,
    /// margin, count)`), within the position limits
    /// `position` (per joint, rad) where the family's inverse kinematics
    /// takes them.
    ///
    /// # Errors
    /// [`ScenarioError::Build`] when the path cannot be followed.
    fn reference(
        &self,
        model: &R,
        trajectory: &Trajectory<Arc<dyn Path<D>>>,
        sampling: (f64, f64, usize),
        position: &[(f64, f64)],
    ) -> Result<Reference<N, D>, ScenarioError>;

    /// The validated scenario of this arm and its `components`, in its
    /// [`CheckedArm`] variant.
    fn checked(&self, components: Components<N>) -> CheckedArm;
}

/// The schema's [`ArmSpec`], the resolved [`ResolvedArm`] and their
/// dispatch, from the list of families: per module, each family's name
/// (the value of `model`, with the family's `cfg` if any), its variant,
/// its table's type and the type the table resolves to.
macro_rules! registry {
    ($($module:ident: $(#[doc = $doc:expr])* $(#[cfg($when:meta)])? $name:literal => $variant:ident($spec:ident -> $resolved:ident);)*) => {
        $(mod $module; $(#[cfg($when)])? pub use $module::{$resolved, $spec};)*

        /// `[arm]`: the arm as the controllers know it, chosen by `model`.
        #[derive(Debug, Clone, PartialEq, Deserialize)]
        #[serde(tag = "model")]
        pub enum ArmSpec {
            $($(#[cfg($when)])? $(#[doc = $doc])* #[serde(rename = $name)] $variant($spec),)*
        }

        /// `[arm]` resolved: its files read once, when a scenario is
        /// loaded (the scenarios derived from it, a sweep's points, share
        /// them: [`crate::Scenario::from_table_reusing`]).
        #[derive(Debug, Clone, PartialEq)]
        pub enum ResolvedArm {
            $($(#[cfg($when)])? $(#[doc = $doc])* $variant($resolved),)*
        }

        impl ArmSpec {
            /// The family's name, the value of `model`.
            pub fn model(&self) -> &'static str {
                match self { $($(#[cfg($when)])? Self::$variant(_) => $name,)* }
            }

            /// [`ArmFamily::read`] of the table's family; `known` is reused
            /// when it is of the same family.
            pub(crate) fn read(&self, known: Option<&ResolvedArm>) -> Result<ResolvedArm, ScenarioError> {
                match self {
                    $($(#[cfg($when)])? Self::$variant(s) => {
                        let known = match known {
                            Some(ResolvedArm::$variant(k)) => Some(k),
                            #[allow(unreachable_patterns, reason = "with one family every arm is of it")]
                            _ => None,
                        };
                        s.read(known).map(ResolvedArm::$variant)
                    })*
                }
            }

            /// [`ArmFamily::check`] of the table's family.
            pub(crate) fn check(&self, path: &PathSpec, mismatch: &MismatchSpec, n: usize) -> Result<(), ScenarioError> {
                match self { $($(#[cfg($when)])? Self::$variant(s) => s.check(path, mismatch, n),)* }
            }

            /// [`ArmFamily::file_mut`] of the table's family.
            pub(crate) fn file_mut(&mut self) -> Option<&mut String> {
                match self { $($(#[cfg($when)])? Self::$variant(s) => s.file_mut(),)* }
            }
        }

        impl ResolvedArm {
            /// Number of joints of the arm.
            pub fn joints(&self) -> usize {
                match self { $($(#[cfg($when)])? Self::$variant(r) => r.joints(),)* }
            }

            /// The joints' names.
            pub fn joint_names(&self) -> Vec<String> {
                match self { $($(#[cfg($when)])? Self::$variant(r) => r.joint_names(),)* }
            }

            /// [`ResolvedFamily::limits`].
            pub(crate) fn limits(&self) -> ArmLimits {
                match self { $($(#[cfg($when)])? Self::$variant(r) => r.limits(),)* }
            }

            /// [`ResolvedFamily::takes_plane`].
            pub(crate) fn takes_plane(&self) -> bool {
                match self { $($(#[cfg($when)])? Self::$variant(r) => r.takes_plane(),)* }
            }

            /// [`ResolvedFamily::visit`].
            pub(crate) fn visit<V: ArmVisitor>(
                &self,
                plane: impl FnOnce() -> Result<Plane, ScenarioError>,
                visitor: V,
            ) -> Result<V::Output, ScenarioError> {
                match self { $($(#[cfg($when)])? Self::$variant(r) => r.visit(plane, visitor),)* }
            }
        }
    };
}

impl ResolvedArm {
    /// The torque and position limits the arm's file states, if it has
    /// one: those of [`ResolvedFamily::limits`] when they include torque
    /// limits (a file's efforts).
    pub(crate) fn stated_limits(&self) -> Option<Limits> {
        let ArmLimits { torque, position, .. } = self.limits();
        torque.map(|torque| Limits { torque, position })
    }
}

registry! {
    two_link:
        /// `model = "two-link"`: the paper's planar two-link arm with point
        /// masses at the link tips (two joints, planar task space).
        "two-link" => TwoLink(TwoLinkSpec -> TwoLink);
    urdf:
        /// `model = "urdf"`: the serial chain from `base` to `tip` of a URDF
        /// file (2 to 7 moving joints; task space: the position of the tip
        /// link's origin in the base frame, gravity along -z).
        "urdf" => Urdf(UrdfSpec -> Urdf);
    // A family of this crate's tests only (its module is empty otherwise):
    // that a family is its module and its line here is checked on every
    // test run.
    scratch:
        /// The paper's arm with its parameters built in.
        #[cfg(test)]
        "scratch-paper" => ScratchPaper(ScratchPaperSpec -> ScratchPaper);
}
