//! `kind = "ctc"`: computed-torque control ([`ComputedTorque`]).

use cesmpc_baselines::{ComputedTorque, validate_ctc_gains};
use cesmpc_model::{JointLimits, Vector};
use serde::Deserialize;

use super::{ControllerKind, KindContext, KindLaw, Named, Resolved};
use crate::config::BoxedController;
use crate::error::{BuildError, ScenarioError};
use crate::robot::Robot;
use crate::spec::{EstimatorSpec, PerJoint, yes};

/// `[controller.<name>]` of `kind = "ctc"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CtcSpec {
    /// Stiffness Kp, 1/s².
    pub kp: PerJoint,
    /// Damping Kd, 1/s.
    pub kd: PerJoint,
    /// Clamp the commanded acceleration to what keeps the limits one
    /// period ahead ([`cesmpc_baselines::ComputedTorque::with_limits`];
    /// default true: what a user adds to CTC on a real arm).
    #[serde(default = "yes")]
    pub clamp_to_limits: bool,
    /// State estimator in front of the law (default: none).
    pub estimator: Option<EstimatorSpec>,
}

/// Gains 1/s² and 1/s, clamped to the limits over the period (s) where
/// they are given.
#[derive(Debug, Clone)]
pub(crate) struct CtcLaw<const N: usize> {
    kp: Vector<N>,
    kd: Vector<N>,
    clamp: Option<(JointLimits<N>, f64)>,
}

impl ControllerKind for CtcSpec {
    type Law<const N: usize> = CtcLaw<N>;

    fn resolve<const N: usize>(&self, arm: &KindContext<'_, N>) -> Result<Resolved<CtcLaw<N>, N>, ScenarioError> {
        let (kp, kd) = (arm.per_joint("kp", &self.kp)?, arm.per_joint("kd", &self.kd)?);
        validate_ctc_gains(&kp, &kd).map_err(|e| arm.refused(e))?;
        let clamp = (self.clamp_to_limits && arm.limits.has_state_limits()).then_some((*arm.limits, arm.plant.period));
        Ok((CtcLaw { kp, kd, clamp }, None))
    }

    fn estimator(&self) -> Option<&EstimatorSpec> {
        self.estimator.as_ref()
    }
}

impl<const N: usize> KindLaw<N> for CtcLaw<N> {
    fn instantiate<R: Robot<N, D>, const D: usize>(
        &self,
        name: &str,
        model: &R,
    ) -> Result<BoxedController<N, D>, BuildError> {
        let mut ctc = ComputedTorque::new(model.clone(), self.kp, self.kd)?;
        if let Some((limits, period)) = self.clamp {
            ctc = ctc.with_limits(limits, period)?;
        }
        Ok(Box::new(Named::new(name, ctc)))
    }
}
