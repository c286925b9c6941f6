//! Small dense kernels of the QP solvers, public for the benchmarks.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltRegularization, cholesky_in_place, cholesky_in_place_scratch};
use faer::{MatMut, MatRef, Par};

/// `y += a x` over the common length.
#[inline]
pub(crate) fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// `S = A⁻¹` of symmetric positive definite `m x m` matrices, with its work
/// buffers (allocation-free after construction).
///
/// `A = L Lᵀ` by faer's Cholesky factorisation (the fastest at these sizes,
/// `cargo bench -p cesmpc-mpc --bench kernels`), then `W = L⁻¹` by rows and
/// `S = Wᵀ W` by rank-one updates with the rows of `W` (lower triangle,
/// then mirrored): every inner loop there is an update `y += a x` of a
/// contiguous slice. faer's triangular inverse and triangular product take
/// about 1.5 times as long at m = 20 (measured in closed loop), so they are
/// not used.
pub struct SpdInverse {
    m: usize,
    l: Vec<f64>,
    w: Vec<f64>,
    stack: MemBuffer,
}

impl SpdInverse {
    /// Buffers for `m x m` matrices.
    pub fn new(m: usize) -> Self {
        Self {
            m,
            l: vec![0.0; m * m],
            w: vec![0.0; m * m],
            stack: MemBuffer::new(cholesky_in_place_scratch::<f64>(m, Par::Seq, Default::default())),
        }
    }

    /// Writes `A⁻¹` (column-major, both triangles) into `s` (length `m²`);
    /// `false` if `A` is not (numerically) positive definite or the inverse
    /// is not finite.
    pub fn invert(&mut self, a: MatRef<'_, f64>, s: &mut [f64]) -> bool {
        let m = self.m;
        let (l, w) = (&mut self.l, &mut self.w);
        let mut factor = MatMut::from_column_major_slice_mut(l, m, m);
        factor.copy_from(a);
        let factored = cholesky_in_place(
            factor,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(&mut self.stack),
            Default::default(),
        );
        if factored.is_err() {
            return false;
        }
        // W = L⁻¹ by rows (row-major): W_i = (e_i - Σ_{c<i} L_ic W_c) / L_ii.
        w.fill(0.0);
        for i in 0..m {
            let (above, row) = w.split_at_mut(i * m);
            let row = &mut row[..m];
            row[i] = 1.0;
            for c in 0..i {
                axpy(&mut row[..=c], -l[c * m + i], &above[c * m..c * m + c + 1]);
            }
            let inv = 1.0 / l[i * m + i];
            for v in &mut row[..=i] {
                *v *= inv;
            }
        }
        // S = Σ_c W_cᵀ W_c on the lower triangle, then mirrored.
        s.fill(0.0);
        for c in 0..m {
            let row = &w[c * m..c * m + c + 1];
            for (j, &x) in row.iter().enumerate() {
                axpy(&mut s[j * m + j..j * m + c + 1], x, &row[j..]);
            }
        }
        for j in 0..m {
            for i in (j + 1)..m {
                s[i * m + j] = s[j * m + i];
            }
        }
        s.iter().all(|v| v.is_finite())
    }
}
