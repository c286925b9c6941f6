//! A built scenario as a replay's scene, and its controllers' runs as the
//! replay's runs.

use cesmpc_contour::ContourDistance;
use cesmpc_model::{Kinematics, Primitive, Skeleton, Vector};
use cesmpc_scenario::{ControllerRun, Setup};
use nalgebra::{Isometry3, Point3};

use crate::{AtLimit, Run, Scene, Shape, Solid};

/// A model's primitive placed at `pose` (in its body's frame) as the
/// replay draws it: a box's corners, a cylinder's ends (its axis the
/// pose's z), a sphere's centre.
#[must_use]
pub fn solid(primitive: &Primitive, pose: &Isometry3<f64>) -> Solid {
    let at = |x: f64, y: f64, z: f64| {
        let p = pose * Point3::new(x, y, z);
        [p.x, p.y, p.z]
    };
    match *primitive {
        Primitive::Box { size } => {
            let h = size / 2.0;
            let sign = |i: usize, bit: usize| if i >> bit & 1 == 1 { 1.0 } else { -1.0 };
            Solid::Box { corners: std::array::from_fn(|i| at(sign(i, 0) * h.x, sign(i, 1) * h.y, sign(i, 2) * h.z)) }
        }
        Primitive::Cylinder { radius, length } => {
            Solid::Cylinder { ends: [at(0.0, 0.0, -length / 2.0), at(0.0, 0.0, length / 2.0)], radius }
        }
        Primitive::Sphere { radius } => Solid::Sphere { centre: at(0.0, 0.0, 0.0), radius },
    }
}

/// The scenario's model arm, its joint limits, and its path as the tip's
/// positions along the reference's joint samples (so that a planar task
/// drawn in the arm's base frame lies on the arm's plane).
impl<R: Kinematics<N, D> + Skeleton<N>, const N: usize, const D: usize> Scene for Setup<R, N, D> {
    fn joints(&self) -> usize {
        N
    }

    fn plane_normal(&self) -> Option<[f64; 3]> {
        self.model.plane_normal().map(|n| [n.x, n.y, n.z])
    }

    fn skeleton(&self, q: &[f64]) -> Vec<[f64; 3]> {
        self.model.skeleton(&Vector::<N>::from_column_slice(q)).iter().map(|p| [p.x, p.y, p.z]).collect()
    }

    fn path(&self) -> Vec<[f64; 3]> {
        let tip = |q: &Vector<N>| *self.model.skeleton(q).last().expect("a skeleton has its tip");
        self.reference.samples().iter().map(|s| tip(&s.q)).map(|p| [p.x, p.y, p.z]).collect()
    }

    fn tolerance(&self) -> f64 {
        self.metric_settings.contour_tolerance
    }

    fn at_limit(&self, joint: usize, q: f64, qd: f64) -> AtLimit {
        AtLimit {
            position: self.limits.position_use(joint, q) >= 1.0,
            speed: self.limits.velocity_use(joint, qd) >= 1.0,
        }
    }

    fn contour_errors(&self, q: &[f64]) -> Vec<f64> {
        let nearest = ContourDistance::new(&*self.path, self.metric_settings.path_resolution);
        q.chunks_exact(N).map(|q| nearest.distance(&self.model.position(&Vector::<N>::from_column_slice(q)))).collect()
    }

    fn shapes(&self) -> Vec<Shape> {
        self.model.shapes().iter().map(|s| Shape { body: s.body, solid: solid(&s.primitive, &s.pose) }).collect()
    }

    fn body_rotations(&self, q: &[f64]) -> Vec<[f64; 4]> {
        let frames = self.model.body_frames(&Vector::<N>::from_column_slice(q));
        frames.iter().map(|f| f.rotation.coords).map(|c| [c.w, c.x, c.y, c.z]).collect()
    }
}

impl Run {
    /// A controller's run of a scenario: its true joint states and the exact
    /// contour errors of its metrics, in its colour.
    #[must_use]
    pub fn of<const N: usize, const D: usize>(run: &ControllerRun<N, D>) -> Self {
        let rows = &run.log.rows;
        Self {
            name: run.name.clone(),
            color: crate::controller_color(&run.name),
            t: rows.iter().map(|r| r.t).collect(),
            q: rows.iter().flat_map(|r| r.q.iter().copied()).collect(),
            qd: rows.iter().flat_map(|r| r.qd.iter().copied()).collect(),
            contour_error: Some(run.metrics.contour_error.clone()),
        }
    }
}
