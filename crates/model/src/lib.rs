//! Manipulator models for contour control.
//!
//! The joint-space dynamics of an n-DoF serial manipulator (paper eq. 1)
//!
//! $$ \tau = M(q)\,\ddot q + C(q,\dot q)\,\dot q + G(q), $$
//!
//! with `M` symmetric positive definite and `C` chosen so that
//! $\dot M - 2C$ is skew symmetric, is described by the [`Dynamics`] trait;
//! end-effector position, position Jacobian and $\dot J \dot q$ by
//! [`Kinematics`]. Both are generic over the number of joints `N` (and the
//! task-space dimension `D`) so that controllers written against them work for
//! any arm. [`TwoLinkArm`] is the paper's planar arm (section 4);
//! [`SerialChain`] any serial chain of revolute and prismatic joints in 3-D.
//!
//! [`TaylorStep`] is the prediction model of eq. (4)-(5); [`Plant`] is the
//! accurate simulator (RK4 with substeps, saturation, friction, noise) that
//! the prediction model is tested against. The two are deliberately separate:
//! model error must be real in simulation.
//!
//! # Units
//! SI throughout: rad, rad/s, rad/s², N m, kg, m, s.
//!
//! # Errors and panics
//! Constructors validate their parameters and return [`ModelError`]; no
//! function panics on finite input. Evaluating the dynamics at a non-finite
//! state yields non-finite numbers, which [`Plant::step`] reports as an error.

mod dynamics;
mod error;
mod in_plane;
mod plant;
mod serial_chain;
mod taylor;
mod two_link;

pub use dynamics::{Dynamics, Kinematics, Matrix, Vector};
pub use error::{InvalidParameter, ModelError};
pub use in_plane::{InPlane, Plane};
pub use plant::{Friction, MeasurementNoise, Plant, PlantSettings, rk4_step};
pub use serial_chain::{ChainDescription, ChainJoint, JointKind, RigidBody, SerialChain};
pub use taylor::TaylorStep;
pub use two_link::{Elbow, TwoLinkArm, TwoLinkParams};
