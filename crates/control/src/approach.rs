//! A joint-space approach from a resting posture to a reference's start,
//! time-scaled to the joints' speed limits and an acceleration bound.

use cesmpc_model::{InvalidParameter, JointLimits, Kinematics, Vector};

use crate::reference::{Reference, ReferenceError};
use crate::window::ReferenceSample;

/// Settings of [`Reference::with_approach`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ApproachSettings {
    /// Fraction of each joint's speed limit the approach may use, in
    /// `(0, 1]` (the rest is left to the feedback that removes the errors of
    /// the model, the sensors and the delays).
    pub speed_fraction: f64,
    /// Largest joint acceleration of the approach, rad/s² (m/s² for a
    /// prismatic joint).
    pub acceleration: f64,
}

impl Default for ApproachSettings {
    /// Half of each speed limit, 3 rad/s².
    fn default() -> Self {
        Self { speed_fraction: 0.5, acceleration: 3.0 }
    }
}

impl ApproachSettings {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`InvalidParameter`] for a `speed_fraction` outside `(0, 1]` or an
    /// `acceleration` that is not finite and `> 0`.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        if !(self.speed_fraction > 0.0 && self.speed_fraction <= 1.0) {
            return Err(InvalidParameter::new("approach.speed_fraction", self.speed_fraction, "must be in (0, 1]"));
        }
        InvalidParameter::positive("approach.acceleration", self.acceleration)?;
        Ok(())
    }
}

/// `max |s'|` of the rest-to-rest quintic `s(τ) = 10τ³ - 15τ⁴ + 6τ⁵` on
/// `[0, 1]` (at `τ = 1/2`).
const QUINTIC_PEAK_SPEED: f64 = 15.0 / 8.0;
/// `max |s''|` of the same quintic (at `τ = 1/2 ∓ √3/6`): `10/√3`.
const QUINTIC_PEAK_ACCELERATION: f64 = 5.773_502_691_896_258;
/// How many times the approach's duration is lengthened (by 5 % each)
/// before it is given up on: the bound of the search, ample for a path
/// that starts within the limits.
const LENGTHENINGS: usize = 200;

/// One joint's quintic from `(q0, 0, 0)` at `t = 0` to `(q1, v1, a1)` at
/// `t = T`: the coefficients `c3, c4, c5` of `q0 + c3 t³ + c4 t⁴ + c5 t⁵`.
fn quintic(h: f64, v1: f64, a1: f64, duration: f64) -> [f64; 3] {
    let t = duration;
    [
        (20.0 * h - 8.0 * v1 * t + a1 * t * t) / (2.0 * t.powi(3)),
        (-30.0 * h + 14.0 * v1 * t - 2.0 * a1 * t * t) / (2.0 * t.powi(4)),
        (12.0 * h - 6.0 * v1 * t + a1 * t * t) / (2.0 * t.powi(5)),
    ]
}

/// `(q - q0, q', q'')` of a quintic with coefficients `c` at time `t`.
fn quintic_at(c: [f64; 3], t: f64) -> (f64, f64, f64) {
    let [c3, c4, c5] = c;
    (
        t.powi(3) * (c3 + t * (c4 + t * c5)),
        t * t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5)),
        t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5)),
    )
}

impl<const N: usize, const D: usize> Reference<N, D> {
    /// This reference preceded by a joint-space approach from `start` (the
    /// arm at rest there) to its first sample, so that a controller started
    /// anywhere within the limits joins the path without being asked for
    /// more than they allow.
    ///
    /// Each joint follows the quintic from `(q_0, 0, 0)` to the first
    /// sample's `(q_r, q_r', q_r'')` over a common duration `T_a`, a whole
    /// number of periods: the shortest found (from the rest-to-rest bound
    /// `T_a >= max_j max(15/8 |Δq_j| / (f v_j), sqrt(10/√3 |Δq_j| / a))`,
    /// lengthened by 5 % at a time) whose samples keep every joint within
    /// its position range, its speed within `max(f v_j, |q_r'_j|)` and its
    /// acceleration within `max(a, |q_r''_j|)`. The approach's samples put
    /// the desired point at the arm's own point `p(q_a)` along the path's
    /// first tangent, so that the contour terms of a controller vanish
    /// there until the path begins. An approach already in front of this
    /// reference is replaced; none is added when `start` is the first
    /// sample's position and the path starts at rest.
    ///
    /// # Errors
    /// [`ReferenceError::InvalidParameter`] for bad settings or limits, or a
    /// non-finite `start`; [`ReferenceError::JointLimit`] for a `start`
    /// outside the position limits (`t = 0`); when no duration keeps the
    /// approach within its bounds, [`ReferenceError::JointLimit`] or
    /// [`ReferenceError::Approach`] with the first sample beyond one in the
    /// longest duration tried.
    pub fn with_approach<K: Kinematics<N, D>>(
        &self,
        start: &Vector<N>,
        limits: &JointLimits<N>,
        settings: &ApproachSettings,
        kinematics: &K,
    ) -> Result<Self, ReferenceError> {
        settings.validate()?;
        limits.validate()?;
        if let Some(j) = (0..N).find(|&j| !start[j].is_finite()) {
            return Err(InvalidParameter::new(format!("approach start[{j}]"), start[j], "must be finite").into());
        }
        if let Some(j) = (0..N).find(|&j| !limits.position_within(j, start[j])) {
            return Err(ReferenceError::JointLimit {
                t: 0.0,
                joint: j,
                value: start[j],
                lower: limits.lower[j],
                upper: limits.upper[j],
            });
        }
        let path = &self.samples()[self.approach_steps()..];
        let end = path[0];
        let h = end.q - start;
        if h.iter().all(|x| *x == 0.0) && end.qd.iter().all(|x| *x == 0.0) && end.qdd.iter().all(|x| *x == 0.0) {
            return Ok(Self::with_samples(self.period(), path.to_vec(), 0));
        }
        let period = self.period();
        let speed = limits.velocity * settings.speed_fraction;
        let bound = (0..N)
            .map(|j| {
                (QUINTIC_PEAK_SPEED * h[j].abs() / speed[j])
                    .max((QUINTIC_PEAK_ACCELERATION * h[j].abs() / settings.acceleration).sqrt())
            })
            .fold(0.0, f64::max);
        let mut steps = ((bound / period) * (1.0 - 1e-12)).ceil().max(1.0) as usize;
        let mut worst = None;
        for _ in 0..=LENGTHENINGS {
            match approach_samples(start, &end, limits, settings, steps, period, kinematics) {
                Ok(mut samples) => {
                    samples.extend_from_slice(path);
                    return Ok(Self::with_samples(period, samples, steps));
                }
                Err(e) => worst = Some(e),
            }
            steps = (steps as f64 * 1.05).ceil() as usize + 1;
        }
        Err(worst.expect("at least one duration is tried"))
    }
}

/// The `steps` samples of the approach over `T_a = steps T` (the first at
/// `start`, the last one period before the path's first sample), or the
/// first sample that leaves a bound (the samples after it are not made: a
/// duration that fails early costs little).
fn approach_samples<const N: usize, const D: usize, K: Kinematics<N, D>>(
    start: &Vector<N>,
    end: &ReferenceSample<N, D>,
    limits: &JointLimits<N>,
    settings: &ApproachSettings,
    steps: usize,
    period: f64,
    kinematics: &K,
) -> Result<Vec<ReferenceSample<N, D>>, ReferenceError> {
    let duration = steps as f64 * period;
    let coefficients: [[f64; 3]; N] =
        std::array::from_fn(|j| quintic(end.q[j] - start[j], end.qd[j], end.qdd[j], duration));
    let mut samples = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * period;
        let mut sample = ReferenceSample { q: *start, qd: Vector::zeros(), qdd: Vector::zeros(), ..*end };
        for (j, &c) in coefficients.iter().enumerate() {
            let (dq, qd, qdd) = quintic_at(c, t);
            sample.q[j] += dq;
            sample.qd[j] = qd;
            sample.qdd[j] = qdd;
            let speed = (settings.speed_fraction * limits.velocity[j]).max(end.qd[j].abs());
            let acceleration = settings.acceleration.max(end.qdd[j].abs());
            if !limits.position_within(j, sample.q[j]) {
                return Err(ReferenceError::JointLimit {
                    t,
                    joint: j,
                    value: sample.q[j],
                    lower: limits.lower[j],
                    upper: limits.upper[j],
                });
            } else if qd.abs() > speed * (1.0 + 1e-9) {
                return Err(ReferenceError::Approach { t, joint: j, quantity: "speed", value: qd, bound: speed });
            } else if qdd.abs() > acceleration * (1.0 + 1e-9) {
                return Err(ReferenceError::Approach {
                    t,
                    joint: j,
                    quantity: "acceleration",
                    value: qdd,
                    bound: acceleration,
                });
            }
        }
        sample.position = kinematics.position(&sample.q);
        samples.push(sample);
    }
    Ok(samples)
}
