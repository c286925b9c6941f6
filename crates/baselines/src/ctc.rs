use cesmpc_control::{Controller, ControllerError, JointState, ReferenceWindow, Step};
use cesmpc_model::{Dynamics, InvalidParameter, Vector};

use crate::non_negative;

/// Computed-torque control (paper section 4, ERRATA 16) on the controller's
/// own model of the arm.
#[derive(Debug, Clone)]
pub struct ComputedTorque<R, const N: usize> {
    model: R,
    kp: Vector<N>,
    kd: Vector<N>,
    /// Estimated input disturbance torque, N m, subtracted from the law.
    disturbance: Vector<N>,
}

impl<R: Dynamics<N>, const N: usize> ComputedTorque<R, N> {
    /// CTC with per-joint stiffness `kp` (1/s²) and damping `kd` (1/s)
    /// (paper: 300 and 20).
    ///
    /// # Errors
    /// [`InvalidParameter`] for a negative or non-finite gain.
    pub fn new(model: R, kp: Vector<N>, kd: Vector<N>) -> Result<Self, InvalidParameter> {
        validate_ctc_gains(&kp, &kd)?;
        Ok(Self { model, kp, kd, disturbance: Vector::zeros() })
    }
}

/// The checks of [`ComputedTorque::new`] on its gains, without a model.
///
/// # Errors
/// [`InvalidParameter`] for a negative or non-finite gain.
pub fn validate_ctc_gains<const N: usize>(kp: &Vector<N>, kd: &Vector<N>) -> Result<(), InvalidParameter> {
    non_negative("kp", kp)?;
    non_negative("kd", kd)
}

impl<R: Dynamics<N>, const N: usize, const D: usize> Controller<N, D> for ComputedTorque<R, N> {
    fn name(&self) -> &str {
        "ctc"
    }

    /// The law becomes `τ = M v + C q' + G - τ_d`: the disturbance is
    /// cancelled like the modelled dynamics.
    fn set_disturbance(&mut self, torque: &Vector<N>) -> Result<(), ControllerError> {
        cesmpc_model::InvalidParameter::finite_each("disturbance", torque.as_slice())?;
        self.disturbance = *torque;
        Ok(())
    }

    fn step(
        &mut self,
        _k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError> {
        state.validate()?;
        let r = window.current();
        let e = r.q - state.q;
        let ed = r.qd - state.qd;
        let v = r.qdd + self.kp.component_mul(&e) + self.kd.component_mul(&ed);
        Ok(Step::torque(self.model.inverse_dynamics(&state.q, &state.qd, &v) - self.disturbance))
    }
}
