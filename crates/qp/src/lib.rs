//! Exact solvers of the dense box-constrained convex QP
//!
//! $$ \min_x \tfrac12 x^\top H x + f^\top x \quad \text{s.t.}\quad l \le x \le u $$
//!
//! of a condensed MPC, allocation-free after construction, with their own
//! status types: this crate knows nothing of controllers, models or logs and
//! depends on faer (and, with the `clarabel` feature, Clarabel) only.
//!
//! - [`BoxQp`] holds the problem; [`ScaledSolve`] solves it after Jacobi
//!   equilibration (ERRATA 10 of the paper this project implements).
//! - [`ActiveSet`]: the primal active-set method on an updated Cholesky
//!   factor. [`DualActiveSet`]: the dual (Goldfarb–Idnani) method on an
//!   explicit inverse, which can be supplied from outside when it is known
//!   in closed form ([`DualActiveSet::solve_with_inverse`]), or on `H⁻¹` as
//!   an operator that is never formed ([`InverseHessian`],
//!   [`DualActiveSet::solve_operator`]: `H⁻¹ f` and one column per bound
//!   that joins).
//! - [`TerminalConstrainedQp`]: the box QP with one soft ellipsoidal
//!   constraint `|C x + c| <= 1 + ξ` (a dual-mode MPC's terminal set), by the
//!   primal active set and a 1-D multiplier search ([`MultiplierSearch`],
//!   which any exact box-QP solver can drive).
//! - [`RowQp`]: the box QP with soft two-sided rows `l^g - s <= C x <= u^g +
//!   s` under an exact penalty on the slacks `s >= 0` (a condensed MPC's
//!   joint position and velocity limits), by [`RowDualActiveSet`], the dual
//!   method over general rows.
//! - With the `clarabel` feature, [`ClarabelQp`] and [`ClarabelTerminalQp`]:
//!   Clarabel's interior-point method on the same problems, a cross-check.
//!
//! Every solver implements [`BoxQpSolver`] (the terminal solvers have their
//! own `solve`) and reports a [`QpInfo`]: its [`SolveStatus`] and the
//! iterations taken. Besides each solver's own cap, a [`Budget`] shared by
//! several solvers bounds the iterations of all their solves together (a
//! control step's).
//!
//! # Example
//!
//! ```
//! use cesmpc_qp::{ActiveSet, BoxQp, BoxQpSolver, SolveStatus};
//!
//! // min 1/2 (x1² + x2²) - 2 x1 - 2 x2 over [-1, 1]²: the minimiser (2, 2)
//! // of the free problem is clipped to the corner (1, 1).
//! let mut qp = BoxQp::zeros(2);
//! for i in 0..2 {
//!     qp.h[(i, i)] = 1.0;
//!     qp.f[i] = -2.0;
//!     qp.lower[i] = -1.0;
//!     qp.upper[i] = 1.0;
//! }
//! let mut x = [0.0; 2];
//! let info = ActiveSet::new(2, 20).solve(&qp, &mut x);
//! assert_eq!(info.status, SolveStatus::Optimal);
//! assert_eq!(x, [1.0, 1.0]);
//! assert!(qp.kkt_residual(&x, 1e-12) < 1e-12);
//! ```

mod active_set;
mod box_qp;
mod budget;
#[cfg(feature = "clarabel")]
mod clarabel_backend;
mod dual_active_set;
mod factor;
mod free_rows;
mod inverse_factor;
pub mod kernels;
mod row_qp;
mod terminal_qp;

pub use active_set::ActiveSet;
pub use box_qp::{BoxQp, BoxQpSolver, QpInfo, ScaledSolve, SolveStatus};
pub use budget::Budget;
#[cfg(feature = "clarabel")]
pub use clarabel_backend::{ClarabelQp, ClarabelTerminalQp};
pub use dual_active_set::{DualActiveSet, InverseHessian};
pub use row_qp::{RowConstraint, RowDualActiveSet, RowPenalty, RowQp};
pub use terminal_qp::{MultiplierSearch, TerminalConstrainedQp};
