//! Small dense kernels of the QP solvers, public for the benchmarks.

use faer::MatRef;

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

/// `S = A⁻¹` of a symmetric positive definite `m x m` matrix `A`:
/// `A = L Lᵀ` ([`cholesky_in_place`]), `W = L⁻¹` by rows, `S = Wᵀ W` by
/// rank-one updates with the rows of `W` (lower triangle, then mirrored).
/// Every inner loop is an update `y += a x` of a contiguous slice (no
/// reductions, which would serialise on the adder's latency); faer's
/// triangular inverse and triangular product take about 1.5 times as long
/// at m = 20 (measured in closed loop). `l` and `w` are work buffers; all
/// three have length `m²`; `s` is column-major with both triangles.
/// Returns `false` if `A` is not (numerically) positive definite.
pub fn spd_inverse(a: MatRef<'_, f64>, l: &mut [f64], w: &mut [f64], s: &mut [f64]) -> bool {
    let m = a.nrows();
    for j in 0..m {
        let column = &mut l[j * m..(j + 1) * m];
        match a.col(j).try_as_col_major() {
            Some(c) => column.copy_from_slice(c.as_slice()),
            None => column.iter_mut().enumerate().for_each(|(i, v)| *v = a[(i, j)]),
        }
    }
    if !cholesky_in_place(l, m, m) {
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
