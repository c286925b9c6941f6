use cesmpc_model::{InvalidParameter, Vector};
use nalgebra::SVector;

/// How far the norm of a reference tangent may be from 1.
pub const TANGENT_TOLERANCE: f64 = 1e-6;

/// The desired motion at one sampling instant: what a controller needs of
/// the reference. Units: rad, rad/s, rad/s² (joints), m (task space).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceSample<const N: usize, const D: usize> {
    /// Joint reference `q_r`, rad.
    pub q: Vector<N>,
    /// Joint reference velocity `q_r'`, rad/s.
    pub qd: Vector<N>,
    /// Joint reference acceleration `q_r''`, rad/s².
    pub qdd: Vector<N>,
    /// Desired end-effector point `d`, m.
    pub position: SVector<f64, D>,
    /// Unit tangent `t` of the desired path at `d` (the geometric tangent,
    /// defined also where the path is at rest; ERRATA 4). It defines the
    /// contour projection `T_c = I - t tᵀ` of eq. (9).
    pub tangent: SVector<f64, D>,
}

impl<const N: usize, const D: usize> ReferenceSample<N, D> {
    /// Checks that every value is finite and the tangent is a unit vector
    /// (norm within [`TANGENT_TOLERANCE`] of 1).
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        let fields: [(&'static str, &[f64]); 5] = [
            ("q", self.q.as_slice()),
            ("qd", self.qd.as_slice()),
            ("qdd", self.qdd.as_slice()),
            ("position", self.position.as_slice()),
            ("tangent", self.tangent.as_slice()),
        ];
        for (name, values) in fields {
            if let Some(j) = values.iter().position(|v| !v.is_finite()) {
                return Err(InvalidParameter::new(format!("reference.{name}[{j}]"), values[j], "must be finite"));
            }
        }
        let norm = self.tangent.norm();
        if (norm - 1.0).abs() > TANGENT_TOLERANCE {
            return Err(InvalidParameter::new("reference.tangent", norm, "must be a unit vector (this is its norm)"));
        }
        Ok(())
    }
}

/// A borrowed look-ahead of the reference: sample 0 is the current instant
/// `k T`, sample `i` is `(k + i) T`. A predictive controller with horizon `Z`
/// reads `Z + 1` samples ([`Controller::window_len`](crate::Controller::window_len)).
///
/// The samples may lie in two slices (the two halves of a ring buffer, see
/// [`ReferenceBuffer`]). A window is never empty; [`ReferenceWindow::sample`]
/// beyond its end gives the last sample.
///
/// A window shorter than what a controller reads
/// ([`Controller::window_len`](crate::Controller::window_len)) is refused by
/// its step ([`ReferenceWindow::require`]) unless the window says that the
/// trajectory stops at its last sample ([`ReferenceWindow::holding_last`]):
/// silently holding a sample that the planner simply did not send yet makes
/// the prediction stop the arm on the path. [`Reference::window`](crate::Reference::window),
/// a whole run, holds its end point by definition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceWindow<'a, const N: usize, const D: usize> {
    head: &'a [ReferenceSample<N, D>],
    tail: &'a [ReferenceSample<N, D>],
    hold_last: bool,
}

impl<'a, const N: usize, const D: usize> ReferenceWindow<'a, N, D> {
    /// A window over `samples` (`samples[0]` is the current instant), each
    /// checked with [`ReferenceSample::validate`].
    ///
    /// # Errors
    /// [`InvalidParameter`] for an empty slice or an invalid sample.
    pub fn new(samples: &'a [ReferenceSample<N, D>]) -> Result<Self, InvalidParameter> {
        Self::from_parts(samples, &[])
    }

    /// A window over `head` followed by `tail`, each sample checked.
    ///
    /// # Errors
    /// As [`ReferenceWindow::new`].
    pub fn from_parts(
        head: &'a [ReferenceSample<N, D>],
        tail: &'a [ReferenceSample<N, D>],
    ) -> Result<Self, InvalidParameter> {
        for (i, s) in head.iter().chain(tail).enumerate() {
            s.validate().map_err(|e| InvalidParameter { name: format!("window sample {i}: {}", e.name), ..e })?;
        }
        Self::unchecked(head, tail).ok_or_else(|| InvalidParameter::new("window", 0.0, "must hold at least one sample"))
    }

    /// A window over samples known to be valid (built by this crate);
    /// `None` when both parts are empty.
    pub(crate) fn unchecked(head: &'a [ReferenceSample<N, D>], tail: &'a [ReferenceSample<N, D>]) -> Option<Self> {
        match (head.is_empty(), tail.is_empty()) {
            (true, true) => None,
            (true, false) => Some(Self { head: tail, tail: &[], hold_last: false }),
            _ => Some(Self { head, tail, hold_last: false }),
        }
    }

    /// The same window, read as a trajectory that stops at its last sample:
    /// a controller that reads more samples than it holds repeats the last
    /// one (the hold policy, asked for explicitly).
    #[must_use]
    pub fn holding_last(self) -> Self {
        Self { hold_last: true, ..self }
    }

    /// Whether the window holds its last sample beyond its end
    /// ([`ReferenceWindow::holding_last`]).
    pub fn holds_last(&self) -> bool {
        self.hold_last
    }

    /// Checks that a reader of `len` samples (a controller's
    /// [`window_len`](crate::Controller::window_len)) finds them: the window
    /// holds at least `len` samples, or holds its last one explicitly.
    ///
    /// # Errors
    /// [`InvalidParameter`] named `window` (its value the samples held) for a
    /// shorter window without the hold policy.
    pub fn require(&self, len: usize) -> Result<(), InvalidParameter> {
        if self.len() >= len || self.hold_last {
            return Ok(());
        }
        Err(InvalidParameter::new(
            format!("window (the controller reads {len} samples)"),
            self.len() as f64,
            "is too short: pass every sample the controller reads, or ask for the hold policy \
             (ReferenceWindow::holding_last in Rust, hold_last in Python and C)",
        ))
    }

    /// Number of samples (at least 1).
    #[allow(clippy::len_without_is_empty, reason = "a window is never empty")]
    pub fn len(&self) -> usize {
        self.head.len() + self.tail.len()
    }

    /// The sample `i` periods ahead; beyond the end, the last sample.
    pub fn sample(&self, i: usize) -> &'a ReferenceSample<N, D> {
        if i < self.head.len() {
            &self.head[i]
        } else {
            match self.tail.get(i - self.head.len()) {
                Some(s) => s,
                None => self.tail.last().unwrap_or_else(|| &self.head[self.head.len() - 1]),
            }
        }
    }

    /// The window from `n` periods ahead on (`skip(n).sample(i) ==
    /// sample(n + i)`); beyond the end, the last sample alone. The hold
    /// policy is kept.
    pub fn skip(&self, n: usize) -> Self {
        let hold_last = self.hold_last;
        if n < self.head.len() {
            Self { head: &self.head[n..], tail: self.tail, hold_last }
        } else if n - self.head.len() < self.tail.len() {
            Self { head: &self.tail[n - self.head.len()..], tail: &[], hold_last }
        } else {
            let last = self.sample(n);
            Self { head: std::slice::from_ref(last), tail: &[], hold_last }
        }
    }

    /// The current sample (`i = 0`).
    pub fn current(&self) -> &'a ReferenceSample<N, D> {
        &self.head[0]
    }

    /// The samples in order.
    pub fn iter(&self) -> impl Iterator<Item = &'a ReferenceSample<N, D>> + 'a {
        self.head.iter().chain(self.tail.iter())
    }
}

/// A fixed-capacity ring buffer of reference samples for a streamed
/// reference: a planner pushes one sample per period and the controller
/// reads the buffer as a [`ReferenceWindow`]. Allocates once, at
/// construction.
///
/// ```
/// # use cesmpc_control::{ReferenceBuffer, ReferenceSample};
/// # use nalgebra::{Vector2, Vector3};
/// # fn planner(k: usize) -> ReferenceSample<3, 2> {
/// #     ReferenceSample { q: Vector3::repeat(0.01 * k as f64), qd: Vector3::zeros(), qdd: Vector3::zeros(),
/// #         position: Vector2::new(0.1, 0.0), tangent: Vector2::new(0.0, 1.0) }
/// # }
/// let horizon = 10;
/// let mut buffer = ReferenceBuffer::<3, 2>::new(horizon + 1)?;
/// for k in 0..horizon {
///     buffer.push(planner(k))?;
/// }
/// for k in 0..100 {
///     buffer.push(planner(k + horizon))?; // drops sample k - 1 once full
///     let window = buffer.window()?;
///     assert_eq!(window.current().q, planner(k).q);
///     // controller.step(k, &state, &window)?
/// }
/// # Ok::<(), cesmpc_model::InvalidParameter>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceBuffer<const N: usize, const D: usize> {
    samples: Vec<ReferenceSample<N, D>>,
    capacity: usize,
    start: usize,
}

impl<const N: usize, const D: usize> ReferenceBuffer<N, D> {
    /// An empty buffer for `capacity` samples (`Z + 1` for horizon `Z`).
    ///
    /// # Errors
    /// [`InvalidParameter`] for a zero capacity.
    pub fn new(capacity: usize) -> Result<Self, InvalidParameter> {
        if capacity == 0 {
            return Err(InvalidParameter::new("capacity", 0.0, "must be at least 1"));
        }
        Ok(Self { samples: Vec::with_capacity(capacity), capacity, start: 0 })
    }

    /// Appends the newest sample; when the buffer is full, the oldest one is
    /// dropped. Does not allocate.
    ///
    /// # Errors
    /// [`InvalidParameter`] for an invalid sample (the buffer is unchanged).
    pub fn push(&mut self, sample: ReferenceSample<N, D>) -> Result<(), InvalidParameter> {
        sample.validate()?;
        if self.samples.len() < self.capacity {
            self.samples.push(sample);
        } else {
            self.samples[self.start] = sample;
            self.start = (self.start + 1) % self.capacity;
        }
        Ok(())
    }

    /// Number of samples held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether no sample is held.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The capacity given at construction.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Drops every sample.
    pub fn clear(&mut self) {
        self.samples.clear();
        self.start = 0;
    }

    /// The samples, oldest first, as a window (without the hold policy: a
    /// buffer not yet filled to a controller's `window_len` is refused by
    /// its step unless the caller adds [`ReferenceWindow::holding_last`]).
    ///
    /// # Errors
    /// [`InvalidParameter`] when the buffer is empty.
    pub fn window(&self) -> Result<ReferenceWindow<'_, N, D>, InvalidParameter> {
        let (tail, head) = self.samples.split_at(self.start);
        ReferenceWindow::unchecked(head, tail)
            .ok_or_else(|| InvalidParameter::new("reference buffer", 0.0, "is empty: push a sample first"))
    }
}
