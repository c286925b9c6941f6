use cesmpc_model::ModelError;
use thiserror::Error;

/// Errors of the simulation crate.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SimError {
    /// A setting is out of its valid range.
    #[error("invalid setting `{name}` = {value}: {reason}")]
    InvalidSetting {
        /// Setting name.
        name: String,
        /// Offending value.
        value: f64,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// The desired path leaves the reachable workspace.
    #[error("the desired path leaves the reachable workspace at t = {t:.4} s: {source}")]
    Unreachable {
        /// Time of the first unreachable sample, s.
        t: f64,
        /// The kinematic failure.
        source: ModelError,
    },
    /// The desired path comes too close to a kinematic singularity.
    #[error(
        "the desired path comes within the singularity margin at t = {t:.4} s: singularity measure {measure:.4} < margin {margin}"
    )]
    NearSingularity {
        /// Time of the worst sample, s.
        t: f64,
        /// The smallest singularity measure along the path (|sin q2| for the two-link arm).
        measure: f64,
        /// The configured margin.
        margin: f64,
    },
    /// The model broke down (e.g. a singular Jacobian).
    #[error("model error: {0}")]
    Model(#[from] ModelError),
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &str, value: f64) -> Result<f64, SimError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(SimError::InvalidSetting { name: name.to_owned(), value, reason: "must be finite and > 0" })
    }
}
