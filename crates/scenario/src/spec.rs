//! The scenario schema. Units: SI (kg, m, s, rad, N m).

use cesmpc_model::VelocityReading;
use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Visitor};

use crate::FieldPath;
use crate::error::ScenarioError;
pub use crate::families::{ArmSpec, TwoLinkSpec, UrdfSpec};
pub use crate::kinds::{CesMpcSpec, ControllerSpec, CtcSpec, Mpc33OneStepSpec, Mpc33PrintedSpec, MpcSpec};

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
    pub fn resolve(&self, field: impl Into<FieldPath>, joints: usize) -> Result<Vec<f64>, ScenarioError> {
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
    /// `[limits]`: the arm's position and speed limits, which the predictive
    /// controllers keep and the metrics count (default: the URDF file's
    /// `<limit>`, the two-link arm's stated ones).
    #[serde(default)]
    pub limits: LimitsSpec,
    /// The simulated plant (default: the model with the URDF file's effort
    /// limits, 10 substeps, ideal sensors; the two-link arm needs its
    /// `torque_limit`).
    #[serde(default)]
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
    /// `[approach]`: the reference begins with a joint-space approach from
    /// the start posture, at rest, to the path's start, time-scaled to the
    /// limits the controllers keep (default: none, the path from `t = 0`).
    #[serde(default)]
    pub approach: Option<ApproachSpec>,
}

/// `[approach]`: the run starts at rest at the path's start plus
/// `run.initial_error` and the reference first moves each joint on a quintic
/// to the path's start ([`cesmpc_control::Reference::with_approach`]), as
/// fast as the kept limits, `speed_fraction` and `acceleration` allow. The
/// run lasts `run.duration` after the approach; the settled metrics start
/// `metrics.settling_window` after it, the settle time counts from `t = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ApproachSpec {
    /// Fraction of each kept speed limit the approach may use, in `(0, 1]`
    /// (default 0.5).
    pub speed_fraction: f64,
    /// Largest joint acceleration of the approach, rad/s² (default 3).
    pub acceleration: f64,
}

impl Default for ApproachSpec {
    fn default() -> Self {
        let d = cesmpc_control::ApproachSettings::default();
        Self { speed_fraction: d.speed_fraction, acceleration: d.acceleration }
    }
}

impl ApproachSpec {
    /// The approach's settings.
    pub fn settings(&self) -> cesmpc_control::ApproachSettings {
        cesmpc_control::ApproachSettings { speed_fraction: self.speed_fraction, acceleration: self.acceleration }
    }
}

/// `[limits]`: each key replaces the arm's own limits (the URDF file's
/// `<limit lower upper velocity>`; for the two-link arm `±π` rad and
/// [`TWO_LINK_VELOCITY_LIMIT`] rad/s); the metrics count the steps beyond
/// them, and the predictive controllers keep them tightened by the margins
/// (which cover the prediction model's error over a step). Acceleration
/// and torque-rate limits (none in a URDF) are kept by the predictive
/// controllers as given, on their commands. Units: rad, rad/s, rad/s²,
/// N m/s (m, m/s, m/s², N/s for prismatic joints); `inf` for none.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsSpec {
    /// Lower position limits.
    pub position_lower: Option<PerJoint>,
    /// Upper position limits.
    pub position_upper: Option<PerJoint>,
    /// Speed limits.
    pub velocity: Option<PerJoint>,
    /// Acceleration limits (default none).
    pub acceleration: Option<PerJoint>,
    /// Torque-rate limits (default none).
    pub torque_rate: Option<PerJoint>,
    /// Distance the controllers keep from each finite position limit, rad
    /// (default [`DEFAULT_POSITION_MARGIN`]).
    pub position_margin: f64,
    /// Fraction of each speed limit the controllers keep free, in `[0, 1)`
    /// (default [`DEFAULT_VELOCITY_MARGIN`]).
    pub velocity_margin: f64,
}

/// Default `[limits] position_margin`, rad.
pub const DEFAULT_POSITION_MARGIN: f64 = 0.01;
/// Default `[limits] velocity_margin`.
pub const DEFAULT_VELOCITY_MARGIN: f64 = 0.05;

impl Default for LimitsSpec {
    fn default() -> Self {
        Self {
            position_lower: None,
            position_upper: None,
            velocity: None,
            acceleration: None,
            torque_rate: None,
            position_margin: DEFAULT_POSITION_MARGIN,
            velocity_margin: DEFAULT_VELOCITY_MARGIN,
        }
    }
}

/// The two-link arm's stated speed limit, rad/s, on both joints (the paper
/// states none; the default scenario's start uses 0.55 of it, the
/// large-error scenario's start the whole of it).
pub const TWO_LINK_VELOCITY_LIMIT: f64 = 2.0 * std::f64::consts::PI;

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
    pub velocity: VelocityReading,
    /// Samples between taking a reading and delivering it (default 0).
    #[serde(default)]
    pub delay: usize,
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
    pub velocity: Option<VelocityReading>,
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

impl Default for PlantSpec {
    fn default() -> Self {
        Self {
            torque_limit: None,
            substeps: default_substeps(),
            friction: None,
            mismatch: MismatchSpec::default(),
            noise: None,
            sensors: None,
        }
    }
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
    pub(crate) fn is_two_link(&self) -> bool {
        let d = Self::default();
        Self { m1: d.m1, m2: d.m2, l1: d.l1, l2: d.l2, ..*self } == d
    }

    /// Whether only the URDF arm's keys are set.
    pub(crate) fn is_urdf(&self) -> bool {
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
            ScenarioError::invalid(FieldPath::parse("path.plane").key(&key), e.value, e.reason)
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

pub(crate) fn default_margin() -> f64 {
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
            let spec =
                ControllerSpec::deserialize(toml::Value::Table(entry)).map_err(|e| de::Error::custom(e.message()))?;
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
                delay + c.horizon()
            })
            .max()
            .unwrap_or(0)
    }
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerminalDesignSpec {
    /// The SDP that maximises the volume of the terminal set (the paper's).
    #[default]
    MaxVolume,
    /// The LQR of the stage weights, its Riccati cost and the largest level
    /// set meeting the acceleration bound.
    Lqr,
}

pub(crate) fn yes() -> bool {
    true
}

pub(crate) fn default_zero() -> PerJoint {
    PerJoint(vec![0.0])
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
