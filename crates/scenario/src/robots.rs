use std::sync::Arc;

use cesmpc_contour::{Path, PlanarPath, SpatialPath, Spline, Timing, Trajectory};
use cesmpc_control::{IkSettings, Reference};
use cesmpc_model::{Dynamics, Elbow, InPlane, Kinematics, SerialChain, TwoLinkArm, TwoLinkParams};
use nalgebra::{Vector2, Vector3};

use crate::ScenarioError;
use crate::arm::{ArmFiles, ChainTask, ChainVisitor, visit_chain};
use crate::build::{Robot, RobotParts, Setup};
use crate::error::BuildError;
use crate::spec::{ArmSpec, ElbowSpec, PathSpec, ScenarioSpec, TimingSpec, spline_of, waypoint_vectors};
use cesmpc_urdf::UrdfChain;

/// A built scenario, for whichever robot its `[arm]` describes. The robot
/// fixes the number of joints `N` and the task dimension `D` at compile time;
/// [`RobotSetup::visit`] hands the typed [`Setup`] to code written once for
/// any `N` and `D`.
/// Every variant is boxed: the setups are large and of different sizes.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub enum RobotSetup {
    /// `model = "two-link"`: the paper's planar arm (N = D = 2).
    TwoLink(Box<Setup<TwoLinkArm, 2, 2>>),
    /// `model = "urdf"` with two moving joints: a planar task (D = 2), the
    /// tip's coordinates in `[path.plane]`.
    Chain2(Box<Setup<InPlane<SerialChain<2>>, 2, 2>>),
    /// ... three (D = 3 from here on).
    Chain3(Box<Setup<SerialChain<3>, 3, 3>>),
    /// ... four.
    Chain4(Box<Setup<SerialChain<4>, 4, 3>>),
    /// ... five.
    Chain5(Box<Setup<SerialChain<5>, 5, 3>>),
    /// ... six (e.g. the UR5).
    Chain6(Box<Setup<SerialChain<6>, 6, 3>>),
    /// ... seven (e.g. the Panda).
    Chain7(Box<Setup<SerialChain<7>, 7, 3>>),
}

/// Code that runs on a [`Setup`] of any robot.
pub trait SetupVisitor {
    /// What the visit returns.
    type Output;
    /// Called with the typed setup.
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output;
}

/// `$body` with `$s` bound to the typed setup of every variant.
macro_rules! each_setup {
    ($value:expr, $s:ident => $body:expr) => {
        match $value {
            RobotSetup::TwoLink(boxed) => {
                let $s = &**boxed;
                $body
            }
            RobotSetup::Chain2(boxed) => {
                let $s = &**boxed;
                $body
            }
            RobotSetup::Chain3(boxed) => {
                let $s = &**boxed;
                $body
            }
            RobotSetup::Chain4(boxed) => {
                let $s = &**boxed;
                $body
            }
            RobotSetup::Chain5(boxed) => {
                let $s = &**boxed;
                $body
            }
            RobotSetup::Chain6(boxed) => {
                let $s = &**boxed;
                $body
            }
            RobotSetup::Chain7(boxed) => {
                let $s = &**boxed;
                $body
            }
        }
    };
}

impl RobotSetup {
    /// Builds the setup of a validated scenario with the arm's files.
    pub(crate) fn new(spec: &ScenarioSpec, files: &ArmFiles) -> Result<Self, ScenarioError> {
        let Some(chain) = files.chain() else {
            return Ok(Self::TwoLink(Box::new(Setup::assemble(spec, two_link(spec)?)?)));
        };
        /// The setup of a chain, in the variant of its number of joints.
        struct Build<'a>(&'a ScenarioSpec, &'a UrdfChain);
        impl ChainVisitor for Build<'_> {
            type Output = RobotSetup;
            fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
                self,
                task: ChainTask<'_, R, N, D>,
            ) -> Result<RobotSetup, ScenarioError> {
                let setup = Setup::assemble(self.0, urdf_parts(self.0, self.1, &task)?)?;
                Ok((task.setup)(Box::new(setup)))
            }
        }
        let plane = || {
            let missing = || ScenarioError::build(BuildError::Inconsistent("a two-joint chain needs [path.plane]"));
            spec.path.plane().ok_or_else(missing)?.plane()
        };
        visit_chain(chain.joint_names.len(), plane, Build(spec, chain))
    }

    /// Runs `visitor` on the typed setup.
    pub fn visit<V: SetupVisitor>(&self, visitor: V) -> V::Output {
        each_setup!(self, setup => visitor.visit(setup))
    }

    /// The scenario name.
    pub fn name(&self) -> &str {
        each_setup!(self, setup => &setup.name)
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

/// The spatial path of `[path]`: a spatial circle, a spline of 3-D
/// waypoints, or a planar shape (spline included) placed in `[path.plane]`
/// (validated: a URDF arm's path is one of them).
pub(crate) fn spatial_path(path: &PathSpec) -> Result<Arc<dyn Path<3>>, ScenarioError> {
    let at = |e| ScenarioError::build_at("path", e);
    Ok(match (path, path.plane()) {
        (PathSpec::SpatialCircle { center, normal, radius, start_direction }, _) => Arc::new(
            SpatialPath::circle(
                Vector3::from(*center),
                Vector3::from(*normal),
                *radius,
                Vector3::from(*start_direction),
            )
            .map_err(at)?,
        ),
        (PathSpec::Spline { waypoints, closed, .. }, None) => Arc::new(spline_of::<3>(waypoints, *closed).map_err(at)?),
        (PathSpec::Spline { waypoints, closed, .. }, Some(plane)) => {
            // The planar spline placed in the plane is the spline through the
            // placed waypoints (an isometry keeps the chord lengths).
            let plane = plane.plane()?;
            let placed: Vec<Vector3<f64>> = waypoint_vectors::<2>(waypoints).iter().map(|p| plane.point(p)).collect();
            Arc::new(Spline::through(&placed, *closed).map_err(at)?)
        }
        (_, Some(plane)) => Arc::new(SpatialPath::placed(planar_shape(path)?, plane.plane()?)),
        _ => {
            return Err(ScenarioError::build(BuildError::Inconsistent(
                "a URDF arm needs a spatial path or [path.plane]",
            )));
        }
    })
}

/// A planar path of `[path]` (a shape or a spline of 2-D waypoints), in the
/// coordinates of its plane.
pub(crate) fn planar_path(path: &PathSpec) -> Result<Arc<dyn Path<2>>, ScenarioError> {
    Ok(match path {
        PathSpec::Spline { waypoints, closed, .. } => {
            Arc::new(spline_of::<2>(waypoints, *closed).map_err(|e| ScenarioError::build_at("path", e))?)
        }
        other => Arc::new(planar_shape(other)?),
    })
}

/// A planar shape of `[path]`.
fn planar_shape(path: &PathSpec) -> Result<PlanarPath, ScenarioError> {
    Ok(match *path {
        PathSpec::Circle { center, radius, start_angle, .. } => {
            PlanarPath::Circle { center: v2(center), radius, start_angle }
        }
        PathSpec::Ellipse { center, semi_major, semi_minor, rotation, start_angle, .. } => {
            PlanarPath::Ellipse { center: v2(center), semi_major, semi_minor, rotation, start_angle }
        }
        PathSpec::Lemniscate { center, half_width, half_height, .. } => {
            PlanarPath::Lemniscate { center: v2(center), half_width, half_height }
        }
        PathSpec::Line { start, end, .. } => PlanarPath::Line { start: v2(start), end: v2(end) },
        PathSpec::SpatialCircle { .. } | PathSpec::Spline { .. } => {
            return Err(ScenarioError::build(BuildError::Inconsistent("not a planar shape")));
        }
    })
}

/// A URDF chain's part of a setup: the model and the plant chain (with the
/// mass factor and payload of `[plant.mismatch]`), each seen through
/// `robot` (the task coordinates), the path, and the joint reference by
/// damped least squares with the posture term (`Reference::from_task_space`)
/// within the file's joint limits.
fn urdf_parts<R, const N: usize, const D: usize>(
    spec: &ScenarioSpec,
    chain: &UrdfChain,
    task: &ChainTask<'_, R, N, D>,
) -> Result<RobotParts<R, N, D>, ScenarioError>
where
    R: Dynamics<N> + Kinematics<N, D>,
{
    let (robot, path) = (task.robot, (task.path)(&spec.path)?);
    let ArmSpec::Urdf { initial, posture_gain, .. } = &spec.arm else {
        return Err(ScenarioError::build(BuildError::Inconsistent("not a URDF arm")));
    };
    let model = robot(SerialChain::<N>::new(&chain.description).map_err(|e| ScenarioError::build_at("arm.file", e))?);
    let mm = &spec.plant.mismatch;
    let plant_arm = robot(
        chain
            .description
            .clone()
            .with_mass_factor(mm.mass)
            .and_then(|d| d.with_payload(mm.payload, Vector3::from(mm.payload_offset)))
            .and_then(|d| SerialChain::<N>::new(&d))
            .map_err(|e| ScenarioError::build_at("plant.mismatch", e))?,
    );
    let r = &spec.run;
    let steps = r.steps();
    let initial = crate::build::per_joint::<N>("arm.initial", initial)?;
    let mut settings = IkSettings::new(initial);
    settings.posture_gain = *posture_gain;
    settings.singularity_margin = r.singularity_margin;
    for (limit, &(lower, upper)) in settings.joint_limits.iter_mut().zip(&chain.position_limits) {
        *limit = (lower, upper);
    }
    let reference = Reference::from_task_space(
        &Trajectory { path: path.clone(), timing: timing(&spec.timing)? },
        &model,
        &settings,
        r.sample_period,
        steps + 1 + spec.controller.max_horizon(),
    )
    .map_err(ScenarioError::build)?;
    Ok(RobotParts { plant_arm, model, path, reference, steps, default_torque_limit: Some(chain.torque_limits.clone()) })
}

/// The two-link arm's part of a setup: the model and the mismatched plant
/// arm, the planar path, and the joint reference by its closed-form inverse
/// kinematics on the chosen elbow branch.
fn two_link(spec: &ScenarioSpec) -> Result<RobotParts<TwoLinkArm, 2, 2>, ScenarioError> {
    let ArmSpec::TwoLink { m1, m2, l1, l2, g, elbow } = spec.arm else {
        return Err(ScenarioError::build(BuildError::Inconsistent("not the two-link arm")));
    };
    let model = TwoLinkArm::new(TwoLinkParams { m1, m2, l1, l2, g }).map_err(ScenarioError::build)?;
    let mm = &spec.plant.mismatch;
    let plant_arm =
        TwoLinkArm::new(TwoLinkParams { m1: m1 * mm.m1, m2: m2 * mm.m2, l1: l1 * mm.l1, l2: l2 * mm.l2, g })
            .map_err(ScenarioError::build)?;
    let path = planar_path(&spec.path)?;
    let r = &spec.run;
    let steps = r.steps();
    let elbow = match elbow {
        ElbowSpec::Positive => Elbow::Positive,
        ElbowSpec::Negative => Elbow::Negative,
    };
    let reference = Reference::from_inverse_kinematics(
        &Trajectory { path: path.clone(), timing: timing(&spec.timing)? },
        &model,
        |p| model.inverse_kinematics(p, elbow),
        |q| model.singularity_measure(q),
        r.singularity_margin,
        r.sample_period,
        steps + 1 + spec.controller.max_horizon(),
    )
    .map_err(ScenarioError::build)?;
    Ok(RobotParts { model, plant_arm, path, reference, steps, default_torque_limit: None })
}
