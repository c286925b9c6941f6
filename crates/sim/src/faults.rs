//! Faults injected into a closed-loop run: what the sensors deliver, what
//! the drives apply, and whether the controller's step succeeds.
//!
//! Each [`Fault`] is active over `[start, end)` of simulated time. The
//! measurement and actuation faults act in [`crate::simulate_with_faults`];
//! solver faults are injected into the controller itself by
//! [`FailingSteps`], so that a supervisor around it sees them.

use cesmpc_control::{Breakdown, Controller, ControllerError, JointState, ReferenceWindow, Step};
use cesmpc_model::{InvalidParameter, Vector};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum FaultKind {
    /// Every measured position and velocity reads NaN.
    NanMeasurement,
    /// Every measured position and velocity reads +∞.
    InfiniteMeasurement,
    /// Every other sample is dropped: the previous reading arrives again.
    DroppedSamples,
    /// The position reading stays at its value at the start of the fault;
    /// the velocity reading stays live.
    FrozenEncoder,
    /// Gaussian noise of standard deviation `std` (rad on positions, rad/s
    /// on velocities) added to every reading, drawn from `seed`.
    NoiseBurst {
        /// Standard deviation, rad and rad/s.
        std: f64,
        /// Seed of the noise.
        seed: u64,
    },
    /// The drives' torque limits drop to `factor` times their value; the
    /// drive announces it (the controller is told through
    /// [`Controller::set_torque_limit`]).
    TorqueLimitDrop {
        /// Fraction of the limit left, in (0, 1].
        factor: f64,
    },
    /// One sample of actuation delay: the drives apply the previous step's
    /// command.
    ActuationDelay,
    /// The controller's step fails (its result is replaced by an error); see
    /// [`FailingSteps`].
    SolverError,
}

/// A fault over `[start, end)`, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// What goes wrong.
    pub kind: FaultKind,
    /// Start time, s.
    pub start: f64,
    /// End time, s (may be infinite: to the end of the run).
    pub end: f64,
}

impl Fault {
    /// Checks the window and the kind's parameters.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the bad value.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        InvalidParameter::non_negative("start", self.start)?;
        if self.end.is_nan() || self.end <= self.start {
            return Err(InvalidParameter::new("end", self.end, "must be later than start"));
        }
        match self.kind {
            FaultKind::NoiseBurst { std, .. } => {
                InvalidParameter::positive("std", std)?;
            }
            FaultKind::TorqueLimitDrop { factor } if !(factor > 0.0 && factor <= 1.0) => {
                return Err(InvalidParameter::new("factor", factor, "must be in (0, 1]"));
            }
            _ => {}
        }
        Ok(())
    }

    /// Whether the fault is active at time `t`.
    pub fn active(&self, t: f64) -> bool {
        t >= self.start && t < self.end
    }
}

/// The drives' torque limits at time `t` under `faults`, from the nominal
/// limits `nominal` (N m).
pub fn torque_limit_at<const N: usize>(faults: &[Fault], nominal: &Vector<N>, t: f64) -> Vector<N> {
    faults.iter().filter(|f| f.active(t)).fold(*nominal, |limit, f| match f.kind {
        FaultKind::TorqueLimitDrop { factor } => limit * factor,
        _ => limit,
    })
}

/// What the faults of a run did, from its log.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultSummary {
    /// Readings the guard replaced by its prediction.
    pub measurement: usize,
    /// Steps whose torque was not the controller's.
    pub fallback: usize,
    /// Of those, steps that held the last torque (no backup, or it failed).
    pub held: usize,
    /// Steps whose torque the guard clamped.
    pub clamped: usize,
    /// Steps whose QP ran out of iterations (its cap or the step budget),
    /// whatever certified answer the step then took.
    pub qp_capped: usize,
    /// Steps whose QP failed.
    pub qp_failed: usize,
    /// Steps whose terminal constraint was relaxed (`ξ > 1e-6`).
    pub relaxed: usize,
    /// Largest `|τ_command,j| / τ_max,j(t)` over the run (at most 1 when every
    /// command is within the limits of its time).
    pub max_torque_ratio: f64,
}

impl FaultSummary {
    /// The summary of `log`, whose plant had nominal limits `nominal` under
    /// `faults`.
    pub fn evaluate<const N: usize, const D: usize>(
        log: &crate::RunLog<N, D>,
        faults: &[Fault],
        nominal: &Vector<N>,
    ) -> Self {
        let mut s = Self::default();
        for row in &log.rows {
            let r = &row.report;
            if let Some(f) = r.faults {
                s.measurement += usize::from(f.measurement.is_some());
                s.fallback += usize::from(f.fallback.is_some());
                s.held += usize::from(f.held);
                s.clamped += usize::from(f.clamped);
            }
            if let Some(qp) = r.qp {
                let failed = qp.status == cesmpc_control::QpStatus::Failed;
                s.qp_capped += usize::from(qp.status.is_fallback() && !failed);
                s.qp_failed += usize::from(failed);
            }
            s.relaxed += usize::from(r.dual_mode.is_some_and(|d| d.relaxation > 1e-6));
            let limit = torque_limit_at(faults, nominal, row.t);
            let ratio = row.tau_command.zip_map(&limit, |t, l| t.abs() / l).max();
            s.max_torque_ratio = s.max_torque_ratio.max(if ratio.is_nan() { f64::INFINITY } else { ratio });
        }
        s
    }
}

/// The sensor and drive side of a fault schedule, stepped by the engine.
pub(crate) struct Injector<'a, const N: usize> {
    faults: &'a [Fault],
    noise: Vec<Option<(StdRng, Normal<f64>)>>,
    /// The reading delivered last (for dropped samples and a frozen encoder).
    delivered: Option<(Vector<N>, Vector<N>)>,
    /// The position at the start of each frozen-encoder fault.
    frozen: Vec<Option<Vector<N>>>,
    nominal_limit: Vector<N>,
    previous_command: Option<Vector<N>>,
}

impl<'a, const N: usize> Injector<'a, N> {
    pub(crate) fn new(faults: &'a [Fault], nominal_limit: Vector<N>) -> Self {
        let noise = faults
            .iter()
            .map(|f| match f.kind {
                FaultKind::NoiseBurst { std, seed } => {
                    Normal::new(0.0, std).ok().map(|n| (StdRng::seed_from_u64(seed), n))
                }
                _ => None,
            })
            .collect();
        Self { faults, noise, delivered: None, frozen: vec![None; faults.len()], nominal_limit, previous_command: None }
    }

    /// The reading the controller receives at sample `k`, time `t`.
    pub(crate) fn measure(&mut self, k: usize, t: f64, mut q: Vector<N>, mut qd: Vector<N>) -> (Vector<N>, Vector<N>) {
        for (i, f) in self.faults.iter().enumerate() {
            if !f.active(t) {
                self.frozen[i] = None;
                continue;
            }
            match f.kind {
                FaultKind::NanMeasurement => (q, qd) = (Vector::repeat(f64::NAN), Vector::repeat(f64::NAN)),
                FaultKind::InfiniteMeasurement => {
                    (q, qd) = (Vector::repeat(f64::INFINITY), Vector::repeat(f64::INFINITY));
                }
                FaultKind::DroppedSamples if k % 2 == 1 => {
                    if let Some(last) = self.delivered {
                        (q, qd) = last;
                    }
                }
                FaultKind::FrozenEncoder => q = *self.frozen[i].get_or_insert(q),
                FaultKind::NoiseBurst { .. } => {
                    if let Some((rng, normal)) = &mut self.noise[i] {
                        q = q.map(|v| v + normal.sample(rng));
                        qd = qd.map(|v| v + normal.sample(rng));
                    }
                }
                _ => {}
            }
        }
        self.delivered = Some((q, qd));
        (q, qd)
    }

    /// The drives' torque limits at time `t`.
    pub(crate) fn torque_limit(&self, t: f64) -> Vector<N> {
        torque_limit_at(self.faults, &self.nominal_limit, t)
    }

    /// The command the drives apply at time `t` given this step's command.
    pub(crate) fn actuate(&mut self, t: f64, command: Vector<N>) -> Vector<N> {
        let delayed = self.faults.iter().any(|f| f.active(t) && f.kind == FaultKind::ActuationDelay);
        let applied = if delayed { self.previous_command.unwrap_or(command) } else { command };
        self.previous_command = Some(command);
        applied
    }
}

/// A controller whose steps fail during the [`FaultKind::SolverError`]
/// faults of a schedule: the controller still runs (its state advances as
/// it would), and its result is replaced by
/// [`ControllerError::Numerical`].
#[derive(Debug, Clone)]
pub struct FailingSteps<C> {
    inner: C,
    /// Windows in samples, `[first, last)`.
    windows: Vec<(usize, usize)>,
}

impl<C> FailingSteps<C> {
    /// Wraps `inner` with the solver faults of `faults` at period `period`.
    pub fn new(inner: C, faults: &[Fault], period: f64) -> Self {
        let sample = |t: f64| if t.is_finite() { (t / period).ceil() as usize } else { usize::MAX };
        let windows = faults
            .iter()
            .filter(|f| f.kind == FaultKind::SolverError)
            .map(|f| (sample(f.start), sample(f.end)))
            .collect();
        Self { inner, windows }
    }
}

impl<C: Controller<N, D>, const N: usize, const D: usize> Controller<N, D> for FailingSteps<C> {
    cesmpc_control::forward_controller!(inner: name, report_fields, window_len, set_torque_limit, set_disturbance, prepare);

    fn step(
        &mut self,
        k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError> {
        let step = self.inner.step(k, state, window);
        if self.windows.iter().any(|&(a, b)| k >= a && k < b) {
            return Err(ControllerError::Numerical(Breakdown::Injected { step: k }));
        }
        step
    }
}
