use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use faer::MatRef;

use crate::box_qp::{BoxQp, BoxQpSolver, QpInfo, SolveStatus};

/// Clarabel's interior-point method on the box QP written as
/// `min 1/2 xᵀPx + qᵀx, [I; -I] x + s = [u; -l], s >= 0`.
///
/// The solver is built on the first call and updated in place afterwards
/// (`update_P`, `update_q`, `update_b`; presolve off so that updates are
/// allowed). The returned point is clipped onto the box (an interior-point
/// solution is within tolerance of it).
pub struct ClarabelQp {
    solver: Option<DefaultSolver<f64>>,
    p_values: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    settings: DefaultSettings<f64>,
}

impl ClarabelQp {
    /// A backend with tight tolerances (1e-10 on gap and feasibility) and at
    /// most `max_iterations` interior-point iterations per solve.
    pub fn new(max_iterations: usize) -> Self {
        Self {
            solver: None,
            p_values: Vec::new(),
            q: Vec::new(),
            b: Vec::new(),
            settings: tight_settings(max_iterations),
        }
    }
}

/// Tolerances 1e-10 on gap and feasibility; presolve off and structural
/// zeros kept, so that the data can be updated in place.
fn tight_settings(max_iterations: usize) -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .tol_ktratio(1e-8)
        .max_iter(u32::try_from(max_iterations).unwrap_or(u32::MAX))
        .build()
        .expect("static Clarabel settings are valid")
}

/// The box QP's data as Clarabel takes it: `p_values` the upper triangle of
/// `H` by columns, `q = f`, `b = [u; -l]` for the rows `[I; -I] x <= b`.
fn fill_box_data(qp: &BoxQp, p_values: &mut Vec<f64>, q: &mut Vec<f64>, b: &mut Vec<f64>) {
    let m = qp.dim();
    p_values.clear();
    for j in 0..m {
        p_values.extend((0..=j).map(|i| qp.h[(i, j)]));
    }
    q.clear();
    q.extend((0..m).map(|i| qp.f[i]));
    b.clear();
    b.extend((0..m).map(|i| qp.upper[i]));
    b.extend((0..m).map(|i| -qp.lower[i]));
}

/// `n x n` CSC matrix holding `values` in the pattern of the upper triangle
/// of its leading `m x m` block (columns from `m` on empty).
fn upper_triangle(m: usize, n: usize, values: Vec<f64>) -> CscMatrix<f64> {
    let colptr: Vec<usize> = (0..=n).map(|j| j.min(m) * (j.min(m) + 1) / 2).collect();
    let rowval: Vec<usize> = (0..m).flat_map(|j| 0..=j).collect();
    CscMatrix::new(n, n, colptr, rowval, values)
}

/// The solver's status as a [`SolveStatus`], with the first `qp.dim()` entries
/// of its point clipped onto the box into `x` unless it failed.
fn read_solution(solver: &DefaultSolver<f64>, qp: &BoxQp, x: &mut [f64]) -> QpInfo {
    let status = match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => SolveStatus::Optimal,
        SolverStatus::MaxIterations | SolverStatus::MaxTime => SolveStatus::MaxIterations,
        _ => SolveStatus::Failed,
    };
    if status != SolveStatus::Failed {
        for (i, xi) in x.iter_mut().enumerate().take(qp.dim()) {
            *xi = solver.solution.x[i].clamp(qp.lower[i], qp.upper[i]);
        }
    }
    QpInfo { status, iterations: solver.info.iterations as usize }
}

impl BoxQpSolver for ClarabelQp {
    fn name(&self) -> &'static str {
        "clarabel"
    }

    /// Not bounded by a budget: only the cap of [`ClarabelQp::new`] bounds
    /// its interior-point iterations.
    fn set_budget(&mut self, _budget: crate::Budget) -> bool {
        false
    }

    fn solve(&mut self, qp: &BoxQp, x: &mut [f64]) -> QpInfo {
        let m = qp.dim();
        fill_box_data(qp, &mut self.p_values, &mut self.q, &mut self.b);
        let fresh = match &self.solver {
            Some(s) => s.solution.x.len() != m,
            None => true,
        };
        if fresh {
            let p = upper_triangle(m, m, self.p_values.clone());
            let a_colptr: Vec<usize> = (0..=m).map(|j| 2 * j).collect();
            let a_rowval: Vec<usize> = (0..m).flat_map(|j| [j, m + j]).collect();
            let a_values: Vec<f64> = (0..m).flat_map(|_| [1.0, -1.0]).collect();
            let a = CscMatrix::new(2 * m, m, a_colptr, a_rowval, a_values);
            let cones = [SupportedConeT::NonnegativeConeT(2 * m)];
            match DefaultSolver::new(&p, &self.q, &a, &self.b, &cones, self.settings.clone()) {
                Ok(s) => self.solver = Some(s),
                Err(_) => return QpInfo { status: SolveStatus::Failed, iterations: 0 },
            }
        }
        let Some(solver) = self.solver.as_mut() else {
            return QpInfo { status: SolveStatus::Failed, iterations: 0 };
        };
        if !fresh
            && (solver.update_P(&self.p_values).is_err()
                || solver.update_q(&self.q).is_err()
                || solver.update_b(&self.b).is_err())
        {
            return QpInfo { status: SolveStatus::Failed, iterations: 0 };
        }
        solver.solve();
        read_solution(solver, qp, x)
    }
}

/// Clarabel on the box QP with the soft terminal constraint of the dual
/// mode (ERRATA 11):
///
/// `min 1/2 xᵀHx + fᵀx + ρ ξ  s.t.  l <= x <= u,  ξ >= 0,  |C x + c| <= 1 + ξ`
///
/// (a second-order cone), where `|C x + c|² = δ(h+Z)ᵀ P δ(h+Z)`. `ρ ξ` is an
/// exact penalty: when the terminal set is reachable and ρ exceeds the
/// constraint's multiplier, `ξ = 0` and the hard constraint holds; when it is
/// not reachable (far from the reference, short horizon) the problem stays
/// feasible and `ξ > 0` reports by how much Ω was missed.
///
/// As [`ClarabelQp`], the solver is built on the first call and updated in
/// place afterwards (`update_P`, `update_q`, `update_A`, `update_b`); `C` is
/// stored dense, zeros included, so that the sparsity pattern never changes.
pub struct ClarabelTerminalQp {
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    /// `(m, k)` of the problem the solver was built for.
    shape: (usize, usize),
    p_values: Vec<f64>,
    q: Vec<f64>,
    a_values: Vec<f64>,
    b: Vec<f64>,
}

impl ClarabelTerminalQp {
    /// A solver with the tolerances of [`ClarabelQp`] and at most
    /// `max_iterations` interior-point iterations per solve.
    pub fn new(max_iterations: usize) -> Self {
        Self {
            settings: tight_settings(max_iterations),
            solver: None,
            shape: (0, 0),
            p_values: Vec::new(),
            q: Vec::new(),
            a_values: Vec::new(),
            b: Vec::new(),
        }
    }

    /// The problem data in the fixed pattern of [`Self::build`]: variables
    /// `(x, ξ)`; rows `[0, m)` upper bounds, `[m, 2m)` lower bounds, `2m`:
    /// `ξ >= 0`, `2m + 1`: the SOC head `1 + ξ`, then the `k` SOC rows
    /// `C x + c`.
    fn fill(&mut self, qp: &BoxQp, c_rows: MatRef<'_, f64>, c: &[f64], rho: f64) {
        let m = qp.dim();
        fill_box_data(qp, &mut self.p_values, &mut self.q, &mut self.b);
        self.q.push(rho);
        self.b.extend([0.0, 1.0]);
        self.b.extend(c.iter().copied());
        self.a_values.clear();
        for j in 0..m {
            self.a_values.extend([1.0, -1.0]);
            self.a_values.extend(c_rows.col(j).iter().map(|v| -v));
        }
        self.a_values.extend([-1.0, -1.0]);
    }

    /// A fresh solver for the filled data of shape `(m, k)`.
    fn build(&self, m: usize, k: usize) -> Option<DefaultSolver<f64>> {
        let n = m + 1;
        let p = upper_triangle(m, n, self.p_values.clone());
        let mut a_colptr: Vec<usize> = (0..=m).map(|j| j * (2 + k)).collect();
        a_colptr.push(m * (2 + k) + 2);
        let mut a_rowval: Vec<usize> =
            (0..m).flat_map(|j| [j, m + j].into_iter().chain(2 * m + 2..2 * m + 2 + k)).collect();
        a_rowval.extend([2 * m, 2 * m + 1]);
        let a = CscMatrix::new(2 * m + 2 + k, n, a_colptr, a_rowval, self.a_values.clone());
        let cones = [SupportedConeT::NonnegativeConeT(2 * m + 1), SupportedConeT::SecondOrderConeT(1 + k)];
        DefaultSolver::new(&p, &self.q, &a, &self.b, &cones, self.settings.clone()).ok()
    }

    /// Solves the problem for `qp` and the terminal rows `c_rows` (`k x m`)
    /// and offset `c` (`k`) with penalty `rho`; writes `x` (clipped onto the
    /// box) and returns the info and the relaxation `ξ`.
    pub fn solve(&mut self, qp: &BoxQp, c_rows: MatRef<'_, f64>, c: &[f64], rho: f64, x: &mut [f64]) -> (QpInfo, f64) {
        let m = qp.dim();
        let k = c_rows.nrows();
        self.fill(qp, c_rows, c, rho);
        let updated = self.shape == (m, k)
            && self.solver.as_mut().is_some_and(|solver| {
                solver.update_P(&self.p_values).is_ok()
                    && solver.update_q(&self.q).is_ok()
                    && solver.update_A(&self.a_values).is_ok()
                    && solver.update_b(&self.b).is_ok()
            });
        if !updated {
            self.solver = self.build(m, k);
            self.shape = (m, k);
        }
        let Some(solver) = self.solver.as_mut() else {
            return (QpInfo { status: SolveStatus::Failed, iterations: 0 }, f64::NAN);
        };
        solver.solve();
        let info = read_solution(solver, qp, x);
        let xi = if info.status == SolveStatus::Failed { f64::NAN } else { solver.solution.x[m].max(0.0) };
        (info, xi)
    }
}
