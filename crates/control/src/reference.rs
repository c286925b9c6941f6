use cesmpc_contour::{Path, Trajectory};
use cesmpc_model::{InvalidParameter, Kinematics, Matrix, ModelError, Vector};
use nalgebra::{SMatrix, SVector};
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
    #[error("the desired path leaves the reachable workspace at t = {t:.4} s")]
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
    /// Inverse kinematics did not reach the path (out of reach, or the
    /// iterations too few).
    #[error("inverse kinematics does not reach the path at t = {t:.4} s: position error {residual:.3e} m")]
    NoConvergence {
        /// Time of the sample, s.
        t: f64,
        /// Position error left, m.
        residual: f64,
    },
    /// The reference leaves a joint's limits.
    #[error("the reference crosses the limits of joint {} at t = {t:.4} s: {value:.4} outside [{lower}, {upper}]", joint + 1)]
    JointLimit {
        /// Time of the sample, s.
        t: f64,
        /// Joint index, from 0.
        joint: usize,
        /// The reference's value, rad or m.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// No approach duration keeps a joint within its speed or acceleration
    /// bound (a path whose first sample asks for more than the limits).
    #[error("no approach keeps the {quantity} of joint {} within {bound} at t = {t:.4} s: {value:.4}", joint + 1)]
    Approach {
        /// Time of the sample, s.
        t: f64,
        /// Joint index, from 0.
        joint: usize,
        /// `"speed"` (rad/s) or `"acceleration"` (rad/s²).
        quantity: &'static str,
        /// The approach's value.
        value: f64,
        /// The bound it exceeds.
        bound: f64,
    },
    /// The path passes through a kinematic singularity: the Jacobian is not
    /// invertible there (possible only with a zero margin).
    #[error("the desired path passes through a kinematic singularity at t = {t:.4} s (the Jacobian is singular)")]
    SingularJacobian {
        /// Time of the sample, s.
        t: f64,
    },
}

/// Settings of [`Reference::from_task_space`]: inverse kinematics by damped
/// least squares, for any arm with `N >= D` joints.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSettings<const N: usize> {
    /// Configuration the first sample's iteration starts from, rad (m for
    /// prismatic joints).
    pub initial_guess: Vector<N>,
    /// Rest configuration of the posture term, rad.
    pub rest: Vector<N>,
    /// Gain `k` of the posture term `(I - J⁺J) k (q_rest - q)` in the joint
    /// velocity, 1/s (0: minimum-norm rates only).
    pub posture_gain: f64,
    /// Damping `λ` of the least-squares steps, m.
    pub damping: f64,
    /// Largest position error accepted, m.
    pub tolerance: f64,
    /// Iterations allowed per sample.
    pub max_iterations: usize,
    /// Smallest singular value of `J` allowed along the reference, m/rad.
    pub singularity_margin: f64,
    /// `(lower, upper)` per joint; the reference must stay within.
    pub joint_limits: [(f64, f64); N],
}

impl<const N: usize> IkSettings<N> {
    /// Defaults around `initial_guess`: rest there, posture gain 1/s,
    /// damping 1e-3 m, tolerance 1e-10 m, 100 iterations, margin 1e-3 m/rad,
    /// no joint limits.
    pub fn new(initial_guess: Vector<N>) -> Self {
        Self {
            initial_guess,
            rest: initial_guess,
            posture_gain: 1.0,
            damping: 1e-3,
            tolerance: 1e-10,
            max_iterations: 100,
            singularity_margin: 1e-3,
            joint_limits: [(f64::NEG_INFINITY, f64::INFINITY); N],
        }
    }
}

/// A whole run's reference, precomputed: sampled at `t_k = k T`,
/// `k = 0, 1, ...`, with enough samples beyond the end of the run for a
/// controller's prediction horizon. [`Reference::window`] lends the
/// controller its look-ahead.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference<const N: usize, const D: usize> {
    period: f64,
    samples: Vec<ReferenceSample<N, D>>,
    /// Number of leading samples that are a joint-space approach to the
    /// path ([`Reference::with_approach`]), not the path itself.
    approach: usize,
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
        Ok(Self { period, samples, approach: 0 })
    }
}

impl<const N: usize, const D: usize> Reference<N, D> {
    /// Samples `trajectory` at `count` instants `k T` and maps it to joint
    /// space for an arm with `N >= D` joints (position-only: a redundant
    /// arm's extra freedom goes to a posture term). Per sample:
    ///
    /// - `q_r`: damped least-squares iterations
    ///   `q += Jᵀ (J Jᵀ + λ² I)⁻¹ (d - p(q))` from the second-order
    ///   prediction `q + T q' + T²/2 q''` of the previous sample (the first
    ///   from `initial_guess`), until `|d - p(q)| <= tolerance`;
    /// - `q_r' = J⁺ d' + (I - J⁺J) k (q_rest - q_r)`, with
    ///   `J⁺ = Jᵀ (J Jᵀ)⁻¹`;
    /// - `q_r'' = J⁺ (d'' - J' q_r') + (I - J⁺J) (d/dt q_r')`, the last
    ///   term the time derivative of the velocity law along the motion
    ///   (central differences over 1 µs),
    ///
    /// so that `J q_r' = d'` and `J q_r'' + J' q_r' = d''` hold exactly, `q_r'`
    /// is the derivative of `q_r` and `q_r''` that of `q_r'` (to the sampling's
    /// second order), and the null-space motion follows the posture term
    /// rather than drifting.
    ///
    /// # Errors
    /// [`ReferenceError::NoConvergence`] when a sample's iterations do not
    /// reach the tolerance (out of reach), [`ReferenceError::NearSingularity`]
    /// when the smallest singular value of `J` falls below the margin,
    /// [`ReferenceError::JointLimit`] when the reference leaves a joint's
    /// limits, each with the time; [`ReferenceError::InvalidParameter`] for
    /// bad settings.
    pub fn from_task_space<P, K>(
        trajectory: &Trajectory<P>,
        kinematics: &K,
        settings: &IkSettings<N>,
        period: f64,
        count: usize,
    ) -> Result<Self, ReferenceError>
    where
        P: Path<D>,
        K: Kinematics<N, D>,
    {
        InvalidParameter::positive("period", period)?;
        InvalidParameter::non_negative("posture_gain", settings.posture_gain)?;
        InvalidParameter::non_negative("damping", settings.damping)?;
        InvalidParameter::positive("tolerance", settings.tolerance)?;
        InvalidParameter::non_negative("singularity_margin", settings.singularity_margin)?;
        if count == 0 || settings.max_iterations == 0 || N < D {
            return Err(InvalidParameter::new(
                "count, max_iterations or joints",
                0.0,
                "must be at least 1 (and N >= D)",
            )
            .into());
        }
        trajectory.timing.validate()?;
        let k_posture = settings.posture_gain;
        let mut samples: Vec<ReferenceSample<N, D>> = Vec::with_capacity(count);
        for k in 0..count {
            let t = k as f64 * period;
            let task = trajectory.sample::<D>(t);
            let mut q = match samples.last() {
                Some(prev) => prev.q + prev.qd * period + prev.qdd * (0.5 * period * period),
                None => settings.initial_guess,
            };
            let mut residual = f64::INFINITY;
            for _ in 0..settings.max_iterations {
                let e = task.position - kinematics.position(&q);
                residual = e.norm();
                if residual <= settings.tolerance {
                    break;
                }
                let j = kinematics.jacobian(&q);
                let jjt = j * j.transpose() + SMatrix::<f64, D, D>::identity() * settings.damping.powi(2);
                let Some(step) = jjt.cholesky().map(|c| j.transpose() * c.solve(&e)) else { break };
                q += step;
            }
            if residual.is_nan() || residual > settings.tolerance {
                return Err(ReferenceError::NoConvergence { t, residual });
            }
            let j = kinematics.jacobian(&q);
            // Precomputation, not the loop: a dynamic SVD is fine here.
            let sigma_min = nalgebra::DMatrix::from_column_slice(D, N, j.as_slice()).singular_values().min();
            if sigma_min.is_nan() || sigma_min < settings.singularity_margin || sigma_min <= 0.0 {
                return Err(ReferenceError::NearSingularity {
                    t,
                    measure: sigma_min,
                    margin: settings.singularity_margin,
                });
            }
            // The velocity law at a configuration and a task velocity: the
            // pseudo-inverse and the null-space projector there too.
            let law = |q: &Vector<N>, velocity: &SVector<f64, D>| {
                let j = kinematics.jacobian(q);
                let pinv = j.transpose() * (j * j.transpose()).try_inverse()?;
                let null = Matrix::<N>::identity() - pinv * j;
                Some((pinv * velocity + null * ((settings.rest - q) * k_posture), pinv, null))
            };
            let (qd, pinv, null) = law(&q, &task.velocity).ok_or(ReferenceError::SingularJacobian { t })?;
            // q'': the task part from d'' exactly, the null-space part from the
            // time derivative of the velocity law along the motion (central
            // differences over 1 µs), so that q' is the derivative of q and
            // q'' that of q'.
            let h = 1e-6;
            let along = |sign: f64| law(&(q + qd * (sign * h)), &trajectory.sample::<D>(t + sign * h).velocity);
            let (Some((ahead, _, _)), Some((behind, _, _))) = (along(1.0), along(-1.0)) else {
                return Err(ReferenceError::SingularJacobian { t });
            };
            let qdd = pinv * (task.acceleration - kinematics.jacobian_dot_qd(&q, &qd))
                + null * ((ahead - behind) / (2.0 * h));
            if let Some((joint, &(lower, upper))) = settings
                .joint_limits
                .iter()
                .enumerate()
                .find(|(i, (lo, hi))| q[*i].is_nan() || q[*i] < *lo || q[*i] > *hi)
            {
                return Err(ReferenceError::JointLimit { t, joint, value: q[joint], lower, upper });
            }
            samples.push(ReferenceSample { q, qd, qdd, position: task.position, tangent: task.tangent });
        }
        Ok(Self { period, samples, approach: 0 })
    }

    /// A reference of given samples `T` apart (a user's own planner; e.g. to
    /// evaluate the metrics of a log against it), each checked with
    /// [`ReferenceSample::validate`].
    ///
    /// # Errors
    /// [`InvalidParameter`] for a period that is not finite and positive, no
    /// samples, or an invalid sample (named by its index).
    pub fn from_samples(period: f64, samples: Vec<ReferenceSample<N, D>>) -> Result<Self, InvalidParameter> {
        InvalidParameter::positive("period", period)?;
        if samples.is_empty() {
            return Err(InvalidParameter::new("reference", 0.0, "must hold at least one sample"));
        }
        for (k, s) in samples.iter().enumerate() {
            s.validate().map_err(|e| InvalidParameter { name: format!("sample {k}: {}", e.name), ..e })?;
        }
        Ok(Self { period, samples, approach: 0 })
    }

    /// A reference of samples known to be valid, the first `approach` of
    /// them an approach to the path.
    pub(crate) fn with_samples(period: f64, samples: Vec<ReferenceSample<N, D>>, approach: usize) -> Self {
        Self { period, samples, approach }
    }

    /// Number of leading samples that approach the path from a resting
    /// posture ([`Reference::with_approach`]; 0 without one): the path's own
    /// first sample is `samples()[approach_steps()]`, at `t = approach_steps() T`.
    pub fn approach_steps(&self) -> usize {
        self.approach
    }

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
    /// end it is shorter and holds the last sample, as [`Reference::at`]
    /// (the hold policy: a run's trajectory stops at its end point).
    pub fn window(&self, k: usize, len: usize) -> ReferenceWindow<'_, N, D> {
        let last = self.samples.len() - 1;
        let start = k.min(last);
        let end = k.saturating_add(len.max(1)).min(self.samples.len()).max(start + 1);
        ReferenceWindow::unchecked(&self.samples[start..end], &[])
            .expect("a built reference is never empty")
            .holding_last()
    }
}

/// Shifts each angle of `q` by a multiple of 2π to lie within π of `prev`.
fn unwrap_towards<const N: usize>(q: &Vector<N>, prev: &Vector<N>) -> Vector<N> {
    use std::f64::consts::TAU;
    q.zip_map(prev, |a, p| a - TAU * ((a - p) / TAU).round())
}
