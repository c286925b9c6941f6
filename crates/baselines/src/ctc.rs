use cesmpc_control::{Controller, ControllerError, JointState, ReferenceWindow, Step};
use cesmpc_model::{Dynamics, InvalidParameter, JointLimits, Vector};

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
    /// The limits the commanded acceleration is clamped to, and the period
    /// it is held over, s ([`ComputedTorque::with_limits`]).
    limits: Option<(JointLimits<N>, f64)>,
}

impl<R: Dynamics<N>, const N: usize> ComputedTorque<R, N> {
    /// CTC with per-joint stiffness `kp` (1/s²) and damping `kd` (1/s)
    /// (paper: 300 and 20).
    ///
    /// # Errors
    /// [`InvalidParameter`] for a negative or non-finite gain.
    pub fn new(model: R, kp: Vector<N>, kd: Vector<N>) -> Result<Self, InvalidParameter> {
        validate_ctc_gains(&kp, &kd)?;
        Ok(Self { model, kp, kd, disturbance: Vector::zeros(), limits: None })
    }

    /// The same law with its commanded acceleration `v` clamped, joint by
    /// joint, to what keeps the arm within `limits` one `period` ahead
    /// (what a user adds to CTC on a real arm):
    /// `|q' + v T| <= v_max` and `lower <= q + q' T + v T²/2 <= upper`, the
    /// speed bound winning where the two conflict (a joint already beyond a
    /// position limit is braked, not thrown back), and `|v| <= a_max` where
    /// an acceleration limit is given ([`JointLimits::clamp_acceleration`]).
    /// A joint with infinite
    /// limits is not clamped, so within the limits the law is unchanged.
    ///
    /// # Errors
    /// [`InvalidParameter`] for limits that do not validate or a period
    /// that is not finite and `> 0`.
    pub fn with_limits(self, limits: JointLimits<N>, period: f64) -> Result<Self, InvalidParameter> {
        limits.validate()?;
        InvalidParameter::positive("period", period)?;
        Ok(Self { limits: Some((limits, period)), ..self })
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
        let mut v = r.qdd + self.kp.component_mul(&e) + self.kd.component_mul(&ed);
        if let Some((limits, period)) = &self.limits {
            v = limits.clamp_acceleration(&v, &state.q, &state.qd, *period);
        }
        Ok(Step::torque(self.model.inverse_dynamics(&state.q, &state.qd, &v) - self.disturbance))
    }
}
