//! Closed-loop simulation of a manipulator following a task-space path.
//!
//! Data flows one way:
//!
//! 1. a task-space [`cesmpc_contour::Trajectory`] is sampled into a joint
//!    [`cesmpc_control::Reference`] by inverse kinematics;
//! 2. [`simulate`] closes the loop between a [`cesmpc_control::Controller`]
//!    and the [`cesmpc_model::Plant`] with sample-and-hold at period `T`,
//!    lends the controller its reference window each step, and records a
//!    [`RunLog`] with the typed step reports;
//! 3. [`Metrics::evaluate`] turns the log into numbers, with the exact
//!    contour error (distance to the nearest point of the whole path,
//!    ERRATA 6) as the main one; [`write_csv`] writes every time series, the
//!    step reports as columns ([`cesmpc_control::ReportFields::columns`]).
//!
//! [`simulate_with_faults`] injects faults into the loop ([`Fault`]:
//! measurement, actuation and, through [`FailingSteps`], solver faults).
//!
//! Only this crate owns time: controllers see the sample index and the
//! reference window, never a clock.
//!
//! In math: the plant integrates `M(q) q'' + C(q, q') q' + G(q) = τ - τ_f(q')`
//! with `τ = sat(τ_k)` held over `[kT, (k+1)T)` (sample and hold), and the
//! main metric is the exact contour error of every sample,
//! `e_c(k) = min_s |p(q(kT)) - c(s)|` over the whole path `c`, with its RMS
//! `sqrt(Σ e_c² / K)` and maximum, over the run and after the settling
//! window.
//!
//! # Example
//!
//! A closed loop on the paper's arm: the reference of a circle by inverse
//! kinematics, a computed-torque law written here against the
//! [`cesmpc_control::Controller`] trait, the RK4 plant, and the metrics of
//! the run: after the first second the exact contour error stays below
//! 0.1 mm.
//!
//! ```
//! use cesmpc_contour::{PlanarPath, Timing, Trajectory};
//! use cesmpc_control::{Controller, ControllerError, JointState, Reference, ReferenceWindow, Step};
//! use cesmpc_model::{Dynamics, Elbow, JointLimits, Plant, PlantSettings, Sensors, TwoLinkArm, TwoLinkParams, Vector};
//! use cesmpc_sim::{MetricSettings, Metrics, simulate};
//! use nalgebra::Vector2;
//!
//! /// τ = M (q_r'' + 300 e + 20 e') + C q' + G, e = q_r - q.
//! struct Ctc(TwoLinkArm);
//! impl Controller<2, 2> for Ctc {
//!     fn name(&self) -> &str {
//!         "ctc"
//!     }
//!     fn step(&mut self, _: usize, s: &JointState<2>, w: &ReferenceWindow<'_, 2, 2>) -> Result<Step<2>, ControllerError> {
//!         let r = w.current();
//!         let v = r.qdd + (r.q - s.q) * 300.0 + (r.qd - s.qd) * 20.0;
//!         Ok(Step::torque(self.0.inverse_dynamics(&s.q, &s.qd, &v)))
//!     }
//! }
//!
//! let arm = TwoLinkArm::new(TwoLinkParams { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8 })?;
//! let circle = PlanarPath::Circle { center: Vector2::new(0.25, 0.05), radius: 0.1, start_angle: 0.0 };
//! let trajectory = Trajectory { path: circle, timing: Timing::Cruise { ramp: 0.5, rate: 0.2 } };
//! let (period, steps) = (0.002, 1000); // 2 s
//! let reference = Reference::from_inverse_kinematics(
//!     &trajectory,
//!     &arm,
//!     |p| arm.inverse_kinematics(p, Elbow::Positive),
//!     |q| arm.singularity_measure(q),
//!     0.01,
//!     period,
//!     steps + 1,
//! )?;
//! let settings = PlantSettings::new(period, 10, Vector::<2>::new(10.0, 1.0));
//! let start = reference.at(0);
//! let mut plant = Plant::new(arm, settings, start.q + Vector2::new(0.03, -0.03), start.qd)?;
//! let log = simulate(&mut plant, &mut Ctc(arm), &reference, steps);
//! let settle = MetricSettings { settling_window: 1.0, contour_tolerance: 1e-3, path_resolution: 1000 };
//! let limits = JointLimits::torque_only(Vector::<2>::new(10.0, 1.0));
//! let metrics = Metrics::evaluate(&log, &reference, &circle, Some(&limits), &settle);
//! assert!(metrics.limit_use.is_some_and(|u| u.within()));
//! assert!(metrics.completed && metrics.contour_max_settled < 1e-4, "{}", metrics.contour_max_settled);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod engine;
mod faults;
mod log;
mod metrics;
mod statistics;

pub use engine::{LogRow, Outcome, RunLog, simulate, simulate_with_faults};
pub use faults::{FailingSteps, Fault, FaultKind, FaultSummary, torque_limit_at};
pub use log::{ColumnFormat, LogColumn, log_columns, write_csv};
pub use metrics::{LimitUse, MetricSettings, Metrics, Range, format_metric, metric_columns};
pub use statistics::{StepTimeTails, quantile, quantile_sorted};
