use cesmpc_model::InvalidParameter;
use nalgebra::SVector;

use crate::path::Path;

/// Time law `s(t)` of the path parameter, with a smooth start from rest.
///
/// The speed rises as `s'(t) = ρ σ(t / t_r)` with the smoothstep
/// `σ(u) = 3u² - 2u³` over the ramp time `t_r`, so acceleration is bounded
/// (`|s''| <= 1.5 ρ / t_r`) and continuous.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Timing {
    /// Ramp up over `ramp`, then cruise forever at `rate` (for closed paths:
    /// laps per second, i.e. `1 / period`).
    Cruise {
        /// Ramp time `t_r`, s (0: start at full speed).
        ramp: f64,
        /// Cruise rate `ρ` of `s`, 1/s.
        rate: f64,
    },
    /// Rest to rest from `s = 0` to `s = 1` in `duration`, with ramps of
    /// `ramp` at both ends; at rest at `s = 1` afterwards.
    RestToRest {
        /// Ramp time at each end, s.
        ramp: f64,
        /// Time to travel `s` from 0 to 1, s (at least `2 ramp`).
        duration: f64,
    },
}

/// `∫_0^u σ`, `σ` and `σ'` of the smoothstep.
fn smoothstep(u: f64) -> (f64, f64, f64) {
    let u = u.clamp(0.0, 1.0);
    (u * u * u - 0.5 * u * u * u * u, 3.0 * u * u - 2.0 * u * u * u, 6.0 * u * (1.0 - u))
}

impl Timing {
    /// Checks the parameters.
    ///
    /// # Errors
    /// [`InvalidParameter`] for a negative or non-finite ramp, a
    /// non-positive rate or duration, or a rest-to-rest duration shorter than
    /// two ramps.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        let ramp = match *self {
            Timing::Cruise { ramp, rate } => {
                InvalidParameter::positive("timing.rate", rate)?;
                ramp
            }
            Timing::RestToRest { ramp, duration } => {
                InvalidParameter::positive("timing.duration", duration)?;
                if duration < 2.0 * ramp {
                    return Err(InvalidParameter::new(
                        "timing.duration",
                        duration,
                        "must be at least twice the ramp time",
                    ));
                }
                ramp
            }
        };
        InvalidParameter::non_negative("timing.ramp", ramp).map(|_| ())
    }

    /// `(s, s', s'')` at time `t` (s); `s = 0` at rest for `t <= 0`.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        if t <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        match *self {
            Timing::Cruise { ramp, rate } => ramp_up(t, ramp, rate),
            Timing::RestToRest { ramp, duration } => {
                let rate = 1.0 / (duration - ramp);
                if t >= duration {
                    (1.0, 0.0, 0.0)
                } else if t <= 0.5 * duration {
                    ramp_up(t, ramp, rate)
                } else {
                    // Mirror image of the first half about t = duration / 2.
                    let (s, sd, sdd) = ramp_up(duration - t, ramp, rate);
                    (1.0 - s, sd, -sdd)
                }
            }
        }
    }
}

fn ramp_up(t: f64, ramp: f64, rate: f64) -> (f64, f64, f64) {
    if t >= ramp {
        (rate * (0.5 * ramp + (t - ramp)), rate, 0.0)
    } else {
        let (integral, value, slope) = smoothstep(t / ramp);
        (rate * ramp * integral, rate * value, rate * slope / ramp)
    }
}

/// The desired end-effector motion at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskSample<const D: usize> {
    /// Time, s.
    pub t: f64,
    /// Path parameter `s(t)`.
    pub s: f64,
    /// Desired position `d(t)`, m.
    pub position: SVector<f64, D>,
    /// Desired velocity `d'(t)`, m/s.
    pub velocity: SVector<f64, D>,
    /// Desired acceleration `d''(t)`, m/s².
    pub acceleration: SVector<f64, D>,
    /// Unit geometric tangent of the path at `s(t)` (defined at rest too).
    pub tangent: SVector<f64, D>,
}

/// A geometric path with a time law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trajectory<P> {
    /// The geometric path.
    pub path: P,
    /// The time law of its parameter.
    pub timing: Timing,
}

impl<P> Trajectory<P> {
    /// Desired motion at time `t`: `d = d(s)`, `d' = d_s s'`,
    /// `d'' = d_ss s'² + d_s s''`.
    pub fn sample<const D: usize>(&self, t: f64) -> TaskSample<D>
    where
        P: Path<D>,
    {
        let (s, sd, sdd) = self.timing.eval(t);
        let ds = self.path.tangent_vector(s);
        TaskSample {
            t,
            s,
            position: self.path.point(s),
            velocity: ds * sd,
            acceleration: self.path.curvature_vector(s) * (sd * sd) + ds * sdd,
            tangent: ds.normalize(),
        }
    }
}
