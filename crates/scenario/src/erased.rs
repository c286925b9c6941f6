//! A controller with its number of joints `N` and task dimension `D`
//! erased, stepped with slices: what a binding (Python, C) holds. The
//! typed controller is inside; joint values are `N` numbers, a reference
//! window is `L` rows laid out row after row.

use std::sync::Arc;

use cesmpc_control::{
    ControllerError, JointState, Reference, ReferenceSample, ReferenceWindow, ReportFields, StepReport,
};
use cesmpc_model::Vector;
use nalgebra::SVector;
use thiserror::Error;

use crate::config::BoxedController;
use crate::input_error::{InputError, joint_lengths};

/// A reference window as slices: `rows` samples of `q`, `qd`, `qdd`
/// (`rows x N`: rad, rad/s, rad/s²) and `position`, `tangent` (`rows x D`:
/// m, unit), each row after row; row 0 is the current sample.
#[derive(Debug, Clone, Copy)]
pub struct WindowSlices<'a> {
    /// Number of samples.
    pub rows: usize,
    /// Joint positions, rad.
    pub q: &'a [f64],
    /// Joint velocities, rad/s.
    pub qd: &'a [f64],
    /// Joint accelerations, rad/s².
    pub qdd: &'a [f64],
    /// Desired task-space points, m.
    pub position: &'a [f64],
    /// Unit tangents of the path there.
    pub tangent: &'a [f64],
    /// Whether the trajectory stops at the last row (the hold policy): a
    /// controller that reads more rows than given repeats it. Without it,
    /// fewer rows than the controller's window length is an input error.
    pub hold_last: bool,
}

/// Why an erased step gave no torque.
#[derive(Debug, Error)]
pub enum ErasedStepError {
    /// Bad input: a slice of the wrong length, a window without samples,
    /// a sample past the reference, or what the controller refuses as
    /// input (e.g. a non-finite reading).
    #[error(transparent)]
    Input(#[from] InputError),
    /// The controller failed (a numerical breakdown, an unsupported call).
    #[error(transparent)]
    Controller(ControllerError),
}

/// Row `r` of row-major values of `M` columns, as a vector.
pub(crate) fn row<const M: usize>(values: &[f64], r: usize) -> SVector<f64, M> {
    SVector::<f64, M>::from_column_slice(&values[r * M..(r + 1) * M])
}

/// Row `r` of a reference's row-major arrays `[q, qd, qdd, position,
/// tangent]` (`N` values per row for the joints, `D` for the task space)
/// as a sample.
pub(crate) fn sample_row<const N: usize, const D: usize>(
    [q, qd, qdd, position, tangent]: [&[f64]; 5],
    r: usize,
) -> ReferenceSample<N, D> {
    ReferenceSample {
        q: row(q, r),
        qd: row(qd, r),
        qdd: row(qdd, r),
        position: row(position, r),
        tangent: row(tangent, r),
    }
}

/// A controller with `N` and `D` erased.
pub trait ErasedController: Send {
    /// The name in reports.
    fn name(&self) -> &str;
    /// Number of joints `N`.
    fn joints(&self) -> usize;
    /// Task dimension `D`.
    fn task_dimension(&self) -> usize;
    /// Samples of its own reference (a scenario's: the run plus the
    /// look-ahead); 0 when it has none and every step needs a window.
    fn samples(&self) -> usize;
    /// Reference samples a step reads.
    fn window_len(&self) -> usize;
    /// Which optional parts its step reports fill.
    fn report_fields(&self) -> ReportFields;
    /// Writes the torque for sample `k` (N m, `N` values) into `torque`
    /// from the measured `q` (rad) and `qd` (rad/s), with `window`, or the
    /// window of its own reference at `k`; returns the step report.
    ///
    /// # Errors
    /// [`ErasedStepError::Input`] for bad input, [`ErasedStepError::Controller`]
    /// when the controller fails.
    fn step(
        &mut self,
        k: usize,
        q: &[f64],
        qd: &[f64],
        window: Option<&WindowSlices<'_>>,
        torque: &mut [f64],
    ) -> Result<StepReport, ErasedStepError>;
}

/// `controller` behind the erased interface, with its own `reference`
/// (`None`: every step is given its window).
pub fn erase<const N: usize, const D: usize>(
    controller: BoxedController<N, D>,
    reference: Option<Arc<Reference<N, D>>>,
) -> Box<dyn ErasedController> {
    let window_len = controller.window_len();
    let scratch = Vec::with_capacity(window_len);
    Box::new(Typed { controller, reference, window_len, scratch })
}

struct Typed<const N: usize, const D: usize> {
    controller: BoxedController<N, D>,
    reference: Option<Arc<Reference<N, D>>>,
    window_len: usize,
    /// The samples of a given window (reused: no allocation once it has
    /// held a full window).
    scratch: Vec<ReferenceSample<N, D>>,
}

impl<const N: usize, const D: usize> Typed<N, D> {
    /// Fills `scratch` from a given window, checking the lengths.
    fn fill(&mut self, w: &WindowSlices<'_>) -> Result<(), ErasedStepError> {
        if w.rows == 0 {
            return Err(InputError::EmptyWindow.into());
        }
        for (what, values, columns) in
            [("q", w.q, N), ("qd", w.qd, N), ("qdd", w.qdd, N), ("position", w.position, D), ("tangent", w.tangent, D)]
        {
            if values.len() != w.rows * columns {
                return Err(InputError::WindowShape { what, len: values.len(), rows: w.rows, columns }.into());
            }
        }
        self.scratch.clear();
        let parts = [w.q, w.qd, w.qdd, w.position, w.tangent];
        self.scratch.extend((0..w.rows).map(|r| sample_row(parts, r)));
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
    fn task_dimension(&self) -> usize {
        D
    }
    fn samples(&self) -> usize {
        self.reference.as_ref().map_or(0, |r| r.len())
    }
    fn window_len(&self) -> usize {
        self.window_len
    }
    fn report_fields(&self) -> ReportFields {
        self.controller.report_fields()
    }
    fn step(
        &mut self,
        k: usize,
        q: &[f64],
        qd: &[f64],
        given: Option<&WindowSlices<'_>>,
        torque: &mut [f64],
    ) -> Result<StepReport, ErasedStepError> {
        // Non-finite readings are the controller's to judge: a plain
        // controller refuses them, a guarded one replaces them.
        joint_lengths::<N>(&[("q", q.len()), ("qd", qd.len()), ("torque", torque.len())])?;
        let state = JointState { q: Vector::<N>::from_column_slice(q), qd: Vector::<N>::from_column_slice(qd) };
        let step = match given {
            Some(w) => {
                self.fill(w)?;
                let window = ReferenceWindow::new(&self.scratch).map_err(InputError::Refused)?;
                let window = if w.hold_last { window.holding_last() } else { window };
                self.controller.step(k, &state, &window)
            }
            None => {
                let Some(reference) = &self.reference else {
                    return Err(InputError::NoReference.into());
                };
                if k >= reference.len() {
                    return Err(InputError::PastReference { sample: k, samples: reference.len() }.into());
                }
                self.controller.step(k, &state, &reference.window(k, self.window_len))
            }
        }
        .map_err(|e| match e {
            ControllerError::InvalidInput(e) => ErasedStepError::Input(InputError::Refused(e)),
            other => ErasedStepError::Controller(other),
        })?;
        torque.copy_from_slice(step.torque.as_slice());
        Ok(step.report)
    }
}
