//! Validation of a parsed scenario: every value checked, with the field
//! path named; the components' own rules run through their validation
//! (written once, in the crate that owns each rule).

use cesmpc_contour::Timing;
use cesmpc_model::InvalidParameter;

use crate::FieldPath;
use crate::error::{ScenarioError, field_error};
use crate::families::{ArmVisitor, ResolvedArm, TypedArm};
use crate::paths::spline_of;
use crate::robot::Robot;
use crate::robot_setup::CheckedArm;
use crate::settings::ArmLimits;
use crate::spec::{
    ControllerSpec, MAX_HORIZON, MAX_PATH_RESOLUTION, MAX_STEPS, MAX_SUBSTEPS, PathSpec, PerJoint, ScenarioSpec,
    TimingSpec, is_file_name,
};

/// A spline's waypoints in `D` coordinates, dispatched on their count.
fn spline_check(waypoints: &[Vec<f64>], closed: bool) -> Result<(), InvalidParameter> {
    if waypoints.first().is_some_and(|w| w.len() == 3) {
        spline_of::<3>(waypoints, closed).map(|_| ())
    } else {
        spline_of::<2>(waypoints, closed).map(|_| ())
    }
}

/// The check of a path's sampling for the exact contour error (`[metrics]
/// path_resolution`, or a resolution given from Python): 16 to
/// [`MAX_PATH_RESOLUTION`] samples.
///
/// # Errors
/// [`ScenarioError::Invalid`] at `field`.
pub(crate) fn path_resolution(field: &str, value: usize) -> Result<(), ScenarioError> {
    if (16..=MAX_PATH_RESOLUTION).contains(&value) {
        Ok(())
    } else {
        Err(ScenarioError::invalid(field, value, format!("must be 16..={MAX_PATH_RESOLUTION}")))
    }
}

/// Field checks that name the field.
pub(crate) struct Check;

impl Check {
    pub(crate) fn finite(field: impl Into<FieldPath>, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() { Ok(v) } else { Err(ScenarioError::invalid(field, v, "must be a finite number")) }
    }
    fn positive(field: impl Into<FieldPath>, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v > 0.0 { Ok(v) } else { Err(ScenarioError::invalid(field, v, "must be finite and > 0")) }
    }
    pub(crate) fn non_negative(field: impl Into<FieldPath>, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v >= 0.0 { Ok(v) } else { Err(ScenarioError::invalid(field, v, "must be finite and >= 0")) }
    }
    pub(crate) fn joints(
        field: &str,
        v: &PerJoint,
        joints: usize,
        check: fn(FieldPath, f64) -> Result<f64, ScenarioError>,
    ) -> Result<Vec<f64>, ScenarioError> {
        let field = FieldPath::parse(field);
        let values = v.resolve(&field, joints)?;
        for (j, x) in values.iter().enumerate() {
            check(field.index(j), *x)?;
        }
        Ok(values)
    }
    fn point(field: &str, p: &[f64; 2]) -> Result<(), ScenarioError> {
        for (j, x) in p.iter().enumerate() {
            Self::finite(FieldPath::parse(field).index(j), *x)?;
        }
        Ok(())
    }
}

impl ScenarioSpec {
    /// Checks every value, with the arm's files as read;
    /// the first violation is returned.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field, the value and the reason.
    pub fn validate(&self, files: &ResolvedArm) -> Result<(), ScenarioError> {
        self.check(files).map(drop)
    }

    /// [`ScenarioSpec::validate`], keeping what it resolved: the arm typed
    /// by its robot type and the components resolved for its joints
    /// ([`ScenarioSpec::components`], which runs the components' own
    /// validation), from which the scenario is built.
    pub(crate) fn check(&self, files: &ResolvedArm) -> Result<CheckedArm, ScenarioError> {
        if !is_file_name(&self.name) {
            return Err(ScenarioError::invalid(
                "name",
                &self.name,
                "must be letters, digits, '-', '_' or '.', start with a letter or digit (it names the output folder)",
            ));
        }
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

        self.path.validate()?;
        self.timing.resolve(self.path.is_closed())?;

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

        path_resolution("metrics.path_resolution", self.metrics.path_resolution)?;
        if let Some(a) = &self.approach {
            a.settings().validate().map_err(|e| field_error("", e))?;
        }

        if self.controller.0.is_empty() {
            return Err(ScenarioError::invalid("controller", "{}", "name at least one controller"));
        }
        for (i, f) in self.fault.iter().enumerate() {
            f.to_fault(&FieldPath::parse("fault").index(i))?;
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
            spec.check_sizes(&FieldPath::parse("controller").key(name))?;
        }
        self.arm.check(&self.path, &self.plant.mismatch, n)?;
        /// The components resolved for the arm's joint count.
        struct Components<'a>(&'a ScenarioSpec, &'a ArmLimits);
        impl ArmVisitor for Components<'_> {
            type Output = CheckedArm;
            fn visit<A: TypedArm<R, N, D>, R: Robot<N, D>, const N: usize, const D: usize>(
                self,
                arm: &A,
            ) -> Result<CheckedArm, ScenarioError> {
                Ok(arm.checked(self.0.components::<N>(self.1)?))
            }
        }
        files.visit(|| self.path.chain_plane(), Components(self, &files.limits()))
    }
}

impl PathSpec {
    /// The plane of a two-joint chain's task: `[path.plane]`, which such a
    /// chain needs.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] at `path.plane` when it is missing or
    /// malformed.
    pub(crate) fn chain_plane(&self) -> Result<cesmpc_model::Plane, ScenarioError> {
        let missing = || ScenarioError::invalid("path.plane", "missing", "a two-joint chain moves in a plane");
        self.plane().ok_or_else(missing)?.plane()
    }

    /// Checks the shape's values (`[path]`, each field named).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field, the value and the reason.
    pub(crate) fn validate(&self) -> Result<(), ScenarioError> {
        match self {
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
                    .map_err(|e| field_error("path", e))?;
            }
            PathSpec::Spline { waypoints, closed, plane } => {
                let dims = waypoints.first().map_or(2, Vec::len);
                if let Some(k) = waypoints.iter().position(|w| w.len() != dims || !(dims == 2 || dims == 3)) {
                    return Err(ScenarioError::invalid(
                        FieldPath::parse("path.waypoints").index(k),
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
                spline_check(waypoints, *closed).map_err(|e| field_error("path", e))?;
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
        Ok(())
    }
}

impl TimingSpec {
    /// The time law (`[timing]`) of a `closed` path (a lap per `period`)
    /// or an open one (rest to rest in `travel_time`), checked.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field, the value and the reason.
    pub(crate) fn resolve(&self, closed: bool) -> Result<Timing, ScenarioError> {
        let t = self;
        Check::non_negative("timing.ramp", t.ramp)?;
        match (closed, t.period, t.travel_time) {
            (true, Some(period), None) => {
                Check::positive("timing.period", period)?;
                Ok(Timing::Cruise { ramp: t.ramp, rate: 1.0 / period })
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
                Ok(Timing::RestToRest { ramp: t.ramp, duration: travel })
            }
            (true, _, _) => Err(ScenarioError::invalid(
                "timing",
                "(period, travel_time)",
                "a closed path needs `period` (time per lap) and no `travel_time`",
            )),
            (false, _, _) => Err(ScenarioError::invalid(
                "timing",
                "(period, travel_time)",
                "a line needs `travel_time` (rest to rest) and no `period`",
            )),
        }
    }
}

impl ControllerSpec {
    /// The check that needs no arm: the horizon of the controller table
    /// `table` (e.g. `controller.<name>`), which sizes the reference's
    /// look-ahead (the iteration cap is `SolverSettings::validate`'s, run
    /// when the table is resolved).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field.
    pub(crate) fn check_sizes(&self, table: &FieldPath) -> Result<(), ScenarioError> {
        let horizon = self.horizon();
        if horizon > MAX_HORIZON {
            return Err(ScenarioError::invalid(table.key("horizon"), horizon, format!("must be 1..={MAX_HORIZON}")));
        }
        Ok(())
    }
}
