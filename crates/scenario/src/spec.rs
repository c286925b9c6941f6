//! The scenario schema. Units: SI (kg, m, s, rad, N m).

use cesmpc_baselines::{BaselineError, validate_ctc_gains, validate_mpc33_weights};
use cesmpc_control::{EstimatorSettings, quantisation_std};
use cesmpc_model::{
    Friction, InvalidParameter, MeasurementNoise, ModelError, PlantSettings, Sensors, TwoLinkArm, TwoLinkParams,
    VelocityReading,
};
use cesmpc_mpc::{MpcError, MpcProblem, Weights};
use cesmpc_sim::{Fault, FaultKind, MetricSettings};
use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Visitor};

use crate::ScenarioError;
use crate::arm::{ArmFiles, ChainTask, ChainVisitor, visit_chain};
use crate::build::{Robot, per_joint};

/// Largest number of control steps of a run (memory: about 0.5 kB per step).
pub const MAX_STEPS: usize = 2_000_000;
/// Largest number of RK4 substeps per period.
pub const MAX_SUBSTEPS: usize = 10_000;
/// Largest number of path samples for the exact contour error.
pub const MAX_PATH_RESOLUTION: usize = 1_000_000;

/// A per-joint quantity: one number for all joints, or one per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct PerJoint(pub Vec<f64>);

impl PerJoint {
    /// The values for an arm of `joints` joints; a single number is used for
    /// every joint.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] when an array has another length.
    pub fn resolve(&self, field: &str, joints: usize) -> Result<Vec<f64>, ScenarioError> {
        match self.0.as_slice() {
            [v] => Ok(vec![*v; joints]),
            v if v.len() == joints => Ok(v.to_vec()),
            v => Err(ScenarioError::invalid(
                field,
                format!("{v:?}"),
                format!("expected one number or {joints} numbers (one per joint)"),
            )),
        }
    }
}

impl<'de> Deserialize<'de> for PerJoint {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = PerJoint;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or an array of numbers (one per joint)")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<PerJoint, E> {
                Ok(PerJoint(vec![v]))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<PerJoint, E> {
                Ok(PerJoint(vec![v as f64]))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<PerJoint, E> {
                Ok(PerJoint(vec![v as f64]))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<PerJoint, A::Error> {
                let mut out = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    out.push(x);
                }
                Ok(PerJoint(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Short name; the output folder is `out/<name>/`.
    pub name: String,
    /// What the scenario is for and where its numbers come from.
    #[serde(default)]
    pub description: String,
    /// The controllers' model of the arm (and the nominal plant).
    pub arm: ArmSpec,
    /// The simulated plant.
    pub plant: PlantSpec,
    /// The desired task-space path.
    pub path: PathSpec,
    /// The time law along the path.
    pub timing: TimingSpec,
    /// Sampling, duration and initial condition.
    pub run: RunSpec,
    /// Metric settings.
    #[serde(default)]
    pub metrics: MetricsSpec,
    /// The controllers to run, each with its parameters.
    pub controller: ControllerSpecs,
    /// `[guard]`: run every controller inside the supervisor
    /// ([`cesmpc_control::Guarded`]); implied by any `[[fault]]`.
    #[serde(default)]
    pub guard: Option<GuardSpec>,
    /// `[[fault]]`: faults injected into every controller's run.
    #[serde(default)]
    pub fault: Vec<FaultSpec>,
}

/// `[guard]`: the supervisor's settings (its torque limits are the
/// plant's, its prediction the controllers' model).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GuardSpec {
    /// Largest accepted distance of a reading from its prediction, rad
    /// (default 0.05).
    pub max_jump: f64,
    /// The law that takes over a failed step: `"ctc"` (default) or `"hold"`
    /// (the last torque).
    pub backup: BackupSpec,
    /// Stiffness of the `"ctc"` backup, 1/s² (default 300).
    pub backup_kp: f64,
    /// Damping of the `"ctc"` backup, 1/s (default 20).
    pub backup_kd: f64,
}

impl Default for GuardSpec {
    fn default() -> Self {
        Self { max_jump: cesmpc_control::DEFAULT_MAX_JUMP, backup: BackupSpec::Ctc, backup_kp: 300.0, backup_kd: 20.0 }
    }
}

/// The guard's backup law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BackupSpec {
    /// Computed-torque control on the controllers' model.
    Ctc,
    /// Hold the last torque.
    Hold,
}

/// The kinds of `[[fault]]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKindSpec {
    /// Every reading NaN.
    NanMeasurement,
    /// Every reading +inf.
    InfiniteMeasurement,
    /// Every other sample dropped (the previous reading again).
    DroppedSamples,
    /// Position reading frozen, velocity live.
    FrozenEncoder,
    /// Gaussian noise of `std` on every reading.
    NoiseBurst,
    /// Torque limits drop to `factor` of their value.
    TorqueLimitDrop,
    /// One sample of actuation delay.
    ActuationDelay,
    /// Every controller step fails.
    SolverError,
}

/// `[[fault]]`: one fault over `[start, end)`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// What goes wrong.
    pub kind: FaultKindSpec,
    /// Start, s.
    pub start: f64,
    /// End, s (default: the end of the run).
    pub end: Option<f64>,
    /// Noise standard deviation, rad and rad/s (`noise-burst` only).
    pub std: Option<f64>,
    /// Noise seed (`noise-burst` only, default 0).
    pub seed: Option<u64>,
    /// Fraction of the torque limit left (`torque-limit-drop` only).
    pub factor: Option<f64>,
}

impl FaultSpec {
    /// The fault, checked; `field` is its place in the file (`fault[i]`).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field.
    pub fn to_fault(&self, field: &str) -> Result<Fault, ScenarioError> {
        let param = |name: &str, value: Option<f64>, wanted: bool| match (value, wanted) {
            (Some(v), true) => Ok(v),
            (None, true) => Err(ScenarioError::invalid(&format!("{field}.{name}"), "missing", "this kind needs it")),
            (Some(v), false) => {
                Err(ScenarioError::invalid(&format!("{field}.{name}"), v, "applies to another kind of fault only"))
            }
            (None, false) => Ok(0.0),
        };
        let noise = self.kind == FaultKindSpec::NoiseBurst;
        let std = param("std", self.std, noise)?;
        let factor = param("factor", self.factor, self.kind == FaultKindSpec::TorqueLimitDrop)?;
        if self.seed.is_some() && !noise {
            return Err(ScenarioError::invalid(&format!("{field}.seed"), "given", "applies to noise-burst only"));
        }
        let kind = match self.kind {
            FaultKindSpec::NanMeasurement => FaultKind::NanMeasurement,
            FaultKindSpec::InfiniteMeasurement => FaultKind::InfiniteMeasurement,
            FaultKindSpec::DroppedSamples => FaultKind::DroppedSamples,
            FaultKindSpec::FrozenEncoder => FaultKind::FrozenEncoder,
            FaultKindSpec::NoiseBurst => FaultKind::NoiseBurst { std, seed: self.seed.unwrap_or(0) },
            FaultKindSpec::TorqueLimitDrop => FaultKind::TorqueLimitDrop { factor },
            FaultKindSpec::ActuationDelay => FaultKind::ActuationDelay,
            FaultKindSpec::SolverError => FaultKind::SolverError,
        };
        let fault = Fault { kind, start: self.start, end: self.end.unwrap_or(f64::INFINITY) };
        fault.validate().map_err(|e| at(field, e))?;
        Ok(fault)
    }
}

/// Inverse-kinematics branch: sign of the elbow angle q2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ElbowSpec {
    /// q2 in (0, pi) (the default).
    #[default]
    Positive,
    /// q2 in (-pi, 0).
    Negative,
}

/// `[arm]`: the arm as the controllers know it, chosen by `model`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ArmSpec {
    /// `model = "two-link"`: the paper's planar two-link arm with point
    /// masses at the link tips (two joints, planar task space).
    TwoLink {
        /// Tip mass of link 1, kg.
        m1: f64,
        /// Tip mass of link 2, kg.
        m2: f64,
        /// Length of link 1, m.
        l1: f64,
        /// Length of link 2, m.
        l2: f64,
        /// Gravity, m/s², along -y.
        g: f64,
        /// Inverse-kinematics branch used for the joint reference (default
        /// positive).
        #[serde(default)]
        elbow: ElbowSpec,
    },
    /// `model = "urdf"`: the serial chain from `base` to `tip` of a URDF
    /// file (2 to 7 moving joints; task space: the position of the tip
    /// link's origin in the base frame, gravity along -z).
    Urdf {
        /// The URDF file; a relative path is taken from the scenario file's
        /// folder.
        file: String,
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
        /// Configuration the inverse kinematics starts from, and the rest
        /// configuration of the posture term, rad (default 0 for every
        /// joint).
        #[serde(default = "default_zero")]
        initial: PerJoint,
        /// Gain of the posture term in the null space, 1/s (default 1).
        #[serde(default = "default_posture_gain")]
        posture_gain: f64,
        /// Gravity in the base frame, m/s² (default `[0, 0, -9.81]`, the
        /// URDF convention; e.g. a wall-mounted arm has it along another
        /// axis).
        #[serde(default = "default_gravity")]
        gravity: [f64; 3],
    },
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -cesmpc_urdf::GRAVITY]
}

fn default_posture_gain() -> f64 {
    1.0
}

/// `[plant]`: the simulated arm.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// Symmetric torque limits |tau_j| <= limit_j, N m (required for the
    /// two-link arm; a URDF arm's default is the file's `<limit effort>`).
    pub torque_limit: Option<PerJoint>,
    /// RK4 substeps per sampling period (default 10).
    #[serde(default = "default_substeps")]
    pub substeps: usize,
    /// Joint friction (default: none).
    pub friction: Option<FrictionSpec>,
    /// Plant parameters as factors of the model's (default: all 1).
    #[serde(default)]
    pub mismatch: MismatchSpec,
    /// Measurement noise (default: none).
    pub noise: Option<NoiseSpec>,
    /// Encoders, velocity reading and measurement delay (default: ideal).
    pub sensors: Option<SensorsSpec>,
}

/// `[plant.sensors]`: what a real arm's sensors deliver beyond
/// `[plant.noise]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsSpec {
    /// Encoder counts per revolution, per joint or one for all (default:
    /// no quantisation).
    pub counts_per_revolution: Option<PerJoint>,
    /// `"measured"` (default: a velocity sensor, with `[plant.noise]
    /// velocity_std`) or `"none"` (the reading is the backward difference
    /// of the position readings).
    #[serde(default)]
    pub velocity: VelocitySpec,
    /// Samples between taking a reading and delivering it (default 0).
    #[serde(default)]
    pub delay: usize,
}

/// Whether the joint velocities are measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocitySpec {
    /// A velocity sensor.
    #[default]
    Measured,
    /// No velocity sensor.
    None,
}

/// `[controller.<name>.estimator]`: a steady-state Kalman filter with
/// disturbance states in front of the controller
/// ([`cesmpc_control::Estimated`]). Defaults derive from the sensors of
/// `[plant.sensors]` and `[plant.noise]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorSpec {
    /// `"measured"` or `"none"` (positions only); default: as
    /// `[plant.sensors] velocity`.
    pub velocity: Option<VelocitySpec>,
    /// Std of a position reading, rad; default: the encoder quantisation
    /// `2π / counts / √12` and `[plant.noise] position_std` combined.
    pub position_std: Option<PerJoint>,
    /// Std of a velocity reading, rad/s; default `[plant.noise]
    /// velocity_std`.
    pub velocity_std: Option<PerJoint>,
    /// Process noise on the accelerations, rad/s² (default 1).
    #[serde(default = "default_acceleration_std")]
    pub acceleration_std: PerJoint,
    /// Random-walk step of the disturbance acceleration per sample, rad/s²
    /// (default 0.1).
    #[serde(default = "default_disturbance_std")]
    pub disturbance_std: PerJoint,
    /// Samples between a reading and the instant it shows; default
    /// `[plant.sensors] delay`.
    pub measurement_delay: Option<usize>,
    /// Samples between a command and the instant it acts (default 0).
    #[serde(default)]
    pub actuation_delay: usize,
}

fn default_acceleration_std() -> PerJoint {
    PerJoint(vec![cesmpc_control::DEFAULT_ACCELERATION_STD])
}
fn default_disturbance_std() -> PerJoint {
    PerJoint(vec![cesmpc_control::DEFAULT_DISTURBANCE_STD])
}

fn default_substeps() -> usize {
    10
}

/// `[plant.friction]`: `tau_f = viscous q' + coulomb tanh(q' / smoothing_velocity)`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionSpec {
    /// Viscous coefficients, N m s/rad.
    pub viscous: PerJoint,
    /// Coulomb levels, N m.
    pub coulomb: PerJoint,
    /// Velocity scale of the smoothed Coulomb term, rad/s.
    pub smoothing_velocity: f64,
}

/// `[plant.mismatch]`: how the simulated arm differs from the controller's
/// model. The two-link arm: plant parameter = model parameter x factor
/// (`m1`, `m2`, `l1`, `l2`). A URDF arm: every body's mass and inertia x
/// `mass`, and a `payload` point mass at `payload_offset` in the tip frame.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MismatchSpec {
    /// Factor on m1 (two-link).
    pub m1: f64,
    /// Factor on m2 (two-link).
    pub m2: f64,
    /// Factor on l1 (two-link).
    pub l1: f64,
    /// Factor on l2 (two-link).
    pub l2: f64,
    /// Factor on every body's mass and inertia (URDF).
    pub mass: f64,
    /// Point mass carried at the tip, kg (URDF).
    pub payload: f64,
    /// Where the payload sits, m, in the tip frame (URDF).
    pub payload_offset: [f64; 3],
}

impl Default for MismatchSpec {
    fn default() -> Self {
        Self { m1: 1.0, m2: 1.0, l1: 1.0, l2: 1.0, mass: 1.0, payload: 0.0, payload_offset: [0.0; 3] }
    }
}

impl MismatchSpec {
    /// Whether only the two-link arm's keys are set (the others at their defaults).
    fn is_two_link(&self) -> bool {
        let d = Self::default();
        Self { m1: d.m1, m2: d.m2, l1: d.l1, l2: d.l2, ..*self } == d
    }

    /// Whether only the URDF arm's keys are set.
    fn is_urdf(&self) -> bool {
        let d = Self::default();
        Self { mass: d.mass, payload: d.payload, payload_offset: d.payload_offset, ..*self } == d
    }
}

/// `[plant.noise]`: Gaussian measurement noise.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// Std of the measured positions, rad.
    pub position_std: f64,
    /// Std of the measured velocities, rad/s.
    pub velocity_std: f64,
    /// Seed.
    pub seed: u64,
}

/// `[path]`: the geometric path, chosen by `shape`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "shape", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PathSpec {
    /// Counter-clockwise circle.
    Circle {
        /// Centre, m.
        center: [f64; 2],
        /// Radius, m.
        radius: f64,
        /// Angle of the start point, rad (default 0).
        #[serde(default)]
        start_angle: f64,
        /// The plane the shape lies in (URDF arms; `[path.plane]`).
        #[serde(default)]
        plane: Option<PlaneSpec>,
    },
    /// Ellipse.
    Ellipse {
        /// Centre, m.
        center: [f64; 2],
        /// Semi-axis along the rotated x axis, m.
        semi_major: f64,
        /// Semi-axis along the rotated y axis, m.
        semi_minor: f64,
        /// Rotation of the axes, rad (default 0).
        #[serde(default)]
        rotation: f64,
        /// Parameter angle of the start point, rad (default 0).
        #[serde(default)]
        start_angle: f64,
        /// The plane the shape lies in (URDF arms; `[path.plane]`).
        #[serde(default)]
        plane: Option<PlaneSpec>,
    },
    /// Lemniscate of Gerono `c + (a cos θ, b sin 2θ)`.
    Lemniscate {
        /// Centre, m.
        center: [f64; 2],
        /// Half width a, m.
        half_width: f64,
        /// Half height b, m.
        half_height: f64,
        /// The plane the shape lies in (URDF arms; `[path.plane]`).
        #[serde(default)]
        plane: Option<PlaneSpec>,
    },
    /// Straight segment, travelled rest to rest.
    Line {
        /// Start, m.
        start: [f64; 2],
        /// End, m.
        end: [f64; 2],
        /// The plane the shape lies in (URDF arms; `[path.plane]`).
        #[serde(default)]
        plane: Option<PlaneSpec>,
    },
    /// A circle in any plane in space (URDF arms), counter-clockwise about
    /// the normal, starting at `center + radius e`, `e` the start direction
    /// projected into the plane.
    SpatialCircle {
        /// Centre, m, in the base frame.
        center: [f64; 3],
        /// Normal of the plane.
        normal: [f64; 3],
        /// Radius, m.
        radius: f64,
        /// Direction of the start point from the centre.
        start_direction: [f64; 3],
    },
    /// The smooth cubic spline through waypoints (chord-length parameter):
    /// closed (periodic) or open (natural ends, travelled rest to rest).
    /// Waypoints of two coordinates are a planar shape (the two-link arm,
    /// or a URDF arm with `[path.plane]`); of three, a path in the base
    /// frame of a URDF arm.
    Spline {
        /// Waypoints, m: all of 2 or all of 3 coordinates.
        waypoints: Vec<Vec<f64>>,
        /// Whether the path returns to the first waypoint (default true).
        #[serde(default = "default_closed")]
        closed: bool,
        /// The plane a planar spline lies in (URDF arms; `[path.plane]`).
        #[serde(default)]
        plane: Option<PlaneSpec>,
    },
}

fn default_closed() -> bool {
    true
}

impl PathSpec {
    /// Whether the path is closed (then `timing.period` applies; otherwise
    /// `timing.travel_time`).
    pub fn is_closed(&self) -> bool {
        match self {
            PathSpec::Line { .. } => false,
            PathSpec::Spline { closed, .. } => *closed,
            _ => true,
        }
    }

    /// Whether the path is given in 3-D (a spatial circle, or a spline with
    /// three coordinates per waypoint).
    pub fn is_spatial(&self) -> bool {
        match self {
            PathSpec::SpatialCircle { .. } => true,
            PathSpec::Spline { waypoints, .. } => waypoints.first().is_some_and(|w| w.len() == 3),
            _ => false,
        }
    }

    /// The plane a planar shape is placed in, if `[path.plane]` is given.
    pub fn plane(&self) -> Option<&PlaneSpec> {
        match self {
            PathSpec::Circle { plane, .. }
            | PathSpec::Ellipse { plane, .. }
            | PathSpec::Lemniscate { plane, .. }
            | PathSpec::Line { plane, .. }
            | PathSpec::Spline { plane, .. } => plane.as_ref(),
            PathSpec::SpatialCircle { .. } => None,
        }
    }
}

/// The spline of `[path] shape = "spline"` in `D` coordinates (validated:
/// every waypoint has `D`).
///
/// # Errors
/// [`InvalidParameter`] as [`cesmpc_contour::Spline::through`], the
/// waypoint named by its index.
pub(crate) fn spline_of<const D: usize>(
    waypoints: &[Vec<f64>],
    closed: bool,
) -> Result<cesmpc_contour::Spline<D>, InvalidParameter> {
    cesmpc_contour::Spline::through(&waypoint_vectors::<D>(waypoints), closed)
}

/// The waypoints of `[path] shape = "spline"` as `D`-vectors (a missing
/// coordinate is NaN, which the spline refuses).
pub(crate) fn waypoint_vectors<const D: usize>(waypoints: &[Vec<f64>]) -> Vec<nalgebra::SVector<f64, D>> {
    waypoints
        .iter()
        .map(|w| nalgebra::SVector::<f64, D>::from_fn(|i, _| w.get(i).copied().unwrap_or(f64::NAN)))
        .collect()
}

/// A spline's waypoints in `D` coordinates, dispatched on their count.
fn spline_check(waypoints: &[Vec<f64>], closed: bool) -> Result<(), InvalidParameter> {
    if waypoints.first().is_some_and(|w| w.len() == 3) {
        spline_of::<3>(waypoints, closed).map(|_| ())
    } else {
        spline_of::<2>(waypoints, closed).map(|_| ())
    }
}

/// `[path.plane]`: where a planar shape lies for a URDF arm. The shape's
/// coordinates `(x, y)` are the point `origin + x u + y v` of the base
/// frame, with `u` the `x_direction` projected into the plane and
/// `v = normal × u` (so that counter-clockwise runs counter-clockwise about
/// the normal).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneSpec {
    /// Origin of the shape's coordinates, m, in the base frame.
    pub origin: [f64; 3],
    /// Normal of the plane.
    pub normal: [f64; 3],
    /// Direction of the shape's x axis (projected into the plane).
    pub x_direction: [f64; 3],
}

impl PlaneSpec {
    /// The plane.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] at `path.plane` for a non-finite origin, a
    /// zero normal or an x direction along the normal.
    pub fn plane(&self) -> Result<cesmpc_model::Plane, ScenarioError> {
        let v3 = |a: &[f64; 3]| nalgebra::Vector3::from(*a);
        cesmpc_model::Plane::new(v3(&self.origin), v3(&self.normal), v3(&self.x_direction)).map_err(|e| {
            let key = e.name.strip_prefix("plane ").unwrap_or(&e.name).replace(' ', "_");
            ScenarioError::invalid(&format!("path.plane.{key}"), e.value, e.reason)
        })
    }
}

/// `[timing]`: smooth start over `ramp`, then one lap per `period` (closed
/// paths) or rest to rest in `travel_time` (open paths).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingSpec {
    /// Smooth-start time, s (0: start at full speed).
    pub ramp: f64,
    /// Time per lap at cruise speed, s (closed paths).
    pub period: Option<f64>,
    /// Time from start to end, s (open paths).
    pub travel_time: Option<f64>,
}

/// `[run]`: sampling and initial condition.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Control sampling period T, s.
    pub sample_period: f64,
    /// Simulated time, s.
    pub duration: f64,
    /// Initial joint position error q(0) - q_r(0), rad (velocity starts at q_r'(0)).
    pub initial_error: PerJoint,
    /// Smallest allowed singularity measure along the reference (|sin q2|), default 0.1.
    #[serde(default = "default_margin")]
    pub singularity_margin: f64,
}

fn default_margin() -> f64 {
    0.1
}

impl RunSpec {
    /// The number of control steps, `duration / sample_period` rounded (at
    /// least 1).
    pub fn steps(&self) -> usize {
        ((self.duration / self.sample_period).round() as usize).max(1)
    }
}

/// `[metrics]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsSpec {
    /// Settled metrics are taken after this time, s (default 1).
    pub settling_window: f64,
    /// Contour tolerance that defines the settle time, m (default 1e-3).
    pub contour_tolerance: f64,
    /// Path samples for the exact contour error (default 4096).
    pub path_resolution: usize,
}

impl Default for MetricsSpec {
    fn default() -> Self {
        Self { settling_window: 1.0, contour_tolerance: 1e-3, path_resolution: 4096 }
    }
}

/// `[controller.<name>]`: every table is a controller to run, in file
/// order, shown under `<name>`. Its `kind` defaults to the name, so
/// `[controller.ctc]` is a CTC; a variant needs an explicit kind, e.g.
/// `[controller.ces-mpc-r0]` with `kind = "ces-mpc"`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ControllerSpecs(pub Vec<(String, ControllerSpec)>);

impl<'de> Deserialize<'de> for ControllerSpecs {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let table = toml::Table::deserialize(d)?;
        let mut out = Vec::with_capacity(table.len());
        for (name, value) in table {
            let toml::Value::Table(mut entry) = value else {
                return Err(de::Error::custom(format!("controller.{name} must be a table")));
            };
            if !entry.contains_key("kind") {
                entry.insert("kind".into(), toml::Value::String(name.clone()));
            }
            let spec = ControllerSpec::deserialize(toml::Value::Table(entry))
                .map_err(|e| de::Error::custom(format!("controller.{name}: {}", e.message())))?;
            out.push((name, spec));
        }
        Ok(Self(out))
    }
}

impl ControllerSpecs {
    /// The longest look-ahead among the controllers, in samples beyond the
    /// current one: the prediction horizon plus an estimator's actuation
    /// delay (0 if none looks ahead).
    pub fn max_horizon(&self) -> usize {
        self.0
            .iter()
            .map(|(_, c)| {
                let delay = c.estimator().map_or(0, |e| e.actuation_delay);
                delay
                    + match c {
                        ControllerSpec::CesMpc { horizon, .. } | ControllerSpec::Mpc { horizon, .. } => *horizon,
                        _ => 0,
                    }
            })
            .max()
            .unwrap_or(0)
    }
}

/// One controller, chosen by `kind`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ControllerSpec {
    /// Computed-torque control.
    Ctc {
        /// Stiffness Kp, 1/s².
        kp: PerJoint,
        /// Damping Kd, 1/s.
        kd: PerJoint,
        /// State estimator in front of the law (default: none).
        estimator: Option<EstimatorSpec>,
    },
    /// The law of \[33\] as printed.
    Mpc33Printed {
        /// Position weight Q1.
        q1: PerJoint,
        /// Velocity weight Q2 (as the paper prints it).
        q2: PerJoint,
        /// Torque weight R.
        r: PerJoint,
    },
    /// The exact one-step minimiser of the law of \[33\].
    Mpc33OneStep {
        /// Position weight Q1.
        q1: PerJoint,
        /// Velocity weight Q2 (as the paper prints it).
        q2: PerJoint,
        /// Torque weight R.
        r: PerJoint,
    },
    /// CES-MPC (single mode): the condensed MPC tracking the corrected
    /// reference of eq. (13).
    CesMpc {
        /// Coupling coefficient λ (default 1, the paper's).
        #[serde(default = "default_lambda")]
        lambda: f64,
        /// Horizon Z (default 10, the paper's).
        #[serde(default = "default_horizon")]
        horizon: usize,
        /// Position weight Q1, 1/rad² (default 10, the paper's).
        #[serde(default = "default_q1")]
        q1: PerJoint,
        /// Velocity weight Q2, s²/rad² (default 0, the paper's).
        #[serde(default = "default_zero")]
        q2: PerJoint,
        /// Torque weight R, 1/(N m)² (default 1e-8: recommended; the paper's is 0).
        #[serde(default = "default_r")]
        r: PerJoint,
        /// Torque-rate weight S, 1/(N m)² per sample (default 0, the paper's).
        #[serde(default = "default_zero")]
        rate: PerJoint,
        /// State estimator in front of the controller (default: none).
        estimator: Option<EstimatorSpec>,
        /// Damping μ of J⁺, m (default 1e-4).
        #[serde(default = "default_damping")]
        damping: f64,
        /// QP solver of the single mode (default auto; the dual mode's
        /// MPC steps use Clarabel for the terminal cone).
        #[serde(default)]
        backend: BackendSpec,
        /// Iteration cap of the QP solver (default 10 max(N Z, 20)).
        #[serde(default)]
        max_iterations: Option<usize>,
        /// `"terminal"` (default: terminal ingredients at every step),
        /// `"dual"` (the paper's: local law inside the terminal set) or
        /// `"single"`.
        #[serde(default)]
        mode: ModeSpec,
        /// Design of the terminal ingredients (dual and terminal modes):
        /// `"max-volume"` (default, the paper's SDP) or `"lqr"`.
        #[serde(default)]
        terminal_design: TerminalDesignSpec,
        /// Acceleration weight of the `"lqr"` design, (rad/s²)⁻² (default 1e-6).
        #[serde(default = "default_terminal_r")]
        terminal_r: f64,
    },
    /// The same condensed MPC with λ = 0 (tracks x_r).
    Mpc {
        /// Horizon Z (default 10).
        #[serde(default = "default_horizon")]
        horizon: usize,
        /// Position weight Q1 (default 10).
        #[serde(default = "default_q1")]
        q1: PerJoint,
        /// Velocity weight Q2 (default 0).
        #[serde(default = "default_zero")]
        q2: PerJoint,
        /// Torque weight R (default 1e-8).
        #[serde(default = "default_r")]
        r: PerJoint,
        /// Torque-rate weight S, 1/(N m)² per sample (default 0).
        #[serde(default = "default_zero")]
        rate: PerJoint,
        /// State estimator in front of the controller (default: none).
        estimator: Option<EstimatorSpec>,
        /// QP solver (default auto).
        #[serde(default)]
        backend: BackendSpec,
        /// Iteration cap of the QP solver (default 10 max(N Z, 20)).
        #[serde(default)]
        max_iterations: Option<usize>,
    },
}

/// How CES-MPC uses terminal ingredients.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModeSpec {
    /// Quasi-infinite horizon (the default: the best certified mode in
    /// docs/results.md): the MPC with the terminal cost and (soft) terminal
    /// constraint at every step; the local law only as the certified
    /// fallback.
    #[default]
    Terminal,
    /// The paper's dual mode (section 3.3): terminal cost and (soft)
    /// terminal constraint from the SDP, local law inside the terminal set.
    Dual,
    /// The condensed MPC alone, no terminal ingredients.
    Single,
}

/// Design of the terminal cost and local gain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerminalDesignSpec {
    /// The SDP that maximises the volume of the terminal set (the paper's).
    #[default]
    MaxVolume,
    /// The LQR of the stage weights, its Riccati cost and the largest level
    /// set meeting the acceleration bound.
    Lqr,
}

fn default_terminal_r() -> f64 {
    1e-6
}

/// QP solver of a predictive controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BackendSpec {
    /// The fastest exact method for the weights: the dual active set when
    /// R = 0, the primal active set otherwise.
    #[default]
    Auto,
    /// The dense primal active-set method.
    ActiveSet,
    /// The dense dual active-set method.
    DualActiveSet,
    /// Clarabel's interior-point method.
    Clarabel,
}

fn default_lambda() -> f64 {
    1.0
}
fn default_horizon() -> usize {
    10
}
fn default_q1() -> PerJoint {
    PerJoint(vec![10.0])
}
fn default_zero() -> PerJoint {
    PerJoint(vec![0.0])
}
fn default_r() -> PerJoint {
    PerJoint(vec![1e-8])
}
fn default_damping() -> f64 {
    1e-4
}

/// Whether `name` is safe as a file or folder name inside an output folder:
/// non-empty, ASCII letters, digits, `-`, `_` or `.`, and starting with a
/// letter or digit (so never `.`, `..` or a hidden name, and never a path).
pub fn is_file_name(name: &str) -> bool {
    name.chars().next().is_some_and(|c| c.is_ascii_alphanumeric())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
}

/// Largest prediction horizon.
pub const MAX_HORIZON: usize = 500;

/// Field checks that name the field.
struct Check;

impl Check {
    fn finite(field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() { Ok(v) } else { Err(ScenarioError::invalid(field, v, "must be a finite number")) }
    }
    fn positive(field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v > 0.0 { Ok(v) } else { Err(ScenarioError::invalid(field, v, "must be finite and > 0")) }
    }
    fn non_negative(field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(ScenarioError::invalid(field, v, "must be finite and >= 0")) }
    }
    fn joints(
        field: &str,
        v: &PerJoint,
        joints: usize,
        check: fn(&str, f64) -> Result<f64, ScenarioError>,
    ) -> Result<Vec<f64>, ScenarioError> {
        let values = v.resolve(field, joints)?;
        for (j, x) in values.iter().enumerate() {
            check(&format!("{field}[{j}]"), *x)?;
        }
        Ok(values)
    }
    fn point(field: &str, p: &[f64; 2]) -> Result<(), ScenarioError> {
        for (j, x) in p.iter().enumerate() {
            Self::finite(&format!("{field}[{j}]"), *x)?;
        }
        Ok(())
    }
}

impl ScenarioSpec {
    /// Checks every value, with the arm's files as read ([`ArmFiles::read`]);
    /// the first violation is returned.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field, the value and the reason.
    pub fn validate(&self, files: &ArmFiles) -> Result<(), ScenarioError> {
        if !is_file_name(&self.name) {
            return Err(ScenarioError::invalid(
                "name",
                &self.name,
                "must be letters, digits, '-', '_' or '.', start with a letter or digit (it names the output folder)",
            ));
        }
        let chain = files.chain();
        let n = files.joints();
        let p = &self.plant;
        if !(1..=MAX_SUBSTEPS).contains(&p.substeps) {
            return Err(ScenarioError::invalid("plant.substeps", p.substeps, format!("must be 1..={MAX_SUBSTEPS}")));
        }
        let m = &p.mismatch;
        Check::positive("plant.mismatch.m1", m.m1)?;
        Check::positive("plant.mismatch.m2", m.m2)?;
        Check::positive("plant.mismatch.l1", m.l1)?;
        Check::positive("plant.mismatch.l2", m.l2)?;
        Check::positive("plant.mismatch.mass", m.mass)?;
        Check::non_negative("plant.mismatch.payload", m.payload)?;
        if let Some(x) = m.payload_offset.iter().find(|x| !x.is_finite()) {
            return Err(ScenarioError::invalid("plant.mismatch.payload_offset", *x, "must be finite"));
        }

        match &self.path {
            PathSpec::Circle { center, radius, start_angle, .. } => {
                Check::point("path.center", center)?;
                Check::positive("path.radius", *radius)?;
                Check::finite("path.start_angle", *start_angle)?;
            }
            PathSpec::Ellipse { center, semi_major, semi_minor, rotation, start_angle, .. } => {
                Check::point("path.center", center)?;
                Check::positive("path.semi_major", *semi_major)?;
                Check::positive("path.semi_minor", *semi_minor)?;
                Check::finite("path.rotation", *rotation)?;
                Check::finite("path.start_angle", *start_angle)?;
            }
            PathSpec::Lemniscate { center, half_width, half_height, .. } => {
                Check::point("path.center", center)?;
                Check::positive("path.half_width", *half_width)?;
                Check::positive("path.half_height", *half_height)?;
            }
            PathSpec::SpatialCircle { center, normal, radius, start_direction } => {
                let v3 = |a: &[f64; 3]| nalgebra::Vector3::from(*a);
                cesmpc_contour::SpatialPath::circle(v3(center), v3(normal), *radius, v3(start_direction))
                    .map_err(|e| at("path", e))?;
            }
            PathSpec::Spline { waypoints, closed, plane } => {
                let dims = waypoints.first().map_or(2, Vec::len);
                if let Some(k) = waypoints.iter().position(|w| w.len() != dims || !(dims == 2 || dims == 3)) {
                    return Err(ScenarioError::invalid(
                        &format!("path.waypoints[{k}]"),
                        waypoints[k].len(),
                        "every waypoint needs 2 coordinates (a planar spline) or 3 (in space), all the same",
                    ));
                }
                if dims == 3 && plane.is_some() {
                    return Err(ScenarioError::invalid(
                        "path.plane",
                        "given",
                        "a spline of 3-D waypoints is already in space; [path.plane] places 2-D waypoints",
                    ));
                }
                spline_check(waypoints, *closed).map_err(|e| at("path", e))?;
            }
            PathSpec::Line { start, end, .. } => {
                Check::point("path.start", start)?;
                Check::point("path.end", end)?;
                let length = ((end[0] - start[0]).powi(2) + (end[1] - start[1]).powi(2)).sqrt();
                if length <= 0.0 {
                    return Err(ScenarioError::invalid("path.end", format!("{end:?}"), "must differ from path.start"));
                }
            }
        }

        let t = &self.timing;
        Check::non_negative("timing.ramp", t.ramp)?;
        match (self.path.is_closed(), t.period, t.travel_time) {
            (true, Some(period), None) => {
                Check::positive("timing.period", period)?;
            }
            (false, None, Some(travel)) => {
                Check::positive("timing.travel_time", travel)?;
                if travel < 2.0 * t.ramp {
                    return Err(ScenarioError::invalid(
                        "timing.travel_time",
                        travel,
                        "must be at least twice timing.ramp",
                    ));
                }
            }
            (true, _, _) => {
                return Err(ScenarioError::invalid(
                    "timing",
                    "(period, travel_time)",
                    "a closed path needs `period` (time per lap) and no `travel_time`",
                ));
            }
            (false, _, _) => {
                return Err(ScenarioError::invalid(
                    "timing",
                    "(period, travel_time)",
                    "a line needs `travel_time` (rest to rest) and no `period`",
                ));
            }
        }

        let r = &self.run;
        Check::positive("run.sample_period", r.sample_period)?;
        Check::positive("run.duration", r.duration)?;
        if r.duration < r.sample_period {
            return Err(ScenarioError::invalid("run.duration", r.duration, "must be at least one sample period"));
        }
        if r.duration / r.sample_period > MAX_STEPS as f64 {
            return Err(ScenarioError::invalid(
                "run.duration",
                r.duration,
                format!("more than {MAX_STEPS} control steps (duration / sample_period)"),
            ));
        }
        Check::joints("run.initial_error", &r.initial_error, n, Check::finite)?;
        Check::non_negative("run.singularity_margin", r.singularity_margin)?;

        let mt = &self.metrics;
        if !(16..=MAX_PATH_RESOLUTION).contains(&mt.path_resolution) {
            return Err(ScenarioError::invalid(
                "metrics.path_resolution",
                mt.path_resolution,
                format!("must be 16..={MAX_PATH_RESOLUTION}"),
            ));
        }

        if self.controller.0.is_empty() {
            return Err(ScenarioError::invalid("controller", "{}", "name at least one controller"));
        }
        for (i, f) in self.fault.iter().enumerate() {
            f.to_fault(&format!("fault[{i}]"))?;
        }
        if let Some(g) = &self.guard {
            Check::positive("guard.max_jump", g.max_jump)?;
            Check::positive("guard.backup_kp", g.backup_kp)?;
            Check::positive("guard.backup_kd", g.backup_kd)?;
        }
        for (name, spec) in &self.controller.0 {
            if !is_file_name(name) {
                return Err(ScenarioError::invalid(
                    "controller",
                    name,
                    "names use letters, digits, '-', '_' or '.' and start with a letter or digit (they name the log files)",
                ));
            }
            spec.check_sizes(&format!("controller.{name}"))?;
        }
        let spatial = self.path.is_spatial();
        let limits = chain.map(|c| c.torque_limits.as_slice());
        match &self.arm {
            ArmSpec::TwoLink { m1, m2, l1, l2, g, .. } => {
                TwoLinkArm::new(TwoLinkParams { m1: *m1, m2: *m2, l1: *l1, l2: *l2, g: *g })
                    .map_err(|e| model_error("arm", e))?;
                if spatial {
                    return Err(ScenarioError::invalid(
                        "path",
                        "3-D",
                        "the two-link arm is planar: give a planar shape",
                    ));
                }
                if self.path.plane().is_some() {
                    return Err(ScenarioError::invalid(
                        "path.plane",
                        "given",
                        "the two-link arm moves in its own x-y plane; [path.plane] places a shape for a URDF arm",
                    ));
                }
                if !m.is_two_link() {
                    return Err(ScenarioError::invalid(
                        "plant.mismatch",
                        "mass, payload or payload_offset",
                        "these are a URDF arm's; the two-link arm takes the factors m1, m2, l1, l2",
                    ));
                }
                self.validate_components::<2>(None)
            }
            ArmSpec::Urdf { initial, posture_gain, .. } => {
                match (spatial, self.path.plane()) {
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
                if !m.is_urdf() {
                    return Err(ScenarioError::invalid(
                        "plant.mismatch",
                        "m1, m2, l1 or l2",
                        "these factors are the two-link arm's; a URDF arm takes mass, payload and payload_offset",
                    ));
                }
                Check::joints("arm.initial", initial, n, Check::finite)?;
                Check::non_negative("arm.posture_gain", *posture_gain)?;
                struct Components<'a>(&'a ScenarioSpec, Option<&'a [f64]>);
                impl ChainVisitor for Components<'_> {
                    type Output = ();
                    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(
                        self,
                        _: ChainTask<'_, R, N, D>,
                    ) -> Result<(), ScenarioError> {
                        self.0.validate_components::<N>(self.1)
                    }
                }
                let plane = || {
                    let missing =
                        || ScenarioError::invalid("path.plane", "missing", "a two-joint chain moves in a plane");
                    self.path.plane().ok_or_else(missing)?.plane()
                };
                visit_chain(n, plane, Components(self, limits))
            }
        }
    }

    /// The checks of the components the scenario builds (plant, metrics,
    /// controllers), run by the components' own validation: written once,
    /// in the crate that owns each rule, with the names given their field
    /// path here.
    fn validate_components<const N: usize>(&self, default_limits: Option<&[f64]>) -> Result<(), ScenarioError> {
        let plant = self.plant_settings::<N>(default_limits)?;
        plant.validate().map_err(|e| at("plant", e))?;
        let steps = self.run.steps();
        if let Some(s) = &self.plant.sensors
            && s.delay >= steps
        {
            return Err(ScenarioError::invalid("plant.sensors.delay", s.delay, "must be shorter than the run"));
        }
        if let Some(n) = &self.plant.noise
            && n.velocity_std > 0.0
            && plant.sensors.velocity == VelocityReading::Differenced
        {
            return Err(ScenarioError::invalid(
                "plant.noise.velocity_std",
                n.velocity_std,
                "velocities are not measured ([plant.sensors] velocity = \"none\"): set it to 0",
            ));
        }
        self.metric_settings().validate().map_err(|e| at("", e))?;
        for (name, spec) in &self.controller.0 {
            spec.validate::<N>(&format!("controller.{name}"), &plant, steps)?;
        }
        Ok(())
    }
}

impl ControllerSpec {
    /// The checks that need no arm: the horizon and the iteration cap of
    /// the controller table `table` (e.g. `controller.<name>`).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field.
    pub(crate) fn check_sizes(&self, table: &str) -> Result<(), ScenarioError> {
        if let ControllerSpec::CesMpc { horizon, .. } | ControllerSpec::Mpc { horizon, .. } = self
            && *horizon > MAX_HORIZON
        {
            let field = format!("{table}.horizon");
            return Err(ScenarioError::invalid(&field, horizon, format!("must be 1..={MAX_HORIZON}")));
        }
        if let ControllerSpec::CesMpc { max_iterations: Some(0), .. }
        | ControllerSpec::Mpc { max_iterations: Some(0), .. } = self
        {
            let field = format!("{table}.max_iterations");
            return Err(ScenarioError::invalid(&field, 0, "must be at least 1"));
        }
        Ok(())
    }

    /// Checks the controller table `table` for an arm of `N` joints, the sampling
    /// period `period` (s) and the torque limits (N m) by the components'
    /// own validation (written once, in the crate that owns each rule),
    /// with the fields named by their path.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field.
    pub(crate) fn validate<const N: usize>(
        &self,
        table: &str,
        plant: &PlantSettings<N>,
        steps: usize,
    ) -> Result<(), ScenarioError> {
        let (period, torque_limit) = (plant.period, &plant.torque_limit);
        if let Some(e) = self.estimator() {
            let settings = estimator_settings::<N>(&format!("{table}.estimator"), e, plant)?;
            let delay = settings.measurement_delay + settings.actuation_delay;
            if delay >= steps {
                let field = format!("{table}.estimator.actuation_delay");
                return Err(ScenarioError::invalid(&field, delay, "measurement and actuation delay exceed the run"));
            }
        }
        let w = |f: &str, v: &PerJoint| per_joint::<N>(&format!("{table}.{f}"), v);
        let baseline = |e: BaselineError| match e {
            BaselineError::InvalidParameter(e) => at(table, e),
            other => ScenarioError::invalid(table, "", other.to_string()),
        };
        let predictive = |lambda, horizon, q1, q2, r, rate, damping| {
            let weights =
                Weights { q1: w("q1", q1)?, q2: w("q2", q2)?, r: w("r", r)?, rate: w("rate", rate)?, terminal: None };
            let problem = MpcProblem { horizon, lambda, damping, ..MpcProblem::new(period, *torque_limit, weights) };
            problem.validate().map_err(|e| match e {
                MpcError::InvalidParameter(e) => at(table, e),
                other => ScenarioError::invalid(table, "", other.to_string()),
            })
        };
        match self {
            ControllerSpec::Ctc { kp, kd, .. } => validate_ctc_gains(&w("kp", kp)?, &w("kd", kd)?).map_err(baseline),
            ControllerSpec::Mpc33Printed { q1, q2, r } | ControllerSpec::Mpc33OneStep { q1, q2, r } => {
                validate_mpc33_weights(&w("q1", q1)?, &w("q2", q2)?, &w("r", r)?, period).map_err(baseline)
            }
            ControllerSpec::CesMpc { lambda, horizon, q1, q2, r, rate, damping, terminal_r, .. } => {
                InvalidParameter::positive("terminal_r", *terminal_r).map_err(|e| at(table, e))?;
                predictive(*lambda, *horizon, q1, q2, r, rate, *damping)
            }
            ControllerSpec::Mpc { horizon, q1, q2, r, rate, .. } => {
                predictive(0.0, *horizon, q1, q2, r, rate, cesmpc_mpc::DEFAULT_DAMPING)
            }
        }
    }

    /// The controller's `estimator` table, if it has one.
    pub(crate) fn estimator(&self) -> Option<&EstimatorSpec> {
        match self {
            ControllerSpec::Ctc { estimator, .. }
            | ControllerSpec::CesMpc { estimator, .. }
            | ControllerSpec::Mpc { estimator, .. } => estimator.as_ref(),
            ControllerSpec::Mpc33Printed { .. } | ControllerSpec::Mpc33OneStep { .. } => None,
        }
    }
}

/// The estimator settings of the table `table` (`controller.<name>.estimator`)
/// for the plant's sensors, noise, period and torque limits, checked.
///
/// # Errors
/// [`ScenarioError::Invalid`] naming the field: a standard deviation that
/// is not finite and positive, or one that the sensors do not give (exact
/// readings) and the table does not either.
pub(crate) fn estimator_settings<const N: usize>(
    table: &str,
    spec: &EstimatorSpec,
    plant: &PlantSettings<N>,
) -> Result<EstimatorSettings<N>, ScenarioError> {
    let field = |name: &str| format!("{table}.{name}");
    let noise = plant.noise;
    let sensors = &plant.sensors;
    let position_std = match &spec.position_std {
        Some(v) => per_joint::<N>(&field("position_std"), v)?,
        None => {
            let quantum = |j: usize| sensors.counts_per_revolution.map_or(0.0, |c| quantisation_std(c[j]));
            let white = noise.map_or(0.0, |n| n.position_std);
            let std = cesmpc_model::Vector::<N>::from_fn(|j, _| quantum(j).hypot(white));
            if std.iter().any(|v| *v <= 0.0) {
                return Err(ScenarioError::invalid(
                    &field("position_std"),
                    "missing",
                    "the position readings are exact ([plant.sensors] and [plant.noise] give no noise): set it",
                ));
            }
            std
        }
    };
    let measured = match spec.velocity {
        Some(v) => v == VelocitySpec::Measured,
        None => sensors.velocity == VelocityReading::Measured,
    };
    let velocity_std = match (&spec.velocity_std, measured) {
        (Some(v), true) => Some(per_joint::<N>(&field("velocity_std"), v)?),
        (Some(_), false) => {
            return Err(ScenarioError::invalid(&field("velocity_std"), "given", "velocities are not measured"));
        }
        (None, false) => None,
        (None, true) => match noise.map(|n| n.velocity_std) {
            Some(std) if std > 0.0 => Some(cesmpc_model::Vector::<N>::repeat(std)),
            _ => {
                return Err(ScenarioError::invalid(
                    &field("velocity_std"),
                    "missing",
                    "the velocity readings are exact ([plant.noise] gives no velocity noise): set it, or velocity = \"none\"",
                ));
            }
        },
    };
    let settings = EstimatorSettings {
        velocity_std,
        acceleration_std: per_joint::<N>(&field("acceleration_std"), &spec.acceleration_std)?,
        disturbance_std: per_joint::<N>(&field("disturbance_std"), &spec.disturbance_std)?,
        measurement_delay: spec.measurement_delay.unwrap_or(sensors.delay),
        actuation_delay: spec.actuation_delay,
        ..EstimatorSettings::new(plant.period, plant.torque_limit, position_std)
    };
    settings.validate().map_err(|e| {
        let name = e.name.strip_prefix("estimator.").unwrap_or(&e.name).to_owned();
        at(table, InvalidParameter { name, ..e })
    })?;
    Ok(settings)
}

impl ScenarioSpec {
    /// The plant settings of `[plant]` (period from `[run]`) for `N` joints,
    /// as validated and as built; `default_limits` (a URDF file's efforts)
    /// stand in for a missing `torque_limit`.
    pub(crate) fn plant_settings<const N: usize>(
        &self,
        default_limits: Option<&[f64]>,
    ) -> Result<PlantSettings<N>, ScenarioError> {
        let p = &self.plant;
        let torque_limit = torque_limits::<N>("plant.torque_limit", p.torque_limit.as_ref(), default_limits)?;
        Ok(PlantSettings {
            period: self.run.sample_period,
            substeps: p.substeps,
            torque_limit,
            friction: match &p.friction {
                Some(f) => Some(Friction {
                    viscous: per_joint("plant.friction.viscous", &f.viscous)?,
                    coulomb: per_joint("plant.friction.coulomb", &f.coulomb)?,
                    smoothing_velocity: f.smoothing_velocity,
                }),
                None => None,
            },
            noise: p.noise.map(|n| MeasurementNoise {
                position_std: n.position_std,
                velocity_std: n.velocity_std,
                seed: n.seed,
            }),
            sensors: match &p.sensors {
                Some(s) => Sensors {
                    counts_per_revolution: match &s.counts_per_revolution {
                        Some(c) => Some(per_joint("plant.sensors.counts_per_revolution", c)?),
                        None => None,
                    },
                    velocity: match s.velocity {
                        VelocitySpec::Measured => VelocityReading::Measured,
                        VelocitySpec::None => VelocityReading::Differenced,
                    },
                    delay: s.delay,
                },
                None => Sensors::default(),
            },
        })
    }

    /// The metric settings of `[metrics]`.
    pub(crate) fn metric_settings(&self) -> MetricSettings {
        let mt = &self.metrics;
        MetricSettings {
            settling_window: mt.settling_window,
            contour_tolerance: mt.contour_tolerance,
            path_resolution: mt.path_resolution,
        }
    }
}

/// The torque limits of `N` joints at `field`, N m: the given ones, or a
/// URDF file's efforts `default` (`N` values); required otherwise (the
/// two-link arm).
///
/// # Errors
/// [`ScenarioError::Invalid`] at `field` when they are missing or have the
/// wrong number of joints.
pub(crate) fn torque_limits<const N: usize>(
    field: &str,
    given: Option<&PerJoint>,
    default: Option<&[f64]>,
) -> Result<cesmpc_model::Vector<N>, ScenarioError> {
    match (given, default) {
        (Some(limit), _) => per_joint(field, limit),
        (None, Some(d)) if d.len() == N => Ok(cesmpc_model::Vector::<N>::from_column_slice(d)),
        _ => Err(ScenarioError::invalid(field, "missing", "required for the two-link arm")),
    }
}

/// A component's refusal of parameter `e.name` under `prefix` (a table such
/// as `plant` or `controller.ces-mpc`) as a validation error naming the
/// field.
fn at(prefix: &str, e: InvalidParameter) -> ScenarioError {
    let field = match (prefix, e.name.as_str()) {
        // The plant's and the controllers' period is the run's sampling period.
        (_, "period") => "run.sample_period".to_owned(),
        ("", name) => name.to_owned(),
        (prefix, name) => format!("{prefix}.{name}"),
    };
    ScenarioError::invalid(&field, e.value, e.reason)
}

/// A model's refusal of its parameters under `prefix`.
pub(crate) fn model_error(prefix: &str, e: ModelError) -> ScenarioError {
    match e {
        ModelError::InvalidParameter(e) => at(prefix, e),
        other => ScenarioError::invalid(prefix, "", other.to_string()),
    }
}
