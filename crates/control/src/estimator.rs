//! State estimation in front of any controller: a steady-state Kalman
//! filter on the prediction model with input-disturbance states
//! (offset-free control) and compensation of measurement and actuation
//! delays.
//!
//! # The model
//!
//! The Taylor discretisation of eq. (4)-(5) with an input disturbance
//! torque `τ_d` beside the command (`M q'' + C q' + G = τ + τ_d`) is, per
//! joint `j`, with `u = M⁻¹(q) (τ - C(q, q') q' - G(q))` the model's
//! acceleration under the applied torque and `d = M⁻¹ τ_d`,
//!
//! ```text
//! q⁺ = q + T q' + T²/2 (u + d)
//! q'⁺ = q' + T (u + d)          y = q (+ v_q)        [and q' (+ v_v)]
//! d⁺ = d (+ w_d)
//! ```
//!
//! with white acceleration noise `w_a` entering as `d` does. The state
//! enters `u` nonlinearly; `u` is a known input evaluated at the estimate
//! each step (the model relinearised there), so the filter's error dynamics
//! are linear, time-invariant and decoupled per joint: one constant
//! steady-state gain per joint ([`SteadyStateKalman`]), computed once.
//! The disturbance state `d` absorbs what the model misses (friction,
//! payload, mass mismatch) and the controller plans with
//! `τ_d = M(q̂) d̂` as a known input ([`Controller::set_disturbance`]): the
//! standard offset-free construction (Pannocchia and Rawlings 2003).
//!
//! # Delays
//!
//! A reading taken `m` samples ago (measurement delay) updates the estimate
//! of the state `m` samples back; a command takes effect `a` samples after
//! it is computed (actuation delay). Each step the filtered state is
//! predicted forward over the `m + a` periods whose torques are already
//! decided (the commands still in flight), and the controller plans from the
//! state at the instant its command acts, with the reference window from
//! that instant on.

use cesmpc_model::{Dynamics, InvalidParameter, Matrix, Vector};
use nalgebra::{DMatrix, Matrix3x2, Vector3};

use crate::controller::{Controller, ControllerError, JointState, Step};
use crate::kalman::SteadyStateKalman;
use crate::report::ReportFields;
use crate::window::ReferenceWindow;

/// Default process noise on the joint accelerations, rad/s² (what the
/// model misses from one period to the next beyond the disturbance).
pub const DEFAULT_ACCELERATION_STD: f64 = 1.0;

/// Default random-walk step of the disturbance acceleration per sample,
/// rad/s² (how fast friction and load change).
pub const DEFAULT_DISTURBANCE_STD: f64 = 0.1;

/// The settings of [`Estimated`]. Units: s, rad, rad/s, rad/s², N m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorSettings<const N: usize> {
    /// Sampling period `T`, s.
    pub period: f64,
    /// Torque limits of the drives, N m: the torque the filter assumes
    /// applied is the command clamped to them.
    pub torque_limit: Vector<N>,
    /// Standard deviation of a position reading, rad (for an encoder of
    /// `n` counts per revolution, at least its quantisation
    /// [`quantisation_std`]).
    pub position_std: Vector<N>,
    /// Standard deviation of a velocity reading, rad/s; `None`: velocities
    /// are not measured (the filter reads positions only).
    pub velocity_std: Option<Vector<N>>,
    /// Process noise on the accelerations, rad/s² ([`DEFAULT_ACCELERATION_STD`]).
    pub acceleration_std: Vector<N>,
    /// Random-walk step of the disturbance acceleration per sample, rad/s²
    /// ([`DEFAULT_DISTURBANCE_STD`]).
    pub disturbance_std: Vector<N>,
    /// Samples between a reading and the instant it shows (0: none).
    pub measurement_delay: usize,
    /// Samples between a command and the instant it acts (0: none).
    pub actuation_delay: usize,
}

/// The standard deviation of the quantisation of an encoder with `counts`
/// counts per revolution, rad: `(2π / counts) / √12`.
pub fn quantisation_std(counts: f64) -> f64 {
    std::f64::consts::TAU / counts / 12f64.sqrt()
}

impl<const N: usize> EstimatorSettings<N> {
    /// Positions-only settings for readings of standard deviation
    /// `position_std` (rad), with the default process noise and no delays.
    pub fn new(period: f64, torque_limit: Vector<N>, position_std: Vector<N>) -> Self {
        Self {
            period,
            torque_limit,
            position_std,
            velocity_std: None,
            acceleration_std: Vector::repeat(DEFAULT_ACCELERATION_STD),
            disturbance_std: Vector::repeat(DEFAULT_DISTURBANCE_STD),
            measurement_delay: 0,
            actuation_delay: 0,
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the first value that is not finite and
    /// positive (every standard deviation, the period and the limits).
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        InvalidParameter::positive("estimator.period", self.period)?;
        InvalidParameter::positive_each("estimator.torque_limit", self.torque_limit.as_slice())?;
        InvalidParameter::positive_each("estimator.position_std", self.position_std.as_slice())?;
        if let Some(v) = &self.velocity_std {
            InvalidParameter::positive_each("estimator.velocity_std", v.as_slice())?;
        }
        InvalidParameter::positive_each("estimator.acceleration_std", self.acceleration_std.as_slice())?;
        InvalidParameter::positive_each("estimator.disturbance_std", self.disturbance_std.as_slice())?;
        Ok(())
    }

    /// The per-joint filter model `(A, C, Q, R)` of joint `j` (state
    /// `[q, q', d]`).
    pub fn joint_model(&self, j: usize) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let t = self.period;
        let a = DMatrix::from_row_slice(3, 3, &[1.0, t, 0.5 * t * t, 0.0, 1.0, t, 0.0, 0.0, 1.0]);
        let g = DMatrix::from_column_slice(3, 1, &[0.5 * t * t, t, 0.0]);
        let mut q = &g * g.transpose() * self.acceleration_std[j].powi(2);
        q[(2, 2)] += self.disturbance_std[j].powi(2);
        let (c, r) = match &self.velocity_std {
            None => (
                DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]),
                DMatrix::from_element(1, 1, self.position_std[j].powi(2)),
            ),
            Some(v) => (
                DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
                DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&[
                    self.position_std[j].powi(2),
                    v[j].powi(2),
                ])),
            ),
        };
        (a, c, q, r)
    }
}

/// A controller behind a state estimator: the controller sees the filtered
/// state predicted to the instant its command acts, the reference from that
/// instant on, and the estimated disturbance torque.
///
/// Per step (allocation-free): predict the filter over the last period with
/// the torque applied then, update it with the reading, predict forward over
/// the commands in flight, hand the controller `τ_d = M(q̂) d̂`, run it, and
/// remember its command (clamped to the limits) as the torque that will be
/// applied. The reading must be finite (a [`crate::Guarded`] around the
/// estimator replaces bad readings first); its velocity is ignored when
/// velocities are not measured.
#[derive(Debug, Clone)]
pub struct Estimated<C, R, const N: usize> {
    inner: C,
    model: R,
    settings: EstimatorSettings<N>,
    /// Per joint, the measurement-update gain (column 1 unused without
    /// velocity readings).
    gains: [Matrix3x2<f64>; N],
    /// Filtered state `(q, q', d)` at the instant of the last reading.
    q: Vector<N>,
    qd: Vector<N>,
    d: Vector<N>,
    /// The last `m + a + 1` commands, by step index modulo the length.
    commands: Vec<Vector<N>>,
    /// The torque assumed applied before the first command acts.
    initial_torque: Vector<N>,
    /// Steps taken so far.
    steps: usize,
}

impl<C, R: Dynamics<N>, const N: usize> Estimated<C, R, N> {
    /// Puts `inner` behind the estimator on the controller's `model` of the
    /// arm; the gains are computed here, once.
    ///
    /// # Errors
    /// [`ControllerError::InvalidInput`] for invalid settings;
    /// [`ControllerError::Unsupported`] when `inner` takes no disturbance
    /// estimate.
    pub fn new<const D: usize>(mut inner: C, model: R, settings: EstimatorSettings<N>) -> Result<Self, ControllerError>
    where
        C: Controller<N, D>,
    {
        settings.validate()?;
        inner.set_disturbance(&Vector::zeros())?;
        let mut gains = [Matrix3x2::zeros(); N];
        for (j, gain) in gains.iter_mut().enumerate() {
            let (a, c, q, r) = settings.joint_model(j);
            let filter = SteadyStateKalman::solve(&a, &c, &q, &r)?;
            for row in 0..3 {
                for col in 0..filter.gain.ncols() {
                    gain[(row, col)] = filter.gain[(row, col)];
                }
            }
        }
        let slots = settings.measurement_delay + settings.actuation_delay + 1;
        Ok(Self {
            inner,
            model,
            settings,
            gains,
            q: Vector::zeros(),
            qd: Vector::zeros(),
            d: Vector::zeros(),
            commands: vec![Vector::zeros(); slots],
            initial_torque: Vector::zeros(),
            steps: 0,
        })
    }

    /// The wrapped controller.
    pub fn inner(&self) -> &C {
        &self.inner
    }

    /// The settings.
    pub fn settings(&self) -> &EstimatorSettings<N> {
        &self.settings
    }

    /// The measurement-update gain of joint `j` (`[q, q', d]` by `[q]` or
    /// `[q, q']`).
    pub fn gain(&self, j: usize) -> DMatrix<f64> {
        let cols = if self.settings.velocity_std.is_some() { 2 } else { 1 };
        DMatrix::from_fn(3, cols, |r, c| self.gains[j][(r, c)])
    }

    /// The filtered state `(q, q')` at the instant of the last reading
    /// (`m` samples back) and the estimated disturbance acceleration
    /// `d = M⁻¹ τ_d`, rad/s².
    pub fn estimate(&self) -> (Vector<N>, Vector<N>, Vector<N>) {
        (self.q, self.qd, self.d)
    }

    /// The torque applied at step `i` (commands act `a` samples late).
    fn applied(&self, i: isize) -> Vector<N> {
        let c = i - self.settings.actuation_delay as isize;
        if c < 0 { self.initial_torque } else { self.commands[c as usize % self.commands.len()] }
    }

    /// One period of the disturbed Taylor model (eq. 4-5) under `tau`.
    fn predict(
        &self,
        q: &Vector<N>,
        qd: &Vector<N>,
        tau: &Vector<N>,
    ) -> Result<(Vector<N>, Vector<N>), ControllerError> {
        let t = self.settings.period;
        let acc = self.model.forward_dynamics(q, qd, tau)? + self.d;
        Ok((q + qd * t + acc * (0.5 * t * t), qd + acc * t))
    }

    /// The measurement update with reading `y`.
    fn update(&mut self, y: &JointState<N>) {
        for j in 0..N {
            let gain = &self.gains[j];
            let eq = y.q[j] - self.q[j];
            let ev = if self.settings.velocity_std.is_some() { y.qd[j] - self.qd[j] } else { 0.0 };
            let correction: Vector3<f64> = gain.column(0) * eq + gain.column(1) * ev;
            self.q[j] += correction[0];
            self.qd[j] += correction[1];
            self.d[j] += correction[2];
        }
    }

    fn clamp(&self, tau: &Vector<N>) -> Vector<N> {
        tau.zip_map(&self.settings.torque_limit, |t, l| if t.is_finite() { t.clamp(-l, l) } else { 0.0 })
    }
}

impl<C, R, const N: usize, const D: usize> Controller<N, D> for Estimated<C, R, N>
where
    C: Controller<N, D>,
    R: Dynamics<N>,
{
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn report_fields(&self) -> ReportFields {
        self.inner.report_fields()
    }

    fn window_len(&self) -> usize {
        self.inner.window_len() + self.settings.actuation_delay
    }

    fn set_torque_limit(&mut self, limit: &Vector<N>) -> Result<(), ControllerError> {
        InvalidParameter::positive_each("estimator.torque_limit", limit.as_slice())?;
        self.inner.set_torque_limit(limit)?;
        self.settings.torque_limit = *limit;
        Ok(())
    }

    /// The estimator supplies the disturbance itself.
    fn set_disturbance(&mut self, _: &Vector<N>) -> Result<(), ControllerError> {
        Err(ControllerError::Unsupported("a disturbance estimate: the estimator makes its own"))
    }

    /// The inner controller prepares at the measured state (without the
    /// first step's prediction over the delays: a warm start only) and the
    /// window its first step will read; the estimator does not move.
    fn prepare(&mut self, state: &JointState<N>, window: &ReferenceWindow<'_, N, D>) -> Result<(), ControllerError> {
        window.require(self.window_len())?;
        let qd = if self.settings.velocity_std.is_some() { state.qd } else { Vector::zeros() };
        self.inner.prepare(&JointState { q: state.q, qd }, &window.skip(self.settings.actuation_delay))
    }

    fn step(
        &mut self,
        k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError> {
        // Checked before the filter moves on: a refused window leaves it as it was.
        window.require(self.window_len())?;
        let velocity = self.settings.velocity_std.is_some();
        InvalidParameter::finite_each("state.q", state.q.as_slice())?;
        if velocity {
            InvalidParameter::finite_each("state.qd", state.qd.as_slice())?;
        }
        let (m, a) = (self.settings.measurement_delay as isize, self.settings.actuation_delay as isize);
        let now = self.steps as isize;
        if self.steps == 0 {
            self.q = state.q;
            self.qd = if velocity { state.qd } else { Vector::zeros() };
            self.d = Vector::zeros();
            self.initial_torque = self.clamp(&self.model.gravity(&state.q));
        } else {
            let tau = self.applied(now - m - 1);
            (self.q, self.qd) = self.predict(&self.q, &self.qd, &tau)?;
            self.update(state);
        }
        let (mut q, mut qd) = (self.q, self.qd);
        for i in (now - m)..(now + a) {
            (q, qd) = self.predict(&q, &qd, &self.applied(i))?;
        }
        let mass: Matrix<N> = self.model.mass_matrix(&q);
        self.inner.set_disturbance(&(mass * self.d))?;
        let result = self.inner.step(k, &JointState { q, qd }, &window.skip(a as usize));
        let slot = self.steps % self.commands.len();
        self.commands[slot] = match &result {
            Ok(step) => self.clamp(&step.torque),
            Err(_) => self.applied(now + a - 1),
        };
        self.steps += 1;
        result
    }
}
