//! The registry of controller kinds. A kind is a module with its table (the
//! keys of `[controller.<name>]` beside `kind`) and how that table resolves
//! to a law for an arm of `N` joints ([`ControllerKind`]); the list at the
//! end of this file is the one place the kinds are named. From it come the
//! schema's [`ControllerSpec`] (one variant per kind, chosen by `kind`) and
//! the resolved [`Law`] a setup keeps.

use cesmpc_control::Controller;
use cesmpc_model::{InvalidParameter, JointLimits, PlantSettings, Vector};
use cesmpc_mpc::DualMode;
use serde::Deserialize;

use crate::FieldPath;
use crate::config::{BoxedController, TerminalRequest};
use crate::error::{BuildError, ScenarioError, field_error};
use crate::robot::Robot;
use crate::settings::per_joint;
use crate::spec::{EstimatorSpec, PerJoint};

/// A controller kind: the table deserialized from `[controller.<name>]`
/// and its resolution for an arm of `N` joints.
pub(crate) trait ControllerKind {
    /// The law the table resolves to.
    type Law<const N: usize>: KindLaw<N>;

    /// Resolves the table for the arm: every value converted and checked by
    /// the owning library's validation, with the terminal set the law needs
    /// designed, if any.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the field.
    fn resolve<const N: usize>(&self, arm: &KindContext<'_, N>) -> Result<Resolved<Self::Law<N>, N>, ScenarioError>;

    /// The table's `estimator`, if the kind has one.
    fn estimator(&self) -> Option<&EstimatorSpec> {
        None
    }

    /// The prediction horizon, samples (0 for a law that does not predict).
    fn horizon(&self) -> usize {
        0
    }

    /// The per-step QP iteration budget and deadline (s), if it has them.
    fn budget(&self) -> (Option<usize>, Option<f64>) {
        (None, None)
    }
}

/// A resolved law and the terminal set it needs designed, if any.
pub(crate) type Resolved<L, const N: usize> = (L, Option<TerminalRequest<N>>);

/// A law resolved for `N` joints, ready to be made on any robot model.
pub(crate) trait KindLaw<const N: usize>: std::fmt::Debug + Clone {
    /// The controller `name` on the controllers' `model` of the arm.
    ///
    /// # Errors
    /// [`BuildError`] when a part refuses (a numerical breakdown: the
    /// parameters were checked when resolved).
    fn instantiate<R: Robot<N, D>, const D: usize>(
        &self,
        name: &str,
        model: &R,
    ) -> Result<BoxedController<N, D>, BuildError>;

    /// The position and speed limits the law keeps (its terminal set is
    /// designed inside them), if any.
    fn kept_limits(&self) -> Option<&JointLimits<N>> {
        None
    }

    /// Gives the law its designed terminal set (only a law that asked for
    /// one in [`ControllerKind::resolve`] is given one).
    fn set_terminal(&mut self, _set: DualMode) {}
}

/// What a controller table resolves against.
pub(crate) struct KindContext<'a, const N: usize> {
    /// Where the table's fields are (`controller.<name>`), for errors.
    pub(crate) table: &'a FieldPath,
    /// The plant's settings: the period, torque limits and sensors.
    pub(crate) plant: &'a PlantSettings<N>,
    /// The arm's limits tightened by `[limits]`'s margins, which the
    /// predictive controllers keep.
    pub(crate) limits: &'a JointLimits<N>,
}

impl<const N: usize> KindContext<'_, N> {
    /// The per-joint value of the table's key `key`.
    pub(crate) fn per_joint(&self, key: &str, value: &PerJoint) -> Result<Vector<N>, ScenarioError> {
        per_joint::<N>(self.table.key(key), value)
    }

    /// A library's refusal of the table's values, at the field it names.
    pub(crate) fn refused(&self, e: InvalidParameter) -> ScenarioError {
        field_error(self.table, e)
    }
}

/// A controller shown under the scenario's name for it.
pub(crate) struct Named<C> {
    name: String,
    inner: C,
}

impl<C> Named<C> {
    /// `inner`, named `name`.
    pub(crate) fn new(name: &str, inner: C) -> Self {
        Self { name: name.to_owned(), inner }
    }
}

impl<C: Controller<N, D>, const N: usize, const D: usize> Controller<N, D> for Named<C> {
    cesmpc_control::forward_controller!(inner: report_fields, window_len, set_torque_limit, set_disturbance, prepare);

    fn name(&self) -> &str {
        &self.name
    }
    fn step(
        &mut self,
        k: usize,
        state: &cesmpc_control::JointState<N>,
        window: &cesmpc_control::ReferenceWindow<'_, N, D>,
    ) -> Result<cesmpc_control::Step<N>, cesmpc_control::ControllerError> {
        self.inner.step(k, state, window)
    }
}

/// The schema's [`ControllerSpec`], the resolved [`Law`] and their
/// dispatch, from the list of kinds: per module, each kind's name (the
/// value of `kind`, with the kind's `cfg` if any), its variant and its
/// table's type.
macro_rules! registry {
    ($($module:ident: $($(#[doc = $doc:expr])* $(#[cfg($when:meta)])? $name:literal => $variant:ident($spec:ident)),+;)*) => {
        $(mod $module; $($(#[cfg($when)])? pub use $module::$spec;)+)*

        /// One controller, chosen by `kind`.
        #[derive(Debug, Clone, PartialEq, Deserialize)]
        #[serde(tag = "kind")]
        pub enum ControllerSpec {
            $($($(#[cfg($when)])? $(#[doc = $doc])* #[serde(rename = $name)] $variant($spec),)+)*
        }

        /// A resolved controller table's law.
        #[derive(Debug, Clone)]
        pub(crate) enum Law<const N: usize> {
            $($($(#[cfg($when)])? $variant(<$spec as ControllerKind>::Law<N>),)+)*
        }

        impl ControllerSpec {
            /// The kind's name, the value of `kind`.
            pub fn kind(&self) -> &'static str {
                match self { $($($(#[cfg($when)])? Self::$variant(_) => $name,)+)* }
            }

            /// The table's `estimator`, if the kind has one.
            pub fn estimator(&self) -> Option<&EstimatorSpec> {
                match self { $($($(#[cfg($when)])? Self::$variant(s) => s.estimator(),)+)* }
            }

            /// The prediction horizon, samples (0 for a law that does not
            /// predict).
            pub fn horizon(&self) -> usize {
                match self { $($($(#[cfg($when)])? Self::$variant(s) => s.horizon(),)+)* }
            }

            /// The controller's per-step QP iteration budget and deadline
            /// (s), if it has them.
            pub fn budget(&self) -> (Option<usize>, Option<f64>) {
                match self { $($($(#[cfg($when)])? Self::$variant(s) => s.budget(),)+)* }
            }

            /// [`ControllerKind::resolve`] of the table's kind.
            pub(crate) fn resolve<const N: usize>(
                &self,
                arm: &KindContext<'_, N>,
            ) -> Result<Resolved<Law<N>, N>, ScenarioError> {
                match self {
                    $($($(#[cfg($when)])? Self::$variant(s) => s.resolve(arm).map(|(law, t)| (Law::$variant(law), t)),)+)*
                }
            }
        }

        impl<const N: usize> KindLaw<N> for Law<N> {
            fn instantiate<R: Robot<N, D>, const D: usize>(
                &self,
                name: &str,
                model: &R,
            ) -> Result<BoxedController<N, D>, BuildError> {
                match self { $($($(#[cfg($when)])? Self::$variant(law) => KindLaw::<N>::instantiate(law, name, model),)+)* }
            }

            fn kept_limits(&self) -> Option<&JointLimits<N>> {
                match self { $($($(#[cfg($when)])? Self::$variant(law) => KindLaw::<N>::kept_limits(law),)+)* }
            }

            fn set_terminal(&mut self, set: DualMode) {
                match self { $($($(#[cfg($when)])? Self::$variant(law) => KindLaw::<N>::set_terminal(law, set),)+)* }
            }
        }
    };
}

registry! {
    ctc:
        /// Computed-torque control.
        "ctc" => Ctc(CtcSpec);
    mpc33:
        /// The law of \[33\] as printed.
        "mpc33-printed" => Mpc33Printed(Mpc33PrintedSpec),
        /// The exact one-step minimiser of the law of \[33\].
        "mpc33-one-step" => Mpc33OneStep(Mpc33OneStepSpec);
    predictive:
        /// CES-MPC: the condensed MPC tracking the corrected reference of
        /// eq. (13).
        "ces-mpc" => CesMpc(CesMpcSpec),
        /// The same condensed MPC with λ = 0 (tracks x_r).
        "mpc" => Mpc(MpcSpec);
    // A kind of this crate's tests only (its module is empty otherwise):
    // that a kind is its module and its line here is checked on every test
    // run.
    scratch:
        /// A constant torque.
        #[cfg(test)]
        "scratch-constant" => ScratchConstant(ScratchConstantSpec);
}
