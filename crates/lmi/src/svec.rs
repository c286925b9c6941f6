//! Clarabel's vectorisation of symmetric matrices for its PSD cone: the upper
//! triangle, column by column, with off-diagonal entries scaled by √2, so that
//! `svec(A) · svec(B) = trace(A B)`.

use nalgebra::DMatrix;

/// Length of `svec` for a `k x k` matrix.
pub fn svec_len(k: usize) -> usize {
    k * (k + 1) / 2
}

/// Position of entry `(i, j)` (either triangle) in `svec`.
pub fn svec_index(i: usize, j: usize) -> usize {
    let (r, c) = if i <= j { (i, j) } else { (j, i) };
    c * (c + 1) / 2 + r
}

/// Scale of entry `(i, j)` in `svec`: 1 on the diagonal, √2 off it.
pub fn svec_scale(i: usize, j: usize) -> f64 {
    if i == j { 1.0 } else { std::f64::consts::SQRT_2 }
}

/// `svec(M)` of a symmetric matrix (the upper triangle is read).
pub fn svec(m: &DMatrix<f64>) -> Vec<f64> {
    let k = m.nrows();
    let mut v = vec![0.0; svec_len(k)];
    for c in 0..k {
        for r in 0..=c {
            v[svec_index(r, c)] = m[(r, c)] * svec_scale(r, c);
        }
    }
    v
}

/// The symmetric matrix of `svec` vector `v`.
pub fn smat(v: &[f64], k: usize) -> DMatrix<f64> {
    DMatrix::from_fn(k, k, |i, j| v[svec_index(i, j)] / svec_scale(i, j))
}

/// A symmetric matrix that is affine in a decision vector,
/// `M(x) = M0 + sum_k x_k M_k`, assembled entry by entry into Clarabel's
/// `A x + s = b` form for a PSD cone: `s = svec(M(x))`, so `b = svec(M0)` and
/// column k of `A` is `-svec(M_k)`.
#[derive(Debug, Clone)]
pub struct AffineSymmetric {
    dim: usize,
    constant: Vec<f64>,
    /// `(svec row, variable, coefficient)`, summed on assembly.
    terms: Vec<(usize, usize, f64)>,
}

impl AffineSymmetric {
    /// A `dim x dim` affine symmetric matrix, zero.
    pub fn new(dim: usize) -> Self {
        Self { dim, constant: vec![0.0; svec_len(dim)], terms: Vec::new() }
    }

    /// Side length.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Adds `value` to entries `(i, j)` and `(j, i)` of `M0`.
    pub fn add_constant(&mut self, i: usize, j: usize, value: f64) {
        self.constant[svec_index(i, j)] += value * svec_scale(i, j);
    }

    /// Adds `coefficient * x_var` to entries `(i, j)` and `(j, i)`.
    pub fn add_term(&mut self, i: usize, j: usize, var: usize, coefficient: f64) {
        if coefficient.abs() > 0.0 {
            self.terms.push((svec_index(i, j), var, coefficient * svec_scale(i, j)));
        }
    }

    /// Appends its rows to a dense `A` (row-major, `cols` variables) and `b`.
    pub fn append_to(&self, a: &mut Vec<Vec<f64>>, b: &mut Vec<f64>, cols: usize) {
        let start = a.len();
        for c in &self.constant {
            a.push(vec![0.0; cols]);
            b.push(*c);
        }
        for &(row, var, coefficient) in &self.terms {
            a[start + row][var] -= coefficient;
        }
    }

    /// `M(x)` for a given `x`.
    pub fn evaluate(&self, x: &[f64]) -> DMatrix<f64> {
        let mut v = self.constant.clone();
        for &(row, var, coefficient) in &self.terms {
            v[row] += coefficient * x[var];
        }
        smat(&v, self.dim)
    }
}
