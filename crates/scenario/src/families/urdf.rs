//! `model = "urdf"`: the serial chain of a URDF file ([`SerialChain`], in
//! a plane for two joints), its joint reference by damped least squares
//! with a posture term.

use std::sync::Arc;

use cesmpc_contour::{Path, Trajectory};
use cesmpc_control::{IkSettings, Reference};
use cesmpc_model::Plane;
use cesmpc_urdf::UrdfChain;
use nalgebra::Vector3;
use serde::Deserialize;

use super::{ArmFamily, ArmVisitor, ResolvedFamily, TypedArm};
use crate::config::Components;
use crate::error::ScenarioError;
use crate::joints::{ChainTask, ChainVisitor, visit_chain};
use crate::robot::Robot;
use crate::robot_setup::CheckedArm;
use crate::robots::Checked;
use crate::settings::{ArmLimits, per_joint};
use crate::spec::{MismatchSpec, PathSpec, PerJoint, default_zero};
use crate::validate::Check;

/// `[arm]` of `model = "urdf"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UrdfSpec {
    /// The URDF file; a relative path is taken from the scenario file's
    /// folder.
    pub file: String,
    /// Base link.
    pub base: String,
    /// Tip link.
    pub tip: String,
    /// Configuration the inverse kinematics starts from, and the rest
    /// configuration of the posture term, rad (default 0 for every joint).
    #[serde(default = "default_zero")]
    pub initial: PerJoint,
    /// Gain of the posture term in the null space, 1/s (default 1).
    #[serde(default = "default_posture_gain")]
    pub posture_gain: f64,
    /// Gravity in the base frame, m/s² (default `[0, 0, -9.81]`, the URDF
    /// convention; e.g. a wall-mounted arm has it along another axis).
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -cesmpc_urdf::GRAVITY]
}

fn default_posture_gain() -> f64 {
    1.0
}

/// A URDF arm resolved: the chain from `base` to `tip` of `file`, with the
/// arm's gravity and the settings of its inverse kinematics.
#[derive(Debug, Clone, PartialEq)]
pub struct Urdf {
    /// The file, base and tip link it was read from.
    pub key: (String, String, String),
    /// The chain, with the arm's gravity.
    pub chain: Arc<UrdfChain>,
    /// Where the inverse kinematics starts, and the posture's rest, rad.
    pub initial: PerJoint,
    /// Gain of the posture term, 1/s.
    pub posture_gain: f64,
}

impl ArmFamily for UrdfSpec {
    type Resolved = Urdf;

    /// The chain of `file`, or `known`'s when it read the same file, base
    /// and tip (only the gravity may differ).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] at `arm.gravity` for a gravity that is not
    /// finite or beyond 1e6 m/s²; [`ScenarioError::Build`] at `arm.file`
    /// when the file cannot be read or the chain is refused.
    fn read(&self, known: Option<&Urdf>) -> Result<Urdf, ScenarioError> {
        let UrdfSpec { file, base, tip, gravity, initial, posture_gain } = self;
        if let Some(g) = gravity.iter().find(|g| !(g.is_finite() && g.abs() <= cesmpc_urdf::MAX_MAGNITUDE)) {
            return Err(ScenarioError::invalid("arm.gravity", *g, "must be finite and within 1e6 m/s²"));
        }
        let key = (file.clone(), base.clone(), tip.clone());
        let gravity = Vector3::from(*gravity);
        let chain = match known {
            Some(Urdf { key: k, chain, .. }) if *k == key => {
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
        Ok(Urdf { key, chain, initial: initial.clone(), posture_gain: *posture_gain })
    }

    /// A path in space, or a planar shape placed by `[path.plane]` (which a
    /// chain of fewer than 3 joints needs); one finite `arm.initial` per
    /// joint and `arm.posture_gain >= 0`; only a URDF arm's mismatch.
    fn check(&self, path: &PathSpec, mismatch: &MismatchSpec, n: usize) -> Result<(), ScenarioError> {
        match (path.is_spatial(), path.plane()) {
            (false, None) => {
                return Err(ScenarioError::invalid(
                    "path.plane",
                    "missing",
                    "a URDF arm needs [path.plane] to place a planar shape in space (or shape = \"spatial-circle\")",
                ));
            }
            (false, Some(plane)) => {
                plane.plane()?;
            }
            (true, _) if n < 3 => {
                return Err(ScenarioError::invalid(
                    "path",
                    "3-D",
                    format!(
                        "a chain of {n} joints cannot follow a path in 3-D: give a planar shape and [path.plane], \
                         the plane it moves in"
                    ),
                ));
            }
            (true, _) => {}
        }
        Check::joints("arm.initial", &self.initial, n, Check::finite)?;
        Check::non_negative("arm.posture_gain", self.posture_gain)?;
        if !mismatch.is_urdf() {
            return Err(ScenarioError::invalid(
                "plant.mismatch",
                "m1, m2, l1 or l2",
                "these factors are the two-link arm's; a URDF arm takes mass, payload and payload_offset",
            ));
        }
        Ok(())
    }

    fn file_mut(&mut self) -> Option<&mut String> {
        Some(&mut self.file)
    }
}

impl ResolvedFamily for Urdf {
    fn joints(&self) -> usize {
        self.chain.joint_names.len()
    }

    fn limits(&self) -> ArmLimits {
        ArmLimits::of_chain(&self.chain)
    }

    fn joint_names(&self) -> Vec<String> {
        self.chain.joint_names.clone()
    }

    fn takes_plane(&self) -> bool {
        self.joints() == 2
    }

    fn visit<V: ArmVisitor>(
        &self,
        plane: impl FnOnce() -> Result<Plane, ScenarioError>,
        visitor: V,
    ) -> Result<V::Output, ScenarioError> {
        /// The chain typed by its number of joints.
        struct Typed<'a, V>(&'a Urdf, V);
        impl<V: ArmVisitor> ChainVisitor for Typed<'_, V> {
            type Output = V::Output;
            fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
                self,
                task: ChainTask<R, N, D>,
            ) -> Result<V::Output, ScenarioError> {
                self.1.visit(&TypedChain { arm: self.0.clone(), task })
            }
        }
        visit_chain(self.joints(), plane, Typed(self, visitor))
    }
}

/// A URDF arm as the robot type of its task.
struct TypedChain<R, const N: usize, const D: usize> {
    arm: Urdf,
    task: ChainTask<R, N, D>,
}

impl<R, const N: usize, const D: usize> Clone for TypedChain<R, N, D> {
    fn clone(&self) -> Self {
        Self { arm: self.arm.clone(), task: self.task.clone() }
    }
}

impl<R: Robot<N, D>, const N: usize, const D: usize> TypedArm<R, N, D> for TypedChain<R, N, D> {
    fn model(&self) -> Result<R, ScenarioError> {
        self.task.model(&self.arm.chain.description, "arm.file")
    }

    /// The mass factor and the payload of `[plant.mismatch]` applied.
    fn plant_model(&self, mm: &MismatchSpec) -> Result<R, ScenarioError> {
        let plant_chain = (self.arm.chain.description.clone().with_mass_factor(mm.mass))
            .and_then(|d| d.with_payload(mm.payload, Vector3::from(mm.payload_offset)))
            .map_err(|e| ScenarioError::build_at("plant.mismatch", e))?;
        self.task.model(&plant_chain, "plant.mismatch")
    }

    fn path(&self, spec: &PathSpec) -> Result<Arc<dyn Path<D>>, ScenarioError> {
        (self.task.path)(spec)
    }

    /// By damped least squares with the posture term
    /// ([`Reference::from_task_space`]) from `arm.initial`, with
    /// `arm.posture_gain`, within `position`.
    fn reference(
        &self,
        model: &R,
        trajectory: &Trajectory<Arc<dyn Path<D>>>,
        (period, margin, count): (f64, f64, usize),
        position: &[(f64, f64)],
    ) -> Result<Reference<N, D>, ScenarioError> {
        let mut settings = IkSettings::new(per_joint::<N>("arm.initial", &self.arm.initial)?);
        settings.posture_gain = self.arm.posture_gain;
        settings.singularity_margin = margin;
        for (limit, &(lower, upper)) in settings.joint_limits.iter_mut().zip(position) {
            *limit = (lower, upper);
        }
        Reference::from_task_space(trajectory, model, &settings, period, count).map_err(ScenarioError::build)
    }

    fn checked(&self, components: Components<N>) -> CheckedArm {
        (self.task.checked)(Box::new(Checked { arm: Arc::new(self.clone()), components }))
    }
}
