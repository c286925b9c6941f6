//! Condensed, torque-constrained predictive control (paper section 3.2) and
//! the box-QP solvers behind it.
//!
//! Over a horizon of `Z` steps with the Taylor model of eq. (4)-(5) frozen
//! at the current state (ERRATA 2), the predicted states are affine in the
//! torque sequence `U` (eq. 17-18), `X = S x + G U + C_p`, and the cost (19)
//!
//! $$ J = \tfrac12 (X - X_{rc})^\top \bar Q (X - X_{rc}) + \tfrac12 U^\top \bar R U $$
//!
//! with `Q̄ = I_Z ⊗ Q_t` (optionally a terminal weight in the last block),
//! `R̄ = I_Z ⊗ R_t` and the corrected reference `X_rc` of eq. (13) (ERRATA 9),
//! becomes the box-constrained QP
//!
//! $$ \min_U \tfrac12 U^\top H U + f^\top U,\quad H = G^\top \bar Q G + \bar R,\quad
//!    f = G^\top \bar Q (S x + C_p - X_{rc}),\quad \tau_{min} \le U \le \tau_{max}, $$
//!
//! solved exactly (ERRATA 9; eq. (20) is only its unconstrained minimiser),
//! after Jacobi scaling (ERRATA 10). [`Condenser`] builds `H` and `f`;
//! [`ActiveSet`] (dense, faer, allocation-free) and [`ClarabelQp`]
//! (interior point) solve it behind [`BoxQpSolver`]; [`PredictiveController`]
//! is the controller (`lambda > 0`: CES-MPC; `lambda = 0`: plain MPC).

mod active_set;
mod clarabel_backend;
mod condense;
mod controller;
mod dual_active_set;
mod factor;
pub mod kernels;
mod qp;
mod terminal_qp;

pub use active_set::ActiveSet;
pub use cesmpc_control::QpStatus;
pub use clarabel_backend::{ClarabelQp, ClarabelTerminalQp};
pub use condense::{Condenser, Weights};
pub use controller::{
    Backend, DEFAULT_DAMPING, DEFAULT_HORIZON, DEFAULT_LAMBDA, DualMode, MpcError, MpcProblem, PredictiveController,
    SolverSettings, TerminalPolicy,
};
pub use dual_active_set::DualActiveSet;
pub use qp::{BoxQp, BoxQpSolver, QpInfo, ScaledSolve};
pub use terminal_qp::TerminalConstrainedQp;
