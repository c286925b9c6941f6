//! How each robot family builds its part of a setup: the models, the path
//! and the joint reference.

use std::sync::Arc;

use cesmpc_contour::{Path, Trajectory};
use cesmpc_control::{IkSettings, Reference};
use cesmpc_model::{Dynamics, Elbow, Kinematics, TwoLinkArm, TwoLinkParams};
use cesmpc_urdf::UrdfChain;
use nalgebra::Vector3;

use crate::arm::ResolvedArm;
use crate::build::{RobotParts, Setup};
use crate::error::ScenarioError;
use crate::joints::{ChainTask, ChainVisitor, visit_chain};
use crate::paths::{planar_path, timing};
use crate::robot::Robot;
use crate::robot_setup::RobotSetup;
use crate::settings::{ArmLimits, per_joint};
use crate::spec::{PerJoint, ScenarioSpec};

impl RobotSetup {
    /// Builds the setup of a validated scenario with the arm's files.
    pub(crate) fn new(spec: &ScenarioSpec, files: &ResolvedArm) -> Result<Self, ScenarioError> {
        let (chain, initial, posture_gain) = match files {
            ResolvedArm::TwoLink { params, elbow } => {
                return Ok(Self::TwoLink(Box::new(Setup::assemble(spec, two_link(spec, *params, *elbow)?)?)));
            }
            ResolvedArm::Urdf { chain, initial, posture_gain, .. } => (chain, initial, *posture_gain),
        };
        /// The setup of a chain, in the variant of its number of joints.
        struct Build<'a>(&'a ScenarioSpec, &'a UrdfChain, (&'a PerJoint, f64));
        impl ChainVisitor for Build<'_> {
            type Output = RobotSetup;
            fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
                self,
                task: ChainTask<'_, R, N, D>,
            ) -> Result<RobotSetup, ScenarioError> {
                let setup = Setup::assemble(self.0, urdf_parts(self.0, self.1, self.2, &task)?)?;
                Ok((task.setup)(Box::new(setup)))
            }
        }
        let plane = || spec.path.chain_plane();
        visit_chain(chain.joint_names.len(), plane, Build(spec, chain, (initial, posture_gain)))
    }
}

/// A URDF chain's part of a setup: the model and the plant chain (with the
/// mass factor and payload of `[plant.mismatch]`), each seen through
/// `robot` (the task coordinates), the path, and the joint reference by
/// damped least squares with the posture term (`Reference::from_task_space`)
/// within the file's joint limits.
fn urdf_parts<R, const N: usize, const D: usize>(
    spec: &ScenarioSpec,
    chain: &UrdfChain,
    (initial, posture_gain): (&PerJoint, f64),
    task: &ChainTask<'_, R, N, D>,
) -> Result<RobotParts<R, N, D>, ScenarioError>
where
    R: Dynamics<N> + Kinematics<N, D>,
{
    let path = (task.path)(&spec.path)?;
    let model = task.model(&chain.description, "arm.file")?;
    let mm = &spec.plant.mismatch;
    let plant_chain = (chain.description.clone().with_mass_factor(mm.mass))
        .and_then(|d| d.with_payload(mm.payload, Vector3::from(mm.payload_offset)))
        .map_err(|e| ScenarioError::build_at("plant.mismatch", e))?;
    let plant_arm = task.model(&plant_chain, "plant.mismatch")?;
    let r = &spec.run;
    let steps = r.steps();
    let trajectory = Trajectory { path: path.clone(), timing: timing(&spec.timing, &spec.path)? };
    let count = steps + 1 + spec.controller.max_horizon();
    // The reference stays within the limits the controllers keep
    // (`[limits]` and its margins applied).
    let torque = spec.plant_settings::<N>(Some(&chain.torque_limits))?.torque_limit;
    let (_, kept) = ArmLimits::of_chain(chain).resolve::<N>(&spec.limits, torque)?;
    let position: Vec<(f64, f64)> = (0..N).map(|j| (kept.lower[j], kept.upper[j])).collect();
    let reference = chain_reference(
        &model,
        &position,
        (initial, posture_gain),
        &trajectory,
        r.sample_period,
        r.singularity_margin,
        count,
    )?;
    Ok(RobotParts { plant_arm, model, path, reference, steps, arm_limits: ArmLimits::of_chain(chain) })
}

/// The two-link arm's part of a setup: the model and the mismatched plant
/// arm, the planar path, and the joint reference by its closed-form inverse
/// kinematics on the chosen elbow branch.
fn two_link(
    spec: &ScenarioSpec,
    params: TwoLinkParams,
    elbow: Elbow,
) -> Result<RobotParts<TwoLinkArm, 2, 2>, ScenarioError> {
    let model = TwoLinkArm::new(params).map_err(ScenarioError::build)?;
    let TwoLinkParams { m1, m2, l1, l2, g } = params;
    let mm = &spec.plant.mismatch;
    let plant_arm =
        TwoLinkArm::new(TwoLinkParams { m1: m1 * mm.m1, m2: m2 * mm.m2, l1: l1 * mm.l1, l2: l2 * mm.l2, g })
            .map_err(ScenarioError::build)?;
    let path = planar_path(&spec.path)?;
    let r = &spec.run;
    let steps = r.steps();
    let trajectory = Trajectory { path: path.clone(), timing: timing(&spec.timing, &spec.path)? };
    let count = steps + 1 + spec.controller.max_horizon();
    let reference = two_link_reference(&model, elbow, &trajectory, r.sample_period, r.singularity_margin, count)?;
    Ok(RobotParts { model, plant_arm, path, reference, steps, arm_limits: ArmLimits::two_link() })
}

/// The joint reference of a URDF chain along `trajectory`: `count` samples
/// `T` apart by damped least squares with the posture term
/// ([`Reference::from_task_space`]) from `arm.initial`, with
/// `arm.posture_gain`, within the position limits `position` (per joint)
/// and `margin` away from singularities.
pub(crate) fn chain_reference<R: Kinematics<N, D>, const N: usize, const D: usize>(
    model: &R,
    position: &[(f64, f64)],
    (initial, posture_gain): (&PerJoint, f64),
    trajectory: &Trajectory<Arc<dyn Path<D>>>,
    period: f64,
    margin: f64,
    count: usize,
) -> Result<Reference<N, D>, ScenarioError> {
    let mut settings = IkSettings::new(per_joint::<N>("arm.initial", initial)?);
    settings.posture_gain = posture_gain;
    settings.singularity_margin = margin;
    for (limit, &(lower, upper)) in settings.joint_limits.iter_mut().zip(position) {
        *limit = (lower, upper);
    }
    Reference::from_task_space(trajectory, model, &settings, period, count).map_err(ScenarioError::build)
}

/// The joint reference of the paper's arm along `trajectory`: `count`
/// samples `T` apart by its closed-form inverse kinematics on the `elbow`
/// branch, `margin` away from singularities.
pub(crate) fn two_link_reference(
    model: &TwoLinkArm,
    elbow: Elbow,
    trajectory: &Trajectory<Arc<dyn Path<2>>>,
    period: f64,
    margin: f64,
    count: usize,
) -> Result<Reference<2, 2>, ScenarioError> {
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
