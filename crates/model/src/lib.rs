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
//!
//! # Example
//!
//! The paper's arm: `M(q)` is symmetric positive definite, the torque that
//! holds the arm at rest is `G(q)`, and the forward dynamics inverts the
//! inverse dynamics.
//!
//! ```
//! use cesmpc_model::{Dynamics, Kinematics, TwoLinkArm, TwoLinkParams, Vector};
//!
//! let arm = TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 })?;
//! let (q, qd) = (Vector::<2>::new(0.3, 1.2), Vector::<2>::new(0.5, -0.4));
//! let m = arm.mass_matrix(&q);
//! assert!((m - m.transpose()).norm() < 1e-15 && m.cholesky().is_some());
//! let hold = arm.inverse_dynamics(&q, &Vector::zeros(), &Vector::zeros());
//! assert!((hold - arm.gravity(&q)).norm() < 1e-12);
//! let qdd = Vector::<2>::new(1.0, -2.0);
//! let tau = arm.inverse_dynamics(&q, &qd, &qdd);
//! assert!((arm.forward_dynamics(&q, &qd, &tau)? - qdd).norm() < 1e-9);
//! // The tip of a straight arm is l1 + l2 from the shoulder.
//! assert!((arm.position(&Vector::zeros()).norm() - 0.4).abs() < 1e-15);
//! # Ok::<(), cesmpc_model::ModelError>(())
//! ```

mod affine;
mod bounds;
mod dynamics;
mod error;
mod in_plane;
mod limits;
mod plant;
mod serial_chain;
mod skeleton;
mod taylor;
mod two_link;

pub use affine::BallAffine;
pub use bounds::{TorqueBound, TorqueBounds};
pub use dynamics::{Dynamics, Kinematics, Matrix, Vector};
pub use error::{ErrorChain, InvalidParameter, ModelError};
pub use in_plane::{InPlane, Plane};
pub use limits::JointLimits;
pub use plant::{Friction, MeasurementNoise, Plant, PlantSettings, Sensors, VelocityReading, rk4_step};
pub use serial_chain::{ChainDescription, ChainJoint, JointKind, RigidBody, SerialChain};
pub use skeleton::{BodyShape, Primitive, Skeleton};
pub use taylor::TaylorStep;
pub use two_link::{Elbow, TwoLinkArm, TwoLinkParams};
