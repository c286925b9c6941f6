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
//!
//! # Example
//!
//! On the exact model and the reference itself, CTC gives the reference's
//! inverse dynamics `M q_d'' + C q_d' + G`.
//!
//! ```
//! use cesmpc_baselines::ComputedTorque;
//! use cesmpc_control::{Controller, JointState, ReferenceSample, ReferenceWindow};
//! use cesmpc_model::{Dynamics, TwoLinkArm, TwoLinkParams, Vector};
//! use nalgebra::Vector2;
//!
//! let arm = TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 })?;
//! let mut ctc = ComputedTorque::new(arm, Vector::repeat(300.0), Vector::repeat(20.0))?;
//! let reference = [ReferenceSample::<2, 2> {
//!     q: Vector2::new(0.3, 1.2),
//!     qd: Vector2::new(0.5, -0.4),
//!     qdd: Vector2::new(1.0, -2.0),
//!     position: Vector2::zeros(),
//!     tangent: Vector2::new(1.0, 0.0),
//! }];
//! let r = &reference[0];
//! let step = ctc.step(0, &JointState { q: r.q, qd: r.qd }, &ReferenceWindow::new(&reference)?)?;
//! assert!((step.torque - arm.inverse_dynamics(&r.q, &r.qd, &r.qdd)).norm() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod ctc;
mod mpc33;

pub use ctc::{ComputedTorque, validate_ctc_gains};
pub use mpc33::{Mpc33, Mpc33Variant, validate_mpc33_weights};

use cesmpc_model::InvalidParameter;

/// Checks that every entry of a per-joint parameter is finite and >= 0.
fn non_negative<const N: usize>(name: &str, v: &cesmpc_model::Vector<N>) -> Result<(), InvalidParameter> {
    for (j, x) in v.iter().enumerate() {
        InvalidParameter::non_negative(&format!("{name}[{j}]"), *x)?;
    }
    Ok(())
}
