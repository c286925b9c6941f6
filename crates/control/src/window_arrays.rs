//! A streamed reference window as plain arrays, for callers that hold the
//! joint count and the task dimension as numbers (the Python package, the C
//! ABI): the planner pushes one sample per period, and the step reads the
//! latest samples as five row-major arrays.

use cesmpc_model::InvalidParameter;

/// The names of a sample's parts, in the order [`WindowArrays::push`]
/// takes them: `q`, `qd`, `qdd` (one value per joint: rad, rad/s, rad/s²),
/// `position` (m) and `tangent` (unit), one value per task coordinate.
pub const WINDOW_PARTS: [&str; 5] = ["q", "qd", "qdd", "position", "tangent"];

/// The last `rows` reference samples pushed, oldest (the current sample)
/// first, kept as five row-major arrays: `q`, `qd`, `qdd` (`rows x
/// joints`) and `position`, `tangent` (`rows x task_dimension`). Allocates
/// when made, never when pushed to; a push into a full buffer shifts the
/// rows up by one (`rows x (3 joints + 2 task_dimension)` copies), so the
/// held rows stay contiguous for a caller that hands them out as pointers
/// or array views.
///
/// The typed [`crate::ReferenceBuffer`] is the same buffer for a caller
/// that knows `N` and `D` at compile time.
///
/// ```
/// use cesmpc_control::WindowArrays;
///
/// let mut buffer = WindowArrays::new(3, 2, 2)?;
/// for k in 0..4 {
///     let q = [0.1 * f64::from(k), 1.0];
///     buffer.push([&q, &[0.1, 0.0], &[0.0, 0.0], &[0.3, 0.0], &[0.0, 1.0]])?;
/// }
/// let [q, ..] = buffer.arrays();
/// assert_eq!(q, [0.1, 1.0, 0.2, 1.0, 0.30000000000000004, 1.0]); // samples 1, 2, 3
/// # Ok::<(), cesmpc_model::InvalidParameter>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct WindowArrays {
    joints: usize,
    task_dimension: usize,
    rows: usize,
    len: usize,
    arrays: [Vec<f64>; 5],
}

impl WindowArrays {
    /// An empty buffer for `rows` samples (a controller's window length)
    /// of an arm of `joints` joints and a path of `task_dimension`
    /// coordinates.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the first of them that is 0.
    pub fn new(rows: usize, joints: usize, task_dimension: usize) -> Result<Self, InvalidParameter> {
        for (name, value) in [("rows", rows), ("joints", joints), ("task_dimension", task_dimension)] {
            if value == 0 {
                return Err(InvalidParameter::new(name, 0.0, "must be at least 1"));
            }
        }
        let (n, d) = (rows.saturating_mul(joints), rows.saturating_mul(task_dimension));
        let arrays = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; d], vec![0.0; d]];
        Ok(Self { joints, task_dimension, rows, len: 0, arrays })
    }

    /// The number of values of each part of a sample.
    fn widths(&self) -> [usize; 5] {
        let (n, d) = (self.joints, self.task_dimension);
        [n, n, n, d, d]
    }

    /// Appends the newest sample, its parts in the order of
    /// [`WINDOW_PARTS`]; when the buffer is full, the oldest is dropped.
    /// Does not allocate.
    ///
    /// # Errors
    /// [`InvalidParameter`] naming the part that has the wrong number of
    /// values (its length as the value) or a value that is not finite; the
    /// buffer is unchanged.
    pub fn push(&mut self, parts: [&[f64]; 5]) -> Result<(), InvalidParameter> {
        let widths = self.widths();
        for ((name, part), width) in WINDOW_PARTS.iter().zip(parts).zip(widths) {
            if part.len() != width {
                return Err(InvalidParameter::new(
                    *name,
                    part.len() as f64,
                    "has the wrong number of values (joints for q, qd, qdd; task_dimension for position, tangent)",
                ));
            }
            InvalidParameter::finite_each(name, part)?;
        }
        let full = self.len == self.rows;
        let row = if full { self.rows - 1 } else { self.len };
        for ((array, part), width) in self.arrays.iter_mut().zip(parts).zip(widths) {
            if full {
                array.copy_within(width.., 0);
            }
            array[row * width..(row + 1) * width].copy_from_slice(part);
        }
        self.len = (self.len + 1).min(self.rows);
        Ok(())
    }

    /// The samples held, oldest first: `q`, `qd`, `qdd` (`len x joints`),
    /// `position`, `tangent` (`len x task_dimension`), row after row.
    pub fn arrays(&self) -> [&[f64]; 5] {
        let widths = self.widths();
        std::array::from_fn(|i| &self.arrays[i][..self.len * widths[i]])
    }

    /// Samples held (at most `rows`).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no sample is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether it holds `rows` samples.
    pub fn is_full(&self) -> bool {
        self.len == self.rows
    }

    /// The samples it holds when full.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The arm's joints.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// The path's coordinates.
    pub fn task_dimension(&self) -> usize {
        self.task_dimension
    }

    /// Drops every sample.
    pub fn clear(&mut self) {
        self.len = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(k: usize) -> ([f64; 3], [f64; 2]) {
        let x = k as f64;
        ([x, 10.0 + x, 20.0 + x], [100.0 + x, 200.0 + x])
    }

    fn push(buffer: &mut WindowArrays, k: usize) {
        let (j, t) = sample(k);
        buffer.push([&j, &j.map(|v| -v), &j.map(|v| 2.0 * v), &t, &t.map(|v| -v)]).expect("a valid sample");
    }

    /// The held rows are the last `rows` pushed, oldest first, in every
    /// array, before and after the buffer fills; the typed ring buffer's
    /// order is the same (the newest is last).
    #[test]
    fn the_held_rows_are_the_last_pushed_oldest_first() {
        let mut buffer = WindowArrays::new(3, 3, 2).expect("a buffer");
        assert_eq!((buffer.rows(), buffer.joints(), buffer.task_dimension()), (3, 3, 2));
        for pushed in 1..=7 {
            push(&mut buffer, pushed - 1);
            let held = pushed.min(3);
            assert_eq!(buffer.len(), held);
            assert_eq!(buffer.is_full(), pushed >= 3);
            let first = pushed - held;
            let [q, qd, qdd, position, tangent] = buffer.arrays();
            let (mut want_q, mut want_t) = (Vec::new(), Vec::new());
            for k in first..pushed {
                let (j, t) = sample(k);
                want_q.extend(j);
                want_t.extend(t);
            }
            assert_eq!(q, want_q.as_slice());
            assert_eq!(qd, want_q.iter().map(|v| -v).collect::<Vec<_>>().as_slice());
            assert_eq!(qdd, want_q.iter().map(|v| 2.0 * v).collect::<Vec<_>>().as_slice());
            assert_eq!(position, want_t.as_slice());
            assert_eq!(tangent, want_t.iter().map(|v| -v).collect::<Vec<_>>().as_slice());
        }
        buffer.clear();
        assert!(buffer.is_empty() && buffer.arrays().iter().all(|a| a.is_empty()));
    }

    /// A part of the wrong length or with a non-finite value is refused by
    /// name and leaves the buffer as it was; a zero size is refused.
    #[test]
    fn bad_samples_and_sizes_are_refused_naming_the_part() {
        let mut buffer = WindowArrays::new(2, 2, 3).expect("a buffer");
        let (q, p) = ([0.0, 1.0], [0.0, 0.0, 1.0]);
        buffer.push([&q, &q, &q, &p, &p]).expect("valid");
        let before = buffer.clone();
        let e = buffer.push([&q, &q, &q, &q, &p]).expect_err("a 2-value position");
        assert_eq!((e.name.as_str(), e.value), ("position", 2.0));
        let e = buffer.push([&q, &[0.0, f64::NAN], &q, &p, &p]).expect_err("NaN");
        assert_eq!(e.name, "qd[1]");
        assert_eq!(buffer, before);
        for (rows, joints, dim, name) in [(0, 2, 2, "rows"), (2, 0, 2, "joints"), (2, 2, 0, "task_dimension")] {
            assert_eq!(WindowArrays::new(rows, joints, dim).expect_err("zero").name, name);
        }
    }
}
