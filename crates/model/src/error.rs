use thiserror::Error;

/// Errors of the model crate: bad parameters and numerical breakdown.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A physical or numerical parameter is out of its valid range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name, as a user would write it.
        name: String,
        /// The offending value.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// The mass matrix is not positive definite at this configuration.
    #[error("mass matrix is not positive definite at q = {q:?}")]
    SingularMassMatrix {
        /// Joint positions in rad.
        q: Vec<f64>,
    },
    /// A task-space point is outside the reachable workspace.
    #[error(
        "point ({x:.4}, {y:.4}) m is out of reach: distance {distance:.4} m from the base, reachable {min_reach:.4}..{max_reach:.4} m"
    )]
    Unreachable {
        /// x in m.
        x: f64,
        /// y in m.
        y: f64,
        /// distance from the base in m.
        distance: f64,
        /// innermost reachable distance in m.
        min_reach: f64,
        /// outermost reachable distance in m.
        max_reach: f64,
    },
    /// The simulated state became non-finite (diverged).
    #[error("plant state became non-finite (diverged)")]
    NonFiniteState,
    /// A torque command contains NaN or infinity.
    #[error("torque command is not finite: {tau:?}")]
    NonFiniteTorque {
        /// The command in N m.
        tau: Vec<f64>,
    },
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ModelError::InvalidParameter { name: name.to_owned(), value, reason: "must be finite and > 0" })
    }
}

/// Checks that `value` is finite and non-negative.
pub(crate) fn non_negative(name: &str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ModelError::InvalidParameter { name: name.to_owned(), value, reason: "must be finite and >= 0" })
    }
}
