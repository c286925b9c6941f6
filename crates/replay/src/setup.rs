//! A built scenario as a replay's scene, and its controllers' runs as the
//! replay's runs.

use cesmpc_contour::ContourDistance;
use cesmpc_model::{Kinematics, Skeleton, Vector};
use cesmpc_scenario::{ControllerRun, Setup};

use crate::{Run, Scene};

/// The scenario's model arm, its joint limits, and its path as the tip's
/// positions along the reference's joint samples (so that a planar task
/// drawn in the arm's base frame lies on the arm's plane).
impl<R: Kinematics<N, D> + Skeleton<N>, const N: usize, const D: usize> Scene for Setup<R, N, D> {
    fn joints(&self) -> usize {
        N
    }

    fn planar(&self) -> bool {
        D == 2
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

    fn at_limit(&self, joint: usize, q: f64, qd: f64) -> bool {
        self.limits.position_use(joint, q) >= 1.0 || self.limits.velocity_use(joint, qd) >= 1.0
    }

    fn contour_errors(&self, q: &[f64]) -> Vec<f64> {
        let nearest = ContourDistance::new(&*self.path, self.metric_settings.path_resolution);
        q.chunks_exact(N).map(|q| nearest.distance(&self.model.position(&Vector::<N>::from_column_slice(q)))).collect()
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
