//! The condensed Hessian's inverse from its structure: for
//! weights equal on every joint, `H⁻¹` is applied in `O(N³ + Z N (Z + N))`
//! per step instead of factorising the dense `N Z x N Z` matrix in
//! `O(Z³ N³)`, and never formed.
//!
//! In math. With `D = I_Z ⊗ M⁻¹` and scalar weights `q1`, `q2`, `r`, `s`
//! (the same on every joint) the Hessian of [`crate::Condenser`] is
//!
//! `H = K_z ⊗ M⁻² + R_z ⊗ I_N + σ Gᵀ P G`,
//!
//! with `K_z` the `Z x Z` state cost of the stages `1..Z` (of `1..Z-1` with
//! a terminal weight `P`), `R_z = r I + s L_z` (`L_z` the torque-rate
//! difference matrix: 2 on the diagonal but 1 last, -1 beside it), `G =
//! [c_0ᵀ ⊗ M⁻¹; c_1ᵀ ⊗ M⁻¹]` the terminal state's map (`c_0(j) = T²(Z - j -
//! 1/2)`, `c_1(j) = T`; no such term without `P`) and `σ = 1` (the
//! terminal constraint's penalty `μ/2 |Lᵀ(G U + r)|²` with `P = L Lᵀ` makes
//! it `σ = 1 + μ`, [`StructuredInverse::scale_terminal`]).
//!
//! The generalised eigenvectors of `(K_z, R_z)`, `Wᵀ R_z W = I`, `Wᵀ K_z W
//! = Λ`, are computed once; per step only `M⁻¹ = V diag(μ) Vᵀ` is
//! decomposed. With `Q = W ⊗ V`, `Qᵀ H₀ Q = Λ ⊗ diag(μ²) + I` for `H₀ = K_z
//! ⊗ M⁻² + R_z ⊗ I`, so
//!
//! `H₀⁻¹ = Q diag(d) Qᵀ`, `d_ij = 1 / (λ_i μ_j² + 1)`,
//!
//! and the terminal term, of rank `2N`, enters by Woodbury's identity in the
//! same basis: with `Ĝ = G Q = [ĉ_kᵀ ⊗ V diag(μ)]` (`ĉ_k = Wᵀ c_k`,
//! computed once),
//!
//! `H⁻¹ = Q (diag(d) - diag(d) Ĝᵀ C⁻¹ Ĝ diag(d)) Qᵀ`, `C = P⁻¹/σ + Ĝ diag(d) Ĝᵀ`,
//!
//! where block `(k, l)` of `Ĝ diag(d) Ĝᵀ` is `V diag(μ_j² Σ_i ĉ_k,i ĉ_l,i
//! d_ij) Vᵀ`: `C` costs `O(Z N + N³)` per step (and per `σ`), a solve the
//! two basis changes `Qᵀ` and `Q` (`O(Z N (Z + N))` each) and `O(Z N +
//! N²)` for the terminal term. A column `H⁻¹ e_i` skips `Qᵀ`: `Qᵀ e_(t, n)
//! = W_t,· ⊗ V_n,·`. Without a terminal weight, block `s` of column
//! `(t, n)` is `V (V_n,· ∘ E_t[s, ·])` with `E_t[s, j] = Σ_i W_si W_ti d_ij`,
//! computed once per step for the `N` columns of time step `t`: `O(Z N²)`
//! per column after an `O(Z² N)` product per time step.

use cesmpc_model::{Matrix, Vector};
use cesmpc_qp::InverseHessian;
use nalgebra::{DMatrix, SymmetricEigen};

use crate::condense::Weights;

/// `H⁻¹` of the condensed QP from its structure, for one horizon, period
/// and set of weights equal on every joint; [`StructuredInverse::factor`]
/// takes the step's `M⁻¹`, [`StructuredInverse::solve`] applies `H⁻¹` and
/// [`StructuredInverse::column`] writes one of its columns.
#[derive(Debug, Clone)]
pub struct StructuredInverse<const N: usize> {
    horizon: usize,
    /// `W` (`Z x Z`) by columns (`w[i Z + t] = W_ti`) and by rows
    /// (`wt[t Z + i] = W_ti`).
    w: Vec<f64>,
    wt: Vec<f64>,
    /// `λ_i`, the generalised eigenvalues of `(K_z, R_z)`.
    lambda: Vec<f64>,
    /// The diagonals of `K_z` and `R_z`, for [`StructuredInverse::diagonal`].
    kz_diagonal: Vec<f64>,
    rz_diagonal: Vec<f64>,
    /// The terminal weight's part, if there is one.
    terminal: Option<Terminal<N>>,
    /// Per step: `V` (eigenvectors of `M⁻¹`), `μ` (its eigenvalues), `M⁻¹`
    /// and `d_ij` (`d[i N + j]`).
    v: Matrix<N>,
    mu: Vector<N>,
    mass_inverse: Matrix<N>,
    d: Vec<f64>,
    /// Modal coordinates of a solve (`N Z`).
    modal: Vec<f64>,
    /// Without a terminal weight, for the columns of time step `t` (when
    /// `cached[t]`): `E_t[s, j] = Σ_i W_si W_ti d_ij` at `e[(t Z + s) N + j]`
    /// (empty with one).
    e: Vec<f64>,
    cached: Vec<bool>,
}

#[derive(Debug, Clone)]
struct Terminal<const N: usize> {
    /// `P` and `P⁻¹` (`2N x 2N`).
    p: DMatrix<f64>,
    p_inverse: DMatrix<f64>,
    /// `P`'s blocks `P_qq`, `P_qv + P_vq` and `P_vv`, for the diagonal.
    p_blocks: [Matrix<N>; 3],
    /// `c_0`, `c_1` and `ĉ_k = Wᵀ c_k`.
    c: [Vec<f64>; 2],
    c_hat: [Vec<f64>; 2],
    /// Per step: the blocks `(0, 0)`, `(0, 1)`, `(1, 1)` of `Ĝ diag(d) Ĝᵀ`.
    gdg: [Matrix<N>; 3],
    /// The lower Cholesky factor of `C` (`2N x 2N`, column-major).
    factor: Vec<f64>,
    /// `t = C⁻¹ u` (`2N`).
    t: Vec<f64>,
}

/// The eigen-decomposition `a = V diag(e) Vᵀ` of a symmetric matrix, as
/// `(e, V)`, by cyclic Jacobi rotations started from the orthonormal basis
/// `start` (allocation-free, for the small fixed sizes of a joint space).
///
/// `start` is made orthonormal (modified Gram–Schmidt) and the rotations
/// diagonalise `startᵀ a start`: from the previous step's eigenvectors, that
/// matrix is nearly diagonal and one or two sweeps suffice where a start
/// from the identity takes four or five (quadratic convergence either way).
/// Sweeps stop when the off-diagonal part is below 1e-15 of `|a|` (at most
/// 64); a rotation whose entry is below its share of that bound is skipped.
/// Each rotation updates the two rows and columns it mixes, symmetrically.
#[allow(clippy::needless_range_loop, reason = "a rotation mixes rows and columns p and q of the same array")]
fn symmetric_eigen<const N: usize>(a: &Matrix<N>, start: &Matrix<N>) -> (Vector<N>, Matrix<N>) {
    // v[k] is column k of V.
    let mut v = [[0.0; N]; N];
    for k in 0..N {
        let mut column = start.column(k).into_owned();
        for done in &v[..k] {
            let done = Vector::<N>::from_column_slice(done);
            column -= done * done.dot(&column);
        }
        let norm = column.norm();
        if norm.is_nan() || norm <= 1e-8 {
            // A degenerate start: the identity instead.
            return symmetric_eigen(a, &Matrix::<N>::identity());
        }
        v[k].copy_from_slice((column / norm).as_slice());
    }
    let basis = Matrix::<N>::from_fn(|r, k| v[k][r]);
    let rotated = basis.transpose() * a * basis;
    let mut m = [[0.0; N]; N];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, value) in row.iter_mut().enumerate() {
            *value = 0.5 * (rotated[(i, j)] + rotated[(j, i)]);
        }
    }
    let limit = (1e-15 * a.norm()).powi(2);
    let share = limit / (N * N.saturating_sub(1) / 2).max(1) as f64;
    for _ in 0..64 {
        let off: f64 = (0..N).map(|p| ((p + 1)..N).map(|q| m[p][q] * m[p][q]).sum::<f64>()).sum();
        if off <= limit {
            break;
        }
        for p in 0..N {
            for q in (p + 1)..N {
                let apq = m[p][q];
                if apq * apq <= share {
                    continue;
                }
                // The rotation that zeroes a_pq: t = tan φ, the smaller root;
                // for |θ| > 1e8 (the late sweeps) t = 1/(2θ) and c = 1 to
                // rounding, without the square roots.
                let theta = (m[q][q] - m[p][p]) / (2.0 * apq);
                let (t, c) = if theta.abs() > 1e8 {
                    (0.5 / theta, 1.0)
                } else {
                    let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                    (t, 1.0 / (t * t + 1.0).sqrt())
                };
                let s = t * c;
                for k in 0..N {
                    if k != p && k != q {
                        let (akp, akq) = (m[k][p], m[k][q]);
                        let (np, nq) = (c * akp - s * akq, s * akp + c * akq);
                        m[k][p] = np;
                        m[p][k] = np;
                        m[k][q] = nq;
                        m[q][k] = nq;
                    }
                }
                m[p][p] -= t * apq;
                m[q][q] += t * apq;
                m[p][q] = 0.0;
                m[q][p] = 0.0;
                let (vp, vq) = (v[p], v[q]);
                for k in 0..N {
                    v[p][k] = c * vp[k] - s * vq[k];
                    v[q][k] = s * vp[k] + c * vq[k];
                }
            }
        }
    }
    (Vector::<N>::from_fn(|j, _| m[j][j]), Matrix::<N>::from_fn(|k, j| v[j][k]))
}

/// The one value of `v` if all its entries are equal.
fn uniform<const N: usize>(v: &Vector<N>) -> Option<f64> {
    let first = v[0];
    v.iter().all(|x| x.to_bits() == first.to_bits()).then_some(first)
}

/// The `N` values of `x` from `at`, as a vector.
fn block<const N: usize>(x: &[f64], at: usize) -> Vector<N> {
    Vector::<N>::from_column_slice(&x[at * N..(at + 1) * N])
}

impl<const N: usize> StructuredInverse<N> {
    /// The structure of `H` for horizon `Z >= 1`, period `T > 0` and
    /// `weights`; `None` when it does not apply: weights that differ between
    /// joints, or `r = s = 0` (then `H = K ⊗ M⁻²` has the simpler inverse
    /// the dual active set already uses), or a terminal weight that is not
    /// positive definite.
    pub fn new(horizon: usize, period: f64, weights: &Weights<N>) -> Option<Self> {
        let (q1, q2, r, s) =
            (uniform(&weights.q1)?, uniform(&weights.q2)?, uniform(&weights.r)?, uniform(&weights.rate)?);
        let z = horizon;
        let t = period;
        if z == 0 || !(r > 0.0 || s > 0.0) {
            return None;
        }
        let a = |i: usize, j: usize| t * t * (i as f64 - j as f64 - 0.5);
        let last_stage = if weights.terminal.is_some() { z - 1 } else { z };
        let kz = DMatrix::from_fn(z, z, |j, k| {
            ((j.max(k) + 1)..=last_stage).map(|i| q1 * a(i, j) * a(i, k) + q2 * t * t).sum::<f64>()
        });
        let rz = DMatrix::from_fn(z, z, |j, k| {
            let rate = match (j == k, j.abs_diff(k) == 1) {
                (true, _) if j + 1 < z => 2.0,
                (true, _) => 1.0,
                (false, true) => -1.0,
                _ => 0.0,
            };
            if j == k { r + s * rate } else { s * rate }
        });
        // Wᵀ R_z W = I, Wᵀ K_z W = Λ: with R_z = C Cᵀ, C⁻¹ K_z C⁻ᵀ = U Λ Uᵀ, W = C⁻ᵀ U.
        let linv = rz.clone().cholesky()?.l().try_inverse()?;
        let reduced = &linv * &kz * linv.transpose();
        let eigen = SymmetricEigen::new((&reduced + reduced.transpose()) * 0.5);
        let w = linv.transpose() * &eigen.eigenvectors;
        let terminal = match &weights.terminal {
            None => None,
            Some(p) => {
                let c = [(0..z).map(|j| a(z, j)).collect::<Vec<_>>(), vec![t; z]];
                let hat = |c: &[f64]| (0..z).map(|i| (0..z).map(|j| w[(j, i)] * c[j]).sum()).collect::<Vec<f64>>();
                let c_hat = [hat(&c[0]), hat(&c[1])];
                let block = |r: usize, c: usize| Matrix::<N>::from_fn(|i, j| p[(r * N + i, c * N + j)]);
                Some(Terminal {
                    p_blocks: [block(0, 0), block(0, 1) + block(1, 0), block(1, 1)],
                    p: p.clone(),
                    p_inverse: p.clone().cholesky()?.inverse(),
                    c,
                    c_hat,
                    gdg: [Matrix::<N>::zeros(); 3],
                    factor: vec![0.0; 4 * N * N],
                    t: vec![0.0; 2 * N],
                })
            }
        };
        // The columns' per-step products serve only the path without a
        // terminal weight.
        let e = if terminal.is_none() { vec![0.0; N * z * z] } else { Vec::new() };
        Some(Self {
            horizon: z,
            w: w.as_slice().to_vec(),
            wt: w.transpose().as_slice().to_vec(),
            lambda: eigen.eigenvalues.as_slice().to_vec(),
            kz_diagonal: kz.diagonal().as_slice().to_vec(),
            rz_diagonal: rz.diagonal().as_slice().to_vec(),
            terminal,
            v: Matrix::<N>::identity(),
            mu: Vector::<N>::zeros(),
            mass_inverse: Matrix::<N>::zeros(),
            d: vec![0.0; N * z],
            modal: vec![0.0; N * z],
            e,
            cached: vec![false; z],
        })
    }

    /// Number of variables `N Z`.
    pub fn dim(&self) -> usize {
        N * self.horizon
    }

    /// Prepares `H⁻¹` for the step's `M⁻¹` (symmetric positive definite),
    /// with the terminal weight as given (`σ = 1`). The eigen-decomposition
    /// of `M⁻¹` starts from the last step's eigenvectors, so the result
    /// depends on the previous calls at the level of rounding. Returns
    /// `false` when `M⁻¹` or the terminal capacitance is not positive
    /// definite.
    pub fn factor(&mut self, mass_inverse: &Matrix<N>) -> bool {
        // From the last step's eigenvectors (the identity at first).
        let (mu, v) = symmetric_eigen(mass_inverse, &self.v);
        if mu.iter().any(|&e| !(e > 0.0 && e.is_finite())) {
            self.v = Matrix::<N>::identity();
            return false;
        }
        (self.v, self.mu, self.mass_inverse) = (v, mu, *mass_inverse);
        self.cached.fill(false);
        for (i, lambda) in self.lambda.iter().enumerate() {
            for j in 0..N {
                self.d[i * N + j] = 1.0 / (lambda * mu[j] * mu[j] + 1.0);
            }
        }
        let Some(terminal) = self.terminal.as_mut() else { return true };
        // Block (k, l) of Ĝ diag(d) Ĝᵀ = V diag(μ_j² Σ_i ĉ_k,i ĉ_l,i d_ij) Vᵀ.
        for (product, (k, l)) in terminal.gdg.iter_mut().zip([(0, 0), (0, 1), (1, 1)]) {
            let mut e = Vector::<N>::zeros();
            for i in 0..self.horizon {
                e += block::<N>(&self.d, i) * (terminal.c_hat[k][i] * terminal.c_hat[l][i]);
            }
            let e = e.component_mul(&mu).component_mul(&mu);
            *product = v * Matrix::<N>::from_diagonal(&e) * v.transpose();
        }
        self.scale_terminal(1.0)
    }

    /// Scales the terminal weight of the last [`StructuredInverse::factor`]
    /// to `σ P` (`σ > 0`; the box QP with the terminal penalty
    /// `μ/2 |Lᵀ(G U + r)|²` has `σ = 1 + μ`): `C = P⁻¹/σ + Ĝ diag(d) Ĝᵀ`
    /// and its factor.
    /// Returns `false` when `C` is not positive definite; no effect without
    /// a terminal weight.
    pub fn scale_terminal(&mut self, sigma: f64) -> bool {
        let Some(terminal) = self.terminal.as_mut() else { return true };
        let n2 = 2 * N;
        let c = &mut terminal.factor;
        for col in 0..n2 {
            for row in col..n2 {
                let (k, l) = (row / N, col / N);
                let g = match (k, l) {
                    (0, 0) => terminal.gdg[0][(row, col)],
                    (1, 0) => terminal.gdg[1][(col, row - N)],
                    _ => terminal.gdg[2][(row - N, col - N)],
                };
                c[col * n2 + row] = terminal.p_inverse[(row, col)] / sigma + g;
            }
        }
        cholesky_in_place(c, n2)
    }

    /// `out = Q ŷ` (`ŷ` in `self.modal`, overwritten).
    fn leave_modal(&mut self, out: &mut [f64]) {
        let z = self.horizon;
        if let Some(terminal) = self.terminal.as_mut() {
            // ŷ -= diag(d) Ĝᵀ C⁻¹ Ĝ ŷ: u_k = V diag(μ) Σ_i ĉ_k,i ŷ_i.
            let mut u = [Vector::<N>::zeros(); 2];
            for i in 0..z {
                let y = block::<N>(&self.modal, i);
                u[0] += y * terminal.c_hat[0][i];
                u[1] += y * terminal.c_hat[1][i];
            }
            for (k, uk) in u.iter().enumerate() {
                let uk = self.v * uk.component_mul(&self.mu);
                terminal.t[k * N..(k + 1) * N].copy_from_slice(uk.as_slice());
            }
            cholesky_solve(&terminal.factor, 2 * N, &mut terminal.t);
            let g = [0, 1].map(|k| (self.v.transpose() * block::<N>(&terminal.t, k)).component_mul(&self.mu));
            for i in 0..z {
                let correction =
                    (g[0] * terminal.c_hat[0][i] + g[1] * terminal.c_hat[1][i]).component_mul(&block::<N>(&self.d, i));
                for (y, c) in self.modal[i * N..(i + 1) * N].iter_mut().zip(correction.iter()) {
                    *y -= c;
                }
            }
        }
        // out_t = V Σ_i W_ti ŷ_i.
        for t in 0..z {
            let row = &self.wt[t * z..(t + 1) * z];
            let mut acc = Vector::<N>::zeros();
            for (i, w) in row.iter().enumerate() {
                acc += block::<N>(&self.modal, i) * *w;
            }
            out[t * N..(t + 1) * N].copy_from_slice((self.v * acc).as_slice());
        }
    }

    /// `H⁻¹ x` into `out` (both `N Z` values, step after step), for the
    /// last [`StructuredInverse::factor`] (and terminal scale). Does not
    /// allocate.
    pub fn solve(&mut self, x: &[f64], out: &mut [f64]) {
        let z = self.horizon;
        // x̂_i = d_i ∘ Σ_t W_ti Vᵀ x_t, with Vᵀ x_t first (into out).
        for t in 0..z {
            let y = self.v.tr_mul(&block::<N>(x, t));
            out[t * N..(t + 1) * N].copy_from_slice(y.as_slice());
        }
        for i in 0..z {
            let column = &self.w[i * z..(i + 1) * z];
            let mut acc = Vector::<N>::zeros();
            for (t, w) in column.iter().enumerate() {
                acc += block::<N>(out, t) * *w;
            }
            let acc = acc.component_mul(&block::<N>(&self.d, i));
            self.modal[i * N..(i + 1) * N].copy_from_slice(acc.as_slice());
        }
        self.leave_modal(out);
    }

    /// Column `i` of `H⁻¹` into `out` (`N Z` values), for the last
    /// [`StructuredInverse::factor`] (and terminal scale). Without a
    /// terminal weight, block `s` of column `(t, n)` is `V (v_n ∘ E_t[s,:])`
    /// with `E_t[s, j] = Σ_i W_si W_ti d_ij` computed once per step for the
    /// `N` columns of time step `t` (`O(Z² N)`, then `O(Z N²)` per column);
    /// with one, `Qᵀ e_i` in closed form, then as
    /// [`StructuredInverse::solve`]. Does not allocate.
    #[inline(always)]
    pub fn column(&mut self, i: usize, out: &mut [f64]) {
        let z = self.horizon;
        let (t, n) = (i / N, i % N);
        let vn = self.v.row(n).transpose();
        if self.terminal.is_none() {
            // Column (t, n) of (W ⊗ V) diag(d) (W ⊗ V)ᵀ: block s is
            // V (v_n ∘ E_t[s, :]), where E_t is shared by the N columns of
            // time step t.
            if !self.cached[t] {
                let e = &mut self.e[t * z * N..(t + 1) * z * N];
                e.fill(0.0);
                for mode in 0..z {
                    let weight = self.wt[t * z + mode];
                    let d = block::<N>(&self.d, mode) * weight;
                    for s in 0..z {
                        let w = self.wt[s * z + mode];
                        for (value, dj) in e[s * N..(s + 1) * N].iter_mut().zip(d.iter()) {
                            *value += w * dj;
                        }
                    }
                }
                self.cached[t] = true;
            }
            for s in 0..z {
                let e = block::<N>(&self.e[t * z * N..], s);
                out[s * N..(s + 1) * N].copy_from_slice((self.v * vn.component_mul(&e)).as_slice());
            }
            return;
        }
        for mode in 0..z {
            let value = (vn * self.wt[t * z + mode]).component_mul(&block::<N>(&self.d, mode));
            self.modal[mode * N..(mode + 1) * N].copy_from_slice(value.as_slice());
        }
        self.leave_modal(out);
    }

    /// The inverse `D⁻¹ H⁻¹ D⁻¹` of the equilibrated Hessian `D H D` (`D =
    /// diag(scale)`, `N Z` values) for the last [`StructuredInverse::factor`]
    /// (and terminal scale), column-major and whole into `out` (`(N Z)²`),
    /// one [`StructuredInverse::column`] per column: `O(Z N²)` each without
    /// a terminal weight, against the `O(Z³ N³)` of inverting `D H D`.
    /// Returns `false` (and `out` unspecified) when a value is not finite,
    /// or as soon as `stop` (asked before each column) says so: a write
    /// that a deadline can interrupt.
    pub fn write_equilibrated(&mut self, scale: &[f64], out: &mut [f64], stop: impl Fn() -> bool) -> bool {
        let m = self.dim();
        for (j, column) in out.chunks_exact_mut(m).take(m).enumerate() {
            if stop() {
                return false;
            }
            InverseHessian::column(self, j, column);
            let sj = scale[j];
            for (value, si) in column.iter_mut().zip(scale) {
                *value /= si * sj;
            }
        }
        out[..m * m].iter().all(|v| v.is_finite())
    }

    /// The diagonal of `H` (terminal weight as given, `σ = 1`) for the last
    /// [`StructuredInverse::factor`], into `out` (`N Z` values): for the
    /// scale of a Jacobi equilibration. `O(N³ + Z N)`.
    pub fn diagonal(&self, out: &mut [f64]) {
        let mi = &self.mass_inverse;
        let squared = Vector::<N>::from_fn(|n, _| mi.row(n).norm_squared());
        // diag(M⁻¹ X M⁻¹)_n = (row n of M⁻¹) X (column n of M⁻¹) for the
        // blocks X of P (q q, q v + v q, v v).
        let terminal = self.terminal.as_ref().map(|terminal| {
            let diagonal = |x: &Matrix<N>| Vector::<N>::from_fn(|n, _| mi.column(n).dot(&(x * mi.column(n))));
            let [qq, qv, vv] = &terminal.p_blocks;
            (diagonal(qq), diagonal(qv), diagonal(vv), &terminal.c)
        });
        for t in 0..self.horizon {
            let mut value = squared * self.kz_diagonal[t] + Vector::<N>::repeat(self.rz_diagonal[t]);
            if let Some((qq, qv, vv, c)) = &terminal {
                let (a, b) = (c[0][t], c[1][t]);
                value += qq * (a * a) + qv * (a * b) + vv * (b * b);
            }
            out[t * N..(t + 1) * N].copy_from_slice(value.as_slice());
        }
    }

    /// The weighted norm `|Lᵀ δ| = sqrt(δᵀ P δ)` of the terminal state's
    /// deviation `δ = G U + r` for torques `u` and offset `r` (`[q; q']`,
    /// the free response's deviation at `h + Z`); `None` without a terminal
    /// weight.
    pub fn terminal_radius(&self, u: &[f64], offset: &[f64]) -> Option<f64> {
        let terminal = self.terminal.as_ref()?;
        let mut sums = [Vector::<N>::zeros(); 2];
        for j in 0..self.horizon {
            let uj = block::<N>(u, j);
            sums[0] += uj * terminal.c[0][j];
            sums[1] += uj * terminal.c[1][j];
        }
        let (dq, dv) = (self.mass_inverse * sums[0], self.mass_inverse * sums[1]);
        let delta = |i: usize| if i < N { dq[i] + offset[i] } else { dv[i - N] + offset[i] };
        let p = &terminal.p;
        let value: f64 = (0..2 * N).map(|r| delta(r) * (0..2 * N).map(|c| p[(r, c)] * delta(c)).sum::<f64>()).sum();
        Some(value.max(0.0).sqrt())
    }

    /// `Gᵀ P r` for the terminal offset `r` (`2N`), into `out` (`N Z`): the
    /// linear term the terminal penalty adds per unit of `μ`. No effect
    /// without a terminal weight.
    pub fn terminal_gradient(&self, offset: &[f64], out: &mut [f64]) {
        let Some(terminal) = self.terminal.as_ref() else { return };
        let p = &terminal.p;
        let y = |k: usize| Vector::<N>::from_fn(|r, _| (0..2 * N).map(|c| p[(k * N + r, c)] * offset[c]).sum::<f64>());
        let (yq, yv) = (self.mass_inverse * y(0), self.mass_inverse * y(1));
        for j in 0..self.horizon {
            let value = yq * terminal.c[0][j] + yv * terminal.c[1][j];
            out[j * N..(j + 1) * N].copy_from_slice(value.as_slice());
        }
    }
}

/// The lower Cholesky factor of the symmetric `n x n` matrix whose lower
/// triangle is in `a` (column-major), in place; `false` when it is not
/// positive definite.
fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut pivot = a[j * n + j];
        for k in 0..j {
            pivot -= a[k * n + j] * a[k * n + j];
        }
        if !(pivot > 0.0 && pivot.is_finite()) {
            return false;
        }
        let pivot = pivot.sqrt();
        let inverse = 1.0 / pivot;
        a[j * n + j] = pivot;
        for i in (j + 1)..n {
            let mut value = a[j * n + i];
            for k in 0..j {
                value -= a[k * n + i] * a[k * n + j];
            }
            a[j * n + i] = value * inverse;
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place for the factor of [`cholesky_in_place`].
fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let s = b[i] - (0..i).map(|k| l[k * n + i] * b[k]).sum::<f64>();
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let s = b[i] - ((i + 1)..n).map(|k| l[i * n + k] * b[k]).sum::<f64>();
        b[i] = s / l[i * n + i];
    }
}

impl<const N: usize> InverseHessian for StructuredInverse<N> {
    fn apply(&mut self, x: &[f64], out: &mut [f64]) {
        self.solve(x, out);
    }

    fn column(&mut self, i: usize, out: &mut [f64]) {
        pulp::Arch::new().dispatch(Column { inverse: self, i, out });
    }
}

/// [`StructuredInverse::column`] as a `pulp` operation: compiled for the
/// widest instruction set the CPU offers, chosen at run time.
struct Column<'a, const N: usize> {
    inverse: &'a mut StructuredInverse<N>,
    i: usize,
    out: &'a mut [f64],
}

impl<const N: usize> pulp::WithSimd for Column<'_, N> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.inverse.column(self.i, self.out);
    }
}
