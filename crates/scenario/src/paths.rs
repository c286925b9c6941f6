//! The path and time law of `[path]` and `[timing]`.

use std::sync::Arc;

use cesmpc_contour::{Path, PlanarPath, SpatialPath, Spline, Timing};
use cesmpc_model::InvalidParameter;
use nalgebra::{Vector2, Vector3};

use crate::error::{BuildError, ScenarioError};
use crate::spec::{PathSpec, TimingSpec};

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

fn v2(a: [f64; 2]) -> Vector2<f64> {
    Vector2::new(a[0], a[1])
}

/// The time law of `[timing]`.
pub(crate) fn timing(t: &TimingSpec) -> Result<Timing, ScenarioError> {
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
