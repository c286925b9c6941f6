//! `model = "scratch-paper"`, a family of the tests only: the paper's arm
//! with its parameters built in. Its module and its line in the registry
//! are all a family needs, which the test below checks from a scenario's
//! text to its runs.
#![cfg(test)]

use cesmpc_model::{Elbow, Plane, TwoLinkParams};
use serde::Deserialize;

use super::{ArmFamily, ArmVisitor, ResolvedFamily, TwoLink, TwoLinkSpec};
use crate::error::ScenarioError;
use crate::settings::ArmLimits;
use crate::spec::{MismatchSpec, PathSpec};

/// `[arm]` of `model = "scratch-paper"`: no keys.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScratchPaperSpec {}

/// The paper's arm, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct ScratchPaper(TwoLink);

/// The paper's arm as a two-link table.
fn paper() -> TwoLinkSpec {
    TwoLinkSpec { m1: 1.0, m2: 0.25, l1: 0.2, l2: 0.2, g: 9.8, elbow: Elbow::default() }
}

impl ArmFamily for ScratchPaperSpec {
    type Resolved = ScratchPaper;

    fn read(&self, _: Option<&ScratchPaper>) -> Result<ScratchPaper, ScenarioError> {
        let TwoLinkSpec { m1, m2, l1, l2, g, elbow } = paper();
        Ok(ScratchPaper(TwoLink { params: TwoLinkParams { m1, m2, l1, l2, g }, elbow }))
    }

    fn check(&self, path: &PathSpec, mismatch: &MismatchSpec, n: usize) -> Result<(), ScenarioError> {
        paper().check(path, mismatch, n)
    }
}

impl ResolvedFamily for ScratchPaper {
    fn joints(&self) -> usize {
        self.0.joints()
    }

    fn limits(&self) -> ArmLimits {
        self.0.limits()
    }

    fn joint_names(&self) -> Vec<String> {
        self.0.joint_names()
    }

    fn visit<V: ArmVisitor>(
        &self,
        plane: impl FnOnce() -> Result<Plane, ScenarioError>,
        visitor: V,
    ) -> Result<V::Output, ScenarioError> {
        self.0.visit(plane, visitor)
    }
}

#[cfg(test)]
mod tests {
    use crate::Scenario;

    /// The library's example scenario with `arm` as its `[arm]`.
    fn scenario(arm: &str) -> Result<Scenario, crate::ScenarioError> {
        let text = format!(
            "name = \"scratch\"\n[arm]\n{arm}\n[plant]\ntorque_limit = [10.0, 1.0]\n\
             [path]\nshape = \"circle\"\ncenter = [0.25, 0.05]\nradius = 0.1\n[timing]\nramp = 0.5\nperiod = 5.0\n\
             [run]\nsample_period = 0.002\nduration = 0.2\ninitial_error = [0.03, -0.03]\n\
             [controller.ctc]\nkp = 300\nkd = 20\n[controller.ces-mpc]\nmode = \"single\"\n"
        );
        Scenario::from_toml(&text, "scratch.toml")
    }

    /// The family is parsed from its name, checked, built and run like a
    /// shipped one: its runs are the two-link arm's with the same values,
    /// bit for bit (the step times aside).
    #[test]
    fn a_family_is_its_module_and_its_registry_line() {
        let metrics = |arm: &str| -> Vec<(String, u64)> {
            let runs = scenario(arm).unwrap().build().unwrap().run_all_metrics().unwrap();
            let values = runs.into_iter().flat_map(|(name, m)| m.into_iter().map(move |(k, v)| (format!("{name} {k}"), v)));
            values.filter(|(k, _)| !k.contains("step_time")).map(|(k, v)| (k, v.to_bits())).collect()
        };
        let scratch = metrics("model = \"scratch-paper\"");
        assert_eq!(scratch.len(), metrics("model = \"two-link\"\nm1 = 1.0\nm2 = 0.25\nl1 = 0.2\nl2 = 0.2\ng = 9.8").len());
        assert!(scratch.len() > 20, "{scratch:?}");
        assert_eq!(scratch, metrics("model = \"two-link\"\nm1 = 1.0\nm2 = 0.25\nl1 = 0.2\nl2 = 0.2\ng = 9.8"));
        assert_ne!(scratch, metrics("model = \"two-link\"\nm1 = 1.0\nm2 = 0.25\nl1 = 0.2\nl2 = 0.2\ng = 9.0"));
        let unknown = scenario("model = \"scratch-paper\"\nm1 = 1.0");
        assert!(matches!(unknown, Err(crate::ScenarioError::Parse { .. })), "{unknown:?}");
    }
}
