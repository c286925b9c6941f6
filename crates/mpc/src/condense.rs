use cesmpc_model::{Matrix, TaylorStep, Vector};
use faer::Mat;
use nalgebra::DMatrix;

use cesmpc_qp::BoxQp;

/// Weights of the cost (16)/(19): diagonal `Q1` (position), `Q2` (velocity),
/// `R` (torque), `S` (torque rate, beyond the paper), and an optional
/// terminal weight replacing `Q_t` in the last block (`2N x 2N`, ordered
/// `[q; q']`).
///
/// The torque-rate term adds `1/2 sum_{k=0}^{Z-1} |τ(h+k) - τ(h+k-1)|²_S`
/// to the cost, with `τ(h-1)` the torque applied over the last period
/// (docs/paper-notes.md, "Torque-rate weight").
#[derive(Debug, Clone, PartialEq)]
pub struct Weights<const N: usize> {
    /// Diagonal of `Q1`, 1/rad².
    pub q1: Vector<N>,
    /// Diagonal of `Q2`, s²/rad².
    pub q2: Vector<N>,
    /// Diagonal of `R_t`, 1/(N m)².
    pub r: Vector<N>,
    /// Diagonal of the torque-rate weight `S`, 1/(N m)² (per sample of
    /// torque change; zero: no rate term, the paper's cost).
    pub rate: Vector<N>,
    /// Terminal weight for `x(h+Z)`, if any.
    pub terminal: Option<DMatrix<f64>>,
}

/// Builds the condensed QP of eq. (17)-(19) for the Taylor model.
///
/// With `B = B̄ M⁻¹` frozen, block `(i, j)` of the prediction matrix `G`
/// (state `x(h+i)`, torque `τ(h+j)`, `j < i`) is `[a_ij I; T I] M⁻¹` with
/// `a_ij = T² (i - j - 1/2)`. Hence `H = D K D + R̄` with `D = I_Z ⊗ M⁻¹` and a
/// constant `K` (kept once [`Condenser::prepare_hessian`] has computed it:
/// a condenser that builds only `f` need not hold its `Z² N²` values), and
/// the free response is
/// `q + iT q' + T² i²/2 f`, `q' + iT f`.
#[derive(Debug, Clone)]
pub struct Condenser<const N: usize> {
    horizon: usize,
    period: f64,
    weights: Weights<N>,
    /// `K_jk`, row-major over `(j, k)` blocks, once
    /// [`Condenser::prepare_hessian`] has computed them (empty before).
    k_blocks: Vec<Matrix<N>>,
}

impl<const N: usize> Weights<N> {
    /// Position, velocity and torque weights, with no torque-rate term and
    /// no terminal weight.
    pub fn new(q1: Vector<N>, q2: Vector<N>, r: Vector<N>) -> Self {
        Self { q1, q2, r, rate: Vector::zeros(), terminal: None }
    }
}

impl<const N: usize> Condenser<N> {
    /// The condenser for horizon `Z >= 1` and period `T > 0` (checked by
    /// the caller, see [`crate::MpcProblem::validate`]). It keeps no `K`
    /// until [`Condenser::prepare_hessian`].
    pub fn new(horizon: usize, period: f64, weights: Weights<N>) -> Self {
        Self { horizon, period, weights, k_blocks: Vec::new() }
    }

    /// Computes and keeps `K` (`Z² N²` values), for [`Condenser::hessian`]
    /// and [`Condenser::k_matrix`]; without it, each of their calls
    /// recomputes `K` (`O(Z³ N²)`, without allocating).
    pub fn prepare_hessian(&mut self) {
        if self.k_blocks.is_empty() {
            let z = self.horizon;
            self.k_blocks = (0..z * z).map(|b| self.compute_k_block(b / z, b % z)).collect();
        }
    }

    /// `K_jk`, kept or computed.
    fn k_block(&self, j: usize, k: usize) -> Matrix<N> {
        match self.k_blocks.get(j * self.horizon + k) {
            Some(block) => *block,
            None => self.compute_k_block(j, k),
        }
    }

    /// `K_jk = Σ_{i > max(j, k)} (a_ij a_ik Q1 + T² Q2)`, the last block `i = Z`
    /// with the terminal weight's blocks instead when there is one.
    fn compute_k_block(&self, j: usize, k: usize) -> Matrix<N> {
        let (z, t, weights) = (self.horizon, self.period, &self.weights);
        let a = |i: usize, j: usize| t * t * (i as f64 - j as f64 - 0.5);
        let q1 = Matrix::<N>::from_diagonal(&weights.q1);
        let q2 = Matrix::<N>::from_diagonal(&weights.q2);
        let block = |p: &DMatrix<f64>, r: usize, c: usize| Matrix::<N>::from_fn(|i, j| p[(r * N + i, c * N + j)]);
        let mut s = Matrix::<N>::zeros();
        for i in (j.max(k) + 1)..=z {
            let (aj, ak) = (a(i, j), a(i, k));
            match (&weights.terminal, i == z) {
                (Some(p), true) => {
                    s += block(p, 0, 0) * (aj * ak)
                        + block(p, 0, 1) * (aj * t)
                        + block(p, 1, 0) * (t * ak)
                        + block(p, 1, 1) * (t * t);
                }
                _ => s += q1 * (aj * ak) + q2 * (t * t),
            }
        }
        s
    }

    /// The constant `K` of `H = D K D + R̄` (`N Z x N Z`), in which the
    /// Hessian in joint-acceleration coordinates `u = D τ` is `K + D⁻¹ R̄ D⁻¹`:
    /// state-independent exactly when `R = 0`.
    pub fn k_matrix(&self) -> Mat<f64> {
        let z = self.horizon;
        let mut k = Mat::zeros(N * z, N * z);
        for j in 0..z {
            for l in 0..z {
                let block = self.k_block(j, l);
                for (r, c) in (0..N).flat_map(|r| (0..N).map(move |c| (r, c))) {
                    k[(j * N + r, l * N + c)] = block[(r, c)];
                }
            }
        }
        k
    }

    /// The horizon `Z`.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The sampling period `T`, s.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Number of decision variables `N Z`.
    pub fn dim(&self) -> usize {
        N * self.horizon
    }

    /// The terminal coupling error as an affine function of the torques,
    /// `δ(h+Z) = G_Z U + r_Z`, written into `g` (`2N x NZ`) and `r` (`2N`),
    /// for the reference `(q_rc, q_rc')` at `h + Z`.
    pub fn terminal_map(
        &self,
        step: &TaylorStep<N>,
        q: &Vector<N>,
        qd: &Vector<N>,
        target: &(Vector<N>, Vector<N>),
        g: &mut DMatrix<f64>,
        r: &mut nalgebra::DVector<f64>,
    ) {
        let z = self.horizon;
        let t = self.period;
        let minv = &step.mass_inverse;
        for j in 0..z {
            let a = t * t * (z as f64 - j as f64 - 0.5);
            for row in 0..N {
                for col in 0..N {
                    g[(row, j * N + col)] = a * minv[(row, col)];
                    g[(N + row, j * N + col)] = t * minv[(row, col)];
                }
            }
        }
        self.terminal_offset(step, q, qd, target, r.as_mut_slice());
    }

    /// `r_Z` of [`Condenser::terminal_map`] into `r` (`2N`, `[q; q']`): the
    /// free response's deviation from `target` at `h + Z`.
    pub fn terminal_offset(
        &self,
        step: &TaylorStep<N>,
        q: &Vector<N>,
        qd: &Vector<N>,
        target: &(Vector<N>, Vector<N>),
        r: &mut [f64],
    ) {
        let zf = self.horizon as f64;
        let t = self.period;
        let rq = q + qd * (zf * t) + step.drift * (0.5 * t * t * zf * zf) - target.0;
        let rv = qd + step.drift * (zf * t) - target.1;
        r[..N].copy_from_slice(rq.as_slice());
        r[N..2 * N].copy_from_slice(rv.as_slice());
    }

    /// Fills `qp.h` and `qp.f` for the current state `(q, q')`, the frozen
    /// Taylor model `step`, the reference `reference(i) = (q_rc, q_rc')` at
    /// `h + i`, `i = 1..=Z`, and the torque `previous = τ(h-1)` applied over
    /// the last period (read only by the torque-rate term). Bounds are left
    /// to the caller.
    ///
    /// The rate term `1/2 sum_k |τ_k - τ_{k-1}|²_S = 1/2 |L U - e_0 ⊗ τ(h-1)|²_S`
    /// (`L` the block difference matrix) adds `Lᵀ S̄ L` to `H` (`2S` on the
    /// diagonal blocks but the last, `S` on the last, `-S` beside the
    /// diagonal) and `-S τ(h-1)` to the first block of `f`.
    pub fn build(
        &self,
        step: &TaylorStep<N>,
        q: &Vector<N>,
        qd: &Vector<N>,
        reference: impl Fn(usize) -> (Vector<N>, Vector<N>),
        previous: &Vector<N>,
        qp: &mut BoxQp,
    ) {
        self.hessian(step, qp);
        let f = qp.f.as_mut().try_as_col_major_mut().expect("an owned column is contiguous").as_slice_mut();
        self.linear(step, q, qd, reference, previous, f);
    }

    /// Fills `qp.h` of [`Condenser::build`] for the frozen Taylor model `step`.
    pub fn hessian(&self, step: &TaylorStep<N>, qp: &mut BoxQp) {
        let z = self.horizon;
        let minv = &step.mass_inverse;
        for j in 0..z {
            for k in j..z {
                let mut b = minv * self.k_block(j, k) * minv;
                let s = &self.weights.rate;
                if j == k {
                    let rate_blocks = if j + 1 < z { 2.0 } else { 1.0 };
                    for d in 0..N {
                        b[(d, d)] += self.weights.r[d] + rate_blocks * s[d];
                    }
                } else if k == j + 1 {
                    for d in 0..N {
                        b[(d, d)] -= s[d];
                    }
                }
                for r in 0..N {
                    for c in 0..N {
                        qp.h[(j * N + r, k * N + c)] = b[(r, c)];
                        qp.h[(k * N + c, j * N + r)] = b[(r, c)];
                    }
                }
            }
        }
    }

    /// Writes `f` of [`Condenser::build`] (`N Z` values) for the state `(q,
    /// q')`, the Taylor model `step`, the reference and the previous torque:
    /// `O(Z N²)`, without the Hessian.
    pub fn linear(
        &self,
        step: &TaylorStep<N>,
        q: &Vector<N>,
        qd: &Vector<N>,
        reference: impl Fn(usize) -> (Vector<N>, Vector<N>),
        previous: &Vector<N>,
        f: &mut [f64],
    ) {
        let z = self.horizon;
        let t = self.period;
        let minv = &step.mass_inverse;
        // s_j = sum_{i > j} (a_ij w_i^q + T w_i^v), f_j = M⁻¹ s_j, with w_i
        // the weighted residual of the free response at h + i.
        let mut acc_a = Vector::<N>::zeros(); // sum_{i > j} w_i^q (i - 1/2)
        let mut acc_w = Vector::<N>::zeros(); // sum_{i > j} w_i^q
        let mut acc_v = Vector::<N>::zeros(); // sum_{i > j} w_i^v
        for i in (1..=z).rev() {
            let fi = i as f64;
            let (q_rc, qd_rc) = reference(i);
            let rq = q + qd * (fi * t) + step.drift * (0.5 * t * t * fi * fi) - q_rc;
            let rv = qd + step.drift * (fi * t) - qd_rc;
            let (wq, wv) = match (&self.weights.terminal, i == z) {
                (Some(p), true) => {
                    let top = Vector::<N>::from_fn(|r, _| {
                        (0..N).map(|c| p[(r, c)] * rq[c] + p[(r, N + c)] * rv[c]).sum::<f64>()
                    });
                    let bottom = Vector::<N>::from_fn(|r, _| {
                        (0..N).map(|c| p[(N + r, c)] * rq[c] + p[(N + r, N + c)] * rv[c]).sum::<f64>()
                    });
                    (top, bottom)
                }
                _ => (self.weights.q1.component_mul(&rq), self.weights.q2.component_mul(&rv)),
            };
            acc_a += wq * (fi - 0.5);
            acc_w += wq;
            acc_v += wv;
            // Block j = i - 1 collects all i' >= i: a_{i'j} = T² (i' - j - 1/2).
            let j = i - 1;
            let sj = (acc_a - acc_w * j as f64) * (t * t) + acc_v * t;
            let mut fj = minv * sj;
            if j == 0 {
                fj -= self.weights.rate.component_mul(previous);
            }
            f[j * N..(j + 1) * N].copy_from_slice(fj.as_slice());
        }
    }
}
