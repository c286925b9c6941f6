//! `[arm]` resolved: the two-link arm's parameters, or a URDF file's chain
//! read once with the settings of its inverse kinematics.

use std::sync::Arc;

use cesmpc_model::{Elbow, TwoLinkParams};
use cesmpc_urdf::UrdfChain;

use crate::error::ScenarioError;
use crate::spec::{ArmSpec, PerJoint};

/// `[arm]` resolved: the paper's two-link arm, or the URDF chain (with the
/// arm's `gravity`) for `model = "urdf"`. A scenario reads the file once,
/// when it is loaded; the scenarios derived from it (a sweep's points)
/// share the chain ([`crate::Scenario::from_table_reusing`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ResolvedArm {
    /// `model = "two-link"`.
    TwoLink {
        /// Masses, lengths and gravity (checked when the model is made).
        params: TwoLinkParams,
        /// The inverse kinematics' branch.
        elbow: Elbow,
    },
    /// `model = "urdf"`: the chain from `base` to `tip` of `file`.
    Urdf {
        /// The file, base and tip link it was read from.
        key: (String, String, String),
        /// The chain, with the arm's gravity.
        chain: Arc<UrdfChain>,
        /// Where the inverse kinematics starts, and the posture's rest, rad.
        initial: PerJoint,
        /// Gain of the posture term, 1/s.
        posture_gain: f64,
    },
}

impl ResolvedArm {
    /// Reads the files of `arm`, or takes them from `known` when it read the
    /// same file, base and tip (only the gravity may differ).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] at `arm.gravity` for a gravity that is not
    /// finite or beyond 1e6 m/s²; [`ScenarioError::Build`] at `arm.file`
    /// when the file cannot be read or the chain is refused.
    pub(crate) fn read(arm: &ArmSpec, known: Option<&ResolvedArm>) -> Result<Self, ScenarioError> {
        let (file, base, tip, gravity, initial, posture_gain) = match arm {
            ArmSpec::TwoLink { m1, m2, l1, l2, g, elbow } => {
                let params = TwoLinkParams { m1: *m1, m2: *m2, l1: *l1, l2: *l2, g: *g };
                return Ok(Self::TwoLink { params, elbow: *elbow });
            }
            ArmSpec::Urdf { file, base, tip, gravity, initial, posture_gain } => {
                (file, base, tip, gravity, initial, *posture_gain)
            }
        };
        if let Some(g) = gravity.iter().find(|g| !(g.is_finite() && g.abs() <= cesmpc_urdf::MAX_MAGNITUDE)) {
            return Err(ScenarioError::invalid("arm.gravity", *g, "must be finite and within 1e6 m/s²"));
        }
        let key = (file.clone(), base.clone(), tip.clone());
        let gravity = nalgebra::Vector3::from(*gravity);
        let chain = match known {
            Some(Self::Urdf { key: k, chain, .. }) if *k == key => {
                if chain.description.gravity == gravity {
                    chain.clone()
                } else {
                    let mut chain = UrdfChain::clone(chain);
                    chain.description.gravity = gravity;
                    Arc::new(chain)
                }
            }
            _ => {
                let mut chain = cesmpc_urdf::read_chain(std::path::Path::new(file), base, tip)
                    .map_err(|e| ScenarioError::build_at("arm.file", e))?;
                chain.description.gravity = gravity;
                Arc::new(chain)
            }
        };
        Ok(Self::Urdf { key, chain, initial: initial.clone(), posture_gain })
    }

    /// The URDF chain, or `None` for the two-link arm.
    pub fn chain(&self) -> Option<&UrdfChain> {
        match self {
            Self::TwoLink { .. } => None,
            Self::Urdf { chain, .. } => Some(chain),
        }
    }

    /// Number of joints of the arm.
    pub fn joints(&self) -> usize {
        self.chain().map_or(2, |c| c.joint_names.len())
    }
}
