//! The terminal ingredients of the dual-mode MPC (paper section 3.3, in the
//! corrected form of ERRATA 12-14).
//!
//! Inside the terminal set the local law `v = H δ` (feedback linearisation in
//! δ coordinates, ERRATA 12) gives the linear closed loop
//! `δ(h+1) = (A + B̄ H) δ(h)`. The terminal cost `δᵀPδ` and the terminal set
//! `Ω = {δ : δᵀ P δ <= 1}` must satisfy the decrease inequality (ERRATA 13)
//!
//! $$ (A+\bar B H)^\top P (A+\bar B H) - P + Q + H^\top R H \preceq 0 $$
//!
//! and keep `|v_j| <= v_max_j` everywhere in Ω. With `S = P⁻¹`, `Y = H S` and
//! γ = 1 both become linear matrix inequalities (ERRATA 14; eq. (35)-(36) as
//! printed are not LMIs); [`synthesize`] solves them with Clarabel's PSD
//! cones, maximising `log det S`, and certifies the answer.
//! [`v_max_from_torque_limits`] derives the acceleration bound from the
//! torque limits over an operating region; [`terminal_ingredients`] runs
//! the whole procedure, from model, weights, limits and reference to a
//! certified `(P, H, Ω)`.
//!
//! # System library
//! Clarabel's SDP support needs BLAS and LAPACK; this crate links the system
//! OpenBLAS (`apt-get install libopenblas-dev`). The build stops with that
//! instruction when the library is missing.
//!
//! # Example
//!
//! The terminal ingredients of the paper's arm for its weights and limits,
//! along a resting reference: `P` is positive definite and the decrease
//! inequality holds for the closed loop of the local law (certified).
//!
//! ```
//! use cesmpc_blas as _;
//! use cesmpc_lmi::{TerminalDesign, TerminalMethod, terminal_ingredients};
//! use cesmpc_model::{TwoLinkArm, TwoLinkParams, Vector};
//!
//! let arm = TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 })?;
//! let rest = (Vector::<2>::new(0.3, 1.2), Vector::<2>::zeros(), Vector::<2>::zeros()); // (q, q', q'')
//! let design = TerminalDesign {
//!     period: 0.002,
//!     q1: Vector::repeat(10.0),
//!     q2: Vector::zeros(),
//!     torque_limit: Vector::<2>::new(10.0, 1.0),
//!     reference: &[rest],
//!     method: TerminalMethod::MaxVolume,
//! };
//! let set = terminal_ingredients(&arm, &design)?;
//! assert_eq!((set.p.nrows(), set.h.shape()), (4, (2, 4)));
//! assert!(set.p.clone().cholesky().is_some());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use cesmpc_blas as _;

mod blocks;
mod certificate;
mod ingredients;
mod lqr;
mod problem;
mod sdp;
mod svec;
mod synthesis;
mod vmax;

pub use certificate::{CERTIFICATE_TOLERANCE, Diagnostics, MAX_BACK_OFF, TerminalSet, certify_terminal_set};
pub use ingredients::{TerminalDesign, TerminalMethod, terminal_ingredients, terminal_ingredients_within};
pub use lqr::lqr_terminal_set;
pub use problem::TerminalSetProblem;
pub use svec::{AffineSymmetric, smat, svec, svec_index, svec_len, svec_scale};
pub use synthesis::synthesize;
pub use vmax::{BLOCK, OperatingRegion, v_max_from_torque_limits};

use cesmpc_model::InvalidParameter;
use thiserror::Error;

/// Errors of the synthesis.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum LmiError {
    /// A parameter is out of range.
    #[error(transparent)]
    InvalidParameter(#[from] InvalidParameter),
    /// Clarabel ended the SDP with this status and no usable iterate.
    #[error("the SDP solver failed: Clarabel status {0:?}")]
    Solver(clarabel::solver::SolverStatus),
    /// Clarabel refused the SDP's data.
    #[error("the SDP solver failed")]
    SolverSetup(#[source] Box<clarabel::solver::SolverError>),
    /// Clarabel refused its settings.
    #[error("the SDP solver failed: settings")]
    SolverSettings(#[source] Box<clarabel::solver::DefaultSettingsBuilderError>),
    /// The answer could not be certified.
    #[error("the terminal set cannot be certified")]
    Uncertified(#[source] Uncertified),
    /// The torque limits leave no room for the local law: on joint `joint`
    /// (from 0) the bound of the torque the reference needs over a box of
    /// the operating region, N m, reaches the limit, N m.
    #[error("no acceleration margin: joint {}: the reference torque {torque:.4} N m reaches the limit {limit} N m", .joint + 1)]
    NoMargin {
        /// The joint, from 0.
        joint: usize,
        /// The bound of the reference torque over the box, N m.
        torque: f64,
        /// Its limit, N m.
        limit: f64,
    },
    /// The terminal set's extent still leaves the region over which its
    /// acceleration bound was proved after `passes` passes of the design.
    #[error(
        "the terminal set does not settle: after {passes} passes it reaches {position_extent:.4} rad and {velocity_extent:.4} rad/s from the reference, beyond the region its acceleration bound holds in"
    )]
    Unsettled {
        /// Passes of the design.
        passes: usize,
        /// Largest position deviation over the last set, rad.
        position_extent: f64,
        /// Largest velocity deviation over the last set, rad/s.
        velocity_extent: f64,
    },
    /// A reference sample is at or beyond a position or speed limit: no
    /// terminal set fits inside the limits around it.
    #[error("no room within the limits: joint {}'s reference {quantity} reaches its limit at sample {sample}", .joint + 1)]
    OutsideLimits {
        /// The joint, from 0.
        joint: usize,
        /// The reference sample, from 0.
        sample: usize,
        /// `"position"` or `"speed"`.
        quantity: &'static str,
    },
}

/// Why a terminal set could not be certified.
#[derive(Debug, Clone, Copy, Error)]
#[non_exhaustive]
pub enum Uncertified {
    /// A matrix that must be invertible is singular: the SDP's `S` or the
    /// terminal cost `P`.
    #[error("{0} is singular")]
    Singular(&'static str),
    /// `R + BᵀPB` of the LQR design is not positive definite.
    #[error("R + BᵀPB is not positive definite")]
    NotPositiveDefinite,
    /// The LQR design's Riccati iteration did not converge.
    #[error("the Riccati iteration did not converge")]
    NoRiccatiFixedPoint,
    /// No level set of the LQR cost meets the acceleration bound `v_max`.
    #[error("no level set meets v_max (level {level:e})")]
    NoLevelSet {
        /// The largest level meeting the bound on every input.
        level: f64,
    },
    /// The decrease inequality is violated by more than the tolerance
    /// even with the largest back-off of `P`.
    #[error(
        "the decrease inequality is violated by {violation:.3e} (tolerance {tolerance:.3e}) even with a back-off of {}",
        MAX_BACK_OFF
    )]
    Decrease {
        /// The worst violation without back-off.
        violation: f64,
        /// The tolerance of the certificate.
        tolerance: f64,
    },
    /// `P` needs a larger back-off than [`MAX_BACK_OFF`] to certify both
    /// inequalities.
    #[error(
        "the solver's P needs a back-off of {back_off:.3e} (decrease {decrease:.3e}, input {input:.3e}) > {}",
        MAX_BACK_OFF
    )]
    BackOff {
        /// The back-off needed.
        back_off: f64,
        /// The back-off the decrease inequality needs.
        decrease: f64,
        /// The back-off the input bound needs.
        input: f64,
    },
}
