//! The path and time law of `[path]` and `[timing]`.

use std::sync::Arc;

use cesmpc_contour::{Path, PlanarPath, SpatialPath, Spline, Timing};
use cesmpc_model::InvalidParameter;
use nalgebra::{Vector2, Vector3};

use crate::error::ScenarioError;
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

/// The time law of `[timing]` along `path`.
///
/// # Errors
/// As [`TimingSpec::resolve`].
pub(crate) fn timing(t: &TimingSpec, path: &PathSpec) -> Result<Timing, ScenarioError> {
    t.resolve(path.is_closed())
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
        (shape, plane) => match (planar_shape(shape), plane) {
            (Some(shape), Some(plane)) => Arc::new(SpatialPath::placed(shape, plane.plane()?)),
            _ => {
                let reason = "a planar shape on a spatial arm needs `[path.plane]` to place it";
                return Err(ScenarioError::invalid("path.plane", "missing", reason));
            }
        },
    })
}

/// A planar path of `[path]` (a shape or a spline of 2-D waypoints), in the
/// coordinates of its plane.
pub(crate) fn planar_path(path: &PathSpec) -> Result<Arc<dyn Path<2>>, ScenarioError> {
    Ok(match path {
        PathSpec::Spline { waypoints, closed, .. } => {
            Arc::new(spline_of::<2>(waypoints, *closed).map_err(|e| ScenarioError::build_at("path", e))?)
        }
        other => Arc::new(planar_shape(other).ok_or_else(|| {
            ScenarioError::invalid("path.shape", "spatial-circle", "a planar arm follows a planar shape")
        })?),
    })
}

/// The planar shape of `[path]`; `None` for a spatial circle or a spline.
fn planar_shape(path: &PathSpec) -> Option<PlanarPath> {
    Some(match *path {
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
        PathSpec::SpatialCircle { .. } | PathSpec::Spline { .. } => return None,
    })
}
