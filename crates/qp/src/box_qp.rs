use faer::{Col, Mat};

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveStatus {
    /// Solved to the solver's tolerance.
    Optimal,
    /// Iteration limit reached; the returned point is feasible (within the
    /// box) but not optimal.
    MaxIterations,
    /// The solver failed (numerical breakdown, or a non-finite input); the
    /// returned point is within the box but meaningless.
    Failed,
}

impl SolveStatus {
    /// The worse of two statuses (failed over capped over optimal): the
    /// status of a solve made of several.
    pub fn worse(self, other: Self) -> Self {
        match (self, other) {
            (SolveStatus::Failed, _) | (_, SolveStatus::Failed) => SolveStatus::Failed,
            (SolveStatus::MaxIterations, _) | (_, SolveStatus::MaxIterations) => SolveStatus::MaxIterations,
            _ => SolveStatus::Optimal,
        }
    }
}

/// A dense box-constrained convex QP
///
/// $$ \min_x \tfrac12 x^\top H x + f^\top x \quad \text{s.t.}\quad l \le x \le u, $$
///
/// with `H` symmetric positive definite (both triangles stored).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxQp {
    /// Hessian `H` (`m x m`, symmetric).
    pub h: Mat<f64>,
    /// Linear term `f`.
    pub f: Col<f64>,
    /// Lower bounds `l`.
    pub lower: Col<f64>,
    /// Upper bounds `u`.
    pub upper: Col<f64>,
}

/// What a solve reports besides the solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QpInfo {
    /// How it ended.
    pub status: SolveStatus,
    /// Iterations taken (active-set changes, or interior-point iterations).
    pub iterations: usize,
}

/// A solver for [`BoxQp`]. `x` holds a warm start on entry (any point; it is
/// projected onto the box) and the solution on exit, always within bounds.
pub trait BoxQpSolver {
    /// Short name for logs.
    fn name(&self) -> &'static str;
    /// Solves `qp`, writing the solution into `x`.
    fn solve(&mut self, qp: &BoxQp, x: &mut [f64]) -> QpInfo;
    /// Shares `budget` ([`crate::Budget`]): each iteration takes one of its
    /// iterations, and a solve stops with `MaxIterations` when none is left.
    /// Returns `false` for a solver that cannot be bounded so (Clarabel,
    /// whose iterations only its own cap bounds).
    fn set_budget(&mut self, budget: crate::Budget) -> bool;
}

impl BoxQp {
    /// A QP of dimension `m` with zero data and unbounded box.
    pub fn zeros(m: usize) -> Self {
        Self {
            h: Mat::zeros(m, m),
            f: Col::zeros(m),
            lower: Col::full(m, f64::NEG_INFINITY),
            upper: Col::full(m, f64::INFINITY),
        }
    }

    /// Number of variables.
    pub fn dim(&self) -> usize {
        self.f.nrows()
    }

    /// `1/2 xᵀHx + fᵀx`.
    #[allow(clippy::needless_range_loop, reason = "H is indexed by (i, j) alongside x")]
    pub fn objective(&self, x: &[f64]) -> f64 {
        let m = self.dim();
        let mut v = 0.0;
        for j in 0..m {
            let mut hx = 0.0;
            for i in 0..m {
                hx += self.h[(i, j)] * x[i];
            }
            v += x[j] * (0.5 * hx + self.f[j]);
        }
        v
    }

    /// `g = Hx + f`, written into `g`.
    #[allow(clippy::needless_range_loop, reason = "H is indexed by (i, j) alongside x")]
    pub fn gradient(&self, x: &[f64], g: &mut [f64]) {
        let m = self.dim();
        for (i, gi) in g.iter_mut().enumerate().take(m) {
            *gi = self.f[i];
        }
        for j in 0..m {
            let xj = x[j];
            for (i, gi) in g.iter_mut().enumerate().take(m) {
                *gi += self.h[(i, j)] * xj;
            }
        }
    }

    /// KKT residual of a candidate: the largest of the bound violation and
    /// the projected-gradient norm (the gradient must vanish on free
    /// variables, be >= 0 at a lower and <= 0 at an upper bound). A point
    /// within `tol` of a bound counts as on it.
    pub fn kkt_residual(&self, x: &[f64], tol: f64) -> f64 {
        let m = self.dim();
        let mut g = vec![0.0; m];
        self.gradient(x, &mut g);
        let mut r: f64 = 0.0;
        for i in 0..m {
            let (l, u) = (self.lower[i], self.upper[i]);
            r = r.max(l - x[i]).max(x[i] - u);
            let at_lower = x[i] <= l + tol;
            let at_upper = x[i] >= u - tol;
            let stationarity = match (at_lower, at_upper) {
                (true, true) => 0.0,
                (true, false) => (-g[i]).max(0.0),
                (false, true) => g[i].max(0.0),
                (false, false) => g[i].abs(),
            };
            r = r.max(stationarity);
        }
        r
    }

    /// Jacobi equilibration in place (ERRATA 10): with `d_i = 1/sqrt(H_ii)`
    /// and `x = D z`, the problem in `z` has unit diagonal Hessian
    /// `DHD`, linear term `Df` and bounds `l/d, u/d`. Writes `d` into
    /// `scale`; the minimiser maps back as `x_i = d_i z_i`.
    pub fn equilibrate(&mut self, scale: &mut [f64]) {
        let m = self.dim();
        for (i, s) in scale.iter_mut().enumerate().take(m) {
            let hii = self.h[(i, i)];
            *s = if hii > 0.0 && hii.is_finite() { 1.0 / hii.sqrt() } else { 1.0 };
        }
        for j in 0..m {
            let sj = scale[j];
            for (h, si) in self.h.col_as_slice_mut(j).iter_mut().zip(scale.iter()) {
                *h *= si * sj;
            }
            self.f[j] *= scale[j];
            self.lower[j] /= scale[j];
            self.upper[j] /= scale[j];
        }
    }
}

/// Solves a [`BoxQp`] after Jacobi equilibration ([`BoxQp::equilibrate`],
/// in place) and maps the solution back, clamped onto the original bounds
/// (unscaling a point on a scaled bound can miss the bound by one rounding).
/// Holds its work buffers: allocation-free after construction.
#[derive(Debug, Clone)]
pub struct ScaledSolve {
    scale: Vec<f64>,
    z: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl ScaledSolve {
    /// Buffers for QPs of dimension `m`.
    pub fn new(m: usize) -> Self {
        Self { scale: vec![1.0; m], z: vec![0.0; m], lower: vec![0.0; m], upper: vec![0.0; m] }
    }

    /// Equilibrates `qp`, solves it with `solver` warm-started from the
    /// unscaled `x`, and writes the unscaled solution into `x`, within the
    /// original bounds.
    pub fn solve(&mut self, qp: &mut BoxQp, solver: &mut dyn BoxQpSolver, x: &mut [f64]) -> QpInfo {
        self.solve_with(qp, x, |qp, _scale, z| solver.solve(qp, z))
    }

    /// As [`ScaledSolve::solve`], with the solve itself given as a closure
    /// that receives the equilibrated QP, the scale `d` (`x = d z`) and `z`
    /// (warm start in, solution out): for solvers with extra constraints that
    /// must be scaled too.
    #[allow(clippy::needless_range_loop, reason = "x, the scale and the bounds share the index")]
    pub fn solve_with<T>(
        &mut self,
        qp: &mut BoxQp,
        x: &mut [f64],
        solve: impl FnOnce(&BoxQp, &[f64], &mut [f64]) -> T,
    ) -> T {
        let m = qp.dim();
        for i in 0..m {
            self.lower[i] = qp.lower[i];
            self.upper[i] = qp.upper[i];
        }
        qp.equilibrate(&mut self.scale);
        for i in 0..m {
            self.z[i] = x[i] / self.scale[i];
        }
        let result = solve(qp, &self.scale, &mut self.z);
        for i in 0..m {
            x[i] = (self.z[i] * self.scale[i]).clamp(self.lower[i], self.upper[i]);
        }
        result
    }
}
