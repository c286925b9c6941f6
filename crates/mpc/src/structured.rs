//! The condensed Hessian's inverse from its structure (issue 23, first
//! part): for weights equal on every joint, `H⁻¹` is applied in
//! `O(N³ + Z N (Z + N))` per step instead of factorising the dense
//! `N Z x N Z` matrix in `O(Z³ N³)`.
//!
//! In math. With `D = I_Z ⊗ M⁻¹` and scalar weights `q1`, `q2`, `r`, `s`
//! (the same on every joint) the Hessian of [`crate::Condenser`] is
//!
//! `H = K_z ⊗ M⁻² + R_z ⊗ I_N + Gᵀ P G`,
//!
//! with `K_z` the `Z x Z` state cost of the stages `1..Z` (of `1..Z-1` with
//! a terminal weight `P`), `R_z = r I + s L_z` (`L_z` the torque-rate
//! difference matrix: 2 on the diagonal but 1 last, -1 beside it) and `G =
//! [a_Z ⊗ I; T 1ᵀ ⊗ I] D` the terminal state's map (`a_Z(j) = T²(Z - j -
//! 1/2)`; no such term without `P`). The generalised eigenvectors of
//! `(K_z, R_z)`, `Wᵀ R_z W = I`, `Wᵀ K_z W = Λ`, are computed once; per
//! step only `M = V Σ Vᵀ` is decomposed. Then `H₀ = K_z ⊗ M⁻² + R_z ⊗ I`
//! is diagonal in the basis `W ⊗ V`:
//!
//! `H₀⁻¹ = (W ⊗ V) diag(σ_j² / (λ_i + σ_j²)) (W ⊗ V)ᵀ`,
//!
//! and the terminal term, of rank `2N`, enters by Woodbury's identity:
//! `H⁻¹ = H₀⁻¹ - H₀⁻¹ Gᵀ C⁻¹ G H₀⁻¹` with `C = P⁻¹ + G H₀⁻¹ Gᵀ`. The
//! columns of `Gᵀ` are Kronecker products, `c_k ⊗ M⁻¹ e_r` (`c_0 = a_Z`,
//! `c_1 = T 1`), so in the basis `W ⊗ V` they are `ĉ_k ⊗ μ ∘ Vᵀ e_r`
//! (`ĉ_k = Wᵀ c_k`, computed once; `μ_j = 1 / σ_j`) and block `(k, l)` of
//! `G H₀⁻¹ Gᵀ` is `V diag(μ_j² Σ_i ĉ_k,i ĉ_l,i d_ij) Vᵀ`: `C` costs
//! `O(Z N + N³)` per step, and a solve two applications of `H₀⁻¹`.

use cesmpc_model::{Matrix, Vector};
use nalgebra::{DMatrix, DVector, SymmetricEigen};

use crate::condense::Weights;

/// `H⁻¹` of the condensed QP from its structure, for one horizon, period
/// and set of weights equal on every joint; [`StructuredInverse::factor`]
/// takes the step's `M⁻¹`, [`StructuredInverse::solve`] applies `H⁻¹`.
#[derive(Debug, Clone)]
pub struct StructuredInverse<const N: usize> {
    horizon: usize,
    /// `W` (`Z x Z`): `Wᵀ R_z W = I`, `Wᵀ K_z W = Λ`; and `Wᵀ`.
    w: DMatrix<f64>,
    wt: DMatrix<f64>,
    /// `λ_i`, the generalised eigenvalues of `(K_z, R_z)`.
    lambda: DVector<f64>,
    /// The terminal weight's part, if there is one.
    terminal: Option<Terminal<N>>,
    /// Per step: `V` (eigenvectors of `M`), `M⁻¹` and `d_ij` (`N x Z`).
    v: DMatrix<f64>,
    mu: Vector<N>,
    mass_inverse: Matrix<N>,
    d: DMatrix<f64>,
    /// `T_j = W diag(d_j) Wᵀ` (`Z x Z`, one per mode `j` of `M`), for
    /// [`StructuredInverse::write_inverse`].
    modes: Vec<DMatrix<f64>>,
    /// Scratch: two `N x Z` matrices and two `N Z` vectors.
    scratch: DMatrix<f64>,
    scratch2: DMatrix<f64>,
    work: Vec<f64>,
    work2: Vec<f64>,
}

#[derive(Debug, Clone)]
struct Terminal<const N: usize> {
    p_inverse: DMatrix<f64>,
    /// `c_0 = a_Z` (`a_Z(j) = T²(Z - j - 1/2)`) and `c_1 = T 1`.
    c: [DVector<f64>; 2],
    /// `ĉ_k = Wᵀ c_k`.
    c_hat: [DVector<f64>; 2],
    /// Per step: `C` (its buffer) and `C⁻¹` (`2N x 2N`).
    capacitance: DMatrix<f64>,
    capacitance_inverse: DMatrix<f64>,
    /// `Ŷ = H₀⁻¹ Gᵀ` (`N Z x 2N`, column-major), for
    /// [`StructuredInverse::write_inverse`].
    y: Vec<f64>,
}

/// The eigen-decomposition `a = V diag(e) Vᵀ` of a symmetric matrix, as
/// `(e, V)`, by cyclic Jacobi rotations (allocation-free, for the small
/// fixed sizes of a joint space): sweeps until the off-diagonal part is
/// below 1e-15 of `|a|` (quadratic convergence: a few sweeps), at most 64.
fn symmetric_eigen<const N: usize>(a: &Matrix<N>) -> (Vector<N>, Matrix<N>) {
    let mut a = *a;
    let mut v = Matrix::<N>::identity();
    let norm = a.norm();
    for _ in 0..64 {
        let off: f64 = (0..N).flat_map(|p| ((p + 1)..N).map(move |q| (p, q))).map(|(p, q)| a[(p, q)].powi(2)).sum();
        if off.sqrt() <= 1e-15 * norm {
            break;
        }
        for p in 0..N {
            for q in (p + 1)..N {
                let apq = a[(p, q)];
                if apq.abs() <= f64::MIN_POSITIVE {
                    continue;
                }
                // The rotation that zeroes a_pq: t = tan φ, the smaller root.
                let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..N {
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..N {
                    let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
                for k in 0..N {
                    let (vkp, vkq) = (v[(k, p)], v[(k, q)]);
                    v[(k, p)] = c * vkp - s * vkq;
                    v[(k, q)] = s * vkp + c * vkq;
                }
            }
        }
    }
    (a.diagonal(), v)
}

/// The one value of `v` if all its entries are equal.
fn uniform<const N: usize>(v: &Vector<N>) -> Option<f64> {
    let first = v[0];
    v.iter().all(|x| x.to_bits() == first.to_bits()).then_some(first)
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
        let linv = rz.cholesky()?.l().try_inverse()?;
        let reduced = &linv * &kz * linv.transpose();
        let eigen = SymmetricEigen::new((&reduced + reduced.transpose()) * 0.5);
        let w = linv.transpose() * &eigen.eigenvectors;
        let wt = w.transpose();
        let terminal = match &weights.terminal {
            None => None,
            Some(p) => {
                let c = [DVector::from_fn(z, |j, _| a(z, j)), DVector::from_element(z, t)];
                let c_hat = [&wt * &c[0], &wt * &c[1]];
                Some(Terminal {
                    p_inverse: p.clone().cholesky()?.inverse(),
                    c,
                    c_hat,
                    capacitance: DMatrix::zeros(2 * N, 2 * N),
                    capacitance_inverse: DMatrix::zeros(2 * N, 2 * N),
                    y: vec![0.0; N * z * 2 * N],
                })
            }
        };
        Some(Self {
            horizon: z,
            w,
            wt,
            lambda: eigen.eigenvalues,
            terminal,
            v: DMatrix::zeros(N, N),
            mu: Vector::<N>::zeros(),
            mass_inverse: Matrix::<N>::zeros(),
            d: DMatrix::zeros(N, z),
            modes: vec![DMatrix::zeros(z, z); N],
            scratch: DMatrix::zeros(N, z),
            scratch2: DMatrix::zeros(N, z),
            work: vec![0.0; N * z],
            work2: vec![0.0; N * z],
        })
    }

    /// Prepares `H⁻¹` for the step's `M⁻¹` (symmetric positive definite).
    /// Returns `false` when `M⁻¹` or the terminal capacitance is not
    /// positive definite.
    pub fn factor(&mut self, mass_inverse: &Matrix<N>) -> bool {
        let (mu, vectors) = symmetric_eigen(mass_inverse);
        if mu.iter().any(|&e| !(e > 0.0 && e.is_finite())) {
            return false;
        }
        for (i, j) in (0..N).flat_map(|i| (0..N).map(move |j| (i, j))) {
            self.v[(i, j)] = vectors[(i, j)];
        }
        self.mu = mu;
        self.mass_inverse = *mass_inverse;
        // M = V Σ Vᵀ with σ_j = 1 / μ_j, μ_j the eigenvalues of M⁻¹.
        for i in 0..self.horizon {
            for j in 0..N {
                let sigma2 = 1.0 / (mu[j] * mu[j]);
                self.d[(j, i)] = sigma2 / (self.lambda[i] + sigma2);
            }
        }
        let Some(terminal) = self.terminal.as_mut() else { return true };
        // C = P⁻¹ + G H₀⁻¹ Gᵀ, block (k, l) = V diag(μ_j² Σ_i ĉ_k,i ĉ_l,i d_ij) Vᵀ.
        let mut c = std::mem::take(&mut terminal.capacitance);
        c.copy_from(&terminal.p_inverse);
        for (k, l) in [(0, 0), (0, 1), (1, 1)] {
            let e = Vector::<N>::from_fn(|j, _| {
                let sum: f64 =
                    (0..self.horizon).map(|i| terminal.c_hat[k][i] * terminal.c_hat[l][i] * self.d[(j, i)]).sum();
                mu[j] * mu[j] * sum
            });
            for r1 in 0..N {
                for r2 in 0..N {
                    let block: f64 = (0..N).map(|j| self.v[(r1, j)] * e[j] * self.v[(r2, j)]).sum();
                    c[(k * N + r1, l * N + r2)] += block;
                    if k != l {
                        c[(l * N + r2, k * N + r1)] += block;
                    }
                }
            }
        }
        // C⁻¹ by the Cholesky factor, in place (the buffers are reused).
        let Some(factor) = c.cholesky() else {
            terminal.capacitance = DMatrix::zeros(2 * N, 2 * N);
            return false;
        };
        terminal.capacitance_inverse.fill_with_identity();
        factor.solve_mut(&mut terminal.capacitance_inverse);
        terminal.capacitance = factor.unpack();
        true
    }

    /// `H₀⁻¹ x` (`N Z` values, step after step) into `out`.
    fn apply_h0(
        (v, w, wt, d): (&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>),
        (scratch, scratch2): (&mut DMatrix<f64>, &mut DMatrix<f64>),
        x: &[f64],
        out: &mut [f64],
    ) {
        let z = w.nrows();
        let x = nalgebra::DMatrixView::from_slice(x, N, z);
        // vec(V (d ∘ (Vᵀ X W)) Wᵀ).
        scratch2.gemm_tr(1.0, v, &x, 0.0);
        scratch.gemm(1.0, scratch2, w, 0.0);
        scratch.component_mul_assign(d);
        scratch2.gemm(1.0, v, scratch, 0.0);
        let mut out = nalgebra::DMatrixViewMut::from_slice(out, N, z);
        out.gemm(1.0, scratch2, wt, 0.0);
    }

    /// `H⁻¹ x` into `out` (both `N Z` values, step after step), for the
    /// `M⁻¹` of the last [`StructuredInverse::factor`]. Does not allocate.
    pub fn solve(&mut self, x: &[f64], out: &mut [f64]) {
        let parts = (&self.v, &self.w, &self.wt, &self.d);
        let scratch = (&mut self.scratch, &mut self.scratch2);
        Self::apply_h0(parts, (&mut *scratch.0, &mut *scratch.1), x, out);
        let Some(terminal) = &self.terminal else { return };
        // u = G y0: u_k = M⁻¹ (Y0 c_k), Y0 = H₀⁻¹ x as N x Z.
        let z = self.horizon;
        let u = [0, 1].map(|k| {
            let mut yc = Vector::<N>::zeros();
            for j in 0..z {
                for n in 0..N {
                    yc[n] += out[j * N + n] * terminal.c[k][j];
                }
            }
            self.mass_inverse * yc
        });
        // t = C⁻¹ u; v = Gᵀ t = sum_k c_k ⊗ M⁻¹ t_k.
        let ci = &terminal.capacitance_inverse;
        let t = [0, 1].map(|k| {
            Vector::<N>::from_fn(|r, _| {
                (0..N).map(|c| ci[(k * N + r, c)] * u[0][c] + ci[(k * N + r, N + c)] * u[1][c]).sum()
            })
        });
        let m = t.map(|tk| self.mass_inverse * tk);
        for (j, block) in self.work.chunks_exact_mut(N).enumerate() {
            let column = m[0] * terminal.c[0][j] + m[1] * terminal.c[1][j];
            block.copy_from_slice(column.as_slice());
        }
        // out = y0 - H₀⁻¹ v.
        Self::apply_h0(parts, (&mut *scratch.0, &mut *scratch.1), &self.work, &mut self.work2);
        for (o, c) in out.iter_mut().zip(&self.work2) {
            *o -= c;
        }
    }

    /// Writes `H⁻¹` (`N Z x N Z`, column-major, both triangles) for the last
    /// [`StructuredInverse::factor`], with rows and columns divided by
    /// `scale` (the inverse of the equilibrated `diag(scale) H
    /// diag(scale)`; ones for `H⁻¹` itself). Entry `((a, p), (b, q))` of
    /// `H₀⁻¹` (steps `a`, `b`, joints `p`, `q`) is `Σ_j V_pj V_qj T_j(a, b)`
    /// with `T_j = W diag(d_{·j}) Wᵀ`: `O(N Z³ + Z² N³)`; the terminal
    /// weight subtracts `Ŷ C⁻¹ Ŷᵀ`, `Ŷ = H₀⁻¹ Gᵀ`, in `O(Z² N³)`. Does not
    /// allocate.
    pub fn write_inverse(&mut self, scale: &[f64], out: &mut [f64]) {
        let z = self.horizon;
        let m = N * z;
        for (j, t) in self.modes.iter_mut().enumerate() {
            for a in 0..z {
                for b in 0..=a {
                    let v: f64 = (0..z).map(|i| self.w[(a, i)] * self.d[(j, i)] * self.w[(b, i)]).sum();
                    t[(a, b)] = v;
                    t[(b, a)] = v;
                }
            }
        }
        for a in 0..z {
            for b in 0..=a {
                for p in 0..N {
                    for q in 0..N {
                        let v: f64 = (0..N).map(|j| self.v[(p, j)] * self.v[(q, j)] * self.modes[j][(a, b)]).sum();
                        let (row, col) = (a * N + p, b * N + q);
                        out[col * m + row] = v;
                        out[row * m + col] = v;
                    }
                }
            }
        }
        if let Some(terminal) = self.terminal.as_mut() {
            // Ŷ's column (k, r) = vec(V E Wᵀ), E_ji = μ_j V_rj ĉ_k,i d_ij.
            for k in 0..2 {
                for r in 0..N {
                    for i in 0..z {
                        for j in 0..N {
                            self.scratch[(j, i)] = self.mu[j] * self.v[(r, j)] * terminal.c_hat[k][i] * self.d[(j, i)];
                        }
                    }
                    self.scratch2.gemm(1.0, &self.v, &self.scratch, 0.0);
                    let column = &mut terminal.y[(k * N + r) * m..(k * N + r + 1) * m];
                    nalgebra::DMatrixViewMut::from_slice(column, N, z).gemm(1.0, &self.scratch2, &self.wt, 0.0);
                }
            }
            // H⁻¹ = H₀⁻¹ - Ŷ C⁻¹ Ŷᵀ, the lower triangle mirrored.
            let (y, ci) = (&terminal.y, &terminal.capacitance_inverse);
            for col in 0..m {
                let t = [0, 1].map(|k| {
                    Vector::<N>::from_fn(|r, _| (0..2 * N).map(|b| ci[(k * N + r, b)] * y[b * m + col]).sum())
                });
                for row in col..m {
                    let low_rank: f64 = (0..N).map(|a| y[a * m + row] * t[0][a] + y[(N + a) * m + row] * t[1][a]).sum();
                    let v = out[col * m + row] - low_rank;
                    out[col * m + row] = v;
                    out[row * m + col] = v;
                }
            }
        }
        for col in 0..m {
            for row in 0..m {
                out[col * m + row] /= scale[row] * scale[col];
            }
        }
    }
}
