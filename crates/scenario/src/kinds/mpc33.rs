//! `kind = "mpc33-printed"` and `"mpc33-one-step"`: the law of \[33\]
//! ([`Mpc33`]) as printed and as its exact one-step minimiser.

use cesmpc_baselines::{Mpc33, Mpc33Variant, validate_mpc33_weights};
use cesmpc_model::Vector;
use serde::Deserialize;

use super::{ControllerKind, KindContext, KindLaw, Named, Resolved};
use crate::config::BoxedController;
use crate::error::{BuildError, ScenarioError};
use crate::robot::Robot;
use crate::spec::PerJoint;

/// `[controller.<name>]` of `kind = "mpc33-printed"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mpc33PrintedSpec {
    /// Position weight Q1.
    pub q1: PerJoint,
    /// Velocity weight Q2 (as the paper prints it).
    pub q2: PerJoint,
    /// Torque weight R.
    pub r: PerJoint,
}

/// `[controller.<name>]` of `kind = "mpc33-one-step"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mpc33OneStepSpec {
    /// Position weight Q1.
    pub q1: PerJoint,
    /// Velocity weight Q2 (as the paper prints it).
    pub q2: PerJoint,
    /// Torque weight R.
    pub r: PerJoint,
}

/// The law of \[33\] in one of its variants, with its weights and the
/// sampling period (s).
#[derive(Debug, Clone)]
pub(crate) struct Mpc33Law<const N: usize> {
    variant: Mpc33Variant,
    q1: Vector<N>,
    q2: Vector<N>,
    r: Vector<N>,
    period: f64,
}

/// The law of `variant` with the weights `(q1, q2, r)` of a table.
fn resolve<const N: usize>(
    arm: &KindContext<'_, N>,
    variant: Mpc33Variant,
    (q1, q2, r): (&PerJoint, &PerJoint, &PerJoint),
) -> Result<Resolved<Mpc33Law<N>, N>, ScenarioError> {
    let (q1, q2, r) = (arm.per_joint("q1", q1)?, arm.per_joint("q2", q2)?, arm.per_joint("r", r)?);
    let period = arm.plant.period;
    validate_mpc33_weights(&q1, &q2, &r, period).map_err(|e| arm.refused(e))?;
    Ok((Mpc33Law { variant, q1, q2, r, period }, None))
}

impl ControllerKind for Mpc33PrintedSpec {
    type Law<const N: usize> = Mpc33Law<N>;

    fn resolve<const N: usize>(&self, arm: &KindContext<'_, N>) -> Result<Resolved<Mpc33Law<N>, N>, ScenarioError> {
        resolve(arm, Mpc33Variant::AsPrinted, (&self.q1, &self.q2, &self.r))
    }
}

impl ControllerKind for Mpc33OneStepSpec {
    type Law<const N: usize> = Mpc33Law<N>;

    fn resolve<const N: usize>(&self, arm: &KindContext<'_, N>) -> Result<Resolved<Mpc33Law<N>, N>, ScenarioError> {
        resolve(arm, Mpc33Variant::OneStepMinimiser, (&self.q1, &self.q2, &self.r))
    }
}

impl<const N: usize> KindLaw<N> for Mpc33Law<N> {
    fn instantiate<R: Robot<N, D>, const D: usize>(
        &self,
        name: &str,
        model: &R,
    ) -> Result<BoxedController<N, D>, BuildError> {
        let law = Mpc33::new(model.clone(), self.variant, self.q1, self.q2, self.r, self.period)?;
        Ok(Box::new(Named::new(name, law)))
    }
}
