//! The control interface of cesmpc: what a controller sees and what it
//! returns, independent of any simulator.
//!
//! Per sampling period `T` a loop (the user's own, or `cesmpc-sim`) hands a
//! [`Controller`] the sample index `k`, the measured [`JointState`] and a
//! [`ReferenceWindow`]: the borrowed look-ahead of the reference from `k T`
//! on, one [`ReferenceSample`] per period (joint reference `q_r, q_r', q_r''`
//! and the task-space desired point and unit tangent used by the coupling
//! term of eq. 9-13). The step returns a [`Step`]: the torque and a typed
//! [`StepReport`] (QP status, iterations, active bounds, solve time, dual
//! mode, `δᵀPδ`, relaxation, synchronisation error).
//!
//! Two ways to fill a window:
//! - [`ReferenceBuffer`], a ring buffer that a user's own planner feeds one
//!   sample per period (a streamed reference);
//! - [`Reference`], a whole run precomputed from a task-space trajectory by
//!   inverse kinematics, lent out by [`Reference::window`].
//!
//! [`Estimated`] puts any controller behind a steady-state Kalman filter
//! with disturbance states (offset-free control) and delay compensation,
//! for noisy, quantised, delayed readings of a real arm.
//!
//! [`Guarded`] wraps any controller in a supervisor for faults in the loop:
//! bad readings replaced by a prediction, a failed step by the last torque,
//! every torque finite and within the limits.
//!
//! Units: SI (rad, rad/s, rad/s², m, s, N m).
//!
//! In math: a controller is a map `τ_k = κ_k(q̃_k, q̃'_k, r_k, ..., r_{k+L-1})`
//! from the sample index, the measured state and the `L` coming reference
//! samples `r = (q_r, q_r', q_r'', p_d, t)` to the torque held over
//! `[kT, (k+1)T)`; it may keep state between steps (warm starts).
//!
//! # Example
//!
//! A planner feeds a ring buffer one sample per period; the controller reads
//! the window of the coming samples, row 0 at the current time.
//!
//! ```
//! use cesmpc_control::{ReferenceBuffer, ReferenceSample};
//! use nalgebra::Vector2;
//!
//! let sample = |k: usize| ReferenceSample::<2, 2> {
//!     q: Vector2::new(0.1 * k as f64, 1.0),
//!     qd: Vector2::new(0.1, 0.0),
//!     qdd: Vector2::zeros(),
//!     position: Vector2::new(0.3, 0.01 * k as f64),
//!     tangent: Vector2::new(0.0, 1.0),
//! };
//! let mut buffer = ReferenceBuffer::new(3)?;
//! for k in 0..5 {
//!     buffer.push(sample(k))?; // the oldest sample drops out
//! }
//! let window = buffer.window()?;
//! assert_eq!(window.len(), 3);
//! assert_eq!(window.current().q, sample(2).q);
//! assert_eq!(window.sample(2).position, sample(4).position);
//! # Ok::<(), cesmpc_model::InvalidParameter>(())
//! ```

mod approach;
mod controller;
mod estimator;
mod guard;
mod kalman;
mod reference;
mod report;
mod window;
mod window_arrays;

pub use approach::ApproachSettings;
/// The joint vector type of [`forward_controller!`]'s signatures.
#[doc(hidden)]
pub use cesmpc_model::Vector as __Vector;
pub use controller::{Breakdown, Controller, ControllerError, JointState, Step};
pub use estimator::{
    DEFAULT_ACCELERATION_STD, DEFAULT_DISTURBANCE_STD, Estimated, EstimatorSettings, quantisation_std,
};
pub use guard::{
    ConstantVelocity, DEFAULT_MAX_JUMP, GuardSettings, Guarded, HoldTorque, MAX_REJECTED_JUMPS, ModelPrediction,
    Predictor,
};
pub use kalman::SteadyStateKalman;
pub use reference::{IkSettings, Reference, ReferenceError};
pub use report::{
    DualModeReport, Fallback, FaultCounts, FaultReport, MeasurementFault, Mode, QpReport, QpStatus, ReportFields,
    StepReport,
};
pub use window::{ReferenceBuffer, ReferenceSample, ReferenceWindow, TANGENT_TOLERANCE};
pub use window_arrays::{WINDOW_PARTS, WindowArrays};
