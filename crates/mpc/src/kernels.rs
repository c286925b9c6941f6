//! Small dense kernels of the QP solvers, public for the benchmarks.

/// `y += a x` over the common length.
#[inline]
pub(crate) fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Cholesky factorisation `A = L Lᵀ` in place of the leading `k x k` block
/// of a column-major buffer with column stride `stride` (`a[c * stride + r]`
/// is `A_rc`); reads and writes the lower triangle only. Right-looking: every
/// inner loop is an update `y += a x` of a contiguous column piece, which
/// vectorises and has no reduction chain (at k = 10..40 this is faster than
/// faer's blocked factorisation, see `cargo bench -p cesmpc-mpc --bench
/// kernels`). Returns `false` on a non-positive or non-finite pivot.
pub fn cholesky_in_place(a: &mut [f64], k: usize, stride: usize) -> bool {
    for j in 0..k {
        let d = a[j * stride + j];
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[j * stride + j] = d;
        for v in &mut a[j * stride + j + 1..j * stride + k] {
            *v /= d;
        }
        let (done, rest) = a.split_at_mut((j + 1) * stride);
        let column = &done[j * stride..j * stride + k];
        for c in (j + 1)..k {
            let start = (c - j - 1) * stride;
            axpy(&mut rest[start + c..start + k], -column[c], &column[c..k]);
        }
    }
    true
}
