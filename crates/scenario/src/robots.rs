use std::sync::Arc;

use cesmpc_contour::{PlanarPath, Timing, Trajectory};
use cesmpc_control::Reference;
use cesmpc_model::{Elbow, TwoLinkArm, TwoLinkParams};
use nalgebra::Vector2;

use crate::ScenarioError;
use crate::build::{Robot, RobotParts, Setup};
use crate::error::BuildError;
use crate::spec::{ArmSpec, ElbowSpec, PathSpec, ScenarioSpec, TimingSpec};

/// A built scenario, for whichever robot its `[arm]` describes. The robot
/// fixes the number of joints `N` and the task dimension `D` at compile time;
/// [`RobotSetup::visit`] hands the typed [`Setup`] to code written once for
/// any `N` and `D`.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub enum RobotSetup {
    /// `model = "two-link"`: the paper's planar arm (N = D = 2).
    TwoLink(Setup<TwoLinkArm, 2, 2>),
}

/// Code that runs on a [`Setup`] of any robot.
pub trait SetupVisitor {
    /// What the visit returns.
    type Output;
    /// Called with the typed setup.
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output;
}

impl RobotSetup {
    /// Builds the setup of a validated scenario.
    pub(crate) fn new(spec: &ScenarioSpec) -> Result<Self, ScenarioError> {
        match &spec.arm {
            ArmSpec::TwoLink { .. } => Ok(Self::TwoLink(Setup::assemble(spec, two_link(spec)?)?)),
        }
    }

    /// Runs `visitor` on the typed setup.
    pub fn visit<V: SetupVisitor>(&self, visitor: V) -> V::Output {
        match self {
            Self::TwoLink(setup) => visitor.visit(setup),
        }
    }

    /// The scenario name.
    pub fn name(&self) -> &str {
        match self {
            Self::TwoLink(setup) => &setup.name,
        }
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

fn v2(a: [f64; 2]) -> Vector2<f64> {
    Vector2::new(a[0], a[1])
}

/// The time law of `[timing]`.
fn timing(t: &TimingSpec) -> Result<Timing, ScenarioError> {
    match (t.period, t.travel_time) {
        (Some(period), _) => Ok(Timing::Cruise { ramp: t.ramp, rate: 1.0 / period }),
        (None, Some(duration)) => Ok(Timing::RestToRest { ramp: t.ramp, duration }),
        (None, None) => {
            Err(ScenarioError::build(BuildError::Inconsistent("timing has neither period nor travel_time")))
        }
    }
}

/// A planar path of `[path]`.
fn planar_path(path: &PathSpec) -> PlanarPath {
    match *path {
        PathSpec::Circle { center, radius, start_angle } => {
            PlanarPath::Circle { center: v2(center), radius, start_angle }
        }
        PathSpec::Ellipse { center, semi_major, semi_minor, rotation, start_angle } => {
            PlanarPath::Ellipse { center: v2(center), semi_major, semi_minor, rotation, start_angle }
        }
        PathSpec::Lemniscate { center, half_width, half_height } => {
            PlanarPath::Lemniscate { center: v2(center), half_width, half_height }
        }
        PathSpec::Line { start, end } => PlanarPath::Line { start: v2(start), end: v2(end) },
    }
}

/// The two-link arm's part of a setup: the model and the mismatched plant
/// arm, the planar path, and the joint reference by its closed-form inverse
/// kinematics on the chosen elbow branch.
fn two_link(spec: &ScenarioSpec) -> Result<RobotParts<TwoLinkArm, 2, 2>, ScenarioError> {
    let ArmSpec::TwoLink { m1, m2, l1, l2, g, elbow } = spec.arm;
    let model = TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2, g }).map_err(ScenarioError::build)?;
    let mm = &spec.plant.mismatch;
    let plant_arm =
        TwoLinkArm::new(TwoLinkParams { m1: m1 * mm.m1, m2: m2 * mm.m2, l1: l1 * mm.l1, l2: l2 * mm.l2, g })
            .map_err(ScenarioError::build)?;
    let path = planar_path(&spec.path);
    let r = &spec.run;
    let steps = ((r.duration / r.sample_period).round() as usize).max(1);
    let elbow = match elbow {
        ElbowSpec::Positive => Elbow::Positive,
        ElbowSpec::Negative => Elbow::Negative,
    };
    let reference = Reference::from_inverse_kinematics(
        &Trajectory { path, timing: timing(&spec.timing)? },
        &model,
        |p| model.inverse_kinematics(p, elbow),
        |q| model.singularity_measure(q),
        r.singularity_margin,
        r.sample_period,
        steps + 1 + spec.controller.max_horizon(),
    )
    .map_err(ScenarioError::build)?;
    Ok(RobotParts { model, plant_arm, path: Arc::new(path), reference, steps })
}
