//! The paper's baseline controllers (section 4).
//!
//! [`ComputedTorque`] (CTC, ERRATA 16):
//!
//! $$ \tau = M(q)(\ddot q_d + K_p e + K_d \dot e) + C(q,\dot q)\dot q + G(q),
//!    \quad e = q_d - q. $$
//!
//! [`Mpc33`], the one-step predictive law of the paper's reference \[33\]
//! (ERRATA 17), with `e = x - x_r`:
//!
//! $$ \tau = -M \bar P^{-1}\Big[c_1 Q_1 e_1 + \tfrac1T(\tfrac12 Q_1 + Q_2) e_2 +
//!    (\tfrac14 Q_1 + Q_2)(f - \ddot q_r)\Big],\quad
//!    \bar P = \tfrac14 Q_1 + Q_2 + T^{-4} M R M. $$
//!
//! [`Mpc33Variant::AsPrinted`] uses the paper's `c_1 = 1/T²`;
//! [`Mpc33Variant::OneStepMinimiser`] uses `c_1 = 1/(2T²)`, which is the
//! exact minimiser of the one-step cost `e1'Q1 e1 + T² e2'Q2 e2 + tau'R tau`
//! at `h+1` on the Taylor model with a Taylor-extrapolated reference. As
//! printed, with `Q2 = R = 0`, the closed loop has `e1(h+1) = -e1(h)`: not
//! asymptotically stable. The one-step minimiser is then a position deadbeat
//! whose velocity error flips sign every step (`e2(h+1) = -e2(h)`).
//!
//! Weights are diagonal, given per joint. Torque saturation is the plant's.

mod ctc;
mod mpc33;

pub use ctc::{ComputedTorque, validate_ctc_gains};
pub use mpc33::{Mpc33, Mpc33Variant, validate_mpc33_weights};

use thiserror::Error;

use cesmpc_model::InvalidParameter;

/// Errors of the baseline controllers: invalid gains or weights.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum BaselineError {
    /// A gain or weight is out of range.
    #[error(transparent)]
    InvalidParameter(#[from] InvalidParameter),
}

/// Checks that every entry of a per-joint parameter is finite and >= 0.
fn non_negative<const N: usize>(name: &str, v: &cesmpc_model::Vector<N>) -> Result<(), BaselineError> {
    for (j, x) in v.iter().enumerate() {
        InvalidParameter::non_negative(&format!("{name}[{j}]"), *x)?;
    }
    Ok(())
}
