//! The controller trait: what a controller that implements only its name
//! and step gets by default, and a boxed controller passing every method on.

use cesmpc_control::{Controller, ControllerError, JointState, ReferenceWindow, ReportFields, Step};
use cesmpc_model::Vector;
use nalgebra::Vector2;

/// A controller that writes only what it must: a name and a step.
struct Minimal;

impl Controller<2, 2> for Minimal {
    fn name(&self) -> &str {
        "minimal"
    }

    fn step(&mut self, _: usize, _: &JointState<2>, _: &ReferenceWindow<'_, 2, 2>) -> Result<Step<2>, ControllerError> {
        Ok(Step::torque(Vector2::zeros()))
    }
}

/// A controller that answers every method with something of its own.
pub(crate) struct Distinct;

impl Controller<2, 2> for Distinct {
    fn name(&self) -> &str {
        "distinct"
    }

    fn report_fields(&self) -> ReportFields {
        ReportFields { qp: true, sync_error: false, dual_mode: true, faults: false }
    }

    fn window_len(&self) -> usize {
        7
    }

    fn set_torque_limit(&mut self, _: &Vector<2>) -> Result<(), ControllerError> {
        Err(ControllerError::Unsupported("a test's limit"))
    }

    fn set_disturbance(&mut self, _: &Vector<2>) -> Result<(), ControllerError> {
        Ok(())
    }

    fn step(&mut self, _: usize, _: &JointState<2>, _: &ReferenceWindow<'_, 2, 2>) -> Result<Step<2>, ControllerError> {
        Ok(Step::torque(Vector2::new(1.0, 2.0)))
    }
}

#[test]
fn a_controller_without_limits_or_disturbances_gets_the_defaults() {
    let mut c = Minimal;
    assert_eq!(c.report_fields(), ReportFields::NONE);
    assert_eq!(c.window_len(), 1);
    assert!(c.set_torque_limit(&Vector2::new(1.0, 1.0)).is_ok());
    assert!(matches!(c.set_disturbance(&Vector2::new(0.1, 0.0)), Err(ControllerError::Unsupported(_))));
}

#[test]
fn a_boxed_controller_passes_every_method_on() {
    let mut boxed: Box<dyn Controller<2, 2>> = Box::new(Distinct);
    assert_eq!(boxed.name(), "distinct");
    assert_eq!(boxed.report_fields(), ReportFields { qp: true, sync_error: false, dual_mode: true, faults: false });
    assert_eq!(boxed.window_len(), 7);
    assert!(matches!(boxed.set_torque_limit(&Vector2::new(3.0, 4.0)), Err(ControllerError::Unsupported(_))));
    assert!(boxed.set_disturbance(&Vector2::new(0.5, -0.5)).is_ok());
    let mut twice: Box<Box<dyn Controller<2, 2>>> = Box::new(Box::new(Minimal));
    assert!(matches!(twice.set_disturbance(&Vector2::zeros()), Err(ControllerError::Unsupported(_))));
    assert_eq!((twice.name(), twice.window_len()), ("minimal", 1));
}
