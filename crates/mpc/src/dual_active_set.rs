use faer::MatRef;

use crate::factor::SubmatrixFactor;
use crate::kernels::{axpy, cholesky_in_place};
use crate::qp::{BoxQp, BoxQpSolver, QpInfo, QpStatus};

/// Dual active-set method (Goldfarb–Idnani) for strictly convex box QPs.
///
/// With `S = H⁻¹` and the signed bound multipliers `ν = λ_upper - λ_lower`,
/// the KKT point is `x = x* - S ν`, where `x* = -S f` is the unconstrained
/// minimiser. The method keeps a dual-feasible working set `W` (empty on a
/// cold start) with `S_WW ν_W = x*_W - b_W`, so that the bounds in `W` hold
/// with equality, and repeatedly adds the most violated bound `p`: it raises
/// `|ν_p|` along the direction that keeps `x_W = b_W` until either `x_p`
/// reaches its bound (`p` joins `W`) or a multiplier in `W` reaches zero
/// (that bound leaves `W`, and the step goes on). The dual objective rises
/// strictly, so no working set repeats; it stops when no bound is violated
/// by more than `1e-12 (1 + |b|)`.
///
/// Per solve: one Cholesky factorisation of `H` and the explicit inverse `S`
/// (O(m³), about m³/2 flops); per working-set change O(k² + m k), with the
/// factor of `S_WW` kept up to date. A warm start proposes as `W` the bounds
/// on which the projected warm start lies; proposed bounds whose multiplier
/// has the wrong sign are dropped one at a time (the most wrong first). All
/// buffers are allocated at construction.
pub struct DualActiveSet {
    m: usize,
    /// `L` of `H = L Lᵀ`, column-major (lower triangle).
    l: Vec<f64>,
    /// `W = L⁻¹`, row-major (lower triangle).
    w: Vec<f64>,
    /// `S = H⁻¹ = Wᵀ W`, column-major, both triangles.
    s: Vec<f64>,
    /// Factor of `S_WW`; its indices are the working set.
    factor: SubmatrixFactor,
    /// Side of each working-set member, by variable (`true`: upper bound).
    at_upper: Vec<bool>,
    in_set: Vec<bool>,
    /// Unconstrained minimiser `x*`.
    x_star: Vec<f64>,
    /// `ν_W`, in factor order.
    nu: Vec<f64>,
    /// `L⁻¹ S_Wp` (the factor row of a joining bound), in factor order.
    v: Vec<f64>,
    /// `S_WW⁻¹ S_Wp`, in factor order.
    r: Vec<f64>,
    /// Primal direction `S_{:,p} - S_{:,W} r`.
    z: Vec<f64>,
    max_iterations: usize,
}

#[allow(clippy::needless_range_loop, reason = "x, the bounds and the working-set flags share the index")]
impl DualActiveSet {
    /// A solver for QPs of dimension `m`; `max_iterations` caps the
    /// working-set changes (e.g. `10 m`).
    pub fn new(m: usize, max_iterations: usize) -> Self {
        Self {
            m,
            l: vec![0.0; m * m],
            w: vec![0.0; m * m],
            s: vec![0.0; m * m],
            factor: SubmatrixFactor::new(m),
            at_upper: vec![false; m],
            in_set: vec![false; m],
            x_star: vec![0.0; m],
            nu: vec![0.0; m],
            v: vec![0.0; m],
            r: vec![0.0; m],
            z: vec![0.0; m],
            max_iterations,
        }
    }

    /// `H = L Lᵀ` (Cholesky), `W = L⁻¹`, `S = Wᵀ W` and `x* = -S f`;
    /// `false` if `H` is not (numerically) positive definite. Every inner
    /// loop is an update `y += a x` of a contiguous slice (no reductions,
    /// which would serialise on the adder's latency). faer's triangular
    /// inverse and triangular product do the same in about 1.5 times the
    /// time at m = 20 (measured in closed loop), so they are not used here.
    fn invert(&mut self, qp: &BoxQp) -> bool {
        let m = self.m;
        let (l, w, s) = (&mut self.l, &mut self.w, &mut self.s);
        for j in 0..m {
            l[j * m..(j + 1) * m].copy_from_slice(qp.h.col_as_slice(j));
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
        // S = Σ_c W_cᵀ W_c (rank-one updates with the rows of W) on the
        // lower triangle, then mirrored.
        s.fill(0.0);
        for c in 0..m {
            let row = &w[c * m..c * m + c + 1];
            for (j, &a) in row.iter().enumerate() {
                axpy(&mut s[j * m + j..j * m + c + 1], a, &row[j..]);
            }
        }
        for j in 0..m {
            for i in (j + 1)..m {
                s[i * m + j] = s[j * m + i];
            }
        }
        self.x_star.fill(0.0);
        for j in 0..m {
            axpy(&mut self.x_star, -qp.f[j], &s[j * m..(j + 1) * m]);
        }
        true
    }

    /// Bound value of working-set member `i`.
    fn bound(&self, qp: &BoxQp, i: usize) -> f64 {
        if self.at_upper[i] { qp.upper[i] } else { qp.lower[i] }
    }

    /// `ν_W = S_WW⁻¹ (x*_W - b_W)` and `x = x* - S_{:,W} ν_W`.
    fn solve_multipliers(&mut self, qp: &BoxQp, x: &mut [f64]) {
        let k = self.factor.indices().len();
        for a in 0..k {
            let i = self.factor.indices()[a];
            self.nu[a] = self.x_star[i] - self.bound(qp, i);
        }
        self.factor.solve_in_place(&mut self.nu[..k]);
        self.primal_from_multipliers(x);
    }

    /// `x = x* - S_{:,W} ν_W`.
    fn primal_from_multipliers(&self, x: &mut [f64]) {
        let m = self.m;
        x[..m].copy_from_slice(&self.x_star);
        for (a, &j) in self.factor.indices().iter().enumerate() {
            let nu = self.nu[a];
            for (xi, sij) in x.iter_mut().zip(&self.s[j * m..j * m + m]) {
                *xi -= sij * nu;
            }
        }
    }

    /// Removes working-set position `a` (its multiplier is dropped).
    fn drop_member(&mut self, a: usize) {
        let i = self.factor.indices()[a];
        self.in_set[i] = false;
        let k = self.factor.indices().len();
        self.nu.copy_within(a + 1..k, a);
        self.factor.remove(a);
    }

    /// Drops proposed members with a multiplier of the wrong sign, the most
    /// wrong first, until the working set is dual feasible.
    fn make_dual_feasible(&mut self, qp: &BoxQp, x: &mut [f64]) -> usize {
        let mut drops = 0;
        loop {
            self.solve_multipliers(qp, x);
            let mut worst = (0.0, None);
            for (a, &i) in self.factor.indices().iter().enumerate() {
                let wrong = if self.at_upper[i] { -self.nu[a] } else { self.nu[a] };
                if wrong > worst.0 {
                    worst = (wrong, Some(a));
                }
            }
            match worst.1 {
                Some(a) => {
                    self.drop_member(a);
                    drops += 1;
                }
                None => return drops,
            }
        }
    }

    /// The most violated bound outside the working set: `(i, upper?)`.
    fn most_violated(&self, qp: &BoxQp, x: &[f64]) -> Option<(usize, bool)> {
        let mut worst = (0.0, None);
        for i in 0..self.m {
            if self.in_set[i] {
                continue;
            }
            let (l, u) = (qp.lower[i], qp.upper[i]);
            let over = x[i] - u - 1e-12 * (1.0 + u.abs());
            let under = l - x[i] - 1e-12 * (1.0 + l.abs());
            if over > worst.0 {
                worst = (over, Some((i, true)));
            } else if under > worst.0 {
                worst = (under, Some((i, false)));
            }
        }
        worst.1
    }
}

#[allow(clippy::needless_range_loop, reason = "x, the bounds and the working-set flags share the index")]
impl BoxQpSolver for DualActiveSet {
    fn name(&self) -> &'static str {
        "dual-active-set"
    }

    fn solve(&mut self, qp: &BoxQp, x: &mut [f64]) -> QpInfo {
        let m = qp.dim();
        let fallback = |x: &mut [f64]| {
            for i in 0..m {
                x[i] = if x[i].is_finite() { x[i] } else { 0.0 }.clamp(qp.lower[i], qp.upper[i]);
            }
        };
        if !self.invert(qp) {
            fallback(x);
            return QpInfo { status: QpStatus::Failed, iterations: 0 };
        }
        // Proposed working set: the bounds the projected warm start lies on.
        for i in 0..m {
            let (l, u) = (qp.lower[i], qp.upper[i]);
            let xi = if x[i].is_finite() { x[i].clamp(l, u) } else { f64::NAN };
            self.in_set[i] = xi <= l || xi >= u;
            self.at_upper[i] = xi >= u;
        }
        let in_set = &self.in_set;
        let s = MatRef::from_column_major_slice(&self.s, m, m);
        if !self.factor.factorise(s, (0..m).filter(|&i| in_set[i])) {
            for flag in self.in_set.iter_mut() {
                *flag = false;
            }
            self.factor.factorise(s, std::iter::empty());
        }
        let mut iterations = self.make_dual_feasible(qp, x);
        while let Some((p, upper)) = self.most_violated(qp, x) {
            let sign = if upper { 1.0 } else { -1.0 };
            let target = if upper { qp.upper[p] } else { qp.lower[p] };
            let mut nu_p = 0.0;
            loop {
                if iterations >= self.max_iterations {
                    fallback(x);
                    return QpInfo { status: QpStatus::MaxIterations, iterations };
                }
                iterations += 1;
                // v = L⁻¹ S_Wp (the factor row p would get), r = L⁻ᵀ v =
                // S_WW⁻¹ S_Wp, θ = S_pp - |v|² > 0 (Schur complement),
                // z = S_{:,p} - S_{:,W} r.
                let k = self.factor.indices().len();
                for (a, &j) in self.factor.indices().iter().enumerate() {
                    self.v[a] = self.s[p * m + j];
                }
                self.factor.forward_in_place(&mut self.v[..k]);
                let s_pp = self.s[p * m + p];
                let theta = s_pp - self.v[..k].iter().map(|x| x * x).sum::<f64>();
                self.r[..k].copy_from_slice(&self.v[..k]);
                self.factor.backward_in_place(&mut self.r[..k]);
                self.z.copy_from_slice(&self.s[p * m..p * m + m]);
                for (a, &j) in self.factor.indices().iter().enumerate() {
                    let ra = self.r[a];
                    for (zi, sij) in self.z.iter_mut().zip(&self.s[j * m..j * m + m]) {
                        *zi -= sij * ra;
                    }
                }
                if theta.is_nan() || theta <= 0.0 {
                    fallback(x);
                    return QpInfo { status: QpStatus::Failed, iterations };
                }
                // Raising |ν_p| by t moves x by -sign t z and ν_W by -sign t r.
                let full = (x[p] - target).abs() / theta;
                let mut step = (full, None);
                for (a, &j) in self.factor.indices().iter().enumerate() {
                    let rate = sign * self.r[a];
                    let nu = self.nu[a];
                    let shrinking = if self.at_upper[j] { rate > 0.0 } else { rate < 0.0 };
                    if shrinking {
                        let t = (nu / rate).max(0.0);
                        if t < step.0 {
                            step = (t, Some(a));
                        }
                    }
                }
                let t = step.0;
                for (xi, zi) in x.iter_mut().zip(&self.z) {
                    *xi -= sign * t * zi;
                }
                for a in 0..k {
                    self.nu[a] -= sign * t * self.r[a];
                }
                nu_p += sign * t;
                match step.1 {
                    Some(a) => self.drop_member(a),
                    None => {
                        self.in_set[p] = true;
                        self.at_upper[p] = upper;
                        let s = MatRef::from_column_major_slice(&self.s, m, m);
                        if !self.factor.append_row(p, &self.v[..k], theta, s_pp) && !self.factor.refactorise(s) {
                            fallback(x);
                            return QpInfo { status: QpStatus::Failed, iterations };
                        }
                        self.nu[k] = nu_p;
                        break;
                    }
                }
            }
        }
        // x from the multipliers, free of the rounding the steps piled up.
        self.primal_from_multipliers(x);
        for &i in self.factor.indices() {
            x[i] = self.bound(qp, i);
        }
        fallback(x);
        QpInfo { status: QpStatus::Optimal, iterations }
    }
}
