//! Why values given through slices (the erased controller, plant and
//! robot: what Python and C call) are refused, as data.

use cesmpc_model::InvalidParameter;
use thiserror::Error;

/// Bad input to an erased controller, plant or robot.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum InputError {
    /// A slice of joint values does not hold one value per joint.
    #[error("{what} has {len} entries; the arm has {joints} joints")]
    JointCount {
        /// The slice, e.g. `q`.
        what: &'static str,
        /// Its length.
        len: usize,
        /// The arm's joints.
        joints: usize,
    },
    /// A joint value is NaN or infinite.
    #[error("{what} must be finite (got {value})")]
    NotFinite {
        /// The slice, e.g. `q`.
        what: &'static str,
        /// The first value that is not finite.
        value: f64,
    },
    /// A given reference window has no samples.
    #[error("the window needs at least one sample")]
    EmptyWindow,
    /// A slice of a given window is not `rows x columns` values.
    #[error("window {what} has {len} values; it needs {rows} x {columns}")]
    WindowShape {
        /// The slice, e.g. `qd`.
        what: &'static str,
        /// Its length.
        len: usize,
        /// The window's samples.
        rows: usize,
        /// Values per sample (`N` or `D`).
        columns: usize,
    },
    /// A controller without a reference of its own was stepped without a
    /// window.
    #[error("a controller built without a scenario has no reference of its own: give `window`")]
    NoReference,
    /// The sample index is past the controller's own reference.
    #[error("sample {sample} is past the reference's {samples} samples")]
    PastReference {
        /// The sample asked for.
        sample: usize,
        /// The reference's samples.
        samples: usize,
    },
    /// A value the controller refuses as input (e.g. a non-finite
    /// reading, a window sample that is not finite).
    #[error(transparent)]
    Refused(#[from] InvalidParameter),
}

/// The first of `slices` (its name and length) that does not hold one
/// value per joint of an `N`-joint arm: the erased controller's, plant's
/// and robot's one check of their slices.
pub(crate) fn joint_lengths<const N: usize>(slices: &[(&'static str, usize)]) -> Result<(), InputError> {
    match slices.iter().find(|(_, len)| *len != N) {
        Some(&(what, len)) => Err(InputError::JointCount { what, len, joints: N }),
        None => Ok(()),
    }
}
