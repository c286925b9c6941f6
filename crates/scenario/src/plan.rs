//! A desired path and its joint reference for a user's own loop, from the
//! scenario schema's `[arm]`, `[path]` and `[timing]` tables: no plant, no
//! controller, no run (the Python package's `cesmpc.Path` and
//! `cesmpc.reference`). Dimensions are erased: arrays row after row.

use std::sync::Arc;

use cesmpc_contour::{ContourDistance, Path, Timing, Trajectory};
use cesmpc_control::Reference;
use cesmpc_model::{Kinematics, Vector};
use nalgebra::SVector;
use serde::Deserialize;

use crate::FieldPath;
use crate::error::{ScenarioError, field_error};
use crate::families::{ArmVisitor, ResolvedArm, TypedArm};
use crate::paths::{planar_path, spatial_path};
use crate::robot::Robot;
use crate::settings::{ArmLimits, per_joint};
use crate::spec::{ApproachSpec, ArmSpec, LimitsSpec, MAX_STEPS, MismatchSpec, PathSpec, PerJoint, TimingSpec};
use crate::validate::path_resolution;

/// A desired path with its task dimension erased.
#[derive(Clone)]
pub enum ErasedPath {
    /// In a plane: a shape of `[path]` without `[path.plane]` (the paper's
    /// arm, or a two-joint chain in its plane's coordinates).
    Planar(Arc<dyn Path<2>>),
    /// In space: a spatial circle, a spline of 3-D waypoints, or a planar
    /// shape placed by `[path.plane]`.
    Spatial(Arc<dyn Path<3>>),
}

impl std::fmt::Debug for ErasedPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ErasedPath").field("dimension", &self.dimension()).finish_non_exhaustive()
    }
}

/// `f(path)` with the path typed by its dimension.
macro_rules! typed {
    ($path:expr, $p:ident => $body:expr) => {
        match $path {
            ErasedPath::Planar($p) => $body,
            ErasedPath::Spatial($p) => $body,
        }
    };
}

impl ErasedPath {
    /// The path of a `[path]` table (validated): in space when it is
    /// spatial or placed by `[path.plane]`, in its plane otherwise.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field of a bad value.
    pub fn from_spec(spec: &PathSpec) -> Result<Self, ScenarioError> {
        spec.validate()?;
        if spec.is_spatial() || spec.plane().is_some() {
            Ok(Self::Spatial(spatial_path(spec)?))
        } else {
            Ok(Self::Planar(planar_path(spec)?))
        }
    }

    /// Parses and validates a `[path]` table; `source` names it in errors.
    ///
    /// # Errors
    /// [`ScenarioError::Parse`] for unknown keys or wrong types, otherwise as
    /// [`ErasedPath::from_spec`].
    pub fn from_table(table: toml::Table, source: &str) -> Result<Self, ScenarioError> {
        let spec = PathSpec::deserialize(toml::Value::Table(table))
            .map_err(|e| ScenarioError::parse(FieldPath::parse("path"), e).in_source(source))?;
        Self::from_spec(&spec).map_err(|e| e.in_source(source))
    }

    /// Task dimension: 2 or 3.
    pub fn dimension(&self) -> usize {
        match self {
            Self::Planar(_) => 2,
            Self::Spatial(_) => 3,
        }
    }

    /// Whether the path is closed (periodic in `s` with period 1).
    pub fn is_closed(&self) -> bool {
        typed!(self, p => p.is_closed())
    }

    /// The points `d(s)` (m) of the parameters `s` (in `[0, 1]`, one lap of
    /// a closed path), row after row.
    pub fn points(&self, s: &[f64]) -> Vec<f64> {
        typed!(self, p => s.iter().flat_map(|&s| p.point(s).iter().copied().collect::<Vec<_>>()).collect())
    }

    /// The unit tangents at the parameters `s`, row after row.
    pub fn unit_tangents(&self, s: &[f64]) -> Vec<f64> {
        typed!(self, p => s.iter().flat_map(|&s| p.unit_tangent(s).iter().copied().collect::<Vec<_>>()).collect())
    }

    /// The exact contour error of each point of `points` (m, rows of the
    /// path's dimension, row after row): the distance to the nearest point
    /// of the whole path and that point's parameter, as `(distances,
    /// parameters)`; the path is sampled at `resolution` points first (as
    /// `[metrics] path_resolution`).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] for a length that is not a multiple of the
    /// dimension, a non-finite coordinate, or a resolution out of
    /// `16..=1_000_000`.
    pub fn nearest(&self, points: &[f64], resolution: usize) -> Result<(Vec<f64>, Vec<f64>), ScenarioError> {
        path_resolution("path_resolution", resolution)?;
        let d = self.dimension();
        if !points.len().is_multiple_of(d) {
            return Err(ScenarioError::invalid("points", points.len(), format!("needs rows of {d} coordinates")));
        }
        if let Some(x) = points.iter().find(|x| !x.is_finite()) {
            return Err(ScenarioError::invalid("points", x, "must be finite"));
        }
        Ok(typed!(self, p => nearest_of(&**p, points, resolution)))
    }
}

fn nearest_of<const D: usize>(path: &dyn Path<D>, points: &[f64], resolution: usize) -> (Vec<f64>, Vec<f64>) {
    let nearest = ContourDistance::new(path, resolution);
    points.chunks(D).map(|p| nearest.nearest(&SVector::<f64, D>::from_column_slice(p))).map(|(s, e)| (e, s)).unzip()
}

/// A reference as arrays, row after row, `t = k T` for row `k`: `q`,
/// `qd`, `qdd` (`rows x joints`: rad, rad/s, rad/s²), `position` and
/// `tangent` (`rows x task_dimension`: m, unit).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceArrays {
    /// Sampling period `T`, s.
    pub period: f64,
    /// Values per row of `q`, `qd`, `qdd`.
    pub joints: usize,
    /// Values per row of `position`, `tangent`.
    pub task_dimension: usize,
    /// Joint positions, rad.
    pub q: Vec<f64>,
    /// Joint velocities, rad/s.
    pub qd: Vec<f64>,
    /// Joint accelerations, rad/s².
    pub qdd: Vec<f64>,
    /// Desired points, m.
    pub position: Vec<f64>,
    /// Unit tangents of the path there.
    pub tangent: Vec<f64>,
    /// Leading rows that approach the path from a start posture (0 without
    /// one): the path's first row is `approach_steps`.
    pub approach_steps: usize,
}

impl ReferenceArrays {
    /// The arrays of a typed reference.
    pub fn of<const N: usize, const D: usize>(reference: &Reference<N, D>) -> Self {
        let flat = |f: &dyn Fn(&cesmpc_control::ReferenceSample<N, D>) -> &[f64]| -> Vec<f64> {
            reference.samples().iter().flat_map(|s| f(s).iter().copied()).collect()
        };
        Self {
            period: reference.period(),
            joints: N,
            task_dimension: D,
            q: flat(&|s| s.q.as_slice()),
            qd: flat(&|s| s.qd.as_slice()),
            qdd: flat(&|s| s.qdd.as_slice()),
            position: flat(&|s| s.position.as_slice()),
            tangent: flat(&|s| s.tangent.as_slice()),
            approach_steps: reference.approach_steps(),
        }
    }

    /// Number of samples.
    pub fn rows(&self) -> usize {
        self.q.len().checked_div(self.joints).unwrap_or(0)
    }
}

/// A joint reference along a path, with the scenario schema's tables:
/// `arm` as `[arm]`, `path` as `[path]`, `timing` as `[timing]`, sampled
/// every `sample_period` over `duration` and `look_ahead` samples beyond it
/// (a controller's horizon: its `window_len - 1`). The inverse kinematics
/// is a scenario's: the paper's arm on its `elbow` branch, a URDF chain by
/// damped least squares with the posture term from `arm.initial`, within
/// its joint limits.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceRecipe {
    /// Where it came from, named in errors (e.g. `<dict>`).
    #[serde(skip)]
    pub source: String,
    /// The arm.
    pub arm: ArmSpec,
    /// The desired path (a two-joint chain's in the coordinates of
    /// `[path.plane]`, which it needs).
    pub path: PathSpec,
    /// The time law along it.
    pub timing: TimingSpec,
    /// Sampling period T, s (default 0.002).
    #[serde(default = "crate::standalone::default_sample_period")]
    pub sample_period: f64,
    /// Time covered, s: rows `0..=round(duration / T)`.
    pub duration: f64,
    /// Further rows beyond `duration` (default 0).
    #[serde(default)]
    pub look_ahead: usize,
    /// Smallest allowed singularity measure along the reference (as
    /// `[run] singularity_margin`, default 0.1).
    #[serde(default = "crate::spec::default_margin")]
    pub singularity_margin: f64,
    /// A posture to start from at rest, rad per joint: the reference then
    /// begins with an approach from there to the path
    /// ([`cesmpc_control::Reference::with_approach`]), within the arm's
    /// limits tightened by the default margins (as a scenario's
    /// controllers keep them); `duration` is the path's part.
    #[serde(default)]
    pub start: Option<PerJoint>,
    /// The approach's settings, as `[approach]` (default: its defaults);
    /// only with `start`.
    #[serde(default)]
    pub approach: Option<ApproachSpec>,
}

impl ReferenceRecipe {
    /// Parses a recipe from a TOML table; `source` names it in errors.
    ///
    /// # Errors
    /// [`ScenarioError::Parse`] for unknown keys or wrong types.
    pub fn from_table(table: toml::Table, source: &str) -> Result<Self, ScenarioError> {
        let recipe = Self::deserialize(toml::Value::Table(table))
            .map_err(|e| ScenarioError::parse(FieldPath::root(), e).in_source(source))?;
        Ok(Self { source: source.to_owned(), ..recipe })
    }

    /// Validates the recipe and samples the reference.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field of a bad value;
    /// [`ScenarioError::Build`] when a URDF file cannot be read or the path
    /// leaves the arm's reach, limits or singularity margin (with the time).
    pub fn build(&self) -> Result<ReferenceArrays, ScenarioError> {
        self.build_typed().map_err(|e| e.in_source(&self.source))
    }

    fn build_typed(&self) -> Result<ReferenceArrays, ScenarioError> {
        let (period, duration) = (self.sample_period, self.duration);
        if !(period.is_finite() && period > 0.0) {
            return Err(ScenarioError::invalid("sample_period", period, "must be finite and > 0"));
        }
        if !(duration.is_finite() && duration >= period) {
            return Err(ScenarioError::invalid("duration", duration, "must be finite and at least sample_period"));
        }
        let steps = ((duration / period).round() as usize).max(1);
        if steps.saturating_add(self.look_ahead) > MAX_STEPS {
            return Err(ScenarioError::invalid(
                "look_ahead",
                self.look_ahead,
                format!("more than {MAX_STEPS} samples (duration / sample_period + look_ahead)"),
            ));
        }
        if !(self.singularity_margin.is_finite() && self.singularity_margin >= 0.0) {
            return Err(ScenarioError::invalid(
                "singularity_margin",
                self.singularity_margin,
                "must be finite and >= 0",
            ));
        }
        self.path.validate()?;
        let timing = self.timing.resolve(self.path.is_closed())?;
        let resolved = self.arm.read(None)?;
        self.arm.check(&self.path, &MismatchSpec::default(), resolved.joints())?;
        let count = steps + 1 + self.look_ahead;
        /// The arm's reference, typed.
        struct Build<'a>(&'a ReferenceRecipe, &'a ResolvedArm, usize, Timing);
        impl ArmVisitor for Build<'_> {
            type Output = ReferenceArrays;
            fn visit<A: TypedArm<R, N, D>, R: Robot<N, D>, const N: usize, const D: usize>(
                self,
                arm: &A,
            ) -> Result<ReferenceArrays, ScenarioError> {
                let Build(recipe, resolved, count, timing) = self;
                let model = arm.model()?;
                let trajectory = Trajectory { path: arm.path(&recipe.path)?, timing };
                let (period, margin) = (recipe.sample_period, recipe.singularity_margin);
                let limits = resolved.limits();
                let reference = arm.reference(&model, &trajectory, (period, margin, count), &limits.position)?;
                Ok(ReferenceArrays::of(&recipe.approached(reference, &model, &limits)?))
            }
        }
        resolved.visit(|| self.path.chain_plane(), Build(self, &resolved, count, timing))
    }

    /// `reference` with the approach from `start`, if the recipe has one,
    /// within the arm's `limits` and the default margins.
    fn approached<K: Kinematics<N, D>, const N: usize, const D: usize>(
        &self,
        reference: Reference<N, D>,
        model: &K,
        limits: &ArmLimits,
    ) -> Result<Reference<N, D>, ScenarioError> {
        let Some(start) = &self.start else {
            if self.approach.is_some() {
                return Err(ScenarioError::invalid("start", "missing", "an approach starts from a posture: give it"));
            }
            return Ok(reference);
        };
        let start = per_joint::<N>("start", start)?;
        let settings = self.approach.unwrap_or_default().settings();
        settings.validate().map_err(|e| field_error("", e))?;
        // The approach keeps positions and speeds only: any torque limit
        // passes the limits' check.
        let (_, kept) = limits.resolve::<N>(&LimitsSpec::default(), Vector::repeat(1.0))?;
        reference.with_approach(&start, &kept, &settings, model).map_err(|e| ScenarioError::build_at("start", e))
    }
}
