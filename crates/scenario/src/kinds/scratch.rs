//! `kind = "scratch-constant"`, a kind of the tests only: a constant
//! torque. Its module and its line in the registry are all a kind needs,
//! which the tests below check from a scenario's text to a controller's
//! step.
#![cfg(test)]

use cesmpc_control::{Controller, ControllerError, JointState, ReferenceWindow, Step};
use cesmpc_model::Vector;
use serde::Deserialize;

use super::{ControllerKind, KindContext, KindLaw, Resolved};
use crate::config::BoxedController;
use crate::error::{BuildError, ScenarioError};
use crate::robot::Robot;
use crate::spec::PerJoint;

/// `[controller.<name>]` of `kind = "scratch-constant"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScratchConstantSpec {
    /// The torque, N m.
    torque: PerJoint,
}

/// The torque, N m, under the controller's name.
#[derive(Debug, Clone)]
pub(crate) struct Constant<const N: usize> {
    name: String,
    torque: Vector<N>,
}

impl ControllerKind for ScratchConstantSpec {
    type Law<const N: usize> = Constant<N>;

    fn resolve<const N: usize>(&self, arm: &KindContext<'_, N>) -> Result<Resolved<Constant<N>, N>, ScenarioError> {
        Ok((Constant { name: String::new(), torque: arm.per_joint("torque", &self.torque)? }, None))
    }
}

impl<const N: usize> KindLaw<N> for Constant<N> {
    fn instantiate<R: Robot<N, D>, const D: usize>(
        &self,
        name: &str,
        _: &R,
    ) -> Result<BoxedController<N, D>, BuildError> {
        Ok(Box::new(Self { name: name.to_owned(), torque: self.torque }))
    }
}

impl<const N: usize, const D: usize> Controller<N, D> for Constant<N> {
    fn name(&self) -> &str {
        &self.name
    }
    fn step(&mut self, _: usize, _: &JointState<N>, _: &ReferenceWindow<'_, N, D>) -> Result<Step<N>, ControllerError> {
        Ok(Step::torque(self.torque))
    }
}

#[cfg(test)]
mod tests {
    use crate::{Scenario, ScenarioError};

    /// The library's example scenario with `table` as its one controller.
    fn scenario(table: &str) -> Result<Scenario, ScenarioError> {
        let text = format!(
            "name = \"scratch\"\n[arm]\nmodel = \"two-link\"\nm1 = 1.0\nm2 = 0.25\nl1 = 0.2\nl2 = 0.2\ng = 9.8\n\
             [plant]\ntorque_limit = [10.0, 1.0]\n[path]\nshape = \"circle\"\ncenter = [0.25, 0.05]\nradius = 0.1\n\
             [timing]\nramp = 0.5\nperiod = 5.0\n[run]\nsample_period = 0.002\nduration = 0.1\ninitial_error = 0.0\n[controller.held]\n{table}\n"
        );
        Scenario::from_toml(&text, "scratch.toml")
    }

    /// The kind is parsed from its name, resolved at its keys, made, named
    /// and stepped like a shipped one.
    #[test]
    fn a_kind_is_its_module_and_its_registry_line() {
        let built = scenario("kind = \"scratch-constant\"\ntorque = [0.5, -0.25]").unwrap().build().unwrap();
        let mut held = built.erased_controller("held").unwrap().expect("the controller");
        assert_eq!(held.name(), "held");
        let mut torque = [0.0; 2];
        held.step(3, &[0.1, 0.2], &[0.0, 0.0], None, &mut torque).unwrap();
        assert_eq!(torque.map(f64::to_bits), [0.5f64, -0.25].map(f64::to_bits));
        let runs = built.run_all_metrics().unwrap();
        assert_eq!(runs.iter().map(|(name, _)| name.as_str()).collect::<Vec<_>>(), ["held"]);

        let wrong_length = scenario("kind = \"scratch-constant\"\ntorque = [1, 2, 3]").and_then(|s| s.build().map(drop));
        match wrong_length {
            Err(ScenarioError::Invalid { field, .. }) => assert_eq!(field.to_string(), "controller.held.torque"),
            other => panic!("expected the field controller.held.torque, got {other:?}"),
        }
        let unknown = scenario("kind = \"scratch-constant\"\ntorque = 1\nspeed = 2");
        assert!(matches!(unknown, Err(ScenarioError::Parse { .. })), "{unknown:?}");
    }
}
