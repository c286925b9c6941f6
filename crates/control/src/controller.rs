use cesmpc_model::{InvalidParameter, ModelError, Vector};
use thiserror::Error;

use crate::report::{ReportFields, StepReport};
use crate::window::ReferenceWindow;

/// The measured joint state a controller sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState<const N: usize> {
    /// Joint positions, rad.
    pub q: Vector<N>,
    /// Joint velocities, rad/s.
    pub qd: Vector<N>,
}

impl<const N: usize> JointState<N> {
    /// Checks that every value is finite.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the first non-finite entry.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        for (name, v) in [("state.q", &self.q), ("state.qd", &self.qd)] {
            if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                return Err(InvalidParameter::new(format!("{name}[{j}]"), v[j], "must be finite"));
            }
        }
        Ok(())
    }
}

/// The result of one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step<const N: usize> {
    /// Torque command, N m (within the controller's limits where it has any).
    pub torque: Vector<N>,
    /// What the controller reports of the step.
    pub report: StepReport,
}

impl<const N: usize> Step<N> {
    /// A torque with an empty report.
    pub fn torque(torque: Vector<N>) -> Self {
        Self { torque, report: StepReport::default() }
    }
}

/// The numerical breakdown behind [`ControllerError::Numerical`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum Breakdown {
    /// `J Jᵀ` is singular at the measured state and the damping of `J⁺` is
    /// zero.
    #[error("J Jᵀ is singular: set a positive damping")]
    SingularJacobian,
    /// The model's mass matrix is not positive definite at the state.
    #[error("mass matrix not positive definite")]
    MassMatrix,
    /// A controller's own Hessian (e.g. MPC-\[33\]'s `P̄`) is not positive
    /// definite.
    #[error("{0} not positive definite")]
    Hessian(&'static str),
    /// No law at all: [`crate::HoldTorque`], the guard's "hold the last
    /// torque".
    #[error("no backup law")]
    NoLaw,
    /// A failure injected on purpose at step `step` (fault injection in a
    /// simulation or a test).
    #[error("injected solver failure at step {step}")]
    Injected {
        /// The failed step.
        step: usize,
    },
}

/// A controller could not produce a torque.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ControllerError {
    /// An input (state or reference window) is invalid.
    #[error(transparent)]
    InvalidInput(#[from] InvalidParameter),
    /// The controller's model broke down.
    #[error("model error")]
    Model(#[from] ModelError),
    /// A numerical breakdown inside the controller.
    #[error("numerical breakdown")]
    Numerical(#[source] Breakdown),
    /// The controller cannot do what was asked (e.g. take a disturbance
    /// estimate).
    #[error("not supported by this controller: {0}")]
    Unsupported(&'static str),
}

/// A discrete-time joint-torque controller, called once per sampling period
/// `T` by the user's loop or the simulator.
///
/// `N` is the number of joints, `D` the task-space dimension of the path
/// (`N >= D` for a redundant arm). A step reads the measured state and a
/// window of the reference starting at the current instant; it never
/// allocates in this workspace's controllers once they are built.
pub trait Controller<const N: usize, const D: usize> {
    /// Name shown in tables, figures and file names.
    fn name(&self) -> &str;

    /// Which parts of the [`StepReport`] this controller fills.
    fn report_fields(&self) -> ReportFields {
        ReportFields::NONE
    }

    /// Number of reference samples a step reads (`Z + 1` for horizon `Z`);
    /// a shorter window is an error of the step unless it holds its last
    /// sample explicitly ([`ReferenceWindow::require`]).
    fn window_len(&self) -> usize {
        1
    }

    /// Adopts new torque limits (N m, e.g. a drive that derates), from the
    /// next step on. Controllers that plan with limits replan within them;
    /// the default ignores them (a controller without limits).
    ///
    /// # Errors
    /// [`ControllerError::InvalidInput`] for a limit that is not finite and
    /// positive.
    fn set_torque_limit(&mut self, limit: &Vector<N>) -> Result<(), ControllerError> {
        let _ = limit;
        Ok(())
    }

    /// Adopts an estimate of the input disturbance torque `τ_d` (N m), the
    /// torque that acts on the arm beside the command, `M q'' + C q' + G =
    /// τ + τ_d` (unmodelled friction, payload, mismatch), from the next step
    /// on. A controller that supports it plans with `τ_d` as a known input:
    /// offset-free control with an estimator ([`crate::Estimated`]).
    ///
    /// # Errors
    /// [`ControllerError::Unsupported`] by default;
    /// [`ControllerError::InvalidInput`] for a non-finite entry.
    fn set_disturbance(&mut self, torque: &Vector<N>) -> Result<(), ControllerError> {
        let _ = torque;
        Err(ControllerError::Unsupported("a disturbance torque estimate"))
    }

    /// Pays the first step's cold cost before the loop starts: a
    /// controller that plans solves at `state` (the state the loop starts
    /// from) and `window` (the first step's) without its per-step budget,
    /// and keeps the answer as the warm start of its first step; nothing
    /// else changes (the next step is still the first, and nothing is
    /// applied). The default does nothing. Call it after construction, out
    /// of the loop's period; an error here is the first step's error too.
    ///
    /// # Errors
    /// As [`Controller::step`].
    fn prepare(&mut self, state: &JointState<N>, window: &ReferenceWindow<'_, N, D>) -> Result<(), ControllerError> {
        let _ = (state, window);
        Ok(())
    }

    /// Torque command for sample `k` (time `k T`) from the measured state
    /// and the reference window (`window.sample(0)` at `k T`).
    ///
    /// # Errors
    /// [`ControllerError`] when no torque can be computed;
    /// [`ControllerError::InvalidInput`] for a window shorter than
    /// [`Controller::window_len`] without the hold policy.
    fn step(
        &mut self,
        k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError>;
}

/// Inside a wrapper's `impl Controller<N, D>` (its const parameters named
/// `N` and `D`), the listed methods of [`Controller`], passed on unchanged
/// to the controller in the field `inner`: any of `name`, `report_fields`,
/// `window_len`, `set_torque_limit`, `set_disturbance` and `prepare`. The
/// wrapper writes only what it changes, and a method that it should pass
/// on cannot fall back to the trait's default by omission.
///
/// ```
/// use cesmpc_control::{Controller, ControllerError, JointState, ReferenceWindow, Step};
///
/// /// Counts the steps of the controller it wraps.
/// struct Counted<C> {
///     inner: C,
///     steps: usize,
/// }
///
/// impl<C: Controller<N, D>, const N: usize, const D: usize> Controller<N, D> for Counted<C> {
///     cesmpc_control::forward_controller!(inner: name, report_fields, window_len, set_torque_limit, set_disturbance, prepare);
///
///     fn step(
///         &mut self,
///         k: usize,
///         state: &JointState<N>,
///         window: &ReferenceWindow<'_, N, D>,
///     ) -> Result<Step<N>, ControllerError> {
///         self.steps += 1;
///         self.inner.step(k, state, window)
///     }
/// }
/// ```
#[macro_export]
macro_rules! forward_controller {
    ($inner:ident: $($method:ident),+ $(,)?) => {
        $($crate::forward_controller!(@one $inner $method);)+
    };
    (@one $inner:ident name) => {
        fn name(&self) -> &str {
            self.$inner.name()
        }
    };
    (@one $inner:ident report_fields) => {
        fn report_fields(&self) -> $crate::ReportFields {
            self.$inner.report_fields()
        }
    };
    (@one $inner:ident window_len) => {
        fn window_len(&self) -> usize {
            self.$inner.window_len()
        }
    };
    (@one $inner:ident set_torque_limit) => {
        fn set_torque_limit(&mut self, limit: &$crate::__Vector<N>) -> Result<(), $crate::ControllerError> {
            self.$inner.set_torque_limit(limit)
        }
    };
    (@one $inner:ident set_disturbance) => {
        fn set_disturbance(&mut self, torque: &$crate::__Vector<N>) -> Result<(), $crate::ControllerError> {
            self.$inner.set_disturbance(torque)
        }
    };
    (@one $inner:ident prepare) => {
        fn prepare(
            &mut self,
            state: &$crate::JointState<N>,
            window: &$crate::ReferenceWindow<'_, N, D>,
        ) -> Result<(), $crate::ControllerError> {
            self.$inner.prepare(state, window)
        }
    };
}

/// A boxed controller is a controller (e.g. to wrap one chosen at run time
/// in a [`crate::Guarded`]).
impl<C: Controller<N, D> + ?Sized, const N: usize, const D: usize> Controller<N, D> for Box<C> {
    fn name(&self) -> &str {
        (**self).name()
    }

    fn report_fields(&self) -> ReportFields {
        (**self).report_fields()
    }

    fn window_len(&self) -> usize {
        (**self).window_len()
    }

    fn set_torque_limit(&mut self, limit: &Vector<N>) -> Result<(), ControllerError> {
        (**self).set_torque_limit(limit)
    }

    fn set_disturbance(&mut self, torque: &Vector<N>) -> Result<(), ControllerError> {
        (**self).set_disturbance(torque)
    }

    fn prepare(&mut self, state: &JointState<N>, window: &ReferenceWindow<'_, N, D>) -> Result<(), ControllerError> {
        (**self).prepare(state, window)
    }

    fn step(
        &mut self,
        k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError> {
        (**self).step(k, state, window)
    }
}
