//! The SDP of ERRATA 14 for Clarabel: the variable layout, the scaled
//! problem assembled as cones, the two-pass solve, and the conversion of
//! the constraint rows to compressed columns.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

use crate::LmiError;
use crate::problem::TerminalSetProblem;
use crate::svec::{AffineSymmetric, svec_len};

/// Variable layout of the SDP: `svec`-ordered entries of `S`, `Y` (row-major),
/// `X` (upper triangle), `Z` (lower triangle, for log det), `t`.
struct Layout {
    m: usize,
    p: usize,
}

impl Layout {
    fn s(&self, i: usize, j: usize) -> usize {
        crate::svec::svec_index(i, j)
    }
    fn y(&self, i: usize, j: usize) -> usize {
        svec_len(self.m) + i * self.m + j
    }
    fn x(&self, i: usize, j: usize) -> usize {
        svec_len(self.m) + self.p * self.m + crate::svec::svec_index(i, j)
    }
    fn z(&self, i: usize, j: usize) -> usize {
        debug_assert!(j <= i);
        svec_len(self.m) + self.p * self.m + svec_len(self.p) + i * (i + 1) / 2 + j
    }
    fn t(&self, i: usize) -> usize {
        2 * svec_len(self.m) + self.p * self.m + svec_len(self.p) + i
    }
    fn count(&self) -> usize {
        2 * svec_len(self.m) + self.p * self.m + svec_len(self.p) + self.m
    }
}

/// Rows `F` with `Fᵀ F = W` for a symmetric PSD `W`, dropping null directions.
fn psd_factor(w: &DMatrix<f64>) -> DMatrix<f64> {
    let eig = w.clone().symmetric_eigen();
    let scale = eig.eigenvalues.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let rows: Vec<usize> = (0..w.nrows()).filter(|&k| eig.eigenvalues[k] > 1e-14 * scale.max(1e-300)).collect();
    DMatrix::from_fn(rows.len(), w.ncols(), |r, c| eig.eigenvalues[rows[r]].sqrt() * eig.eigenvectors[(c, rows[r])])
}

/// Pass 1 in the problem's scaling; pass 2 rescaled so that the found Ω
/// has unit half-widths and the input bound is 1: the SDP's numbers are
/// then O(1) whatever T, Q and v_max are.
pub(crate) fn solve_two_pass(problem: &TerminalSetProblem) -> Result<Solved, LmiError> {
    let first = solve_scaled(problem, &problem.state_scale, &problem.input_scale)?;
    let half_widths = DVector::from_fn(first.s.nrows(), |i, _| first.s[(i, i)].max(0.0).sqrt());
    if !half_widths.iter().all(|w| w.is_finite() && *w > 0.0) {
        return Ok(first);
    }
    let second = solve_scaled(problem, &half_widths, &problem.v_max)?;
    Ok(Solved {
        info: SolveInfo {
            iterations: first.info.iterations + second.info.iterations,
            time: first.info.time + second.info.time,
            ..second.info
        },
        ..second
    })
}

/// One solve of the SDP in the variables `δ = Ds δ̃`, `v = Dv ṽ`; returns
/// `S` and `Y` in the original variables.
pub(crate) struct Solved {
    pub(crate) s: DMatrix<f64>,
    pub(crate) y: DMatrix<f64>,
    pub(crate) info: SolveInfo,
}

/// What the solver reported, for the diagnostics.
pub(crate) struct SolveInfo {
    pub(crate) statuses: Vec<SolverStatus>,
    pub(crate) iterations: u32,
    pub(crate) time: f64,
    pub(crate) blocks: usize,
}

fn solve_scaled(
    problem: &TerminalSetProblem,
    state_scale: &DVector<f64>,
    input_scale: &DVector<f64>,
) -> Result<Solved, LmiError> {
    let (m, p) = (problem.a.nrows(), problem.b.ncols());
    let ds = DMatrix::from_diagonal(state_scale);
    let dv = DMatrix::from_diagonal(input_scale);
    let ds_inv = DMatrix::from_diagonal(&state_scale.map(|x| 1.0 / x));
    // The scaled problem.
    let scaled = Scaled {
        a: &ds_inv * &problem.a * &ds,
        b: &ds_inv * &problem.b * &dv,
        f: psd_factor(&(&ds * &problem.q * &ds)),
        g: psd_factor(&(&dv * &problem.r * &dv)),
        v_max: problem.v_max.component_mul(&input_scale.map(|x| 1.0 / x)),
    };
    let l = Layout { m, p };
    let ConeSolution { x, status, iterations, time } = ConeProgram::new(&l, &scaled).solve()?;
    let s_scaled = DMatrix::from_fn(m, m, |i, j| x[l.s(i, j)]);
    let y_scaled = DMatrix::from_fn(p, m, |i, j| x[l.y(i, j)]);
    // Back to the original variables: S = Ds S̃ Ds, Y = Dv Ỹ Ds.
    Ok(Solved {
        s: &ds * s_scaled * &ds,
        y: &dv * y_scaled * &ds,
        info: SolveInfo { statuses: vec![status], iterations, time, blocks: 1 },
    })
}

/// The problem in scaled variables: `A`, `B`, the factors `F`, `G` of the
/// weights (`Q = Fᵀ F`, `R = Gᵀ G`) and the input bounds.
struct Scaled {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    f: DMatrix<f64>,
    g: DMatrix<f64>,
    v_max: DVector<f64>,
}

/// The decrease LMI of eq. (35)-(36) in its convex form (ERRATA 14, with
/// `γ = 1`): `[S, ·; A S + B Y, S; F S, 0, I; G Y, 0, 0, I] ⪰ 0`, as
/// affine terms in the variables of `l`.
fn decrease_lmi(l: &Layout, p: &Scaled) -> AffineSymmetric {
    let m = l.m;
    let (kf, kg) = (p.f.nrows(), p.g.nrows());
    let mut lmi = AffineSymmetric::new(2 * m + kf + kg);
    for i in 0..m {
        for j in i..m {
            lmi.add_term(i, j, l.s(i, j), 1.0);
            lmi.add_term(m + i, m + j, l.s(i, j), 1.0);
        }
    }
    for i in 0..m {
        for j in 0..m {
            // (AS + BY)_ij at (m + i, j).
            for c in 0..m {
                lmi.add_term(m + i, j, l.s(c, j), p.a[(i, c)]);
            }
            for c in 0..l.p {
                lmi.add_term(m + i, j, l.y(c, j), p.b[(i, c)]);
            }
        }
    }
    for i in 0..kf {
        for j in 0..m {
            for c in 0..m {
                lmi.add_term(2 * m + i, j, l.s(c, j), p.f[(i, c)]);
            }
        }
        lmi.add_constant(2 * m + i, 2 * m + i, 1.0);
    }
    for i in 0..kg {
        for j in 0..m {
            for c in 0..l.p {
                lmi.add_term(2 * m + kf + i, j, l.y(c, j), p.g[(i, c)]);
            }
        }
        lmi.add_constant(2 * m + kf + i, 2 * m + kf + i, 1.0);
    }
    lmi
}

/// The input-bound LMI `[X Y; Yᵀ S] ⪰ 0`.
fn input_bound_lmi(l: &Layout) -> AffineSymmetric {
    let (m, p) = (l.m, l.p);
    let mut lmi = AffineSymmetric::new(p + m);
    for i in 0..p {
        for j in i..p {
            lmi.add_term(i, j, l.x(i, j), 1.0);
        }
        for j in 0..m {
            lmi.add_term(i, p + j, l.y(i, j), 1.0);
        }
    }
    for i in 0..m {
        for j in i..m {
            lmi.add_term(p + i, p + j, l.s(i, j), 1.0);
        }
    }
    lmi
}

/// The log-det LMI `[S Z; Zᵀ diag(Z)] ⪰ 0` (`Z` lower triangular): with
/// `t_i <= log Z_ii`, `Σ t_i` bounds `log det S` from below.
fn log_det_lmi(l: &Layout) -> AffineSymmetric {
    let m = l.m;
    let mut lmi = AffineSymmetric::new(2 * m);
    for i in 0..m {
        for j in i..m {
            lmi.add_term(i, j, l.s(i, j), 1.0);
        }
        for j in 0..=i {
            lmi.add_term(i, m + j, l.z(i, j), 1.0);
        }
        lmi.add_term(m + i, m + i, l.z(i, i), 1.0);
    }
    lmi
}

/// The conic program in Clarabel's form: maximise `Σ t_i` subject to
/// `b - A x` in the cones (the three LMIs, `X_jj <= v_max_j²`, and
/// `t_i <= log Z_ii`).
struct ConeProgram {
    rows: Vec<Vec<f64>>,
    rhs: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    objective: Vec<f64>,
}

impl ConeProgram {
    fn new(l: &Layout, scaled: &Scaled) -> Self {
        let (m, p, nvar) = (l.m, l.p, l.count());
        let mut rows: Vec<Vec<f64>> = Vec::new();
        let mut rhs: Vec<f64> = Vec::new();
        let mut cones = Vec::new();
        for lmi in [&decrease_lmi(l, scaled), &input_bound_lmi(l), &log_det_lmi(l)] {
            lmi.append_to(&mut rows, &mut rhs, nvar);
            cones.push(SupportedConeT::PSDTriangleConeT(lmi.dim()));
        }
        // X_jj <= v_max_j².
        for j in 0..p {
            let mut row = vec![0.0; nvar];
            row[l.x(j, j)] = 1.0;
            rows.push(row);
            rhs.push(scaled.v_max[j] * scaled.v_max[j]);
        }
        cones.push(SupportedConeT::NonnegativeConeT(p));
        // (t_i, 1, Z_ii) in the exponential cone: t_i <= log Z_ii.
        for i in 0..m {
            let mut r1 = vec![0.0; nvar];
            r1[l.t(i)] = -1.0;
            rows.push(r1);
            rhs.push(0.0);
            rows.push(vec![0.0; nvar]);
            rhs.push(1.0);
            let mut r3 = vec![0.0; nvar];
            r3[l.z(i, i)] = -1.0;
            rows.push(r3);
            rhs.push(0.0);
            cones.push(SupportedConeT::ExponentialConeT());
        }
        let mut objective = vec![0.0; nvar];
        for i in 0..m {
            objective[l.t(i)] = -1.0;
        }
        Self { rows, rhs, cones, objective }
    }

    /// Solves it with Clarabel.
    ///
    /// A stalled solve (insufficient progress, iteration or time limit)
    /// still carries its last iterate: pass 1 only needs it for the
    /// scaling, and `certify` checks any answer against the inequalities
    /// themselves.
    fn solve(&self) -> Result<ConeSolution, LmiError> {
        let nvar = self.objective.len();
        let a_csc = dense_to_csc(&self.rows, nvar);
        let p_csc = CscMatrix::new(nvar, nvar, vec![0; nvar + 1], vec![], vec![]);
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(200)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .build()
            .map_err(|e| LmiError::SolverSettings(Box::new(e)))?;
        let start = Instant::now();
        let mut solver = DefaultSolver::new(&p_csc, &self.objective, &a_csc, &self.rhs, &self.cones, settings)
            .map_err(|e| LmiError::SolverSetup(Box::new(e)))?;
        solver.solve();
        let solve_time = start.elapsed().as_secs_f64();
        let status = solver.solution.status;
        let usable = matches!(
            status,
            SolverStatus::Solved
                | SolverStatus::AlmostSolved
                | SolverStatus::InsufficientProgress
                | SolverStatus::MaxIterations
                | SolverStatus::MaxTime
        );
        let x = std::mem::take(&mut solver.solution.x);
        if !usable || x.iter().any(|v| !v.is_finite()) {
            return Err(LmiError::Solver(status));
        }
        Ok(ConeSolution { x, status, iterations: solver.info.iterations, time: solve_time })
    }
}

/// Clarabel's answer to a [`ConeProgram`].
struct ConeSolution {
    /// The point.
    x: Vec<f64>,
    status: SolverStatus,
    iterations: u32,
    /// Solve time, s.
    time: f64,
}

fn dense_to_csc(rows: &[Vec<f64>], cols: usize) -> CscMatrix<f64> {
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for c in 0..cols {
        for (r, row) in rows.iter().enumerate() {
            if row[c].abs() > 0.0 {
                rowval.push(r);
                nzval.push(row[c]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows.len(), cols, colptr, rowval, nzval)
}
