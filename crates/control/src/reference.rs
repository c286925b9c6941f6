use cesmpc_contour::{Path, Trajectory};
use cesmpc_model::{InvalidParameter, Kinematics, ModelError, Vector};
use nalgebra::SVector;
use thiserror::Error;

use crate::window::{ReferenceSample, ReferenceWindow};

/// A joint reference could not be built from a task-space trajectory.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ReferenceError {
    /// A setting is out of range.
    #[error(transparent)]
    InvalidParameter(#[from] InvalidParameter),
    /// The desired path leaves the reachable workspace.
    #[error("the desired path leaves the reachable workspace at t = {t:.4} s: {source}")]
    Unreachable {
        /// Time of the first unreachable sample, s.
        t: f64,
        /// The kinematic failure.
        source: ModelError,
    },
    /// The desired path comes too close to a kinematic singularity.
    #[error(
        "the desired path comes within the singularity margin at t = {t:.4} s: singularity measure {measure:.4} < margin {margin}"
    )]
    NearSingularity {
        /// Time of the worst sample, s.
        t: f64,
        /// The smallest singularity measure along the path (|sin q2| for the two-link arm).
        measure: f64,
        /// The configured margin.
        margin: f64,
    },
    /// The path passes through a kinematic singularity: the Jacobian is not
    /// invertible there (possible only with a zero margin).
    #[error("the desired path passes through a kinematic singularity at t = {t:.4} s (the Jacobian is singular)")]
    SingularJacobian {
        /// Time of the sample, s.
        t: f64,
    },
}

/// A whole run's reference, precomputed: sampled at `t_k = k T`,
/// `k = 0, 1, ...`, with enough samples beyond the end of the run for a
/// controller's prediction horizon. [`Reference::window`] lends the
/// controller its look-ahead.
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
    /// [`ReferenceError::Unreachable`] at the first unreachable sample,
    /// [`ReferenceError::SingularJacobian`] at a sample where the Jacobian is
    /// singular, [`ReferenceError::NearSingularity`] with the worst sample
    /// when the margin is violated, [`ReferenceError::InvalidParameter`] for a bad
    /// period, count, margin or timing.
    pub fn from_inverse_kinematics<P, K>(
        trajectory: &Trajectory<P>,
        kinematics: &K,
        ik: impl Fn(&SVector<f64, N>) -> Result<Vector<N>, ModelError>,
        singularity: impl Fn(&Vector<N>) -> f64,
        singularity_margin: f64,
        period: f64,
        count: usize,
    ) -> Result<Self, ReferenceError>
    where
        P: Path<N>,
        K: Kinematics<N, N>,
    {
        InvalidParameter::positive("period", period)?;
        InvalidParameter::non_negative("singularity_margin", singularity_margin)?;
        if count == 0 {
            return Err(InvalidParameter::new("count", 0.0, "must be at least 1").into());
        }
        trajectory.timing.validate()?;
        let mut samples: Vec<ReferenceSample<N, N>> = Vec::with_capacity(count);
        let mut worst = (f64::INFINITY, 0.0);
        for k in 0..count {
            let t = k as f64 * period;
            let task = trajectory.sample::<N>(t);
            let mut q = ik(&task.position).map_err(|source| ReferenceError::Unreachable { t, source })?;
            if let Some(prev) = samples.last() {
                q = unwrap_towards(&q, &prev.q);
            }
            let measure = singularity(&q);
            if measure < worst.0 {
                worst = (measure, t);
            }
            let j_inv = kinematics.jacobian(&q).try_inverse().ok_or(ReferenceError::SingularJacobian { t })?;
            let qd = j_inv * task.velocity;
            let qdd = j_inv * (task.acceleration - kinematics.jacobian_dot_qd(&q, &qd));
            samples.push(ReferenceSample { q, qd, qdd, position: task.position, tangent: task.tangent });
        }
        if worst.0 < singularity_margin {
            return Err(ReferenceError::NearSingularity { t: worst.1, measure: worst.0, margin: singularity_margin });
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

    /// The window of `len` samples from index `k` (`len >= 1`); near the
    /// end it is shorter and holds the last sample, as [`Reference::at`].
    pub fn window(&self, k: usize, len: usize) -> ReferenceWindow<'_, N, D> {
        let last = self.samples.len() - 1;
        let start = k.min(last);
        let end = k.saturating_add(len.max(1)).min(self.samples.len()).max(start + 1);
        ReferenceWindow::unchecked(&self.samples[start..end], &[]).expect("a built reference is never empty")
    }
}

/// Shifts each angle of `q` by a multiple of 2π to lie within π of `prev`.
fn unwrap_towards<const N: usize>(q: &Vector<N>, prev: &Vector<N>) -> Vector<N> {
    use std::f64::consts::TAU;
    q.zip_map(prev, |a, p| a - TAU * ((a - p) / TAU).round())
}
