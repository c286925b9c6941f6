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
//! [`Guarded`] wraps any controller in a supervisor for faults in the loop:
//! bad readings replaced by a prediction, a failed step by the last torque,
//! every torque finite and within the limits.
//!
//! Units: SI (rad, rad/s, rad/s², m, s, N m).

mod controller;
mod guard;
mod reference;
mod report;
mod window;

pub use controller::{Controller, ControllerError, JointState, Step};
pub use guard::{
    ConstantVelocity, DEFAULT_MAX_JUMP, GuardSettings, Guarded, HoldTorque, MAX_REJECTED_JUMPS, ModelPrediction,
    Predictor,
};
pub use reference::{IkSettings, Reference, ReferenceError};
pub use report::{
    DualModeReport, Fallback, FaultCounts, FaultReport, MeasurementFault, Mode, QpReport, QpStatus, ReportFields,
    StepReport,
};
pub use window::{ReferenceBuffer, ReferenceSample, ReferenceWindow, TANGENT_TOLERANCE};
