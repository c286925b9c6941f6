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
//! after Jacobi scaling (ERRATA 10). [`Condenser`] builds `H` and `f`; the
//! solvers of the `cesmpc-qp` crate ([`qp`]) solve it; for weights equal on
//! every joint with `R` or a rate weight set, [`StructuredQp`] solves it on
//! the Hessian's Kronecker structure instead ([`StructuredInverse`]: `H⁻¹`
//! applied, never formed; in torques, its violations weighed as the
//! equilibrated problem sees them), which is what the default backend takes;
//! [`PredictiveController`] is the controller (`lambda > 0`: CES-MPC;
//! `lambda = 0`: plain MPC).
//!
//! # Example
//!
//! CES-MPC with the paper's weights, horizon and limits: at rest on a
//! resting reference, the optimal torque sequence holds the arm, so the first
//! torque is the gravity torque `G(q)`.
//!
//! ```
//! # use cesmpc_blas as _; // links the BLAS of Clarabel's SDP support
//! use cesmpc_control::{Controller, JointState, ReferenceSample, ReferenceWindow};
//! use cesmpc_model::{Dynamics, Kinematics, TwoLinkArm, TwoLinkParams};
//! use cesmpc_mpc::{MpcProblem, PredictiveController, SolverSettings, Weights};
//! use nalgebra::Vector2;
//!
//! let arm = TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 })?;
//! let weights = Weights { q1: Vector2::repeat(10.0), q2: Vector2::zeros(), r: Vector2::zeros(), rate: Vector2::zeros(), terminal: None };
//! let problem = MpcProblem::new(0.002, Vector2::new(10.0, 1.0), weights); // T = 2 ms, limits in N m
//! let mut mpc = PredictiveController::new("ces-mpc", arm, problem, SolverSettings::default())?;
//! let q = Vector2::new(0.3, 1.2);
//! let rest = ReferenceSample { q, qd: Vector2::zeros(), qdd: Vector2::zeros(), position: arm.position(&q), tangent: Vector2::new(0.0, 1.0) };
//! let window = vec![rest; mpc.window_len()]; // Z + 1 = 11 samples
//! let step = mpc.step(0, &JointState { q, qd: Vector2::zeros() }, &ReferenceWindow::new(&window)?)?;
//! assert!((step.torque - arm.gravity(&q)).norm() < 1e-6, "{}", step.torque);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod condense;
mod controller;
mod dual_mode;
mod problem;
mod qp_solver;
mod state_limits;
mod structured;
mod structured_qp;

/// The QP solvers (the `cesmpc-qp` crate), for [`Condenser`]'s [`qp::BoxQp`].
pub use cesmpc_qp as qp;
pub use condense::{Condenser, Weights};
pub use controller::PredictiveController;
pub use problem::{
    Backend, DEFAULT_DAMPING, DEFAULT_HORIZON, DEFAULT_LAMBDA, DualMode, MpcProblem, SolverSettings, TerminalPolicy,
};
pub use state_limits::LIMIT_PENALTY;
pub use structured::StructuredInverse;
pub use structured_qp::StructuredQp;
