use crate::box_qp::{BoxQp, BoxQpSolver, QpInfo, SolveStatus};
use crate::budget::Budget;
use crate::factor::SubmatrixFactor;
use crate::kernels::axpy;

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
/// kept up to date as the working set changes (O(k²) per change); a join
/// that would lose positive definiteness to rounding triggers a fresh
/// factorisation. All buffers are allocated at construction.
pub struct ActiveSet {
    bounds: Vec<Bound>,
    /// Factor of `H_FF`; its indices are the free variables.
    factor: SubmatrixFactor,
    y: Vec<f64>,
    /// Work vector (`H_{:,W} x_W`).
    gradient: Vec<f64>,
    max_iterations: usize,
    budget: Budget,
    multiplier_tolerance: f64,
}

impl ActiveSet {
    /// A solver for QPs of dimension `m`; `max_iterations` caps the
    /// working-set changes (e.g. `10 m`).
    pub fn new(m: usize, max_iterations: usize) -> Self {
        Self {
            bounds: vec![Bound::Free; m],
            factor: SubmatrixFactor::new(m),
            y: vec![0.0; m],
            gradient: vec![0.0; m],
            max_iterations,
            budget: Budget::unlimited(),
            multiplier_tolerance: 1e-12,
        }
    }

    /// `y = H_FF⁻¹ (-(f_F + H_FW x_W))` with the current factor; the product
    /// `H_{:,W} x_W` is summed column by column (contiguous updates).
    fn solve_free(&mut self, qp: &BoxQp, x: &[f64]) {
        let m = qp.dim();
        let t = &mut self.gradient[..m];
        t.fill(0.0);
        for (j, b) in self.bounds.iter().enumerate() {
            if *b != Bound::Free {
                axpy(t, x[j], qp.h.col_as_slice(j));
            }
        }
        let free = self.factor.indices();
        for (a, &i) in free.iter().enumerate() {
            self.y[a] = -(qp.f[i] + t[i]);
        }
        let k = free.len();
        self.factor.solve_in_place(&mut self.y[..k]);
    }

    /// The most negative bound multiplier below `-tolerance`: `g_i = (Hx + f)_i`
    /// (a lower bound's multiplier) or `-g_i` (an upper bound's), on the
    /// working set only; `H` is symmetric, so row `i` is column `i`.
    fn worst_multiplier(&self, qp: &BoxQp, x: &[f64]) -> Option<usize> {
        let mut worst = (-self.multiplier_tolerance, None);
        for (i, b) in self.bounds.iter().enumerate() {
            let sign = match b {
                Bound::Free => continue,
                Bound::Lower => 1.0,
                Bound::Upper => -1.0,
            };
            let g = qp.f[i] + qp.h.col_as_slice(i).iter().zip(x).map(|(h, x)| h * x).sum::<f64>();
            if sign * g < worst.0 {
                worst = (sign * g, Some(i));
            }
        }
        worst.1
    }
}

impl BoxQpSolver for ActiveSet {
    fn name(&self) -> &'static str {
        "active-set"
    }

    /// Each working-set change takes one iteration of `budget`; a solve
    /// past the budget's deadline stops before its factorisation.
    fn set_budget(&mut self, budget: Budget) -> bool {
        self.budget = budget;
        true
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
        if self.budget.exhausted() {
            return QpInfo { status: SolveStatus::MaxIterations, iterations: 0 };
        }
        let bounds = &self.bounds;
        if !self.factor.factorise(qp.h.as_ref(), (0..m).filter(|&i| bounds[i] == Bound::Free)) {
            return QpInfo { status: SolveStatus::Failed, iterations: 0 };
        }
        for iteration in 0..self.max_iterations {
            if !self.budget.take() {
                return QpInfo { status: SolveStatus::MaxIterations, iterations: iteration };
            }
            self.solve_free(qp, x);
            // Step from x_F towards y until the first bound blocks.
            let mut alpha = 1.0;
            let mut blocking = None;
            let free = self.factor.indices();
            for (a, &i) in free.iter().enumerate() {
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
            for (a, &i) in free.iter().enumerate() {
                x[i] += alpha * (self.y[a] - x[i]);
            }
            if let Some((a, side)) = blocking {
                let i = free[a];
                x[i] = if side == Bound::Lower { qp.lower[i] } else { qp.upper[i] };
                self.bounds[i] = side;
                self.factor.remove(a);
                continue;
            }
            // Full step: check the multipliers of the working set.
            match self.worst_multiplier(qp, x) {
                None => return QpInfo { status: SolveStatus::Optimal, iterations: iteration + 1 },
                Some(i) => {
                    self.bounds[i] = Bound::Free;
                    if !self.factor.append(qp.h.as_ref(), i) && !self.factor.refactorise(qp.h.as_ref()) {
                        return QpInfo { status: SolveStatus::Failed, iterations: iteration + 1 };
                    }
                }
            }
        }
        QpInfo { status: SolveStatus::MaxIterations, iterations: self.max_iterations }
    }
}
