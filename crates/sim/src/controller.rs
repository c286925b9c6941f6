use cesmpc_model::{ModelError, Vector};
use thiserror::Error;

use crate::reference::Reference;

/// The measured joint state a controller sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState<const N: usize> {
    /// Joint positions, rad.
    pub q: Vector<N>,
    /// Joint velocities, rad/s.
    pub qd: Vector<N>,
}

/// A controller could not produce a torque.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ControllerError {
    /// The controller's model broke down.
    #[error("model error: {0}")]
    Model(#[from] ModelError),
    /// A numerical breakdown inside the controller.
    #[error("numerical breakdown: {0}")]
    Numerical(String),
}

/// A discrete-time joint-torque controller running at the reference's
/// sampling period.
///
/// Per-step diagnostics (solver status, iterations, ...) are written into a
/// caller-provided slice, one value per name in
/// [`diagnostic_names`](Controller::diagnostic_names), so that a step needs
/// no allocation.
pub trait Controller<const N: usize, const D: usize> {
    /// Name shown in tables, figures and file names.
    fn name(&self) -> &str;

    /// Names (with units in brackets) of the per-step diagnostics.
    fn diagnostic_names(&self) -> &[&'static str] {
        &[]
    }

    /// Torque command for sample `k` (time `k T`) from the measured state.
    ///
    /// # Errors
    /// [`ControllerError`] when no torque can be computed; the run then stops
    /// with that reason.
    fn step(
        &mut self,
        k: usize,
        state: &JointState<N>,
        reference: &Reference<N, D>,
        diagnostics: &mut [f64],
    ) -> Result<Vector<N>, ControllerError>;
}
