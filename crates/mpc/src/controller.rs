use std::time::Instant;

use cesmpc_contour::Synchronisation;
use cesmpc_model::{Dynamics, Kinematics, Matrix, TaylorStep, Vector};
use cesmpc_sim::{Controller, ControllerError, JointState, Reference};
use nalgebra::{DMatrix, DVector};
use thiserror::Error;

use crate::active_set::ActiveSet;
use crate::clarabel_backend::{ClarabelQp, ClarabelTerminalQp};
use crate::condense::{Condenser, Weights};
use crate::dual_active_set::DualActiveSet;
use crate::kernels::SpdInverse;
use crate::qp::{BoxQp, BoxQpSolver, QpStatus, ScaledSolve};

/// Which QP solver a controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// The fastest exact backend for the weights (measured in
    /// `docs/performance.md`): [`Backend::DualActiveSet`] when R = 0 (its
    /// Hessian inverse is then computed once at set-up),
    /// [`Backend::ActiveSet`] otherwise.
    Auto,
    /// The dense primal active-set method ([`ActiveSet`]): exact, allocation-free.
    ActiveSet,
    /// The dense dual active-set method ([`DualActiveSet`]): exact, allocation-free.
    DualActiveSet,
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
    /// Dual mode (paper section 3.3): the terminal set and local law. `None`
    /// is the single-mode controller.
    pub dual_mode: Option<DualMode>,
}

/// The ingredients of the dual mode, from the terminal-set synthesis
/// (`cesmpc-lmi`): `Ω = {δ : δᵀPδ <= 1}` and the local law `v = H δ`.
#[derive(Debug, Clone, PartialEq)]
pub struct DualMode {
    /// Terminal weight `P` (`2N x 2N`, SPD), also the terminal cost of the MPC.
    pub p: DMatrix<f64>,
    /// Local gain `H` (`N x 2N`), rad/s² per unit of δ.
    pub h: DMatrix<f64>,
    /// Exact-penalty weight of the terminal-constraint relaxation, relative
    /// to the equilibrated QP (e.g. 1e4).
    pub penalty: f64,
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
        if let Some(d) = &self.dual_mode {
            if d.p.shape() != (2 * N, 2 * N) || d.p.clone().cholesky().is_none() {
                return bad(
                    "dual_mode.p".into(),
                    d.p.nrows() as f64,
                    "must be a symmetric positive definite 2N x 2N matrix",
                );
            }
            if d.h.shape() != (N, 2 * N) || d.h.iter().any(|v| !v.is_finite()) {
                return bad("dual_mode.h".into(), d.h.nrows() as f64, "must be a finite N x 2N matrix");
            }
            if !(d.penalty.is_finite() && d.penalty > 0.0) {
                return bad("dual_mode.penalty".into(), d.penalty, "must be finite and > 0");
            }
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
    solver: Solver,
    scaled: ScaledSolve,
    u: Vec<f64>,
    targets: Vec<(Vector<N>, Vector<N>)>,
    last: Option<Vector<N>>,
    dual: Option<DualState>,
}

/// The single mode's QP solver.
enum Solver {
    /// Any backend, solving the QP as built.
    Generic(Box<dyn BoxQpSolver + Send>),
    /// The dual active set with `H⁻¹ = (I ⊗ M) K⁻¹ (I ⊗ M)`, valid for
    /// R = 0 (then `K` is the whole Hessian in joint-acceleration
    /// coordinates and constant): `K⁻¹` (column-major) is computed once at
    /// set-up instead of inverting `H` every step.
    Structured { dual: Box<DualActiveSet>, k_inverse: Vec<f64> },
}

/// Work data of the dual mode, allocated once.
struct DualState {
    /// `Lᵀ` with `P = L Lᵀ`, so that `δᵀPδ = |Lᵀδ|²`.
    lt: DMatrix<f64>,
    g: DMatrix<f64>,
    r: DVector<f64>,
    rows: DMatrix<f64>,
    offset: DVector<f64>,
    delta: Vec<f64>,
    solver: ClarabelTerminalQp,
}

impl<R: Dynamics<N>, const N: usize> PredictiveController<R, N> {
    /// Builds the controller; `name` is shown in tables (`ces-mpc`, `mpc`).
    ///
    /// # Errors
    /// As [`MpcSettings::validate`].
    pub fn new(name: &str, model: R, mut settings: MpcSettings<N>) -> Result<Self, MpcError> {
        settings.validate()?;
        let dual = settings.dual_mode.as_ref().map(|d| {
            let m = N * settings.horizon;
            DualState {
                lt: d.p.clone().cholesky().expect("validated SPD").l().transpose(),
                g: DMatrix::zeros(2 * N, m),
                r: DVector::zeros(2 * N),
                rows: DMatrix::zeros(2 * N, m),
                offset: DVector::zeros(2 * N),
                delta: vec![0.0; 2 * N],
                solver: ClarabelTerminalQp::new(),
            }
        });
        if let Some(d) = &settings.dual_mode {
            // The terminal cost of (21) is the terminal set's P.
            settings.weights.terminal = Some(d.p.clone());
        }
        let condenser = Condenser::new(settings.horizon, settings.period, settings.weights.clone());
        let m = condenser.dim();
        let cap = 10 * m.max(settings.max_iterations / 10);
        let r_zero = settings.weights.r.iter().all(|r| *r == 0.0);
        let solver = match settings.backend {
            Backend::ActiveSet => Solver::Generic(Box::new(ActiveSet::new(m, cap))),
            Backend::Auto if !r_zero => Solver::Generic(Box::new(ActiveSet::new(m, cap))),
            Backend::Auto | Backend::DualActiveSet => {
                let mut k_inverse = vec![0.0; m * m];
                if r_zero && SpdInverse::new(m).invert(&condenser.k_matrix(), &mut k_inverse) {
                    Solver::Structured { dual: Box::new(DualActiveSet::new(m, cap)), k_inverse }
                } else {
                    Solver::Generic(Box::new(DualActiveSet::new(m, cap)))
                }
            }
            Backend::Clarabel => Solver::Generic(Box::new(ClarabelQp::new())),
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
            dual,
            settings,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings<N> {
        &self.settings
    }

    fn fallback(&self, q: &Vector<N>) -> Vector<N> {
        let tau = self.last.unwrap_or_else(|| self.model.gravity(q));
        tau.zip_map(&self.settings.torque_limit, |t, l| if t.is_finite() { t.clamp(-l, l) } else { 0.0 })
    }
}

/// Names of the per-step diagnostics, for the consumers of the logs.
pub mod diagnostic {
    /// QP status code.
    pub const QP_STATUS: &str = "qp_status [0 optimal, 1 iteration limit, 2 failed]";
    /// QP iterations.
    pub const QP_ITERATIONS: &str = "qp_iterations [-]";
    /// Torques on a limit in the solution.
    pub const ACTIVE_BOUNDS: &str = "active_bounds [-]";
    /// Time of the QP build and solve (or of the local law).
    pub const QP_TIME: &str = "qp_time [us]";
    /// Norm of the synchronisation error ε.
    pub const SYNC_ERROR: &str = "sync_error_norm [rad]";
    /// Dual mode: 1 in the local law, 0 in the MPC.
    pub const MODE: &str = "mode [0 mpc, 1 local law]";
    /// Dual mode: δᵀPδ at the sample.
    pub const TERMINAL_VALUE: &str = "terminal_value [delta'P delta]";
    /// Dual mode: relaxation ξ of the terminal constraint.
    pub const TERMINAL_RELAXATION: &str = "terminal_relaxation [-]";
}

/// The per-step diagnostics in log order (the dual mode adds the last three).
const DIAGNOSTICS: [&str; 8] = [
    diagnostic::QP_STATUS,
    diagnostic::QP_ITERATIONS,
    diagnostic::ACTIVE_BOUNDS,
    diagnostic::QP_TIME,
    diagnostic::SYNC_ERROR,
    diagnostic::MODE,
    diagnostic::TERMINAL_VALUE,
    diagnostic::TERMINAL_RELAXATION,
];
const SINGLE: usize = 5;

impl<R, const N: usize, const D: usize> Controller<N, D> for PredictiveController<R, N>
where
    R: Dynamics<N> + Kinematics<N, D>,
{
    fn name(&self) -> &str {
        &self.name
    }

    fn diagnostic_names(&self) -> &[&'static str] {
        if self.dual.is_some() { &DIAGNOSTICS } else { &DIAGNOSTICS[..SINGLE] }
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
        let start = Instant::now();
        let mut terminal_value = f64::NAN;
        if let (Some(dual), Some(dm)) = (self.dual.as_mut(), self.settings.dual_mode.as_ref()) {
            // δ(h) = x - x_rc(h) (eq. 13) and V = δᵀPδ.
            let r0 = sample.joint;
            for i in 0..N {
                dual.delta[i] = q[i] - (r0.q[i] + offset[i]);
                dual.delta[N + i] = qd[i] - r0.qd[i];
            }
            terminal_value = quadratic_form(&dm.p, &dual.delta);
            if terminal_value <= 1.0 {
                // Local law (ERRATA 12): tau = M (q''_rc + H δ) + C q' + G.
                let v = Vector::<N>::from_fn(|j, _| (0..2 * N).map(|c| dm.h[(j, c)] * dual.delta[c]).sum::<f64>());
                let tau = self.model.inverse_dynamics(&q, &qd, &(r0.qdd + v));
                let limit = &self.settings.torque_limit;
                if tau.iter().zip(limit.iter()).all(|(t, l)| t.abs() <= *l) {
                    let local_time = start.elapsed().as_secs_f64();
                    self.u.copy_within(N.., 0);
                    self.last = Some(tau);
                    if diagnostics.len() == DIAGNOSTICS.len() {
                        diagnostics.copy_from_slice(&[
                            0.0,
                            0.0,
                            0.0,
                            local_time * 1e6,
                            sync.epsilon.norm(),
                            1.0,
                            terminal_value,
                            0.0,
                        ]);
                    }
                    return Ok(tau);
                }
            }
        }
        let step = TaylorStep::at(&self.model, &q, &qd, self.settings.period)?;
        let m = self.condenser.dim();
        for i in 0..m {
            self.qp.upper[i] = self.settings.torque_limit[i % N];
            self.qp.lower[i] = -self.settings.torque_limit[i % N];
        }
        let targets = &self.targets;
        self.condenser.build(&step, &q, &qd, |i| targets[i - 1], &mut self.qp);
        let mut relaxation = f64::NAN;
        let info = match (self.dual.as_mut(), self.settings.dual_mode.as_ref()) {
            (Some(dual), Some(dm)) => {
                // Terminal constraint |Lᵀ δ(h+Z)| <= 1 (+ ξ), δ(h+Z) = G_Z U + r_Z.
                let last = self.targets[self.settings.horizon - 1];
                self.condenser.terminal_map(&step, &q, &qd, &last, &mut dual.g, &mut dual.r);
                dual.rows.gemm(1.0, &dual.lt, &dual.g, 0.0);
                dual.offset.gemv(1.0, &dual.lt, &dual.r, 0.0);
                let (rows, offset, solver) = (&mut dual.rows, &dual.offset, &mut dual.solver);
                let (info, xi) = self.scaled.solve_with(&mut self.qp, &mut self.u, |qp, scale, z| {
                    for (j, s) in scale.iter().enumerate() {
                        rows.column_mut(j).scale_mut(*s);
                    }
                    let f_max = (0..qp.dim()).map(|i| qp.f[i].abs()).fold(0.0, f64::max);
                    solver.solve(qp, rows, offset, dm.penalty * (1.0 + f_max), z)
                });
                relaxation = xi;
                info
            }
            _ => match &mut self.solver {
                Solver::Generic(solver) => self.scaled.solve(&mut self.qp, solver.as_mut(), &mut self.u),
                Solver::Structured { dual, k_inverse } => {
                    let mass = self.model.mass_matrix(&q);
                    self.scaled.solve_with(&mut self.qp, &mut self.u, |qp, scale, z| {
                        dual.solve_with_inverse(qp, |s| structured_inverse(k_inverse, &mass, scale, s), z)
                    })
                }
            },
        };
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
        let values = [
            info.status.code(),
            info.iterations as f64,
            active as f64,
            qp_time * 1e6,
            sync.epsilon.norm(),
            0.0,
            terminal_value,
            relaxation,
        ];
        let count = diagnostics.len().min(values.len());
        diagnostics[..count].copy_from_slice(&values[..count]);
        Ok(tau)
    }
}

/// `S_z = D⁻¹ (I ⊗ M) K⁻¹ (I ⊗ M) D⁻¹`, the inverse of the equilibrated
/// Hessian `D H D` (`x = D z`, `D = diag(scale)`) when `H = (I ⊗ M⁻¹) K
/// (I ⊗ M⁻¹)`; column-major into `out`, block by block (`N x N`).
fn structured_inverse<const N: usize>(k_inverse: &[f64], mass: &Matrix<N>, scale: &[f64], out: &mut [f64]) {
    let m = scale.len();
    let z = m / N;
    for bk in 0..z {
        for bj in 0..=bk {
            let block = Matrix::<N>::from_fn(|r, c| k_inverse[(bk * N + c) * m + bj * N + r]);
            let b = mass * block * mass;
            for c in 0..N {
                let col = bk * N + c;
                for r in 0..N {
                    let row = bj * N + r;
                    let v = b[(r, c)] / (scale[row] * scale[col]);
                    out[col * m + row] = v;
                    out[row * m + col] = v;
                }
            }
        }
    }
}

/// `xᵀ P x` without allocation.
fn quadratic_form(p: &DMatrix<f64>, x: &[f64]) -> f64 {
    let mut v = 0.0;
    for (j, xj) in x.iter().enumerate() {
        for (i, xi) in x.iter().enumerate() {
            v += xi * p[(i, j)] * xj;
        }
    }
    v
}
