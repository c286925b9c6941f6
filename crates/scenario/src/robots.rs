//! A validated scenario resolved for its robot type ([`Checked`]: the
//! typed arm and the components, resolved once, when the scenario is
//! validated), and the build of its setup from it: the models, the path and
//! the joint reference, written once for every family and robot type.

use std::sync::Arc;

use cesmpc_contour::Trajectory;

use crate::build::{RobotParts, Setup};
use crate::config::Components;
use crate::error::ScenarioError;
use crate::families::TypedArm;
use crate::paths::timing;
use crate::robot::Robot;
use crate::spec::ScenarioSpec;

/// A validated scenario for the robot type `R`: its arm typed and its
/// components resolved and checked.
pub(crate) struct Checked<R, const N: usize, const D: usize> {
    /// The arm as `R`.
    pub(crate) arm: Arc<dyn TypedArm<R, N, D> + Send + Sync>,
    /// The plant, limits, metrics, faults, guard and controllers.
    pub(crate) components: Components<N>,
}

impl<R, const N: usize, const D: usize> Clone for Checked<R, N, D> {
    fn clone(&self) -> Self {
        Self { arm: self.arm.clone(), components: self.components.clone() }
    }
}

impl<R, const N: usize, const D: usize> std::fmt::Debug for Checked<R, N, D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Checked").field("joints", &N).field("task_dimension", &D).finish_non_exhaustive()
    }
}

impl<R: Robot<N, D>, const N: usize, const D: usize> Checked<R, N, D> {
    /// The setup of `spec` (the scenario this was checked from).
    pub(crate) fn build(&self, spec: &ScenarioSpec) -> Result<Setup<R, N, D>, ScenarioError> {
        Setup::assemble(spec, self.parts(spec)?, self.components.clone())
    }

    /// The robot's part of the setup: the controllers' model and the
    /// plant's arm (with `[plant.mismatch]`), the path, and the joint
    /// reference within the position limits the controllers keep
    /// (`[limits]` and its margins applied).
    fn parts(&self, spec: &ScenarioSpec) -> Result<RobotParts<R, N, D>, ScenarioError> {
        let arm = &self.arm;
        let path = arm.path(&spec.path)?;
        let model = arm.model()?;
        let plant_arm = arm.plant_model(&spec.plant.mismatch)?;
        let r = &spec.run;
        let steps = r.steps();
        let trajectory = Trajectory { path: path.clone(), timing: timing(&spec.timing, &spec.path)? };
        let count = steps + 1 + spec.controller.max_horizon();
        let kept = &self.components.kept;
        let position: Vec<(f64, f64)> = (0..N).map(|j| (kept.lower[j], kept.upper[j])).collect();
        let sampling = (r.sample_period, r.singularity_margin, count);
        let reference = arm.reference(&model, &trajectory, sampling, &position)?;
        Ok(RobotParts { model, plant_arm, path, reference, steps })
    }
}
