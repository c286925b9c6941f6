//! How a setup gets its robot's part: the models, the path and the joint
//! reference, written once for every family and robot type.

use cesmpc_contour::Trajectory;

use crate::build::{RobotParts, Setup};
use crate::error::ScenarioError;
use crate::families::{ArmVisitor, ResolvedArm, TypedArm};
use crate::paths::timing;
use crate::robot::Robot;
use crate::robot_setup::RobotSetup;
use crate::spec::ScenarioSpec;

impl RobotSetup {
    /// Builds the setup of a validated scenario with its resolved arm.
    pub(crate) fn new(spec: &ScenarioSpec, resolved: &ResolvedArm) -> Result<Self, ScenarioError> {
        /// The setup of the typed arm, in its variant.
        struct Build<'a>(&'a ScenarioSpec, &'a ResolvedArm);
        impl ArmVisitor for Build<'_> {
            type Output = RobotSetup;
            fn visit<A: TypedArm<R, N, D>, R: Robot<N, D>, const N: usize, const D: usize>(
                self,
                arm: &A,
            ) -> Result<RobotSetup, ScenarioError> {
                let setup = Setup::assemble(self.0, parts(self.0, self.1, arm)?)?;
                Ok(arm.setup(Box::new(setup)))
            }
        }
        resolved.visit(|| spec.path.chain_plane(), Build(spec, resolved))
    }
}

/// The robot's part of a setup: the controllers' model and the plant's arm
/// (with `[plant.mismatch]`), the path, and the joint reference within the
/// position limits the controllers keep (`[limits]` and its margins
/// applied).
fn parts<A, R, const N: usize, const D: usize>(
    spec: &ScenarioSpec,
    resolved: &ResolvedArm,
    arm: &A,
) -> Result<RobotParts<R, N, D>, ScenarioError>
where
    A: TypedArm<R, N, D>,
    R: Robot<N, D>,
{
    let path = arm.path(&spec.path)?;
    let model = arm.model()?;
    let plant_arm = arm.plant_model(&spec.plant.mismatch)?;
    let r = &spec.run;
    let steps = r.steps();
    let trajectory = Trajectory { path: path.clone(), timing: timing(&spec.timing, &spec.path)? };
    let count = steps + 1 + spec.controller.max_horizon();
    let arm_limits = resolved.limits();
    let torque = spec.plant_settings::<N>(arm_limits.torque.as_deref())?.torque_limit;
    let (_, kept) = arm_limits.resolve::<N>(&spec.limits, torque)?;
    let position: Vec<(f64, f64)> = (0..N).map(|j| (kept.lower[j], kept.upper[j])).collect();
    let reference = arm.reference(&model, &trajectory, (r.sample_period, r.singularity_margin, count), &position)?;
    Ok(RobotParts { model, plant_arm, path, reference, steps, arm_limits })
}
