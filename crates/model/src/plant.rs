use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

use crate::{Dynamics, InvalidParameter, ModelError, Vector};

/// Joint friction `tau_f = b ∘ q' + c ∘ tanh(q' / v_s)`: viscous plus a
/// Coulomb term smoothed over the velocity scale `v_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction<const N: usize> {
    /// Viscous coefficients `b`, N m s/rad.
    pub viscous: Vector<N>,
    /// Coulomb levels `c`, N m.
    pub coulomb: Vector<N>,
    /// Smoothing velocity `v_s` of the Coulomb term, rad/s.
    pub smoothing_velocity: f64,
}

impl<const N: usize> Friction<N> {
    /// Friction torque at joint velocity `qd`, N m (opposes the motion when
    /// subtracted from the applied torque).
    pub fn torque(&self, qd: &Vector<N>) -> Vector<N> {
        Vector::<N>::from_fn(|i, _| {
            self.viscous[i] * qd[i] + self.coulomb[i] * (qd[i] / self.smoothing_velocity).tanh()
        })
    }
}

/// Zero-mean Gaussian measurement noise, seeded for reproducibility.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementNoise {
    /// Standard deviation of the measured joint positions, rad.
    pub position_std: f64,
    /// Standard deviation of the measured joint velocities, rad/s.
    pub velocity_std: f64,
    /// Seed of the noise generator.
    pub seed: u64,
}

/// How the joint velocities are read (`"measured"` or `"none"` in a
/// configuration file).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize), serde(rename_all = "kebab-case"))]
pub enum VelocityReading {
    /// A velocity sensor (tachometer, or the drive's own filtered
    /// estimate): the true velocity plus the noise of
    /// [`MeasurementNoise::velocity_std`]. The default.
    #[default]
    Measured,
    /// No velocity sensor: the reading is the backward difference of the
    /// position readings, `(q̃_k - q̃_{k-1}) / T` (0 at the first sample).
    #[cfg_attr(feature = "serde", serde(rename = "none"))]
    Differenced,
}

/// What the sensors of a real arm add to the true state, beyond the
/// Gaussian [`MeasurementNoise`]: encoder quantisation, no velocity sensor,
/// a measurement delay. The default is ideal sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensors<const N: usize> {
    /// Encoder counts per revolution per joint: a position reading is the
    /// nearest multiple of `2π / counts` (a prismatic joint's reading: of
    /// `2π / counts` metres). `None`: no quantisation.
    pub counts_per_revolution: Option<Vector<N>>,
    /// How velocities are read.
    pub velocity: VelocityReading,
    /// Samples between taking a reading and delivering it (0: none).
    pub delay: usize,
}

impl<const N: usize> Sensors<N> {
    /// The position resolution per joint, `2π / counts` (rad, or m for a
    /// prismatic joint, per count); zero without quantisation.
    pub fn resolution(&self) -> Vector<N> {
        self.counts_per_revolution.map_or_else(Vector::zeros, |c| c.map(|n| std::f64::consts::TAU / n))
    }
}

impl<const N: usize> Default for Sensors<N> {
    fn default() -> Self {
        Self { counts_per_revolution: None, velocity: VelocityReading::Measured, delay: 0 }
    }
}

/// Settings of the simulated plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantSettings<const N: usize> {
    /// Sampling period `T` over which each torque is held, s.
    pub period: f64,
    /// RK4 substeps per sampling period (10 is a good default).
    pub substeps: usize,
    /// Symmetric torque limits: the applied torque is clamped to
    /// `[-limit_j, limit_j]`, N m.
    pub torque_limit: Vector<N>,
    /// Joint friction, if any.
    pub friction: Option<Friction<N>>,
    /// Measurement noise, if any (added before quantisation).
    pub noise: Option<MeasurementNoise>,
    /// Encoder quantisation, velocity reading and measurement delay.
    pub sensors: Sensors<N>,
}

impl<const N: usize> PlantSettings<N> {
    /// An ideal plant: torques held over `period` (s), integrated by RK4 in
    /// `substeps` steps and clamped to `torque_limit` (N m), without
    /// friction or noise, read by ideal sensors. Add the rest with struct
    /// update syntax: `PlantSettings { friction: Some(f), ..PlantSettings::new(T, 10, limit) }`.
    /// Not checked: [`PlantSettings::validate`] is.
    pub fn new(period: f64, substeps: usize, torque_limit: Vector<N>) -> Self {
        Self { period, substeps, torque_limit, friction: None, noise: None, sensors: Sensors::default() }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`InvalidParameter`] for a non-positive period, zero substeps,
    /// non-positive torque limits, negative friction or a non-positive
    /// smoothing velocity, negative noise levels, or encoder counts that
    /// are not finite and positive.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        InvalidParameter::positive("period", self.period)?;
        if self.substeps == 0 {
            return Err(InvalidParameter::new("substeps", 0.0, "must be at least 1"));
        }
        InvalidParameter::positive_each("torque_limit", self.torque_limit.as_slice())?;
        if let Some(f) = &self.friction {
            for i in 0..N {
                InvalidParameter::non_negative(&format!("friction.viscous[{i}]"), f.viscous[i])?;
                InvalidParameter::non_negative(&format!("friction.coulomb[{i}]"), f.coulomb[i])?;
            }
            InvalidParameter::positive("friction.smoothing_velocity", f.smoothing_velocity)?;
        }
        if let Some(n) = &self.noise {
            InvalidParameter::non_negative("noise.position_std", n.position_std)?;
            InvalidParameter::non_negative("noise.velocity_std", n.velocity_std)?;
        }
        if let Some(counts) = &self.sensors.counts_per_revolution {
            InvalidParameter::positive_each("sensors.counts_per_revolution", counts.as_slice())?;
        }
        Ok(())
    }
}

/// One classical RK4 step of length `h` of `q'' = f(q, q')` from `(q, q')`.
///
/// # Errors
/// The first error of `f`.
pub fn rk4_step<const N: usize>(
    f: impl Fn(&Vector<N>, &Vector<N>) -> Result<Vector<N>, ModelError>,
    q: &Vector<N>,
    qd: &Vector<N>,
    h: f64,
) -> Result<(Vector<N>, Vector<N>), ModelError> {
    let (q, qd) = (*q, *qd);
    let k1 = f(&q, &qd)?;
    let (q2, v2) = (q + qd * (0.5 * h), qd + k1 * (0.5 * h));
    let k2 = f(&q2, &v2)?;
    let (q3, v3) = (q + v2 * (0.5 * h), qd + k2 * (0.5 * h));
    let k3 = f(&q3, &v3)?;
    let (q4, v4) = (q + v3 * h, qd + k3 * h);
    let k4 = f(&q4, &v4)?;
    Ok((q + (qd + (v2 + v3) * 2.0 + v4) * (h / 6.0), qd + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)))
}

/// The simulated manipulator: the continuous dynamics (1), integrated with
/// classical RK4, torque saturated and held constant (zero-order hold) over
/// each sampling period.
#[derive(Debug)]
pub struct Plant<R, const N: usize> {
    robot: R,
    settings: PlantSettings<N>,
    q: Vector<N>,
    qd: Vector<N>,
    time: f64,
    noise: Option<(StdRng, Normal<f64>, Normal<f64>)>,
    /// The last `delay + 1` readings `(q̃, q̃')`, by measurement index
    /// modulo the length, and the number taken.
    readings: Vec<(Vector<N>, Vector<N>)>,
    taken: usize,
}

impl<R: Dynamics<N>, const N: usize> Plant<R, N> {
    /// Creates the plant at rest state `(q0, qd0)` at time 0.
    ///
    /// # Errors
    /// [`ModelError::InvalidParameter`] for a non-positive period, zero
    /// substeps, non-positive torque limits, negative friction, or negative
    /// noise levels; [`ModelError::NonFiniteState`] for a non-finite
    /// initial state.
    pub fn new(robot: R, settings: PlantSettings<N>, q0: Vector<N>, qd0: Vector<N>) -> Result<Self, ModelError> {
        settings.validate()?;
        let noise = match settings.noise {
            Some(n) => {
                let normal = |std: f64| Normal::new(0.0, std).expect("std validated finite and >= 0");
                Some((StdRng::seed_from_u64(n.seed), normal(n.position_std), normal(n.velocity_std)))
            }
            None => None,
        };
        if !(q0.iter().chain(qd0.iter()).all(|v| v.is_finite())) {
            return Err(ModelError::NonFiniteState);
        }
        let readings = vec![(q0, qd0); settings.sensors.delay + 1];
        Ok(Self { robot, settings, q: q0, qd: qd0, time: 0.0, noise, readings, taken: 0 })
    }

    /// The simulated robot (its parameters may differ from a controller's model).
    pub fn robot(&self) -> &R {
        &self.robot
    }

    /// The plant settings.
    pub fn settings(&self) -> &PlantSettings<N> {
        &self.settings
    }

    /// The true state `(q, q')`.
    pub fn state(&self) -> (Vector<N>, Vector<N>) {
        (self.q, self.qd)
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The measured state, called once per sample: the true state plus
    /// measurement noise, if any, positions quantised to the encoder
    /// counts, velocities measured or differenced, delivered
    /// [`Sensors::delay`] samples late (before that many samples have
    /// passed, the first reading).
    pub fn measure(&mut self) -> (Vector<N>, Vector<N>) {
        let (mut q, mut qd) = match &mut self.noise {
            None => (self.q, self.qd),
            Some((rng, nq, nv)) => (self.q.map(|v| v + nq.sample(rng)), self.qd.map(|v| v + nv.sample(rng))),
        };
        let sensors = &self.settings.sensors;
        if sensors.counts_per_revolution.is_some() {
            q = q.zip_map(&sensors.resolution(), |v, step| (v / step).round() * step);
        }
        let len = self.readings.len();
        if sensors.velocity == VelocityReading::Differenced {
            qd = match self.taken {
                0 => Vector::zeros(),
                i => (q - self.readings[(i - 1) % len].0) / self.settings.period,
            };
        }
        self.readings[self.taken % len] = (q, qd);
        let delivered = self.taken.saturating_sub(sensors.delay);
        self.taken += 1;
        self.readings[delivered % len]
    }

    /// Changes the torque limits (a drive that derates), N m.
    ///
    /// # Errors
    /// [`InvalidParameter`] for a limit that is not finite and positive.
    pub fn set_torque_limit(&mut self, limit: &Vector<N>) -> Result<(), InvalidParameter> {
        InvalidParameter::positive_each("torque_limit", limit.as_slice())?;
        self.settings.torque_limit = *limit;
        Ok(())
    }

    /// Clamps a torque command to the plant's limits.
    pub fn saturate(&self, tau: &Vector<N>) -> Vector<N> {
        tau.zip_map(&self.settings.torque_limit, |t, l| t.clamp(-l, l))
    }

    /// Applies `tau_cmd` (saturated) for one sampling period and returns the
    /// applied torque.
    ///
    /// # Errors
    /// [`ModelError::NonFiniteTorque`] for a NaN or infinite command (the
    /// state is left unchanged), [`ModelError::NonFiniteState`] if the
    /// integration diverges, [`ModelError::SingularMassMatrix`] if the model
    /// breaks down.
    pub fn step(&mut self, tau_cmd: &Vector<N>) -> Result<Vector<N>, ModelError> {
        if !tau_cmd.iter().all(|v| v.is_finite()) {
            return Err(ModelError::NonFiniteTorque { tau: tau_cmd.iter().copied().collect() });
        }
        let tau = self.saturate(tau_cmd);
        let h = self.settings.period / self.settings.substeps as f64;
        let (mut q, mut qd) = (self.q, self.qd);
        for _ in 0..self.settings.substeps {
            (q, qd) = rk4_step(|q, qd| self.acceleration(q, qd, &tau), &q, &qd, h)?;
        }
        if !(q.iter().chain(qd.iter()).all(|v| v.is_finite())) {
            return Err(ModelError::NonFiniteState);
        }
        self.q = q;
        self.qd = qd;
        self.time += self.settings.period;
        Ok(tau)
    }

    fn acceleration(&self, q: &Vector<N>, qd: &Vector<N>, tau: &Vector<N>) -> Result<Vector<N>, ModelError> {
        let tau_net = match &self.settings.friction {
            Some(f) => tau - f.torque(qd),
            None => *tau,
        };
        self.robot.forward_dynamics(q, qd, &tau_net)
    }
}
