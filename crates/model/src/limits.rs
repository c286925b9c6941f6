//! The limits a real arm enforces on each joint.

use crate::{InvalidParameter, Vector};

/// Per-joint limits of an arm: position `[lower, upper]`, speed `|q'| <=
/// velocity`, torque `|τ| <= torque`, and optionally acceleration `|q''| <=
/// acceleration` and torque rate `|τ(k) - τ(k-1)| <= torque_rate T` per
/// sample of period `T`. Units: rad, rad/s, N m, rad/s², N m/s (m, m/s, N,
/// m/s², N/s for prismatic joints). A continuous joint has the position
/// range `(-∞, ∞)`, a joint without a speed, acceleration or torque-rate
/// limit an infinite one; the torque limit is always finite.
///
/// The one description of the limits for the controllers, the simulator's
/// metrics and the reference: the controllers keep their predictions
/// within them, the metrics count the steps beyond them on the true state,
/// the inverse kinematics refuses a reference outside the positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits<const N: usize> {
    /// Lower position limits, rad (`-∞`: none).
    pub lower: Vector<N>,
    /// Upper position limits, rad (`∞`: none).
    pub upper: Vector<N>,
    /// Speed limits, rad/s (`∞`: none).
    pub velocity: Vector<N>,
    /// Symmetric torque limits, N m.
    pub torque: Vector<N>,
    /// Acceleration limits, rad/s² (`∞`: none).
    pub acceleration: Vector<N>,
    /// Torque-rate limits, N m/s (`∞`: none).
    pub torque_rate: Vector<N>,
}

impl<const N: usize> JointLimits<N> {
    /// Torque limits alone: no position or speed limit.
    pub fn torque_only(torque: Vector<N>) -> Self {
        Self {
            lower: Vector::repeat(f64::NEG_INFINITY),
            upper: Vector::repeat(f64::INFINITY),
            velocity: Vector::repeat(f64::INFINITY),
            torque,
            acceleration: Vector::repeat(f64::INFINITY),
            torque_rate: Vector::repeat(f64::INFINITY),
        }
    }

    /// These limits with no acceleration and no torque-rate limit.
    pub fn without_rates(self) -> Self {
        Self { acceleration: Vector::repeat(f64::INFINITY), torque_rate: Vector::repeat(f64::INFINITY), ..self }
    }

    /// Checks the limits.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the first bad entry (`position_lower[j]`,
    /// `position_upper[j]`, `velocity[j]`, `acceleration[j]`,
    /// `torque_rate[j]`, `torque_limit[j]`): a NaN or a lower limit at `∞`
    /// or an upper one at `-∞`, a lower limit above the upper one, a speed,
    /// acceleration or torque-rate limit that is not `> 0` (NaN included),
    /// a torque limit that is not finite and `> 0`.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        for j in 0..N {
            let (l, u) = (self.lower[j], self.upper[j]);
            if l.is_nan() || l == f64::INFINITY {
                return Err(InvalidParameter::new(format!("position_lower[{j}]"), l, "must be a number below ∞"));
            }
            if u.is_nan() || u == f64::NEG_INFINITY {
                return Err(InvalidParameter::new(format!("position_upper[{j}]"), u, "must be a number above -∞"));
            }
            if l > u {
                return Err(InvalidParameter::new(
                    format!("position_lower[{j}]"),
                    l,
                    "must not exceed the upper position limit",
                ));
            }
            for (name, v) in [
                ("velocity", self.velocity[j]),
                ("acceleration", self.acceleration[j]),
                ("torque_rate", self.torque_rate[j]),
            ] {
                if v.is_nan() || v <= 0.0 {
                    return Err(InvalidParameter::new(format!("{name}[{j}]"), v, "must be > 0 (or ∞: none)"));
                }
            }
        }
        InvalidParameter::positive_each("torque_limit", self.torque.as_slice())
    }

    /// The limits tightened by a margin: the position range shrunk by
    /// `position_margin` at each finite end (rad), the speed limits scaled
    /// by `1 - velocity_fraction`; the acceleration and torque-rate limits
    /// as they are (they bound the commands, which the controller sets
    /// exactly, not a state the plant may carry beyond its prediction).
    ///
    /// # Errors
    /// [`InvalidParameter`] for a negative or non-finite margin, a fraction
    /// outside `[0, 1)`, or a margin that empties a joint's range
    /// (`position_margin[j]`).
    pub fn tightened(&self, position_margin: f64, velocity_fraction: f64) -> Result<Self, InvalidParameter> {
        InvalidParameter::non_negative("position_margin", position_margin)?;
        if !(0.0..1.0).contains(&velocity_fraction) {
            return Err(InvalidParameter::new("velocity_margin", velocity_fraction, "must be in [0, 1)"));
        }
        let mut out = *self;
        for j in 0..N {
            out.lower[j] += position_margin;
            out.upper[j] -= position_margin;
            if out.lower[j] > out.upper[j] {
                return Err(InvalidParameter::new(
                    format!("position_margin[{j}]"),
                    position_margin,
                    "empties the joint's position range",
                ));
            }
            out.velocity[j] *= 1.0 - velocity_fraction;
        }
        Ok(out)
    }

    /// How much of joint `j`'s position range `q` uses: `|q - c| / w` with
    /// the range's centre `c` and half-width `w`, so 1 at a limit and above
    /// 1 beyond it; 0 for a joint with an infinite end (a one-sided range
    /// counts `(q - u) / 1 + 1` beyond its finite end, rad).
    pub fn position_use(&self, j: usize, q: f64) -> f64 {
        let (l, u) = (self.lower[j], self.upper[j]);
        match (l.is_finite(), u.is_finite()) {
            (true, true) if u > l => (q - 0.5 * (l + u)).abs() / (0.5 * (u - l)),
            // A range of one point: at it, or beyond it.
            (true, true) => {
                if (q - l).abs() > 0.0 {
                    f64::INFINITY
                } else {
                    1.0
                }
            }
            (true, false) => (1.0 + (l - q)).max(0.0),
            (false, true) => (1.0 + (q - u)).max(0.0),
            (false, false) => 0.0,
        }
    }

    /// `|q'| / velocity` of joint `j` (0 without a speed limit).
    pub fn velocity_use(&self, j: usize, qd: f64) -> f64 {
        qd.abs() / self.velocity[j]
    }

    /// Whether joint `j`'s position `q` is within its range.
    pub fn position_within(&self, j: usize, q: f64) -> bool {
        q >= self.lower[j] && q <= self.upper[j]
    }

    /// Whether every position lies within its range and every speed within
    /// its limit.
    pub fn contains(&self, q: &Vector<N>, qd: &Vector<N>) -> bool {
        (0..N).all(|j| self.position_within(j, q[j]) && qd[j].abs() <= self.velocity[j])
    }

    /// The acceleration nearest to `qdd`, joint by joint, that held over one
    /// period `t` from `(q, q')` keeps the acceleration limit, the next
    /// position `q + q' t + qdd t²/2` within its range and the next speed
    /// `q' + qdd t` within its limit:
    /// `2 (lower - q - q' t) / t² <= qdd <= 2 (upper - q - q' t) / t²` and
    /// `(-v - q') / t <= qdd <= (v - q') / t`. Where the bounds conflict
    /// (a joint already beyond a limit, or too fast to stop within its
    /// range), the speed bound wins over the position bound, and both over
    /// the acceleration limit. Infinite limits leave `qdd` unchanged.
    pub fn clamp_acceleration(&self, qdd: &Vector<N>, q: &Vector<N>, qd: &Vector<N>, t: f64) -> Vector<N> {
        Vector::from_fn(|j, _| {
            let a = self.acceleration[j];
            let coast = q[j] + qd[j] * t;
            let position = qdd[j]
                .clamp(-a, a)
                .max(2.0 * (self.lower[j] - coast) / (t * t))
                .min(2.0 * (self.upper[j] - coast) / (t * t));
            let v = self.velocity[j];
            position.max((-v - qd[j]) / t).min((v - qd[j]) / t)
        })
    }

    /// Whether any position or speed limit is finite.
    pub fn has_state_limits(&self) -> bool {
        (0..N).any(|j| self.lower[j].is_finite() || self.upper[j].is_finite() || self.velocity[j].is_finite())
    }

    /// Whether any acceleration or torque-rate limit is finite (with
    /// [`JointLimits::has_state_limits`]: the predictive controllers add
    /// rows only where one of them holds).
    pub fn has_rate_limits(&self) -> bool {
        (0..N).any(|j| self.acceleration[j].is_finite() || self.torque_rate[j].is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::JointLimits;
    use crate::Vector;

    fn limits() -> JointLimits<2> {
        JointLimits {
            lower: Vector::<2>::new(-1.0, f64::NEG_INFINITY),
            upper: Vector::<2>::new(3.0, f64::INFINITY),
            velocity: Vector::<2>::new(2.0, f64::INFINITY),
            torque: Vector::<2>::new(10.0, 1.0),
            acceleration: Vector::<2>::new(f64::INFINITY, 50.0),
            torque_rate: Vector::<2>::new(500.0, f64::INFINITY),
        }
    }

    #[test]
    fn use_is_one_at_a_limit_and_above_one_beyond() {
        let l = limits();
        assert!((l.position_use(0, 3.0) - 1.0).abs() < 1e-15);
        assert!((l.position_use(0, -1.0) - 1.0).abs() < 1e-15);
        assert!((l.position_use(0, 1.0)).abs() < 1e-15);
        assert!((l.position_use(0, 4.0) - 1.5).abs() < 1e-15);
        assert!(l.position_use(1, 1e9).abs() < 1e-300);
        assert!((l.velocity_use(0, -3.0) - 1.5).abs() < 1e-15);
        assert!(l.velocity_use(1, 1e9).abs() < 1e-300);
        assert!(l.contains(&Vector::<2>::new(2.9, 50.0), &Vector::<2>::new(-2.0, 1e3)));
        assert!(!l.contains(&Vector::<2>::new(3.1, 0.0), &Vector::<2>::zeros()));
        assert!(!l.contains(&Vector::<2>::zeros(), &Vector::<2>::new(2.1, 0.0)));
        let one_sided = JointLimits { upper: Vector::<2>::new(f64::INFINITY, 0.5), ..l };
        assert!((one_sided.position_use(0, -1.5) - 1.5).abs() < 1e-15);
        assert!((one_sided.position_use(1, 0.5) - 1.0).abs() < 1e-15);
        assert!(one_sided.position_use(1, -3.0).abs() < 1e-300);
    }

    /// From states within the limits (and able to stop in range), the
    /// clamped acceleration keeps the next state within them and moves
    /// `qdd` no more than needed; beyond a limit the speed bound wins; with
    /// no finite limit `qdd` is unchanged.
    #[test]
    fn the_clamped_acceleration_keeps_the_next_state_within_the_limits() {
        let l = limits();
        let t = 0.002;
        let next = |a: &Vector<2>, q: &Vector<2>, qd: &Vector<2>| (q + qd * t + a * (0.5 * t * t), qd + a * t);
        for (i, (q0, v0, a0)) in
            [(0.0, 0.0, 1e4), (2.999, 1.9, 300.0), (-0.999, -1.99, -3e3), (1.0, 1.0, -2.0)].into_iter().enumerate()
        {
            let (q, qd, qdd) = (Vector::<2>::new(q0, 1.0), Vector::<2>::new(v0, 7.0), Vector::<2>::new(a0, a0));
            let a = l.clamp_acceleration(&qdd, &q, &qd, t);
            let (qn, qdn) = next(&a, &q, &qd);
            assert!(l.contains(&qn, &qdn) || qn[0] <= 3.0 + 1e-12 && qdn[0].abs() <= 2.0 + 1e-12, "{i}: {qn} {qdn}");
            assert!(a[1].abs() <= 50.0 && (a[1] - a0.clamp(-50.0, 50.0)).abs() <= 1e-12, "{i}: {a}");
            if i == 3 {
                assert_eq!(a, qdd, "nothing binds");
            }
        }
        // Beyond the speed limit, at the end of the range: the position bound
        // asks for more braking than the speed bound allows, which wins.
        let a =
            l.clamp_acceleration(&Vector::<2>::zeros(), &Vector::<2>::new(2.9999, 0.0), &Vector::<2>::new(3.0, 0.0), t);
        assert!((a[0] - (-2.0 - 3.0) / t).abs() < 1e-9, "{a}");
        let free = JointLimits::torque_only(Vector::<2>::new(1.0, 1.0));
        let qdd = Vector::<2>::new(1e6, -1e6);
        assert_eq!(free.clamp_acceleration(&qdd, &Vector::<2>::new(1e3, 0.0), &Vector::<2>::new(1e3, 0.0), t), qdd);
    }

    /// Where one bound binds, the clamped acceleration is that bound's:
    /// the next position on the limit it would cross, the next speed at
    /// its limit, the acceleration at its limit.
    #[test]
    fn the_clamped_acceleration_is_the_binding_bounds() {
        let l = limits();
        let t = 0.002;
        let clamp = |q: f64, qd: f64, qdd: f64| {
            let (q, qd) = (Vector::<2>::new(q, 0.0), Vector::<2>::new(qd, 0.0));
            let a = l.clamp_acceleration(&Vector::<2>::new(qdd, qdd), &q, &qd, t);
            (a, q[0] + qd[0] * t + a[0] * 0.5 * t * t, qd[0] + a[0] * t)
        };
        let (_, next_q, _) = clamp(-0.999, -1.99, -3e3);
        assert!((next_q + 1.0).abs() < 1e-12, "onto the lower limit: {next_q}");
        let (_, next_q, _) = clamp(2.999, 1.9, 300.0);
        assert!((next_q - 3.0).abs() < 1e-12, "onto the upper limit: {next_q}");
        let (a, _, next_qd) = clamp(0.0, 1.99, 1e4);
        assert!((next_qd - 2.0).abs() < 1e-12 && (a[0] - 5.0).abs() < 1e-9, "onto the speed limit: {next_qd}");
        assert!((a[1] - 50.0).abs() < 1e-300, "at the acceleration limit: {a}");
    }

    #[test]
    fn a_range_of_one_point_is_used_fully_at_it_and_infinitely_beyond() {
        let point = JointLimits { lower: Vector::<2>::new(0.5, 0.0), upper: Vector::<2>::new(0.5, 0.0), ..limits() };
        assert!((point.position_use(0, 0.5) - 1.0).abs() < 1e-300);
        assert!(point.position_use(0, 0.6).is_infinite() && point.position_use(1, -1e-9).is_infinite());
    }

    #[test]
    fn state_limits_are_any_finite_position_or_speed_limit() {
        let free = JointLimits::torque_only(Vector::<2>::new(1.0, 1.0));
        assert!(!free.has_state_limits() && !free.has_rate_limits());
        assert!(limits().has_state_limits());
        let rates_only =
            JointLimits { acceleration: Vector::<2>::new(1.0, 1.0), torque_rate: Vector::<2>::new(1.0, 1.0), ..free };
        assert!(!rates_only.has_state_limits() && rates_only.has_rate_limits());
        let mut lower = free;
        lower.lower[1] = -1.0;
        let mut upper = free;
        upper.upper[1] = 1.0;
        let mut speed = free;
        speed.velocity[1] = 1.0;
        assert!(lower.has_state_limits() && upper.has_state_limits() && speed.has_state_limits());
    }

    #[test]
    fn bad_limits_and_margins_are_named() {
        assert!(limits().validate().is_ok());
        let name = |l: JointLimits<2>| l.validate().unwrap_err().name;
        let mut l = limits();
        l.lower[0] = 4.0;
        assert_eq!(name(l), "position_lower[0]");
        let mut l = limits();
        l.upper[1] = f64::NAN;
        assert_eq!(name(l), "position_upper[1]");
        let mut l = limits();
        l.velocity[1] = 0.0;
        assert_eq!(name(l), "velocity[1]");
        let mut l = limits();
        l.torque[0] = f64::INFINITY;
        assert_eq!(name(l), "torque_limit[0]");
        let mut l = limits();
        l.acceleration[0] = -1.0;
        assert_eq!(name(l), "acceleration[0]");
        let mut l = limits();
        l.torque_rate[1] = f64::NAN;
        assert_eq!(name(l), "torque_rate[1]");
        assert!(limits().has_rate_limits() && !limits().without_rates().has_rate_limits());
        assert_eq!(limits().tightened(0.5, 0.1).unwrap().torque_rate, limits().torque_rate);
        let tight = limits().tightened(0.5, 0.1).unwrap();
        let (l0, u0, v0) = (tight.lower[0], tight.upper[0], tight.velocity[0]);
        assert!((l0 + 0.5).abs() < 1e-15 && (u0 - 2.5).abs() < 1e-15 && (v0 - 1.8).abs() < 1e-15);
        assert!(tight.lower[1].is_infinite() && tight.velocity[1].is_infinite());
        assert_eq!(limits().tightened(2.5, 0.0).unwrap_err().name, "position_margin[0]");
        assert_eq!(limits().tightened(0.0, 1.0).unwrap_err().name, "velocity_margin");
        assert_eq!(limits().tightened(-0.1, 0.0).unwrap_err().name, "position_margin");
    }
}
