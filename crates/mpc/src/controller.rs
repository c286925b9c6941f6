use std::time::Instant;

use cesmpc_contour::Synchronisation;
use cesmpc_model::{Dynamics, Kinematics, TaylorStep, Vector};
use cesmpc_sim::{Controller, ControllerError, JointState, Reference};
use thiserror::Error;

use crate::active_set::ActiveSet;
use crate::clarabel_backend::ClarabelQp;
use crate::condense::{Condenser, Weights};
use crate::qp::{BoxQp, BoxQpSolver, QpStatus, ScaledSolve};

/// Which QP solver a controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// The dense primal active-set method ([`ActiveSet`]): exact, allocation-free.
    ActiveSet,
    /// Clarabel's interior-point method ([`ClarabelQp`]).
    Clarabel,
}

/// Invalid controller settings.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum MpcError {
    /// A setting is out of range.
    #[error("invalid MPC setting `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Setting name.
        name: String,
        /// Offending value.
        value: f64,
        /// Why.
        reason: &'static str,
    },
}

/// Settings of the predictive controller. Units: s, rad, N m.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSettings<const N: usize> {
    /// Prediction horizon `Z` (paper: 10).
    pub horizon: usize,
    /// Coupling coefficient `λ` of eq. (12)-(13) (paper: 1; 0 = plain MPC).
    pub lambda: f64,
    /// Cost weights.
    pub weights: Weights<N>,
    /// Symmetric torque limits, N m.
    pub torque_limit: Vector<N>,
    /// Sampling period `T`, s.
    pub period: f64,
    /// Damping `μ` of the least-squares inverse `J⁺` (ERRATA 5), m.
    pub damping: f64,
    /// QP solver.
    pub backend: Backend,
    /// Iteration cap of the active-set solver (working-set changes).
    pub max_iterations: usize,
}

impl<const N: usize> MpcSettings<N> {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`MpcError::InvalidParameter`] for a zero horizon, negative or
    /// non-finite `λ`, weights or damping, non-positive limits or period, a
    /// terminal weight of the wrong size, or all of `Q1` zero (then the cost
    /// does not pin the position and `H` may be singular when `R = 0`).
    pub fn validate(&self) -> Result<(), MpcError> {
        let bad = |name: String, value: f64, reason| Err(MpcError::InvalidParameter { name, value, reason });
        if self.horizon == 0 {
            return bad("horizon".into(), 0.0, "must be at least 1");
        }
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            return bad("lambda".into(), self.lambda, "must be finite and >= 0");
        }
        if !(self.period.is_finite() && self.period > 0.0) {
            return bad("period".into(), self.period, "must be finite and > 0");
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return bad("damping".into(), self.damping, "must be finite and >= 0");
        }
        for j in 0..N {
            for (name, v) in [("q1", self.weights.q1[j]), ("q2", self.weights.q2[j]), ("r", self.weights.r[j])] {
                if !(v.is_finite() && v >= 0.0) {
                    return bad(format!("{name}[{j}]"), v, "must be finite and >= 0");
                }
            }
            if !(self.weights.q1[j] > 0.0 || self.weights.r[j] > 0.0) {
                return bad(format!("q1[{j}]"), self.weights.q1[j], "q1 and r are both zero on this joint");
            }
            let l = self.torque_limit[j];
            if !(l.is_finite() && l > 0.0) {
                return bad(format!("torque_limit[{j}]"), l, "must be finite and > 0");
            }
        }
        if let Some(p) = &self.weights.terminal
            && (p.nrows() != 2 * N || p.ncols() != 2 * N || p.iter().any(|v| !v.is_finite()))
        {
            return bad("terminal".into(), p.nrows() as f64, "must be a finite 2N x 2N matrix");
        }
        if self.max_iterations == 0 {
            return bad("max_iterations".into(), 0.0, "must be at least 1");
        }
        Ok(())
    }
}

/// The condensed predictive controller. With `λ > 0` it tracks the corrected
/// reference of eq. (13) (CES-MPC, single mode); with `λ = 0` it is the plain
/// MPC that tracks `x_r` (the ablation of the synchronisation term).
///
/// Per step: `ε = J⁺ T_c J e1` at the measured `q` and the tangent of the
/// current sample; the tangential offset `λ/(1+λ)(e1 - ε)` is held over the
/// horizon (ERRATA 7); the Taylor model is frozen at the measured state; the
/// QP is built, equilibrated and solved warm-started from the shifted
/// previous solution. The first torque is applied.
///
/// Fallback: if the solver fails, the controller returns its previous torque
/// (or the gravity torque at the first step), clamped to the limits, and logs
/// status 2. An iteration limit returns the solver's feasible iterate
/// (status 1). The torque is never NaN and always within the limits.
pub struct PredictiveController<R, const N: usize> {
    name: String,
    model: R,
    settings: MpcSettings<N>,
    condenser: Condenser<N>,
    qp: BoxQp,
    solver: Box<dyn BoxQpSolver + Send>,
    scaled: ScaledSolve,
    u: Vec<f64>,
    targets: Vec<(Vector<N>, Vector<N>)>,
    last: Option<Vector<N>>,
}

impl<R: Dynamics<N>, const N: usize> PredictiveController<R, N> {
    /// Builds the controller; `name` is shown in tables (`ces-mpc`, `mpc`).
    ///
    /// # Errors
    /// As [`MpcSettings::validate`].
    pub fn new(name: &str, model: R, settings: MpcSettings<N>) -> Result<Self, MpcError> {
        settings.validate()?;
        let condenser = Condenser::new(settings.horizon, settings.period, settings.weights.clone());
        let m = condenser.dim();
        let solver: Box<dyn BoxQpSolver + Send> = match settings.backend {
            Backend::ActiveSet => Box::new(ActiveSet::new(m, 10 * m.max(settings.max_iterations / 10))),
            Backend::Clarabel => Box::new(ClarabelQp::new()),
        };
        let mut qp = BoxQp::zeros(m);
        for i in 0..m {
            qp.upper[i] = settings.torque_limit[i % N];
            qp.lower[i] = -settings.torque_limit[i % N];
        }
        Ok(Self {
            name: name.to_owned(),
            model,
            condenser,
            qp,
            solver,
            scaled: ScaledSolve::new(m),
            u: vec![0.0; m],
            targets: vec![(Vector::<N>::zeros(), Vector::<N>::zeros()); settings.horizon],
            last: None,
            settings,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings<N> {
        &self.settings
    }

    /// The QP of the last step, after equilibration (for inspection and tests).
    pub fn last_qp(&self) -> &BoxQp {
        &self.qp
    }

    fn fallback(&self, q: &Vector<N>) -> Vector<N> {
        let tau = self.last.unwrap_or_else(|| self.model.gravity(q));
        tau.zip_map(&self.settings.torque_limit, |t, l| if t.is_finite() { t.clamp(-l, l) } else { 0.0 })
    }
}

/// Names of the per-step diagnostics.
const DIAGNOSTICS: [&str; 5] = [
    "qp_status [0 optimal, 1 iteration limit, 2 failed]",
    "qp_iterations [-]",
    "active_bounds [-]",
    "qp_time [us]",
    "sync_error_norm [rad]",
];

impl<R, const N: usize, const D: usize> Controller<N, D> for PredictiveController<R, N>
where
    R: Dynamics<N> + Kinematics<N, D>,
{
    fn name(&self) -> &str {
        &self.name
    }

    fn diagnostic_names(&self) -> &[&'static str] {
        &DIAGNOSTICS
    }

    fn step(
        &mut self,
        k: usize,
        state: &JointState<N>,
        reference: &Reference<N, D>,
        diagnostics: &mut [f64],
    ) -> Result<Vector<N>, ControllerError> {
        let (q, qd) = (state.q, state.qd);
        let sample = reference.at(k);
        let e1 = q - sample.joint.q;
        let jacobian = self.model.jacobian(&q);
        let sync = Synchronisation::new(&e1, &jacobian, &sample.task.tangent, self.settings.damping)
            .ok_or_else(|| ControllerError::Numerical("J Jᵀ is singular: set a positive damping".into()))?;
        let offset = sync.reference_offset(self.settings.lambda);
        for (i, target) in self.targets.iter_mut().enumerate() {
            let r = reference.at(k + i + 1).joint;
            *target = (r.q + offset, r.qd);
        }
        let step = TaylorStep::at(&self.model, &q, &qd, self.settings.period)?;
        let start = Instant::now();
        let m = self.condenser.dim();
        for i in 0..m {
            self.qp.upper[i] = self.settings.torque_limit[i % N];
            self.qp.lower[i] = -self.settings.torque_limit[i % N];
        }
        let targets = &self.targets;
        self.condenser.build(&step, &q, &qd, |i| targets[i - 1], &mut self.qp);
        let info = self.scaled.solve(&mut self.qp, self.solver.as_mut(), &mut self.u);
        let qp_time = start.elapsed().as_secs_f64();
        let tau = if info.status == QpStatus::Failed || self.u.iter().any(|v| !v.is_finite()) {
            self.u.fill(0.0);
            self.fallback(&q)
        } else {
            Vector::<N>::from_fn(|j, _| self.u[j])
        };
        let active = (0..m).filter(|&i| self.u[i].abs() >= self.settings.torque_limit[i % N] * (1.0 - 1e-9)).count();
        // Warm start of the next step: the sequence shifted by one sample.
        self.u.copy_within(N.., 0);
        self.last = Some(tau);
        if diagnostics.len() == DIAGNOSTICS.len() {
            diagnostics.copy_from_slice(&[
                info.status.code(),
                info.iterations as f64,
                active as f64,
                qp_time * 1e6,
                sync.epsilon.norm(),
            ]);
        }
        Ok(tau)
    }
}
