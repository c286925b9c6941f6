//! A supervisor around any controller: bad measurements replaced by a
//! prediction, a failed step replaced by the last good torque, and every
//! torque finite and within the limits.
//!
//! Per step, [`Guarded`] checks the measured state before the controller
//! sees it:
//! - a NaN or infinite entry ([`MeasurementFault::NonFinite`]);
//! - a position bit-identical to the previous reading while the arm was
//!   moving by more than one encoder count per period on some joint
//!   ([`MeasurementFault::Stale`]: a dropped sample resent, or a frozen
//!   encoder; `resolution`, 0 for a continuous sensor);
//! - a position farther than `max_jump` from the prediction
//!   ([`MeasurementFault::Jump`]: a noise burst or a glitch); after
//!   [`MAX_REJECTED_JUMPS`] such readings in a row the reading is accepted
//!   again (the prediction, not the sensor, is then the one that is off).
//!
//! A faulty reading is replaced by a [`Predictor`]'s prediction from the
//! last accepted state and the last torque: the controller's model
//! integrated over one period ([`ModelPrediction`]), or, without a model,
//! [`ConstantVelocity`] (`q̂ = q + T q'`, `q̂' = q'`). The prediction drifts
//! from the truth while the fault lasts (model error, friction): the run's
//! contour error says how much. The controller then
//! runs; when it returns an error or a non-finite torque ([`Fallback`]), the
//! backup law runs instead (e.g. computed-torque control on the same model),
//! and when there is none or it fails too, the last torque the guard put out
//! is held (zero before the first). The
//! torque is finally clamped to the limits, which a drive may lower at run
//! time ([`Guarded::set_torque_limit`]). Each step's [`FaultReport`] says
//! what happened and carries the counts since the start.

use cesmpc_model::{Dynamics, InvalidParameter, Vector, rk4_step};

use crate::controller::{Breakdown, Controller, ControllerError, JointState, Step};
use crate::report::{Fallback, FaultCounts, FaultReport, MeasurementFault, ReportFields};
use crate::window::ReferenceWindow;

/// Default largest accepted distance of a measured position from its
/// prediction, rad: 0.05 rad in one period is 25 rad/s at 2 ms, far beyond
/// any joint of the shipped arms.
pub const DEFAULT_MAX_JUMP: f64 = 0.05;

/// Consecutive jumps rejected before a reading is trusted again.
pub const MAX_REJECTED_JUMPS: u32 = 5;

/// The guard's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardSettings<const N: usize> {
    /// Sampling period `T`, s.
    pub period: f64,
    /// Torque limits `τ_max` (symmetric), N m.
    pub torque_limit: Vector<N>,
    /// Largest accepted `|q_measured - q̂|∞`, rad ([`DEFAULT_MAX_JUMP`]).
    pub max_jump: f64,
    /// Encoder resolution per joint, rad per count (0: continuous): a
    /// repeated position is stale only where the arm was expected to move
    /// by more than this in one period.
    pub resolution: Vector<N>,
}

impl<const N: usize> GuardSettings<N> {
    /// Settings with the default jump threshold.
    pub fn new(period: f64, torque_limit: Vector<N>) -> Self {
        Self { period, torque_limit, max_jump: DEFAULT_MAX_JUMP, resolution: Vector::zeros() }
    }

    /// Checks the period, limits and threshold.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the first bad value.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        InvalidParameter::positive("guard.period", self.period)?;
        InvalidParameter::positive_each("guard.torque_limit", self.torque_limit.as_slice())?;
        InvalidParameter::positive("guard.max_jump", self.max_jump)?;
        for (j, r) in self.resolution.iter().enumerate() {
            InvalidParameter::non_negative(&format!("guard.resolution[{j}]"), *r)?;
        }
        Ok(())
    }
}

/// How the guard predicts the state one period ahead.
pub trait Predictor<const N: usize> {
    /// The state at `t + T` from the state at `t` under torque `tau` held
    /// over the period.
    fn predict(&self, state: &JointState<N>, tau: &Vector<N>, period: f64) -> JointState<N>;
}

/// `q̂ = q + T q'`, `q̂' = q'`: no model, the torque ignored.
#[derive(Debug, Clone, Copy, Default)]
pub struct ConstantVelocity;

impl<const N: usize> Predictor<N> for ConstantVelocity {
    fn predict(&self, state: &JointState<N>, _tau: &Vector<N>, period: f64) -> JointState<N> {
        JointState { q: state.q + state.qd * period, qd: state.qd }
    }
}

/// The model's forward dynamics (eq. 1) integrated over one period by
/// classical RK4 with the torque held; [`ConstantVelocity`] where the model
/// breaks down.
#[derive(Debug, Clone)]
pub struct ModelPrediction<R>(pub R);

impl<R: Dynamics<N>, const N: usize> Predictor<N> for ModelPrediction<R> {
    fn predict(&self, state: &JointState<N>, tau: &Vector<N>, h: f64) -> JointState<N> {
        let f = |q: &Vector<N>, qd: &Vector<N>| self.0.forward_dynamics(q, qd, tau);
        match rk4_step(f, &state.q, &state.qd, h).map(|(q, qd)| JointState { q, qd }) {
            Ok(next) if next.validate().is_ok() => next,
            _ => ConstantVelocity.predict(state, tau, h),
        }
    }
}

/// No backup law: a failed step holds the last torque.
#[derive(Debug, Clone, Copy, Default)]
pub struct HoldTorque;

impl<const N: usize, const D: usize> Controller<N, D> for HoldTorque {
    fn name(&self) -> &str {
        "hold"
    }

    fn step(&mut self, _: usize, _: &JointState<N>, _: &ReferenceWindow<'_, N, D>) -> Result<Step<N>, ControllerError> {
        Err(ControllerError::Numerical(Breakdown::NoLaw))
    }
}

/// A controller inside the guard, predicting with `P`, with the backup law
/// `B`.
#[derive(Debug, Clone)]
pub struct Guarded<C, const N: usize, P = ConstantVelocity, B = HoldTorque> {
    inner: C,
    predictor: P,
    backup: B,
    settings: GuardSettings<N>,
    /// Last raw reading and last accepted state.
    previous: Option<(JointState<N>, JointState<N>)>,
    last_torque: Vector<N>,
    rejected_jumps: u32,
    counts: FaultCounts,
}

impl<C, const N: usize> Guarded<C, N> {
    /// Wraps `inner`, predicting at constant velocity.
    ///
    /// # Errors
    /// [`InvalidParameter`] for invalid settings.
    pub fn new(inner: C, settings: GuardSettings<N>) -> Result<Self, InvalidParameter> {
        Guarded::with_parts(inner, settings, ConstantVelocity, HoldTorque)
    }
}

impl<C, const N: usize, P: Predictor<N>, B> Guarded<C, N, P, B> {
    /// Wraps `inner`, predicting with `predictor` (e.g.
    /// [`ModelPrediction`] of the controller's model) and falling back on
    /// `backup` ([`HoldTorque`] for none).
    ///
    /// # Errors
    /// [`InvalidParameter`] for invalid settings.
    pub fn with_parts(inner: C, settings: GuardSettings<N>, predictor: P, backup: B) -> Result<Self, InvalidParameter> {
        settings.validate()?;
        Ok(Self {
            inner,
            predictor,
            backup,
            settings,
            previous: None,
            last_torque: Vector::zeros(),
            rejected_jumps: 0,
            counts: FaultCounts::default(),
        })
    }

    /// The wrapped controller.
    pub fn inner(&self) -> &C {
        &self.inner
    }

    /// The counts since the start.
    pub fn counts(&self) -> FaultCounts {
        self.counts
    }

    /// The state the controller is given, and the fault of the reading;
    /// remembers the reading (a non-finite one is not) and the state given.
    fn accept(&mut self, raw: &JointState<N>) -> (Option<JointState<N>>, Option<MeasurementFault>) {
        let finite = raw.validate().is_ok();
        let Some((last_raw, accepted)) = self.previous else {
            if !finite {
                return (None, Some(MeasurementFault::NonFinite));
            }
            self.previous = Some((*raw, *raw));
            return (Some(*raw), None);
        };
        let predicted = self.predictor.predict(&accepted, &self.last_torque, self.settings.period);
        let fault = if !finite {
            Some(MeasurementFault::NonFinite)
        } else if raw.q == last_raw.q
            && accepted
                .qd
                .iter()
                .zip(self.settings.resolution.iter())
                .any(|(v, r)| (v * self.settings.period).abs() > *r)
        {
            Some(MeasurementFault::Stale)
        } else if (raw.q - predicted.q).amax() > self.settings.max_jump && self.rejected_jumps < MAX_REJECTED_JUMPS {
            Some(MeasurementFault::Jump)
        } else {
            None
        };
        self.rejected_jumps = if fault == Some(MeasurementFault::Jump) { self.rejected_jumps + 1 } else { 0 };
        let used = if fault.is_some() { predicted } else { *raw };
        self.previous = Some((if finite { *raw } else { last_raw }, used));
        (Some(used), fault)
    }
}

impl<C, P, B, const N: usize, const D: usize> Controller<N, D> for Guarded<C, N, P, B>
where
    C: Controller<N, D>,
    P: Predictor<N>,
    B: Controller<N, D>,
{
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn report_fields(&self) -> ReportFields {
        ReportFields { faults: true, ..self.inner.report_fields() }
    }

    fn window_len(&self) -> usize {
        self.inner.window_len()
    }

    fn set_torque_limit(&mut self, limit: &Vector<N>) -> Result<(), ControllerError> {
        InvalidParameter::positive_each("guard.torque_limit", limit.as_slice())?;
        self.inner.set_torque_limit(limit)?;
        self.backup.set_torque_limit(limit)?;
        self.settings.torque_limit = *limit;
        Ok(())
    }

    /// The wrapped controller adopts the estimate; the backup law too,
    /// where it can (a backup that cannot keeps its law).
    fn set_disturbance(&mut self, torque: &Vector<N>) -> Result<(), ControllerError> {
        self.inner.set_disturbance(torque)?;
        match self.backup.set_disturbance(torque) {
            Ok(()) | Err(ControllerError::Unsupported(_)) => Ok(()),
            Err(e) => Err(e),
        }
    }

    /// The wrapped controller prepares; its failure is not a fault of the
    /// arm (the first step meets the same state and falls back if it must).
    fn prepare(&mut self, state: &JointState<N>, window: &ReferenceWindow<'_, N, D>) -> Result<(), ControllerError> {
        window.require(self.window_len())?;
        let _ = self.inner.prepare(state, window);
        Ok(())
    }

    /// Every outcome of the wrapped controller becomes a finite torque
    /// within the limits. Fails only for a window shorter than
    /// [`Controller::window_len`] without the hold policy: a mistake of the
    /// caller's loop, not a fault of the arm, so it is not hidden by a
    /// fallback.
    fn step(
        &mut self,
        k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError> {
        window.require(self.window_len())?;
        let (used, measurement) = self.accept(state);
        let finite = |step: &Step<N>| step.torque.iter().all(|v| v.is_finite());
        let outcome = used.map(|s| self.inner.step(k, &s, window));
        let (mut torque, mut report, fallback) = match outcome {
            Some(Ok(step)) if finite(&step) => (step.torque, step.report, None),
            Some(Ok(step)) => (self.last_torque, step.report, Some(Fallback::NonFiniteTorque)),
            Some(Err(_)) => (self.last_torque, Default::default(), Some(Fallback::ControllerError)),
            None => (self.last_torque, Default::default(), Some(Fallback::NoState)),
        };
        let mut held = fallback.is_some();
        if let (Some(Fallback::ControllerError | Fallback::NonFiniteTorque), Some(s)) = (fallback, used)
            && let Ok(step) = self.backup.step(k, &s, window)
            && finite(&step)
        {
            torque = step.torque;
            held = false;
        }
        let limit = self.settings.torque_limit;
        let clamped_torque = torque.zip_map(&limit, |t, l| t.clamp(-l, l));
        let clamped = clamped_torque != torque;
        self.counts.measurement += u32::from(measurement.is_some());
        self.counts.fallback += u32::from(fallback.is_some());
        self.counts.clamped += u32::from(clamped);
        self.last_torque = clamped_torque;
        report.faults = Some(FaultReport { measurement, fallback, held, clamped, counts: self.counts });
        Ok(Step { torque: clamped_torque, report })
    }
}
