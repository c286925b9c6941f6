use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltRegularization, cholesky_in_place, cholesky_in_place_scratch};
use faer::{MatMut, Par};

use crate::qp::{BoxQp, BoxQpSolver, QpInfo, QpStatus};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Free,
    Lower,
    Upper,
}

/// Primal active-set method for strictly convex box QPs.
///
/// The working set holds the variables fixed at a bound. Each iteration
/// solves the equality-constrained subproblem on the free variables
/// (`H_FF y = -(f_F + H_FW x_W)`), steps towards `y` until the first bound
/// blocks (which joins the working set), and at a full step releases the
/// bound with the most negative multiplier; it stops when all multipliers
/// are non-negative. The result is exact up to rounding. Any warm start
/// works: it is projected onto the box and the variables it leaves on a bound
/// form the initial working set.
///
/// The Cholesky factor of `H_FF` is computed once per solve (faer) and then
/// kept up to date as the working set changes: a variable that leaves the
/// free set is a row-and-column deletion followed by a rank-one update of the
/// trailing block, one that joins it is an appended row (forward
/// substitution); both O(k²) instead of the O(k³) refactorisation. A join
/// that would lose positive definiteness to rounding triggers a fresh
/// factorisation. All buffers are allocated at construction.
pub struct ActiveSet {
    m: usize,
    bounds: Vec<Bound>,
    /// Free variables in the order of the factor.
    free: Vec<usize>,
    /// Lower-triangular factor, column-major with stride `m`.
    l: Vec<f64>,
    y: Vec<f64>,
    v: Vec<f64>,
    gradient: Vec<f64>,
    stack: MemBuffer,
    max_iterations: usize,
    multiplier_tolerance: f64,
}

impl ActiveSet {
    /// A solver for QPs of dimension `m`; `max_iterations` caps the
    /// working-set changes (e.g. `10 m`).
    pub fn new(m: usize, max_iterations: usize) -> Self {
        Self {
            m,
            bounds: vec![Bound::Free; m],
            free: Vec::with_capacity(m),
            l: vec![0.0; m * m],
            y: vec![0.0; m],
            v: vec![0.0; m],
            gradient: vec![0.0; m],
            stack: MemBuffer::new(cholesky_in_place_scratch::<f64>(m, Par::Seq, Default::default())),
            max_iterations,
            multiplier_tolerance: 1e-12,
        }
    }

    fn at(&self, r: usize, c: usize) -> f64 {
        self.l[c * self.m + r]
    }

    fn set(&mut self, r: usize, c: usize, value: f64) {
        self.l[c * self.m + r] = value;
    }

    /// Factorises `H_FF` from scratch; `false` if it is not positive definite.
    fn factorise(&mut self, qp: &BoxQp) -> bool {
        let k = self.free.len();
        for a in 0..k {
            for b in a..k {
                let value = qp.h[(self.free[b], self.free[a])];
                self.set(b, a, value);
            }
        }
        if k == 0 {
            return true;
        }
        let view = MatMut::from_column_major_slice_with_stride_mut(&mut self.l[..(k - 1) * self.m + k], k, k, self.m);
        cholesky_in_place(
            view,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(&mut self.stack),
            Default::default(),
        )
        .is_ok()
    }

    /// `y = H_FF⁻¹ (-(f_F + H_FW x_W))` with the current factor.
    fn solve_free(&mut self, qp: &BoxQp, x: &[f64]) {
        let k = self.free.len();
        for a in 0..k {
            let i = self.free[a];
            let mut r = -qp.f[i];
            for (j, b) in self.bounds.iter().enumerate() {
                if *b != Bound::Free {
                    r -= qp.h[(i, j)] * x[j];
                }
            }
            self.y[a] = r;
        }
        for a in 0..k {
            let mut s = self.y[a];
            for c in 0..a {
                s -= self.at(a, c) * self.y[c];
            }
            self.y[a] = s / self.at(a, a);
        }
        for a in (0..k).rev() {
            let mut s = self.y[a];
            for r in (a + 1)..k {
                s -= self.at(r, a) * self.y[r];
            }
            self.y[a] = s / self.at(a, a);
        }
    }

    /// Removes position `p` from the free set and the factor: delete row and
    /// column `p`, then a rank-one update of the trailing block with the
    /// deleted column's lower part.
    fn remove_free(&mut self, p: usize) {
        let k = self.free.len();
        let tail = k - p - 1;
        for j in 0..tail {
            self.v[j] = self.at(p + 1 + j, p);
        }
        // Shift: rows below p up by one in columns < p; the trailing block up
        // and left by one.
        for c in 0..p {
            for r in p..(k - 1) {
                let value = self.at(r + 1, c);
                self.set(r, c, value);
            }
        }
        for c in p..(k - 1) {
            for r in c..(k - 1) {
                let value = self.at(r + 1, c + 1);
                self.set(r, c, value);
            }
        }
        // Rank-one update L33 L33ᵀ + v vᵀ of the trailing block at (p, p).
        for j in 0..tail {
            let d = self.at(p + j, p + j);
            let r = d.hypot(self.v[j]);
            let (c, s) = (r / d, self.v[j] / d);
            self.set(p + j, p + j, r);
            for i in (j + 1)..tail {
                let lij = (self.at(p + i, p + j) + s * self.v[i]) / c;
                self.v[i] = c * self.v[i] - s * lij;
                self.set(p + i, p + j, lij);
            }
        }
        self.free.remove(p);
    }

    /// Appends variable `i` to the free set and the factor; `false` when the
    /// new pivot is not safely positive (then the caller refactorises).
    fn append_free(&mut self, qp: &BoxQp, i: usize) -> bool {
        let k = self.free.len();
        for a in 0..k {
            let mut s = qp.h[(self.free[a], i)];
            for c in 0..a {
                s -= self.at(a, c) * self.v[c];
            }
            self.v[a] = s / self.at(a, a);
        }
        let hii = qp.h[(i, i)];
        let d2 = hii - (0..k).map(|a| self.v[a] * self.v[a]).sum::<f64>();
        self.free.push(i);
        if d2.is_nan() || d2 <= 1e-12 * hii.abs() {
            return false;
        }
        for c in 0..k {
            let value = self.v[c];
            self.set(k, c, value);
        }
        self.set(k, k, d2.sqrt());
        true
    }
}

impl BoxQpSolver for ActiveSet {
    fn name(&self) -> &'static str {
        "active-set"
    }

    #[allow(clippy::needless_range_loop, reason = "x, the bounds and the working set share the index")]
    fn solve(&mut self, qp: &BoxQp, x: &mut [f64]) -> QpInfo {
        let m = qp.dim();
        for i in 0..m {
            let (l, u) = (qp.lower[i], qp.upper[i]);
            x[i] = if x[i].is_finite() { x[i].clamp(l, u) } else { 0.0f64.clamp(l, u) };
            self.bounds[i] = if x[i] <= l {
                Bound::Lower
            } else if x[i] >= u {
                Bound::Upper
            } else {
                Bound::Free
            };
        }
        self.free.clear();
        self.free.extend((0..m).filter(|&i| self.bounds[i] == Bound::Free));
        if !self.factorise(qp) {
            return QpInfo { status: QpStatus::Failed, iterations: 0 };
        }
        for iteration in 0..self.max_iterations {
            self.solve_free(qp, x);
            // Step from x_F towards y until the first bound blocks.
            let mut alpha = 1.0;
            let mut blocking = None;
            for (a, &i) in self.free.iter().enumerate() {
                let (y, xi) = (self.y[a], x[i]);
                let p = y - xi;
                if y < qp.lower[i] && p < 0.0 {
                    let t = (qp.lower[i] - xi) / p;
                    if t < alpha {
                        alpha = t;
                        blocking = Some((a, Bound::Lower));
                    }
                } else if y > qp.upper[i] && p > 0.0 {
                    let t = (qp.upper[i] - xi) / p;
                    if t < alpha {
                        alpha = t;
                        blocking = Some((a, Bound::Upper));
                    }
                }
            }
            for (a, &i) in self.free.iter().enumerate() {
                x[i] += alpha * (self.y[a] - x[i]);
            }
            if let Some((a, side)) = blocking {
                let i = self.free[a];
                x[i] = if side == Bound::Lower { qp.lower[i] } else { qp.upper[i] };
                self.bounds[i] = side;
                self.remove_free(a);
                continue;
            }
            // Full step: check the multipliers of the working set.
            qp.gradient(x, &mut self.gradient);
            let mut worst = (-self.multiplier_tolerance, None);
            for i in 0..m {
                let mu = match self.bounds[i] {
                    Bound::Free => continue,
                    Bound::Lower => self.gradient[i],
                    Bound::Upper => -self.gradient[i],
                };
                if mu < worst.0 {
                    worst = (mu, Some(i));
                }
            }
            match worst.1 {
                None => return QpInfo { status: QpStatus::Optimal, iterations: iteration + 1 },
                Some(i) => {
                    self.bounds[i] = Bound::Free;
                    if !self.append_free(qp, i) && !self.factorise(qp) {
                        return QpInfo { status: QpStatus::Failed, iterations: iteration + 1 };
                    }
                }
            }
        }
        QpInfo { status: QpStatus::MaxIterations, iterations: self.max_iterations }
    }
}
