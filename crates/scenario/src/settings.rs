//! The library settings a scenario's tables describe: plant, metrics,
//! estimator, faults and per-joint values, each converted once and used by
//! validation and build alike.

use cesmpc_control::{EstimatorSettings, quantisation_std};
use cesmpc_model::{Friction, InvalidParameter, MeasurementNoise, PlantSettings, Sensors, Vector, VelocityReading};
use cesmpc_sim::{Fault, FaultKind, MetricSettings};

use crate::FieldPath;
use crate::error::{ScenarioError, field_error};
use crate::spec::{EstimatorSpec, FaultKindSpec, FaultSpec, PerJoint, ScenarioSpec};

/// The estimator settings of the table `table` (`controller.<name>.estimator`)
/// for the plant's sensors, noise, period and torque limits, checked.
///
/// # Errors
/// [`ScenarioError::Invalid`] naming the field: a standard deviation that
/// is not finite and positive, or one that the sensors do not give (exact
/// readings) and the table does not either.
pub(crate) fn estimator_settings<const N: usize>(
    table: &FieldPath,
    spec: &EstimatorSpec,
    plant: &PlantSettings<N>,
) -> Result<EstimatorSettings<N>, ScenarioError> {
    let field = |name: &str| table.key(name);
    let noise = plant.noise;
    let sensors = &plant.sensors;
    let position_std = match &spec.position_std {
        Some(v) => per_joint::<N>(field("position_std"), v)?,
        None => {
            let quantum = |j: usize| sensors.counts_per_revolution.map_or(0.0, |c| quantisation_std(c[j]));
            let white = noise.map_or(0.0, |n| n.position_std);
            let std = cesmpc_model::Vector::<N>::from_fn(|j, _| quantum(j).hypot(white));
            if std.iter().any(|v| *v <= 0.0) {
                return Err(ScenarioError::invalid(
                    field("position_std"),
                    "missing",
                    "the position readings are exact ([plant.sensors] and [plant.noise] give no noise): set it",
                ));
            }
            std
        }
    };
    let measured = match spec.velocity {
        Some(v) => v == VelocityReading::Measured,
        None => sensors.velocity == VelocityReading::Measured,
    };
    let velocity_std = match (&spec.velocity_std, measured) {
        (Some(v), true) => Some(per_joint::<N>(field("velocity_std"), v)?),
        (Some(_), false) => {
            return Err(ScenarioError::invalid(field("velocity_std"), "given", "velocities are not measured"));
        }
        (None, false) => None,
        (None, true) => match noise.map(|n| n.velocity_std) {
            Some(std) if std > 0.0 => Some(cesmpc_model::Vector::<N>::repeat(std)),
            _ => {
                return Err(ScenarioError::invalid(
                    field("velocity_std"),
                    "missing",
                    "the velocity readings are exact ([plant.noise] gives no velocity noise): set it, or velocity = \"none\"",
                ));
            }
        },
    };
    let settings = EstimatorSettings {
        velocity_std,
        acceleration_std: per_joint::<N>(field("acceleration_std"), &spec.acceleration_std)?,
        disturbance_std: per_joint::<N>(field("disturbance_std"), &spec.disturbance_std)?,
        measurement_delay: spec.measurement_delay.unwrap_or(sensors.delay),
        actuation_delay: spec.actuation_delay,
        ..EstimatorSettings::new(plant.period, plant.torque_limit, position_std)
    };
    settings.validate().map_err(|e| {
        let name = e.name.strip_prefix("estimator.").unwrap_or(&e.name).to_owned();
        field_error(table, InvalidParameter { name, ..e })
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
                    velocity: s.velocity,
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
    field: impl Into<FieldPath>,
    given: Option<&PerJoint>,
    default: Option<&[f64]>,
) -> Result<cesmpc_model::Vector<N>, ScenarioError> {
    match (given, default) {
        (Some(limit), _) => per_joint(field, limit),
        (None, Some(d)) if d.len() == N => Ok(cesmpc_model::Vector::<N>::from_column_slice(d)),
        _ => Err(ScenarioError::invalid(field, "missing", "required for the two-link arm")),
    }
}

impl FaultSpec {
    /// The fault, checked; `field` is its place in the file (`fault[i]`).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field.
    pub fn to_fault(&self, field: &FieldPath) -> Result<Fault, ScenarioError> {
        let param = |name: &str, value: Option<f64>, wanted: bool| match (value, wanted) {
            (Some(v), true) => Ok(v),
            (None, true) => Err(ScenarioError::invalid(field.key(name), "missing", "this kind needs it")),
            (Some(v), false) => {
                Err(ScenarioError::invalid(field.key(name), v, "applies to another kind of fault only"))
            }
            (None, false) => Ok(0.0),
        };
        let noise = self.kind == FaultKindSpec::NoiseBurst;
        let std = param("std", self.std, noise)?;
        let factor = param("factor", self.factor, self.kind == FaultKindSpec::TorqueLimitDrop)?;
        if self.seed.is_some() && !noise {
            return Err(ScenarioError::invalid(field.key("seed"), "given", "applies to noise-burst only"));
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
        fault.validate().map_err(|e| field_error(field, e))?;
        Ok(fault)
    }
}

/// The per-joint values of `v` as a vector (`N` values or one for all).
pub(crate) fn per_joint<const N: usize>(field: impl Into<FieldPath>, v: &PerJoint) -> Result<Vector<N>, ScenarioError> {
    Ok(Vector::<N>::from_column_slice(&v.resolve(field, N)?))
}

/// The limits the arm itself states, before `[plant]` and `[limits]`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ArmLimits {
    /// Torque limits when `[plant]` gives none (a URDF file's efforts).
    pub(crate) torque: Option<Vec<f64>>,
    /// `(lower, upper)` per joint, rad (infinite: none).
    pub(crate) position: Vec<(f64, f64)>,
    /// Speed limits per joint, rad/s (infinite: none).
    pub(crate) velocity: Vec<f64>,
}

impl ArmLimits {
    /// A URDF chain's `<limit>`s.
    pub(crate) fn of_chain(chain: &cesmpc_urdf::UrdfChain) -> Self {
        Self {
            torque: Some(chain.torque_limits.clone()),
            position: chain.position_limits.clone(),
            velocity: chain.velocity_limits.clone(),
        }
    }

    /// The two-link arm's stated limits: `±π` rad and
    /// [`TWO_LINK_VELOCITY_LIMIT`](crate::spec::TWO_LINK_VELOCITY_LIMIT) on
    /// both joints; its torque limits are `[plant]`'s.
    pub(crate) fn two_link() -> Self {
        let pi = std::f64::consts::PI;
        Self { torque: None, position: vec![(-pi, pi); 2], velocity: vec![crate::spec::TWO_LINK_VELOCITY_LIMIT; 2] }
    }

    /// The limits of the run: these, each `[limits]` key in their place, and
    /// the plant's torque limits (what the metrics count against); and the
    /// limits the controllers keep, tightened by `[limits]`'s margins.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] at the `[limits]` key: a wrong length,
    /// limits that are not valid ([`JointLimits::validate`]), a margin out
    /// of range or one that empties a joint's range.
    pub(crate) fn resolve<const N: usize>(
        &self,
        spec: &crate::spec::LimitsSpec,
        torque: Vector<N>,
    ) -> Result<(cesmpc_model::JointLimits<N>, cesmpc_model::JointLimits<N>), ScenarioError> {
        let own = |values: Vec<f64>, key: &str, given: &Option<PerJoint>| match given {
            Some(v) => per_joint::<N>(FieldPath::parse("limits").key(key), v),
            None => Ok(Vector::<N>::from_fn(|j, _| values.get(j).copied().unwrap_or(f64::NAN))),
        };
        let limits = cesmpc_model::JointLimits {
            lower: own(self.position.iter().map(|p| p.0).collect(), "position_lower", &spec.position_lower)?,
            upper: own(self.position.iter().map(|p| p.1).collect(), "position_upper", &spec.position_upper)?,
            velocity: own(self.velocity.clone(), "velocity", &spec.velocity)?,
            torque,
            acceleration: own(vec![f64::INFINITY; N], "acceleration", &spec.acceleration)?,
            torque_rate: own(vec![f64::INFINITY; N], "torque_rate", &spec.torque_rate)?,
        };
        limits.validate().map_err(|e| field_error("limits", e))?;
        let kept =
            limits.tightened(spec.position_margin, spec.velocity_margin).map_err(|e| field_error("limits", e))?;
        Ok((limits, kept))
    }
}
