//! A scenario's plant with its number of joints `N` erased, stepped with
//! slices: the project's simulation of the arm as a stand-in for the robot
//! in a binding's own loop (C, C++).

use cesmpc_model::{Dynamics, ModelError, Plant, Vector};
use thiserror::Error;

use crate::input_error::{InputError, joint_lengths};

/// Why an erased plant call did nothing.
#[derive(Debug, Error)]
pub enum ErasedPlantError {
    /// A slice of the wrong length.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The plant refused the torque (not finite) or its state diverged.
    #[error(transparent)]
    Model(ModelError),
}

/// A plant with `N` erased: the true arm of a scenario (its mismatch,
/// friction, sensors and noise), one sampling period per step.
pub trait ErasedPlant: Send {
    /// Number of joints `N`.
    fn joints(&self) -> usize;
    /// Writes the true state: `q` (rad) and `qd` (rad/s), `N` values each.
    ///
    /// # Errors
    /// [`ErasedPlantError::Input`] for slices of the wrong length.
    fn state(&self, q: &mut [f64], qd: &mut [f64]) -> Result<(), ErasedPlantError>;
    /// Writes what the sensors read at this sample (noise, quantisation,
    /// delay, as the scenario's `[plant.sensors]` and `[plant.noise]` say);
    /// call it once per sample, before the step.
    ///
    /// # Errors
    /// As [`ErasedPlant::state`].
    fn measure(&mut self, q: &mut [f64], qd: &mut [f64]) -> Result<(), ErasedPlantError>;
    /// Applies `torque` (N m, `N` values) for one sampling period, as the
    /// drives do (saturated at the torque limits), and writes the torque
    /// applied into `applied`.
    ///
    /// # Errors
    /// [`ErasedPlantError::Input`] for slices of the wrong length,
    /// [`ErasedPlantError::Model`] for a non-finite torque or a diverged
    /// state.
    fn step(&mut self, torque: &[f64], applied: &mut [f64]) -> Result<(), ErasedPlantError>;
}

/// `plant` behind the erased interface.
pub(crate) fn erase_plant<R: Dynamics<N> + Send + 'static, const N: usize>(plant: Plant<R, N>) -> Box<dyn ErasedPlant> {
    Box::new(TypedPlant(plant))
}

struct TypedPlant<R, const N: usize>(Plant<R, N>);

/// [`joint_lengths`] as a plant error.
fn lengths<const N: usize>(slices: [(&'static str, usize); 2]) -> Result<(), ErasedPlantError> {
    Ok(joint_lengths::<N>(&slices)?)
}

/// Copies a state into slices of checked lengths.
fn write<const N: usize>(q: &mut [f64], qd: &mut [f64], values: (Vector<N>, Vector<N>)) {
    q.copy_from_slice(values.0.as_slice());
    qd.copy_from_slice(values.1.as_slice());
}

impl<R: Dynamics<N> + Send, const N: usize> ErasedPlant for TypedPlant<R, N> {
    fn joints(&self) -> usize {
        N
    }
    fn state(&self, q: &mut [f64], qd: &mut [f64]) -> Result<(), ErasedPlantError> {
        lengths::<N>([("q", q.len()), ("qd", qd.len())])?;
        write(q, qd, self.0.state());
        Ok(())
    }
    fn measure(&mut self, q: &mut [f64], qd: &mut [f64]) -> Result<(), ErasedPlantError> {
        lengths::<N>([("q", q.len()), ("qd", qd.len())])?;
        write(q, qd, self.0.measure());
        Ok(())
    }
    fn step(&mut self, torque: &[f64], applied: &mut [f64]) -> Result<(), ErasedPlantError> {
        lengths::<N>([("torque", torque.len()), ("applied", applied.len())])?;
        let tau = self.0.step(&Vector::<N>::from_column_slice(torque)).map_err(ErasedPlantError::Model)?;
        applied.copy_from_slice(tau.as_slice());
        Ok(())
    }
}
