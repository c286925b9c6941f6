//! `model = "two-link"`: the paper's planar two-link arm
//! ([`TwoLinkArm`]), its joint reference by closed-form inverse kinematics.

use std::sync::Arc;

use cesmpc_contour::{Path, Trajectory};
use cesmpc_control::Reference;
use cesmpc_model::{Elbow, Plane, TwoLinkArm, TwoLinkParams};
use serde::Deserialize;

use super::{ArmFamily, ArmVisitor, ResolvedFamily, TypedArm};
use crate::config::Components;
use crate::error::{ScenarioError, model_error};
use crate::paths::planar_path;
use crate::robot_setup::CheckedArm;
use crate::robots::Checked;
use crate::settings::ArmLimits;
use crate::spec::{MismatchSpec, PathSpec};

/// `[arm]` of `model = "two-link"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TwoLinkSpec {
    /// Tip mass of link 1, kg.
    pub m1: f64,
    /// Tip mass of link 2, kg.
    pub m2: f64,
    /// Length of link 1, m.
    pub l1: f64,
    /// Length of link 2, m.
    pub l2: f64,
    /// Gravity, m/s², along -y.
    pub g: f64,
    /// Inverse-kinematics branch used for the joint reference (default
    /// positive).
    #[serde(default)]
    pub elbow: Elbow,
}

/// The two-link arm resolved: its parameters (checked when the model is
/// made) and the inverse kinematics' branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLink {
    /// Masses, lengths and gravity.
    pub params: TwoLinkParams,
    /// The inverse kinematics' branch.
    pub elbow: Elbow,
}

impl ArmFamily for TwoLinkSpec {
    type Resolved = TwoLink;

    fn read(&self, _: Option<&TwoLink>) -> Result<TwoLink, ScenarioError> {
        let TwoLinkSpec { m1, m2, l1, l2, g, elbow } = *self;
        Ok(TwoLink { params: TwoLinkParams { m1, m2, l1, l2, g }, elbow })
    }

    /// The model's parameters; the path planar, with no `[path.plane]`;
    /// only the two-link arm's mismatch factors.
    fn check(&self, path: &PathSpec, mismatch: &MismatchSpec, _: usize) -> Result<(), ScenarioError> {
        TwoLinkArm::new(self.read(None)?.params).map_err(|e| model_error("arm", e))?;
        if path.is_spatial() {
            return Err(ScenarioError::invalid("path", "3-D", "the two-link arm is planar: give a planar shape"));
        }
        if path.plane().is_some() {
            return Err(ScenarioError::invalid(
                "path.plane",
                "given",
                "the two-link arm moves in its own x-y plane; [path.plane] places a shape for a URDF arm",
            ));
        }
        if !mismatch.is_two_link() {
            return Err(ScenarioError::invalid(
                "plant.mismatch",
                "mass, payload or payload_offset",
                "these are a URDF arm's; the two-link arm takes the factors m1, m2, l1, l2",
            ));
        }
        Ok(())
    }
}

impl ResolvedFamily for TwoLink {
    fn joints(&self) -> usize {
        2
    }

    fn limits(&self) -> ArmLimits {
        ArmLimits::two_link()
    }

    fn joint_names(&self) -> Vec<String> {
        vec!["joint1".into(), "joint2".into()]
    }

    fn visit<V: ArmVisitor>(
        &self,
        _: impl FnOnce() -> Result<Plane, ScenarioError>,
        visitor: V,
    ) -> Result<V::Output, ScenarioError> {
        visitor.visit(self)
    }
}

impl TypedArm<TwoLinkArm, 2, 2> for TwoLink {
    fn model(&self) -> Result<TwoLinkArm, ScenarioError> {
        TwoLinkArm::new(self.params).map_err(|e| model_error("arm", e))
    }

    /// The factors `m1`, `m2`, `l1`, `l2` of `[plant.mismatch]` applied.
    fn plant_model(&self, mm: &MismatchSpec) -> Result<TwoLinkArm, ScenarioError> {
        let TwoLinkParams { m1, m2, l1, l2, g } = self.params;
        TwoLinkArm::new(TwoLinkParams { m1: m1 * mm.m1, m2: m2 * mm.m2, l1: l1 * mm.l1, l2: l2 * mm.l2, g })
            .map_err(|e| model_error("plant.mismatch", e))
    }

    fn path(&self, spec: &PathSpec) -> Result<Arc<dyn Path<2>>, ScenarioError> {
        planar_path(spec)
    }

    /// By the closed-form inverse kinematics on the elbow branch, which
    /// takes no limits (`position` is not used).
    fn reference(
        &self,
        model: &TwoLinkArm,
        trajectory: &Trajectory<Arc<dyn Path<2>>>,
        (period, margin, count): (f64, f64, usize),
        _: &[(f64, f64)],
    ) -> Result<Reference<2, 2>, ScenarioError> {
        let elbow = self.elbow;
        Reference::from_inverse_kinematics(
            trajectory,
            model,
            |p| model.inverse_kinematics(p, elbow),
            |q| model.singularity_measure(q),
            margin,
            period,
            count,
        )
        .map_err(ScenarioError::build)
    }

    fn checked(&self, components: Components<2>) -> CheckedArm {
        CheckedArm::TwoLink(Box::new(Checked { arm: Arc::new(*self), components }))
    }
}
