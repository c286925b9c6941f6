//! A controller with its joint count and task dimension erased, stepped
//! with slices and 2-D arrays from Python.

use std::sync::Arc;

use cesmpc_control::{ControllerError, JointState, Reference};
use cesmpc_model::Vector;
use cesmpc_scenario::{BoxedController, ControllerVisitor, Robot, ScenarioError, Setup, SetupVisitor};

/// A controller of a built scenario with its own copy of the scenario's
/// reference, its joint count and task dimension erased.
pub(crate) trait ErasedController: Send {
    fn name(&self) -> &str;
    fn joints(&self) -> usize;
    fn samples(&self) -> usize;
    fn window_len(&self) -> usize;
    /// The torque and the report's `(column, value)` pairs for sample `k`,
    /// with the window of the scenario's reference at `k`, or `window`.
    fn step(
        &mut self,
        k: usize,
        q: &[f64],
        qd: &[f64],
        window: Option<&WindowArrays<'_>>,
    ) -> Result<StepOutput, StepError>;
}

/// A reference window given from Python: `L` rows of `q`, `qd`, `qdd`
/// (`L x N`) and `position`, `tangent` (`L x D`).
pub(crate) struct WindowArrays<'a> {
    pub(crate) q: numpy::ndarray::ArrayView2<'a, f64>,
    pub(crate) qd: numpy::ndarray::ArrayView2<'a, f64>,
    pub(crate) qdd: numpy::ndarray::ArrayView2<'a, f64>,
    pub(crate) position: numpy::ndarray::ArrayView2<'a, f64>,
    pub(crate) tangent: numpy::ndarray::ArrayView2<'a, f64>,
}

/// A step's torque (N m) and its report as `(column, value)` pairs.
pub(crate) type StepOutput = (Vec<f64>, Vec<(&'static str, f64)>);

/// Why a step gave no torque.
pub(crate) enum StepError {
    /// Bad input from Python (a `ValueError`).
    Input(String),
    /// The controller failed (a `CesmpcError`).
    Controller(ControllerError),
}

struct Typed<const N: usize, const D: usize> {
    controller: BoxedController<N, D>,
    /// The scenario's reference; `None` for a controller built from a
    /// recipe, whose windows the user gives.
    reference: Option<Arc<Reference<N, D>>>,
    window_len: usize,
    /// The samples of a window given from Python (reused: no allocation
    /// once it has held a full window).
    scratch: Vec<cesmpc_control::ReferenceSample<N, D>>,
}

impl<const N: usize, const D: usize> Typed<N, D> {
    /// Fills `scratch` from a window given from Python, checking shapes.
    fn fill(&mut self, w: &WindowArrays<'_>) -> Result<(), StepError> {
        let rows = w.q.nrows();
        if rows == 0 {
            return Err(StepError::Input("the window needs at least one sample".into()));
        }
        for (what, a, cols) in [
            ("q", &w.q, N),
            ("qd", &w.qd, N),
            ("qdd", &w.qdd, N),
            ("position", &w.position, D),
            ("tangent", &w.tangent, D),
        ] {
            if a.dim() != (rows, cols) {
                return Err(StepError::Input(format!(
                    "window {what} has shape {:?}; it needs ({rows}, {cols}) ({rows} samples of the window's q)",
                    a.dim()
                )));
            }
        }
        self.scratch.clear();
        for r in 0..rows {
            self.scratch.push(cesmpc_control::ReferenceSample {
                q: Vector::<N>::from_fn(|i, _| w.q[[r, i]]),
                qd: Vector::<N>::from_fn(|i, _| w.qd[[r, i]]),
                qdd: Vector::<N>::from_fn(|i, _| w.qdd[[r, i]]),
                position: nalgebra::SVector::<f64, D>::from_fn(|i, _| w.position[[r, i]]),
                tangent: nalgebra::SVector::<f64, D>::from_fn(|i, _| w.tangent[[r, i]]),
            });
        }
        Ok(())
    }
}

impl<const N: usize, const D: usize> ErasedController for Typed<N, D> {
    fn name(&self) -> &str {
        self.controller.name()
    }
    fn joints(&self) -> usize {
        N
    }
    fn samples(&self) -> usize {
        self.reference.as_ref().map_or(0, |r| r.len())
    }
    fn window_len(&self) -> usize {
        self.window_len
    }
    fn step(
        &mut self,
        k: usize,
        q: &[f64],
        qd: &[f64],
        given: Option<&WindowArrays<'_>>,
    ) -> Result<StepOutput, StepError> {
        // Non-finite readings are the controller's to judge: a plain
        // controller refuses them (a ValueError), a guarded one replaces them.
        for (what, v) in [("q", q), ("qd", qd)] {
            if v.len() != N {
                return Err(StepError::Input(format!("{what} has {} entries; the arm has {N} joints", v.len())));
            }
        }
        let state = JointState { q: Vector::<N>::from_column_slice(q), qd: Vector::<N>::from_column_slice(qd) };
        let step = match given {
            Some(w) => {
                self.fill(w)?;
                let window = cesmpc_control::ReferenceWindow::new(&self.scratch)
                    .map_err(|e| StepError::Input(format!("window: {e}")))?;
                self.controller.step(k, &state, &window)
            }
            None => {
                let Some(reference) = &self.reference else {
                    return Err(StepError::Input(
                        "a controller built without a scenario has no reference of its own: give `window`".into(),
                    ));
                };
                if k >= reference.len() {
                    return Err(StepError::Input(format!(
                        "sample {k} is past the reference's {} samples",
                        reference.len()
                    )));
                }
                self.controller.step(k, &state, &reference.window(k, self.window_len))
            }
        }
        .map_err(|e| match e {
            ControllerError::InvalidInput(e) => StepError::Input(e.to_string()),
            other => StepError::Controller(other),
        })?;
        let report = step.report.record(self.controller.report_fields());
        Ok((step.torque.as_slice().to_vec(), report))
    }
}

/// Builds one controller of a setup by name, with the setup's reference.
pub(crate) struct BuildController<'a> {
    pub(crate) name: &'a str,
}

impl SetupVisitor for BuildController<'_> {
    type Output = Result<Option<Box<dyn ErasedController>>, ScenarioError>;
    fn visit<R: Robot<N, D>, const N: usize, const D: usize>(self, setup: &Setup<R, N, D>) -> Self::Output {
        let reference = Arc::new(setup.reference.clone());
        Ok(setup.controller(self.name)?.map(|c| erased(c, Some(reference))))
    }
}

/// A typed controller behind the erased interface.
fn erased<const N: usize, const D: usize>(
    controller: BoxedController<N, D>,
    reference: Option<Arc<Reference<N, D>>>,
) -> Box<dyn ErasedController> {
    let window_len = controller.window_len();
    let scratch = Vec::with_capacity(window_len);
    Box::new(Typed { controller, reference, window_len, scratch })
}

/// Erases a controller built from a recipe (it has no reference).
pub(crate) struct FromRecipe;

impl ControllerVisitor for FromRecipe {
    type Output = Box<dyn ErasedController>;
    fn visit<const N: usize, const D: usize>(self, controller: BoxedController<N, D>) -> Self::Output {
        erased::<N, D>(controller, None)
    }
}
