use thiserror::Error;

/// An error and its causes as one line: each message of the
/// [`std::error::Error::source`] chain, joined by `": "`, as anyhow's
/// `{:#}` prints it.
///
/// The workspace's errors follow one convention: an error that wraps
/// another keeps it as its `source` and does not repeat its message, so this
/// (or `{:#}`) is how a user reads the whole of one.
///
/// ```
/// use cesmpc_model::{ErrorChain, InvalidParameter, ModelError};
///
/// let e = ModelError::from(InvalidParameter::new("m1", -1.0, "must be > 0"));
/// assert_eq!(ErrorChain(&e).to_string(), "invalid parameter `m1` = -1: must be > 0");
/// ```
#[derive(Debug, Clone, Copy)]
pub struct ErrorChain<'a>(pub &'a (dyn std::error::Error + 'static));

impl std::fmt::Display for ErrorChain<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)?;
        let mut cause = self.0.source();
        while let Some(e) = cause {
            write!(f, ": {e}")?;
            cause = e.source();
        }
        Ok(())
    }
}

/// A parameter, setting or dimension out of its valid range.
///
/// The one such error of the workspace: every crate's error type wraps it
/// (`#[from]`), so a caller can match on it at any layer and always gets the
/// name as a user would write it, the offending value and the reason.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("invalid parameter `{name}` = {value}: {reason}")]
pub struct InvalidParameter {
    /// Parameter name, as a user would write it (e.g. `torque_limit[1]`).
    pub name: String,
    /// The offending value (a count or a size as a number for dimensions).
    pub value: f64,
    /// Why it is invalid.
    pub reason: &'static str,
}

impl InvalidParameter {
    /// The error for `name` = `value`.
    pub fn new(name: impl Into<String>, value: f64, reason: &'static str) -> Self {
        Self { name: name.into(), value, reason }
    }

    /// `value` if it is finite and strictly positive.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming `name` otherwise.
    pub fn positive(name: &str, value: f64) -> Result<f64, Self> {
        if value.is_finite() && value > 0.0 { Ok(value) } else { Err(Self::new(name, value, "must be finite and > 0")) }
    }

    /// Every entry of `values` finite and strictly positive; the first that
    /// is not is named `name[j]`.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the first bad entry.
    pub fn positive_each(name: &str, values: &[f64]) -> Result<(), Self> {
        for (j, &v) in values.iter().enumerate() {
            Self::positive(&format!("{name}[{j}]"), v)?;
        }
        Ok(())
    }

    /// Every entry of `values` finite; the first that is not is named
    /// `name[j]`. Allocates only for the error.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the first non-finite entry.
    pub fn finite_each(name: &str, values: &[f64]) -> Result<(), Self> {
        match values.iter().position(|v| !v.is_finite()) {
            Some(j) => Err(Self::new(format!("{name}[{j}]"), values[j], "must be finite")),
            None => Ok(()),
        }
    }

    /// `value` if it is finite and non-negative.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming `name` otherwise.
    pub fn non_negative(name: &str, value: f64) -> Result<f64, Self> {
        if value.is_finite() && value >= 0.0 {
            Ok(value)
        } else {
            Err(Self::new(name, value, "must be finite and >= 0"))
        }
    }
}

/// Errors of the model crate: bad parameters and numerical breakdown.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A physical or numerical parameter is out of its valid range.
    #[error(transparent)]
    InvalidParameter(#[from] InvalidParameter),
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
    Ok(InvalidParameter::positive(name, value)?)
}

/// Checks that `value` is finite and non-negative.
pub(crate) fn non_negative(name: &str, value: f64) -> Result<f64, ModelError> {
    Ok(InvalidParameter::non_negative(name, value)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Error)]
    #[error("outer")]
    struct Outer(#[source] Middle);

    #[derive(Debug, Error)]
    #[error("middle")]
    struct Middle(#[source] InvalidParameter);

    /// Every message of the chain, outermost first, each once.
    #[test]
    fn a_chain_prints_every_cause_once_outermost_first() {
        let e = Outer(Middle(InvalidParameter::new("k", 2.0, "must be < 1")));
        assert_eq!(ErrorChain(&e).to_string(), "outer: middle: invalid parameter `k` = 2: must be < 1");
    }
}
