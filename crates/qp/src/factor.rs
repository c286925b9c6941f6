use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltRegularization, cholesky_in_place, cholesky_in_place_scratch};
use faer::{MatMut, MatRef, Par};

use crate::kernels::{axpy, dot};

/// Cholesky factor `L Lᵀ = A[I, I]` of a principal submatrix of a symmetric
/// positive definite `A`, kept up to date as indices join and leave `I`:
/// a join is an appended row (forward substitution), a leave is a row and
/// column deletion followed by a rank-one update of the trailing block; both
/// O(k²) instead of the O(k³) refactorisation. The primal active set keeps
/// `H_FF` this way (the dual one keeps the inverse of the factor of
/// `H⁻¹_WW` instead, `InverseFactor`). Allocation-free after construction.
pub(crate) struct SubmatrixFactor {
    m: usize,
    /// The indices `I`, in the order of the factor.
    index: Vec<usize>,
    /// Lower-triangular factor, column-major with stride `m`.
    l: Vec<f64>,
    /// `1 / L_aa`, by factor position: the substitutions multiply instead
    /// of dividing, which keeps divisions off their dependency chains.
    reciprocal: Vec<f64>,
    v: Vec<f64>,
    stack: MemBuffer,
}

#[allow(clippy::needless_range_loop, reason = "triangular loops index the factor and the vector alike")]
impl SubmatrixFactor {
    /// An empty factor for submatrices of an `m x m` matrix.
    pub(crate) fn new(m: usize) -> Self {
        Self {
            m,
            index: Vec::with_capacity(m),
            l: vec![0.0; m * m],
            reciprocal: vec![0.0; m],
            v: vec![0.0; m],
            stack: MemBuffer::new(cholesky_in_place_scratch::<f64>(m, Par::Seq, Default::default())),
        }
    }

    /// The indices `I`, in factor order.
    pub(crate) fn indices(&self) -> &[usize] {
        &self.index
    }

    fn at(&self, r: usize, c: usize) -> f64 {
        self.l[c * self.m + r]
    }

    fn set(&mut self, r: usize, c: usize, value: f64) {
        self.l[c * self.m + r] = value;
    }

    /// Sets `I` to `indices` and factorises `A[I, I]` from scratch; `false`
    /// if it is not positive definite.
    pub(crate) fn factorise(&mut self, a: MatRef<'_, f64>, indices: impl IntoIterator<Item = usize>) -> bool {
        self.index.clear();
        self.index.extend(indices);
        self.refactorise(a)
    }

    /// Factorises `A[I, I]` from scratch for the current `I`.
    pub(crate) fn refactorise(&mut self, a: MatRef<'_, f64>) -> bool {
        let k = self.index.len();
        for c in 0..k {
            let column = a.col(self.index[c]).try_as_col_major().expect("contiguous columns").as_slice();
            for r in c..k {
                self.l[c * self.m + r] = column[self.index[r]];
            }
        }
        if k == 0 {
            return true;
        }
        let view = MatMut::from_column_major_slice_with_stride_mut(&mut self.l[..(k - 1) * self.m + k], k, k, self.m);
        let ok = cholesky_in_place(
            view,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(&mut self.stack),
            Default::default(),
        )
        .is_ok();
        for a in 0..k {
            self.reciprocal[a] = 1.0 / self.at(a, a);
        }
        ok
    }

    /// Solves `A[I, I] y = b` in place (`b` has length `|I|`).
    #[inline(always)]
    pub(crate) fn solve_in_place(&self, b: &mut [f64]) {
        self.forward_in_place(b);
        self.backward_in_place(b);
    }

    /// Solves `L y = b` in place, by columns: once `y_c` is known, column
    /// `c` of `L` below the diagonal is subtracted from the rest of `b`
    /// (contiguous, vectorised).
    #[inline(always)]
    fn forward_in_place(&self, b: &mut [f64]) {
        let k = self.index.len();
        for c in 0..k {
            let y = b[c] * self.reciprocal[c];
            b[c] = y;
            axpy(&mut b[c + 1..k], -y, &self.l[c * self.m + c + 1..c * self.m + k]);
        }
    }

    /// Solves `Lᵀ y = b` in place; each step is a dot product with a
    /// contiguous column of `L`.
    #[inline(always)]
    fn backward_in_place(&self, b: &mut [f64]) {
        let k = self.index.len();
        for a in (0..k).rev() {
            let column = &self.l[a * self.m + a + 1..a * self.m + k];
            b[a] = (b[a] - dot(column, &b[a + 1..k])) * self.reciprocal[a];
        }
    }

    /// Removes position `p` from `I` and the factor.
    #[inline(always)]
    pub(crate) fn remove(&mut self, p: usize) {
        let k = self.index.len();
        let tail = k - p - 1;
        for j in 0..tail {
            self.v[j] = self.at(p + 1 + j, p);
        }
        // Shift: rows below p up by one in columns < p; the trailing block up
        // and left by one.
        for c in 0..p {
            for r in p..(k - 1) {
                let value = self.at(r + 1, c);
                self.set(r, c, value);
            }
        }
        for c in p..(k - 1) {
            for r in c..(k - 1) {
                let value = self.at(r + 1, c + 1);
                self.set(r, c, value);
            }
        }
        // Rank-one update L33 L33ᵀ + v vᵀ of the trailing block at (p, p).
        for j in 0..tail {
            let d = self.at(p + j, p + j);
            let r = d.hypot(self.v[j]);
            let (c, s) = (r / d, self.v[j] / d);
            self.set(p + j, p + j, r);
            self.reciprocal[p + j] = 1.0 / r;
            for i in (j + 1)..tail {
                let lij = (self.at(p + i, p + j) + s * self.v[i]) / c;
                self.v[i] = c * self.v[i] - s * lij;
                self.set(p + i, p + j, lij);
            }
        }
        self.index.remove(p);
    }

    /// Appends index `i` to `I` and the factor; `false` when the new pivot
    /// is not safely positive (`i` is appended to `I` all the same, so the
    /// caller can [`SubmatrixFactor::refactorise`]).
    pub(crate) fn append(&mut self, a: MatRef<'_, f64>, i: usize) -> bool {
        let k = self.index.len();
        for r in 0..k {
            self.v[r] = a[(self.index[r], i)];
        }
        let mut v = std::mem::take(&mut self.v);
        self.forward_in_place(&mut v[..k]);
        let aii = a[(i, i)];
        let d2 = aii - v[..k].iter().map(|x| x * x).sum::<f64>();
        let ok = self.append_row(i, &v[..k], d2, aii);
        self.v = v;
        ok
    }

    /// Appends index `i` with its new factor row `v = L⁻¹ A[I, i]` and
    /// squared pivot `d2 = A_ii - |v|²` (the Schur complement), computed by
    /// the caller; `false` as in [`SubmatrixFactor::append`].
    #[inline(always)]
    fn append_row(&mut self, i: usize, v: &[f64], d2: f64, aii: f64) -> bool {
        let k = self.index.len();
        self.index.push(i);
        if d2.is_nan() || d2 <= 1e-12 * aii.abs() {
            return false;
        }
        for (c, &value) in v.iter().enumerate() {
            self.set(k, c, value);
        }
        let pivot = d2.sqrt();
        self.set(k, k, pivot);
        self.reciprocal[k] = 1.0 / pivot;
        true
    }
}
