use cesmpc_control::{Breakdown, Controller, ControllerError, JointState, ReferenceWindow, Step};
use cesmpc_model::{Dynamics, InvalidParameter, Matrix, Vector};

use crate::non_negative;

/// Which form of the law of \[33\] to use (ERRATA 17).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mpc33Variant {
    /// The formula exactly as printed in the paper (`e1` coefficient `Q1/T²`).
    AsPrinted,
    /// The exact one-step minimiser on the Taylor model (`Q1/(2T²)`).
    OneStepMinimiser,
}

/// The one-step predictive law of the paper's reference \[33\].
#[derive(Debug, Clone)]
pub struct Mpc33<R, const N: usize> {
    model: R,
    variant: Mpc33Variant,
    q1: Vector<N>,
    q2: Vector<N>,
    r: Vector<N>,
    period: f64,
}

impl<R: Dynamics<N>, const N: usize> Mpc33<R, N> {
    /// The law with diagonal weights `q1` (position), `q2` (velocity, as the
    /// paper prints it) and `r` (torque), at sampling period `period` (s).
    ///
    /// # Errors
    /// [`InvalidParameter`] for negative or non-finite weights,
    /// a non-positive period, or all of `q1/4 + q2` and `r` zero on a joint
    /// (then `P̄` is singular).
    pub fn new(
        model: R,
        variant: Mpc33Variant,
        q1: Vector<N>,
        q2: Vector<N>,
        r: Vector<N>,
        period: f64,
    ) -> Result<Self, InvalidParameter> {
        validate_mpc33_weights(&q1, &q2, &r, period)?;
        Ok(Self { model, variant, q1, q2, r, period })
    }

    /// The torque of the law at measured state `(q, q')` for reference
    /// `(q_r, q_r', q_r'')`.
    ///
    /// # Errors
    /// [`ControllerError`] if `M` or `P̄` is not positive definite.
    pub fn torque(
        &self,
        q: &Vector<N>,
        qd: &Vector<N>,
        q_ref: &Vector<N>,
        qd_ref: &Vector<N>,
        qdd_ref: &Vector<N>,
    ) -> Result<Vector<N>, ControllerError> {
        let t = self.period;
        let m = self.model.mass_matrix(q);
        let drift = -m
            .cholesky()
            .ok_or(ControllerError::Numerical(Breakdown::MassMatrix))?
            .solve(&self.model.bias_torque(q, qd));
        let e1 = q - q_ref;
        let e2 = qd - qd_ref;
        let c1 = match self.variant {
            Mpc33Variant::AsPrinted => 1.0 / (t * t),
            Mpc33Variant::OneStepMinimiser => 0.5 / (t * t),
        };
        let w_acc = self.q1 / 4.0 + self.q2;
        let rhs = (self.q1 * c1).component_mul(&e1)
            + ((self.q1 / 2.0 + self.q2) / t).component_mul(&e2)
            + w_acc.component_mul(&(drift - qdd_ref));
        let p_bar = Matrix::<N>::from_diagonal(&w_acc) + m * Matrix::<N>::from_diagonal(&self.r) * m / t.powi(4);
        let sol = p_bar.cholesky().ok_or(ControllerError::Numerical(Breakdown::Hessian("P-bar")))?.solve(&rhs);
        Ok(-(m * sol))
    }
}

/// The checks of [`Mpc33::new`] on its weights and period, without a model.
///
/// # Errors
/// As [`Mpc33::new`].
pub fn validate_mpc33_weights<const N: usize>(
    q1: &Vector<N>,
    q2: &Vector<N>,
    r: &Vector<N>,
    period: f64,
) -> Result<(), InvalidParameter> {
    non_negative("q1", q1)?;
    non_negative("q2", q2)?;
    non_negative("r", r)?;
    InvalidParameter::positive("period", period)?;
    if let Some(j) = (0..N).find(|&j| q1[j] / 4.0 + q2[j] <= 0.0 && r[j] <= 0.0) {
        return Err(InvalidParameter::new(
            format!("q1[{j}]"),
            q1[j],
            "q1/4 + q2 and r are all zero on this joint: the law is undefined",
        ));
    }
    Ok(())
}

impl<R: Dynamics<N>, const N: usize, const D: usize> Controller<N, D> for Mpc33<R, N> {
    fn name(&self) -> &str {
        match self.variant {
            Mpc33Variant::AsPrinted => "mpc33-printed",
            Mpc33Variant::OneStepMinimiser => "mpc33-one-step",
        }
    }

    fn step(
        &mut self,
        _k: usize,
        state: &JointState<N>,
        window: &ReferenceWindow<'_, N, D>,
    ) -> Result<Step<N>, ControllerError> {
        state.validate()?;
        let r = window.current();
        self.torque(&state.q, &state.qd, &r.q, &r.qd, &r.qdd).map(Step::torque)
    }
}
