use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltRegularization, cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::cholesky::llt::solve::solve_in_place;
use faer::prelude::*;
use faer::{Mat, Par};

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
/// (`H_FF y = -(f_F + H_FW x_W)`, Cholesky by faer), steps towards `y` until
/// the first bound blocks (which joins the working set), and at a full step
/// releases the bound with the most negative multiplier; it stops when all
/// multipliers are non-negative. The result is exact up to rounding (no
/// tolerance on optimality beyond `multiplier_tolerance`). Any warm start
/// works: it is projected onto the box and the variables it leaves on a bound
/// form the initial working set. All buffers are allocated at construction.
pub struct ActiveSet {
    bounds: Vec<Bound>,
    free: Vec<usize>,
    work: Mat<f64>,
    rhs: Mat<f64>,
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
            bounds: vec![Bound::Free; m],
            free: Vec::with_capacity(m),
            work: Mat::zeros(m, m),
            rhs: Mat::zeros(m, 1),
            gradient: vec![0.0; m],
            stack: MemBuffer::new(cholesky_in_place_scratch::<f64>(m, Par::Seq, Default::default())),
            max_iterations,
            multiplier_tolerance: 1e-12,
        }
    }

    /// Solves the subproblem on the free set into `rhs[0..k]`; `false` if
    /// `H_FF` is not positive definite.
    fn solve_free(&mut self, qp: &BoxQp, x: &[f64]) -> bool {
        let k = self.free.len();
        for (a, &i) in self.free.iter().enumerate() {
            let mut r = -qp.f[i];
            for (j, b) in self.bounds.iter().enumerate() {
                if *b != Bound::Free {
                    r -= qp.h[(i, j)] * x[j];
                }
            }
            self.rhs[(a, 0)] = r;
            for (c, &j) in self.free.iter().enumerate().take(a + 1) {
                self.work[(a, c)] = qp.h[(i, j)];
            }
        }
        if k == 0 {
            return true;
        }
        let mut l = self.work.as_mut().submatrix_mut(0, 0, k, k);
        let stack = MemStack::new(&mut self.stack);
        if cholesky_in_place(l.rb_mut(), LltRegularization::default(), Par::Seq, stack, Default::default()).is_err() {
            return false;
        }
        let rhs = self.rhs.as_mut().submatrix_mut(0, 0, k, 1);
        solve_in_place(l.rb(), rhs, Par::Seq, MemStack::new(&mut self.stack));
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
        for iteration in 0..self.max_iterations {
            self.free.clear();
            self.free.extend((0..m).filter(|&i| self.bounds[i] == Bound::Free));
            if !self.solve_free(qp, x) {
                return QpInfo { status: QpStatus::Failed, iterations: iteration };
            }
            // Step from x_F towards y until the first bound blocks.
            let mut alpha = 1.0;
            let mut blocking = None;
            for (a, &i) in self.free.iter().enumerate() {
                let (y, xi) = (self.rhs[(a, 0)], x[i]);
                let p = y - xi;
                if y < qp.lower[i] && p < 0.0 {
                    let t = (qp.lower[i] - xi) / p;
                    if t < alpha {
                        alpha = t;
                        blocking = Some((i, Bound::Lower));
                    }
                } else if y > qp.upper[i] && p > 0.0 {
                    let t = (qp.upper[i] - xi) / p;
                    if t < alpha {
                        alpha = t;
                        blocking = Some((i, Bound::Upper));
                    }
                }
            }
            for (a, &i) in self.free.iter().enumerate() {
                x[i] += alpha * (self.rhs[(a, 0)] - x[i]);
            }
            if let Some((i, side)) = blocking {
                x[i] = if side == Bound::Lower { qp.lower[i] } else { qp.upper[i] };
                self.bounds[i] = side;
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
                Some(i) => self.bounds[i] = Bound::Free,
            }
        }
        QpInfo { status: QpStatus::MaxIterations, iterations: self.max_iterations }
    }
}
