//! Small dense kernels of the QP solvers, public for the benchmarks.

use faer::Mat;

/// `y += a x` over the common length.
#[inline]
pub(crate) fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// `xᵀy` over the common length, in four interleaved partial sums so that
/// the additions do not wait on each other (and vectorise).
#[inline]
pub(crate) fn dot(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &y[..n]);
    let mut partial = [0.0; 4];
    let (xs, ys) = (x.chunks_exact(4), y.chunks_exact(4));
    let tail: f64 = xs.remainder().iter().zip(ys.remainder()).map(|(a, b)| a * b).sum();
    for (a, b) in xs.zip(ys) {
        for lane in 0..4 {
            partial[lane] += a[lane] * b[lane];
        }
    }
    (partial[0] + partial[2]) + (partial[1] + partial[3]) + tail
}

/// `S = A⁻¹` of symmetric positive definite `m x m` matrices, with its work
/// buffer (allocation-free after construction).
///
/// Gauss–Jordan sweeps on the pivots in order (no pivoting is needed: the
/// k-th pivot is the Schur complement `L_kk²` of the Cholesky factor, so it
/// is positive exactly when `A` is positive definite). Each sweep is a
/// rank-one update of whole rows, `a_i -= (a_ik / a_kk) a_k`, contiguous and
/// of full length m: m³ multiply-adds against m³/2 for Cholesky, triangular
/// inverse and product, but without their short loops, whose per-call
/// overhead dominated at these sizes. The sweeps run in the widest
/// instruction set the CPU offers (AVX2 where present, chosen at run time by
/// `pulp`). `cargo bench -p cesmpc-qp --bench kernels -- inverse`: 1.3 to
/// 1.6 times faster than the Cholesky route at m = 10, 20 and 40, about even
/// at m = 80 (CHANGELOG.md, "Kernels").
pub struct SpdInverse {
    m: usize,
    /// Row `k` of the matrix before sweep `k`.
    pivot: Vec<f64>,
    arch: pulp::Arch,
}

impl SpdInverse {
    /// Buffers for `m x m` matrices.
    pub fn new(m: usize) -> Self {
        Self { m, pivot: vec![0.0; m], arch: pulp::Arch::new() }
    }

    /// Writes `A⁻¹` (column-major, both triangles, symmetric to rounding) into
    /// `s` (length `m²`) for a symmetric `A` with both triangles stored;
    /// `false` if `A` is not (numerically) positive definite or the inverse
    /// is not finite.
    pub fn invert(&mut self, a: &Mat<f64>, s: &mut [f64]) -> bool {
        self.invert_until(a, s, || false)
    }

    /// [`SpdInverse::invert`], asking `stop` before each of its `m` sweeps
    /// (`O(m²)` each) and returning `false` (`s` unspecified) as soon as it
    /// says so: an inversion that a deadline can interrupt.
    pub fn invert_until(&mut self, a: &Mat<f64>, s: &mut [f64], stop: impl Fn() -> bool) -> bool {
        let m = self.m;
        for j in 0..m {
            for (to, from) in s[j * m..(j + 1) * m].iter_mut().zip(a.col_as_slice(j)) {
                *to = *from;
            }
        }
        self.arch.dispatch(Sweeps { a: s, m, pivot: &mut self.pivot, stop: &stop })
    }
}

/// The sweeps of [`SpdInverse::invert`] on a symmetric `m x m` buffer, as
/// a `pulp` operation so that they are compiled for each instruction set.
struct Sweeps<'a> {
    a: &'a mut [f64],
    m: usize,
    pivot: &'a mut [f64],
    stop: &'a dyn Fn() -> bool,
}

impl pulp::WithSimd for Sweeps<'_> {
    type Output = bool;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> bool {
        let Self { a, m, pivot, stop } = self;
        // Sweep k: a_ij -= a_ik a_kj / d (i, j != k), a_ik = a_ik / d,
        // a_kj = a_kj / d, a_kk = -1 / d with d = a_kk; after all m sweeps
        // the buffer holds -A⁻¹.
        for k in 0..m {
            let d = a[k * m + k];
            if d.is_nan() || d <= 0.0 || stop() {
                return false;
            }
            let inv = 1.0 / d;
            pivot.copy_from_slice(&a[k * m..(k + 1) * m]);
            for i in 0..m {
                if i != k {
                    let row = &mut a[i * m..(i + 1) * m];
                    let f = row[k] * inv;
                    for (r, p) in row.iter_mut().zip(pivot.iter()) {
                        *r -= f * p;
                    }
                    row[k] = f;
                }
            }
            for (r, p) in a[k * m..(k + 1) * m].iter_mut().zip(pivot.iter()) {
                *r = p * inv;
            }
            a[k * m + k] = -inv;
        }
        let mut finite = true;
        for v in a.iter_mut() {
            *v = -*v;
            finite &= v.is_finite();
        }
        finite
    }
}
