use crate::kernels::{axpy, dot};

/// The inverse `T = L⁻¹` of the Cholesky factor `L Lᵀ = A[I, I]` of a
/// principal submatrix of a symmetric positive definite `A`, kept up to
/// date as indices join and leave `I`; the dual active set keeps it for
/// `A = H⁻¹` and `I` its working set.
///
/// With `T` explicit, what the dual iterations need are matrix-vector
/// products, whose rows are independent, instead of triangular
/// substitutions, whose steps wait on each other: `v = T A[I, p]`,
/// `r = Tᵀ v = A[I, I]⁻¹ A[I, p]` and `A[I, I]⁻¹ b = Tᵀ T b`.
///
/// - A join of `p` appends the row `[-rᵀ / d, 1 / d]`, with the Schur
///   complement `d² = A_pp - |v|²`: the inverse of the bordered factor
///   `[[L, 0], [vᵀ, d]]`, in O(k).
/// - A leave of position `a` rotates rows `a + 1..` of `T` against row `a`
///   (Givens) until column `a` is zero outside row `a`, then deletes that
///   column and row: `Qᵀ T` with the rows re-triangularised is the inverse
///   of the factor with row `a` deleted, in O(k²).
///
/// Goldfarb and Idnani keep `J = L⁻ᵀ Q` the same way. Allocation-free
/// after construction.
pub(crate) struct InverseFactor {
    m: usize,
    /// The indices `I`, in the order of the factor.
    index: Vec<usize>,
    /// `T`, row-major with stride `m`: row `j` holds `T_{j, 0..=j}`.
    t: Vec<f64>,
    /// Row `a` of `T` while it is rotated out (leave), and `T b` (solve).
    work: Vec<f64>,
    /// `A[I, i]` while `i` is appended from scratch.
    column: Vec<f64>,
    /// An empty index list (capacity `m`) for [`InverseFactor::refactorise`].
    spare: Vec<usize>,
}

impl InverseFactor {
    /// An empty factor for submatrices of an `m x m` matrix.
    pub(crate) fn new(m: usize) -> Self {
        Self {
            m,
            index: Vec::with_capacity(m),
            t: vec![0.0; m * m],
            work: vec![0.0; m],
            column: vec![0.0; m],
            spare: Vec::with_capacity(m),
        }
    }

    /// The indices `I`, in factor order.
    pub(crate) fn indices(&self) -> &[usize] {
        &self.index
    }

    /// Row `j` of `T`, `T_{j, 0..=j}`.
    #[inline(always)]
    fn row(&self, j: usize) -> &[f64] {
        &self.t[j * self.m..j * self.m + j + 1]
    }

    /// `v = T g` (`g` and `v` of length `|I|`).
    #[inline(always)]
    pub(crate) fn times(&self, g: &[f64], v: &mut [f64]) {
        for (j, vj) in v.iter_mut().enumerate().take(self.index.len()) {
            *vj = dot(self.row(j), &g[..=j]);
        }
    }

    /// `r = Tᵀ v` (`v` and `r` of length `|I|`).
    #[inline(always)]
    pub(crate) fn transposed_times(&self, v: &[f64], r: &mut [f64]) {
        let k = self.index.len();
        r[..k].fill(0.0);
        for (j, &vj) in v.iter().enumerate().take(k) {
            axpy(&mut r[..=j], vj, self.row(j));
        }
    }

    /// Solves `A[I, I] y = b` in place: `y = Tᵀ T b`.
    #[inline(always)]
    pub(crate) fn solve_in_place(&mut self, b: &mut [f64]) {
        let k = self.index.len();
        let mut work = std::mem::take(&mut self.work);
        self.times(b, &mut work[..k]);
        self.transposed_times(&work[..k], b);
        self.work = work;
    }

    /// Appends index `i` with `r = A[I, I]⁻¹ A[I, i]` and the Schur
    /// complement `d2 = A_ii - |T A[I, i]|²`, computed by the caller;
    /// `false` when `d2` is not safely positive (`i` is appended to `I` all
    /// the same, so the caller can [`InverseFactor::refactorise`]).
    #[inline(always)]
    pub(crate) fn append(&mut self, i: usize, r: &[f64], d2: f64, aii: f64) -> bool {
        let k = self.index.len();
        self.index.push(i);
        if d2.is_nan() || d2 <= 1e-12 * aii.abs() {
            return false;
        }
        let scale = 1.0 / d2.sqrt();
        let row = &mut self.t[k * self.m..k * self.m + k + 1];
        for (value, &rc) in row.iter_mut().zip(&r[..k]) {
            *value = -rc * scale;
        }
        row[k] = scale;
        true
    }

    /// Sets `I` to `indices` and builds `T` for `A[I, I]` by appending them
    /// in turn; `a` holds the columns of `A` of `I` (column-major, stride
    /// `m`). `false` if `A[I, I]` is not (numerically) positive definite.
    #[inline(always)]
    pub(crate) fn factorise(&mut self, a: &[f64], indices: impl IntoIterator<Item = usize>) -> bool {
        self.index.clear();
        let (mut column, mut v) = (std::mem::take(&mut self.column), std::mem::take(&mut self.work));
        let mut ok = true;
        for i in indices {
            if !ok {
                self.index.push(i);
                continue;
            }
            let k = self.index.len();
            for (value, &j) in column.iter_mut().zip(&self.index) {
                *value = a[i * self.m + j];
            }
            self.times(&column[..k], &mut v[..k]);
            let aii = a[i * self.m + i];
            let d2 = aii - dot(&v[..k], &v[..k]);
            // r = Tᵀ v, over A[I, i], which is no longer needed.
            self.transposed_times(&v[..k], &mut column);
            ok = self.append(i, &column[..k], d2, aii);
        }
        self.column = column;
        self.work = v;
        ok
    }

    /// Builds `T` from scratch for the current `I` ([`InverseFactor::factorise`]).
    pub(crate) fn refactorise(&mut self, a: &[f64]) -> bool {
        let indices = std::mem::replace(&mut self.index, std::mem::take(&mut self.spare));
        let ok = self.factorise(a, indices.iter().copied());
        self.spare = indices;
        self.spare.clear();
        ok
    }

    /// Removes position `p` from `I` and the factor.
    #[inline(always)]
    pub(crate) fn remove(&mut self, p: usize) {
        let (m, k) = (self.m, self.index.len());
        let mut carried = std::mem::take(&mut self.work);
        carried[..k].fill(0.0);
        carried[..=p].copy_from_slice(self.row(p));
        for j in p + 1..k {
            let (alpha, beta) = (carried[p], self.t[j * m + p]);
            let rho = alpha.hypot(beta);
            let (c, s) = (alpha / rho, beta / rho);
            // Row j, rotated, moves up to row j - 1 without column p.
            for (col, carried) in carried[..=j].iter_mut().enumerate() {
                let (w, t) = (*carried, self.t[j * m + col]);
                *carried = c * w + s * t;
                let rotated = c * t - s * w;
                if col < p {
                    self.t[(j - 1) * m + col] = rotated;
                } else if col > p {
                    self.t[(j - 1) * m + col - 1] = rotated;
                }
            }
        }
        self.work = carried;
        self.index.remove(p);
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::InverseFactor;

    /// `A = B Bᵀ + I` (column-major, `m x m`) from the entries of `B`.
    fn spd(m: usize, b: &[f64]) -> Vec<f64> {
        let mut a = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                a[j * m + i] =
                    (0..m).map(|l| b[i * m + l] * b[j * m + l]).sum::<f64>() + if i == j { 1.0 } else { 0.0 };
            }
        }
        a
    }

    /// The largest entry of `|T A[I, I] Tᵀ - I|`, and whether `T` has a
    /// positive diagonal.
    fn residual(f: &InverseFactor, a: &[f64], m: usize) -> (f64, bool) {
        let index = f.indices();
        let k = index.len();
        let entry = |r: usize, c: usize| if c <= r { f.t[r * m + c] } else { 0.0 };
        let mut worst: f64 = 0.0;
        for r in 0..k {
            for c in 0..k {
                let mut sum = 0.0;
                for p in 0..k {
                    for q in 0..k {
                        sum += entry(r, p) * a[index[q] * m + index[p]] * entry(c, q);
                    }
                }
                worst = worst.max((sum - if r == c { 1.0 } else { 0.0 }).abs());
            }
        }
        (worst, (0..k).all(|j| f.t[j * m + j] > 0.0))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// After any sequence of joins (appended from scratch, and by the
        /// dual iteration's own `v = T A[I, p]`, `r = Tᵀ v`) and leaves,
        /// `T A[I, I] Tᵀ = I` with a positive diagonal, and
        /// `solve_in_place` solves `A[I, I] y = b`.
        #[test]
        fn the_inverse_factor_stays_the_inverse_of_a_cholesky_factor(
            b in proptest::collection::vec(-1.0..1.0f64, 81),
            moves in proptest::collection::vec((0..9usize, any::<bool>()), 1..40),
            rhs in proptest::collection::vec(-1.0..1.0f64, 9),
        ) {
            let m = 9;
            let a = spd(m, &b);
            let mut f = InverseFactor::new(m);
            prop_assert!(f.factorise(&a, [4, 1, 7]));
            let (mut g, mut v, mut r) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
            for (pick, join) in moves {
                let k = f.indices().len();
                let outside: Vec<usize> = (0..m).filter(|i| !f.indices().contains(i)).collect();
                if join && !outside.is_empty() || k == 0 {
                    let p = outside[pick % outside.len()];
                    for (gi, &j) in g.iter_mut().zip(f.indices()) {
                        *gi = a[p * m + j];
                    }
                    f.times(&g[..k], &mut v[..k]);
                    let d2 = a[p * m + p] - v[..k].iter().map(|x| x * x).sum::<f64>();
                    f.transposed_times(&v[..k], &mut r[..k]);
                    prop_assert!(f.append(p, &r[..k], d2, a[p * m + p]));
                } else {
                    f.remove(pick % k);
                }
                let (worst, positive) = residual(&f, &a, m);
                prop_assert!(worst < 1e-10, "|T A Tᵀ - I| = {worst:e}");
                prop_assert!(positive);
            }
            let k = f.indices().len();
            let mut y = rhs[..k].to_vec();
            f.solve_in_place(&mut y);
            for (r, &i) in f.indices().iter().enumerate() {
                let back: f64 = f.indices().iter().zip(&y).map(|(&j, yj)| a[j * m + i] * yj).sum();
                prop_assert!((back - rhs[r]).abs() < 1e-10, "row {r}: {back} against {}", rhs[r]);
            }
            let mut rebuilt = InverseFactor::new(m);
            prop_assert!(rebuilt.factorise(&a, f.indices().to_vec()));
            for j in 0..k {
                for c in 0..=j {
                    prop_assert!((rebuilt.t[j * m + c] - f.t[j * m + c]).abs() < 1e-10);
                }
            }
        }
    }
}
