use cesmpc_model::{Kinematics, ModelError, Vector};
use nalgebra::SVector;

use crate::error::{SimError, positive};
use crate::path::Path;
use crate::timing::{TaskSample, Trajectory};

/// Desired joint motion at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSample<const N: usize> {
    /// `q_r`, rad.
    pub q: Vector<N>,
    /// `q_r'`, rad/s.
    pub qd: Vector<N>,
    /// `q_r''`, rad/s².
    pub qdd: Vector<N>,
}

/// Desired task and joint motion at one sampling instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceSample<const N: usize, const D: usize> {
    /// The task-space sample.
    pub task: TaskSample<D>,
    /// The joint-space sample.
    pub joint: JointSample<N>,
}

/// The reference sampled at `t_k = k T`, `k = 0, 1, ...`, with enough samples
/// beyond the end of the run for a controller's prediction horizon.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference<const N: usize, const D: usize> {
    period: f64,
    samples: Vec<ReferenceSample<N, D>>,
}

impl<const N: usize> Reference<N, N> {
    /// Samples `trajectory` at `count` instants `k T` and maps it to joint
    /// space by inverse kinematics:
    /// `q_r = ik(d)`, `q_r' = J⁻¹ d'`, `q_r'' = J⁻¹ (d'' - J' q_r')`.
    ///
    /// Joint angles are unwrapped so that the reference is continuous.
    /// `singularity` measures the distance to a singularity (`|sin q2|` for
    /// the two-link arm); every sample must keep it at or above
    /// `singularity_margin`.
    ///
    /// # Errors
    /// [`SimError::Unreachable`] at the first unreachable sample,
    /// [`SimError::NearSingularity`] with the worst sample when the margin is
    /// violated, [`SimError::InvalidSetting`] for a bad period, count or margin.
    pub fn from_inverse_kinematics<P, K>(
        trajectory: &Trajectory<P>,
        kinematics: &K,
        ik: impl Fn(&SVector<f64, N>) -> Result<Vector<N>, ModelError>,
        singularity: impl Fn(&Vector<N>) -> f64,
        singularity_margin: f64,
        period: f64,
        count: usize,
    ) -> Result<Self, SimError>
    where
        P: Path<N>,
        K: Kinematics<N, N>,
    {
        positive("period", period)?;
        if !(singularity_margin.is_finite() && singularity_margin >= 0.0) {
            return Err(SimError::InvalidSetting {
                name: "singularity_margin".into(),
                value: singularity_margin,
                reason: "must be finite and >= 0",
            });
        }
        if count == 0 {
            return Err(SimError::InvalidSetting { name: "count".into(), value: 0.0, reason: "must be at least 1" });
        }
        trajectory.timing.validate()?;
        let mut samples: Vec<ReferenceSample<N, N>> = Vec::with_capacity(count);
        let mut worst = (f64::INFINITY, 0.0);
        for k in 0..count {
            let t = k as f64 * period;
            let task = trajectory.sample::<N>(t);
            let mut q = ik(&task.position).map_err(|source| SimError::Unreachable { t, source })?;
            if let Some(prev) = samples.last() {
                q = unwrap_towards(&q, &prev.joint.q);
            }
            let measure = singularity(&q);
            if measure < worst.0 {
                worst = (measure, t);
            }
            let j_inv = kinematics.jacobian(&q).try_inverse().ok_or(SimError::NearSingularity {
                t,
                measure,
                margin: singularity_margin,
            })?;
            let qd = j_inv * task.velocity;
            let qdd = j_inv * (task.acceleration - kinematics.jacobian_dot_qd(&q, &qd));
            samples.push(ReferenceSample { task, joint: JointSample { q, qd, qdd } });
        }
        if worst.0 < singularity_margin {
            return Err(SimError::NearSingularity { t: worst.1, measure: worst.0, margin: singularity_margin });
        }
        Ok(Self { period, samples })
    }
}

impl<const N: usize, const D: usize> Reference<N, D> {
    /// Sampling period `T`, s.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// All samples, `samples()[k]` at `t = k T`.
    pub fn samples(&self) -> &[ReferenceSample<N, D>] {
        &self.samples
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there are no samples (never true for a built reference).
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The sample at index `k`, or the last one beyond the end.
    pub fn at(&self, k: usize) -> &ReferenceSample<N, D> {
        &self.samples[k.min(self.samples.len() - 1)]
    }
}

/// Shifts each angle of `q` by a multiple of 2π to lie within π of `prev`.
fn unwrap_towards<const N: usize>(q: &Vector<N>, prev: &Vector<N>) -> Vector<N> {
    use std::f64::consts::TAU;
    q.zip_map(prev, |a, p| a - TAU * ((a - p) / TAU).round())
}
