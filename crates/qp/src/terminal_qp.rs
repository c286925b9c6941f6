use faer::{Col, Mat, MatRef};

use crate::active_set::ActiveSet;
use crate::box_qp::{BoxQp, BoxQpSolver, QpInfo, SolveStatus};

/// Largest number of multiplier evaluations (each one warm-started box QP).
const MAX_EVALUATIONS: usize = 60;
/// Relative tolerance on the multiplier equation (`1 - r` or `μ r / ρ - 1`).
const TOLERANCE: f64 = 1e-10;

/// The box QP with one soft ellipsoidal constraint, the dual mode's and the
/// terminal mode's problem (ERRATA 11):
///
/// `min 1/2 xᵀHx + fᵀx + ρ ξ  s.t.  l <= x <= u,  ξ >= 0,  |C x + c| <= 1 + ξ`,
///
/// solved exactly by the project's primal active-set method and a 1-D
/// search on the multiplier, allocation-free.
///
/// With `x(μ)` the minimiser over the box of `1/2 xᵀHx + fᵀx + μ/2 |Cx + c|²`
/// (a box QP with Hessian `H + μ CᵀC`) and `r(μ) = |C x(μ) + c|`, the KKT
/// conditions of the problem are those of the box QP at the `μ` where
/// - `r(0) <= 1`: `μ = 0`, the constraint is inactive;
/// - otherwise, if `r(ρ) <= 1`: `r(μ) = 1` (the hard constraint is active
///   with norm multiplier `ν = μ <= ρ`, `ξ = 0`);
/// - otherwise: `μ r(μ) = ρ` (the penalty is exact no longer, `ν = ρ`,
///   `ξ = r - 1 > 0`).
///
/// `r(μ)` is non-increasing and `μ r(μ)` (the norm multiplier as a function
/// of the radius, which is non-increasing) non-decreasing in `μ`, so each
/// equation has one root in `[0, ρ]`, found by false position with the
/// Illinois safeguard to a relative tolerance of 1e-10; each evaluation is
/// an exact box QP warm-started from the previous one. The iteration cap of
/// the active-set method applies to each of these solves.
pub struct TerminalConstrainedQp {
    inner: ActiveSet,
    /// The box QP of the current `μ`.
    shifted: BoxQp,
    /// `CᵀC`.
    ctc: Mat<f64>,
    /// `Cᵀc`.
    ctv: Col<f64>,
    search: MultiplierSearch,
}

/// The inner solves of one problem: working-set changes and the worst status.
struct Tally {
    iterations: usize,
    status: SolveStatus,
}

impl Tally {
    fn info(&self) -> QpInfo {
        QpInfo { status: self.status, iterations: self.iterations }
    }
}

impl TerminalConstrainedQp {
    /// A solver for `m` variables (any number of constraint rows);
    /// `max_iterations` caps each inner box-QP solve.
    pub fn new(m: usize, max_iterations: usize) -> Self {
        Self {
            inner: ActiveSet::new(m, max_iterations),
            shifted: BoxQp::zeros(m),
            ctc: Mat::zeros(m, m),
            ctv: Col::zeros(m),
            search: MultiplierSearch::new(m),
        }
    }

    /// Shares `budget` with the inner box-QP solver (see [`crate::Budget`]).
    pub fn set_budget(&mut self, budget: crate::Budget) {
        self.inner.set_budget(budget);
    }

    /// Solves the problem for `qp`, the constraint rows `c_rows` (`k x m`),
    /// the offset `c` (`k`) and the penalty `rho`; `x` holds a warm start on
    /// entry and the solution (within the box) on exit. Returns the info
    /// (iterations: all inner working-set changes) and the relaxation `ξ`.
    pub fn solve(&mut self, qp: &BoxQp, c_rows: MatRef<'_, f64>, c: &[f64], rho: f64, x: &mut [f64]) -> (QpInfo, f64) {
        let info = self.inner.solve(qp, x);
        self.solve_from(qp, c_rows, c, rho, x, info)
    }

    /// As [`TerminalConstrainedQp::solve`], given `x` already solving the box
    /// QP without the constraint (`μ = 0`, by any exact solver, which
    /// reported `info`): the common case where the constraint is inactive
    /// costs only `|C x + c|`.
    pub fn solve_from(
        &mut self,
        qp: &BoxQp,
        c_rows: MatRef<'_, f64>,
        c: &[f64],
        rho: f64,
        x: &mut [f64],
        info: QpInfo,
    ) -> (QpInfo, f64) {
        let m = qp.dim();
        let x = &mut x[..m];
        let r0 = radius(c_rows, c, x);
        if let Some(answer) = MultiplierSearch::settled(r0, info) {
            return answer;
        }
        let k = c_rows.nrows();
        for j in 0..m {
            for i in 0..m {
                self.ctc[(i, j)] = (0..k).map(|r| c_rows[(r, i)] * c_rows[(r, j)]).sum();
            }
            self.ctv[j] = (0..k).map(|r| c_rows[(r, j)] * c[r]).sum();
            self.shifted.lower[j] = qp.lower[j];
            self.shifted.upper[j] = qp.upper[j];
        }
        let (inner, shifted, ctc, ctv) = (&mut self.inner, &mut self.shifted, &self.ctc, &self.ctv);
        self.search.run(r0, rho, info, x, |mu, x| {
            for j in 0..m {
                for i in 0..m {
                    shifted.h[(i, j)] = qp.h[(i, j)] + mu * ctc[(i, j)];
                }
                shifted.f[j] = qp.f[j] + mu * ctv[j];
            }
            let info = inner.solve(shifted, x);
            (radius(c_rows, c, x), info)
        })
    }
}

/// `r = |C x + c|`.
fn radius(c_rows: MatRef<'_, f64>, c: &[f64], x: &[f64]) -> f64 {
    (0..c.len())
        .map(|i| c[i] + x.iter().enumerate().map(|(j, xj)| c_rows[(i, j)] * xj).sum::<f64>())
        .map(|w| w * w)
        .sum::<f64>()
        .sqrt()
}

/// The 1-D search on the norm multiplier `μ` of [`TerminalConstrainedQp`],
/// over any exact solver of the box QP with the added penalty `μ/2 |Cx +
/// c|²`: the same equations, bracket and tolerance, for solvers that apply
/// the penalty their own way (the structured one of `cesmpc-mpc` scales
/// its terminal weight). Allocation-free after construction.
pub struct MultiplierSearch {
    /// The point of the best feasible evaluation so far.
    kept: Vec<f64>,
}

impl MultiplierSearch {
    /// Buffers for `m` variables.
    pub fn new(m: usize) -> Self {
        Self { kept: vec![0.0; m] }
    }

    /// The answer of [`MultiplierSearch::run`] when no search is needed,
    /// from the radius `r0` and the info of the solve without the
    /// constraint: a failed solve or a radius that is not finite (failed,
    /// `ξ` NaN), or `r0 <= 1` (the constraint inactive, `ξ = 0`); `None`
    /// when the search must run.
    pub fn settled(r0: f64, info: QpInfo) -> Option<(QpInfo, f64)> {
        if !r0.is_finite() || info.status == SolveStatus::Failed {
            return Some((QpInfo { status: SolveStatus::Failed, iterations: info.iterations }, f64::NAN));
        }
        (r0 <= 1.0).then_some((info, 0.0))
    }

    /// Given `x`, the box QP's solution without the constraint (reported by
    /// `info`), and `r0 = |C x + c|` there, finds the `μ` of the problem's
    /// KKT conditions for the penalty `rho` and leaves its solution in `x`.
    /// `evaluate(μ, x)` solves the box QP of `μ` warm-started from `x`, in
    /// place, and returns `r(μ)` and its info. Returns the info (iterations:
    /// all solves') and the relaxation `ξ` (NaN when a solve failed or a
    /// radius is not finite). A solve that reaches its iteration limit (its
    /// cap, or a shared [`crate::Budget`]) ends the search with the answer
    /// so far, status `MaxIterations`.
    pub fn run(
        &mut self,
        r0: f64,
        rho: f64,
        info: QpInfo,
        x: &mut [f64],
        mut evaluate: impl FnMut(f64, &mut [f64]) -> (f64, QpInfo),
    ) -> (QpInfo, f64) {
        let m = x.len();
        if let Some(answer) = Self::settled(r0, info) {
            return answer;
        }
        let mut tally = Tally { iterations: info.iterations, status: info.status };
        let failed = |tally: &Tally| (QpInfo { status: SolveStatus::Failed, iterations: tally.iterations }, f64::NAN);
        let mut evaluate = |mu: f64, x: &mut [f64], tally: &mut Tally| {
            let (r, info) = evaluate(mu, x);
            tally.iterations += info.iterations;
            tally.status = tally.status.worse(info.status);
            r
        };
        let r_rho = evaluate(rho, x, &mut tally);
        if !r_rho.is_finite() || tally.status == SolveStatus::Failed {
            return failed(&tally);
        }
        // g(μ) is increasing with a root in (0, ρ]: 1 - r (hard constraint)
        // or μ r / ρ - 1 (relaxed).
        let hard = r_rho <= 1.0;
        let g = |mu: f64, r: f64| if hard { 1.0 - r } else { mu * r / rho - 1.0 };
        let (mut lo, mut g_lo) = (0.0, g(0.0, r0));
        let (mut hi, mut g_hi) = (rho, g(rho, r_rho));
        // The answer so far: the upper end (feasible in the hard case).
        self.kept[..m].copy_from_slice(x);
        let mut r_answer = r_rho;
        let mut side = 0i8;
        for _ in 0..MAX_EVALUATIONS {
            if g_hi <= TOLERANCE || hi - lo <= 1e-15 * hi || tally.status == SolveStatus::MaxIterations {
                break;
            }
            let mut mu = (lo * g_hi - hi * g_lo) / (g_hi - g_lo);
            if !(mu > lo && mu < hi) {
                mu = 0.5 * (lo + hi);
            }
            let r = evaluate(mu, x, &mut tally);
            let value = g(mu, r);
            if !value.is_finite() || tally.status == SolveStatus::Failed {
                return failed(&tally);
            }
            if tally.status == SolveStatus::MaxIterations {
                // Out of iterations (a budget): the answer so far stands.
                break;
            }
            if value < 0.0 {
                (lo, g_lo) = (mu, value);
                if side == -1 {
                    g_hi *= 0.5;
                }
                side = -1;
                if !hard && -value <= TOLERANCE {
                    // Relaxed case: either side of the root will do.
                    self.kept[..m].copy_from_slice(x);
                    r_answer = r;
                    break;
                }
            } else {
                (hi, g_hi) = (mu, value);
                if side == 1 {
                    g_lo *= 0.5;
                }
                side = 1;
                self.kept[..m].copy_from_slice(x);
                r_answer = r;
            }
        }
        x[..m].copy_from_slice(&self.kept[..m]);
        (tally.info(), (r_answer - 1.0).max(0.0))
    }
}
