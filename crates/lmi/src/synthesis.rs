use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

use cesmpc_model::InvalidParameter;

use crate::LmiError;
use crate::svec::{AffineSymmetric, svec_len};

/// The data of the terminal-set synthesis (ERRATA 13-14): the linear
/// coupling-error dynamics `δ(h+1) = A δ(h) + B v(h)` of the local law, the
/// stage weights `Q` (on δ) and `R` (on v), and the bound `|v_j| <= v_max_j`
/// that the local law must respect everywhere in Ω.
///
/// `state_scale` and `input_scale` define the change of variables
/// `δ = diag(state_scale) δ̃`, `v = diag(input_scale) ṽ` in which the SDP is
/// solved (an exact reformulation; it only conditions the numbers).
#[derive(Debug, Clone, PartialEq)]
pub struct TerminalSetProblem {
    /// `A` (`m x m`).
    pub a: DMatrix<f64>,
    /// `B` (`m x p`).
    pub b: DMatrix<f64>,
    /// `Q` (`m x m`, symmetric PSD).
    pub q: DMatrix<f64>,
    /// `R` (`p x p`, symmetric PSD).
    pub r: DMatrix<f64>,
    /// `v_max` (`p`), > 0.
    pub v_max: DVector<f64>,
    /// State scaling of the SDP (`m`), > 0.
    pub state_scale: DVector<f64>,
    /// Input scaling of the SDP (`p`), > 0.
    pub input_scale: DVector<f64>,
}

impl TerminalSetProblem {
    /// The local-law dynamics of the manipulator in δ coordinates (ERRATA 12):
    /// `A = [[I, T I], [0, I]]`, `B̄ = [T²/2 I; T I]` for `n` joints, with
    /// diagonal weights `Q = diag(q1, q2)`, `R = diag(r)` (on the
    /// acceleration `v`, (rad/s²)⁻²) and the bound `v_max` (rad/s²). The SDP
    /// is scaled to time units where `T = 1` and position units where the
    /// largest position weight is 1.
    ///
    /// # Errors
    /// [`LmiError::InvalidParameter`] for a non-positive period or `v_max`,
    /// negative or non-finite weights, or slices of the wrong length.
    pub fn double_integrator(period: f64, q1: &[f64], q2: &[f64], r: &[f64], v_max: &[f64]) -> Result<Self, LmiError> {
        let n = q1.len();
        let bad =
            |name: &str, value: f64, reason: &'static str| LmiError::from(InvalidParameter::new(name, value, reason));
        if !(period.is_finite() && period > 0.0) {
            return Err(bad("period", period, "must be finite and > 0"));
        }
        if n == 0 || q2.len() != n || r.len() != n || v_max.len() != n {
            return Err(bad("weights", n as f64, "q1, q2, r and v_max need one entry per joint"));
        }
        for (name, v) in [("q1", q1), ("q2", q2), ("r", r)] {
            if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
                return Err(bad(name, *x, "must be finite and >= 0"));
            }
        }
        if let Some(x) = v_max.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
            return Err(bad("v_max", *x, "must be finite and > 0"));
        }
        let t = period;
        let m = 2 * n;
        let mut a = DMatrix::identity(m, m);
        let mut b = DMatrix::zeros(m, n);
        for j in 0..n {
            a[(j, n + j)] = t;
            b[(j, j)] = 0.5 * t * t;
            b[(n + j, j)] = t;
        }
        let q = DMatrix::from_diagonal(&DVector::from_iterator(m, q1.iter().chain(q2).copied()));
        let r = DMatrix::from_diagonal(&DVector::from_column_slice(r));
        let position = 1.0
            / q1.iter()
                .chain(q2.iter().map(|x| x / (t * t)).collect::<Vec<_>>().iter())
                .fold(1e-12f64, |a, b| a.max(*b))
                .sqrt();
        let state_scale = DVector::from_fn(m, |i, _| if i < n { position } else { position / t });
        let input_scale = DVector::from_element(n, position / (t * t));
        Ok(Self { a, b, q, r, v_max: DVector::from_column_slice(v_max), state_scale, input_scale })
    }
}

/// The certified result of the synthesis.
#[derive(Debug, Clone, PartialEq)]
pub struct TerminalSet {
    /// Terminal weight `P = S⁻¹` (after any back-off).
    pub p: DMatrix<f64>,
    /// Local gain `H = Y S⁻¹`: `v = H δ`.
    pub h: DMatrix<f64>,
    /// `S = P⁻¹`: `Ω = {δ : δᵀ P δ <= 1} = {S^{1/2} u : |u| <= 1}`.
    pub s: DMatrix<f64>,
    /// What the synthesis found and checked.
    pub diagnostics: Diagnostics,
}

/// Diagnostics of a synthesis.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    /// Clarabel's status at the end of each solve, distinct ones only, in
    /// the order of the blocks (one when the SDP was solved whole); empty
    /// for a set certified by [`certify_terminal_set`].
    pub solver_statuses: Vec<SolverStatus>,
    /// Independent SDPs solved ([`synthesize`] splits the problem into the
    /// groups that nothing couples); 0 for a set certified by
    /// [`certify_terminal_set`].
    pub blocks: usize,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Wall time of the SDP solve, s.
    pub solve_time: f64,
    /// Eigenvalues of `(A+BH)ᵀP(A+BH) - P + Q + HᵀRH` (all <= 0 when certified).
    pub decrease_eigenvalues: Vec<f64>,
    /// Spectral radius of `A + BH`.
    pub spectral_radius: f64,
    /// Semi-axes of the ellipsoid Ω (square roots of the eigenvalues of `S`).
    pub semi_axes: Vec<f64>,
    /// Half-width of Ω along each coordinate, `sqrt(S_ii)`.
    pub half_widths: Vec<f64>,
    /// Largest `|v_j|` of the local law over Ω, `sqrt(H_j S H_jᵀ)`.
    pub max_input: Vec<f64>,
    /// Factor applied to the solver's `P` so that the inequalities hold
    /// exactly (1 when none was needed).
    pub back_off: f64,
}

/// Slack that the certificate allows: the largest eigenvalue of the decrease
/// matrix may be at most this times the largest eigenvalue of `P`.
pub const CERTIFICATE_TOLERANCE: f64 = 1e-9;
/// Largest back-off factor accepted before the result is declared uncertified.
pub const MAX_BACK_OFF: f64 = 1.01;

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

/// Solves the SDP of ERRATA 14 with γ = 1, maximising `log det S` (the
/// volume of Ω):
///
/// ```text
/// [ S          (AS+BY)ᵀ   S Fᵀ    Yᵀ Gᵀ ]
/// [ AS+BY      S          0       0     ]  ⪰ 0,    [ X  Y ]  ⪰ 0,  X_jj <= v_max_j²,
/// [ F S        0          I       0     ]          [ Yᵀ S ]
/// [ G Y        0          0       I     ]
/// ```
///
/// with `FᵀF = Q`, `GᵀG = R`, then `P = S⁻¹`, `H = Y S⁻¹`. `log det S` is
/// represented exactly by `[S Z; Zᵀ diag(Z)] ⪰ 0` with `Z` lower triangular
/// and `t_i <= log Z_ii` (exponential cones). The result is checked against
/// the decrease inequality and the input bound; a small violation (solver
/// tolerance) is removed by scaling `P` up by at most [`MAX_BACK_OFF`], which
/// shrinks Ω and keeps both certificates valid.
///
/// Groups of states and inputs that no entry of `A`, `B`, `Q`, `R` couples
/// (each joint of the double integrator with diagonal weights) are solved as
/// separate SDPs, which has the same optimum (a symmetry argument, at
/// `decoupled_blocks` in the source):
/// a 6-joint arm is six 2 x 2 problems instead of one 12 x 12 problem, whose
/// badly scaled cones Clarabel does not solve. The certificate is checked on
/// the assembled whole.
///
/// # Errors
/// [`LmiError::Solver`] when Clarabel finds the SDP infeasible or fails
/// without an iterate, [`LmiError::Uncertified`] when the answer cannot be
/// certified. A solve that stalls (e.g. `InsufficientProgress` on a badly
/// scaled first pass) is not an error by itself: its iterate is used, and
/// the certificate decides; the status is kept in the diagnostics.
pub fn synthesize(problem: &TerminalSetProblem) -> Result<TerminalSet, LmiError> {
    validate(problem)?;
    cesmpc_blas::single_threaded();
    let blocks = decoupled_blocks(problem);
    let solved = if blocks.len() > 1 && blocks.iter().all(|(states, inputs)| !states.is_empty() && !inputs.is_empty()) {
        solve_blocks(problem, &blocks)?
    } else {
        solve_two_pass(problem)?
    };
    let p_raw = solved.s.try_inverse().ok_or(LmiError::Uncertified { reason: "S is singular".into() })?;
    let h = &solved.y * &p_raw;
    certify(problem, p_raw, h, solved.info)
}

/// The groups of states and inputs (indices into `δ` and `v`) that no
/// entry of `A`, `B`, `Q` or `R` couples: the connected components of
/// their sparsity pattern, each sorted, in order of their first state.
///
/// The SDP separates over these groups exactly. Flipping the sign of one
/// group's states and inputs maps the feasible set onto itself (the input
/// bound `X_jj <= v_max_j²` is per input) and leaves `log det S` unchanged;
/// averaging an optimum with its flip is feasible (convexity) and no worse
/// (concavity), and zeroes every `S`, `Y`, `X` entry between that group and
/// the rest. With all such entries zero every LMI is block diagonal, so the
/// problem is one independent SDP per group, with `log det S` their sum.
pub(crate) fn decoupled_blocks(problem: &TerminalSetProblem) -> Vec<(Vec<usize>, Vec<usize>)> {
    let (m, p) = (problem.a.nrows(), problem.b.ncols());
    // Nodes 0..m are states, m..m+p inputs.
    let mut parent: Vec<usize> = (0..m + p).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut join = |i: usize, j: usize| {
        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
        parent[a.max(b)] = a.min(b);
    };
    for i in 0..m {
        for j in 0..m {
            if problem.a[(i, j)] != 0.0 || problem.q[(i, j)] != 0.0 {
                join(i, j);
            }
        }
        for j in 0..p {
            if problem.b[(i, j)] != 0.0 {
                join(i, m + j);
            }
        }
    }
    for i in 0..p {
        for j in 0..p {
            if problem.r[(i, j)] != 0.0 {
                join(m + i, m + j);
            }
        }
    }
    let mut groups: Vec<(usize, Vec<usize>, Vec<usize>)> = Vec::new();
    for node in 0..m + p {
        let r = root(&mut parent, node);
        let k = match groups.iter().position(|g| g.0 == r) {
            Some(k) => k,
            None => {
                groups.push((r, Vec::new(), Vec::new()));
                groups.len() - 1
            }
        };
        if node < m { groups[k].1.push(node) } else { groups[k].2.push(node - m) }
    }
    groups.into_iter().map(|(_, states, inputs)| (states, inputs)).collect()
}

/// The problem restricted to one group of states and inputs.
fn restricted(problem: &TerminalSetProblem, states: &[usize], inputs: &[usize]) -> TerminalSetProblem {
    let pick = |m: &DMatrix<f64>, rows: &[usize], cols: &[usize]| {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])])
    };
    let pick_vector = |v: &DVector<f64>, idx: &[usize]| DVector::from_fn(idx.len(), |i, _| v[idx[i]]);
    TerminalSetProblem {
        a: pick(&problem.a, states, states),
        b: pick(&problem.b, states, inputs),
        q: pick(&problem.q, states, states),
        r: pick(&problem.r, inputs, inputs),
        v_max: pick_vector(&problem.v_max, inputs),
        state_scale: pick_vector(&problem.state_scale, states),
        input_scale: pick_vector(&problem.input_scale, inputs),
    }
}

/// One SDP per decoupled group ([`decoupled_blocks`]), assembled into the
/// block-diagonal `S` and `Y` of the whole problem.
fn solve_blocks(problem: &TerminalSetProblem, blocks: &[(Vec<usize>, Vec<usize>)]) -> Result<Solved, LmiError> {
    let (m, p) = (problem.a.nrows(), problem.b.ncols());
    let mut s = DMatrix::zeros(m, m);
    let mut y = DMatrix::zeros(p, m);
    let mut statuses: Vec<SolverStatus> = Vec::new();
    let (mut iterations, mut time) = (0, 0.0);
    for (states, inputs) in blocks {
        let part = solve_two_pass(&restricted(problem, states, inputs))?;
        for (a, &i) in states.iter().enumerate() {
            for (b, &j) in states.iter().enumerate() {
                s[(i, j)] = part.s[(a, b)];
            }
        }
        for (a, &i) in inputs.iter().enumerate() {
            for (b, &j) in states.iter().enumerate() {
                y[(i, j)] = part.y[(a, b)];
            }
        }
        for status in part.info.statuses {
            if !statuses.contains(&status) {
                statuses.push(status);
            }
        }
        iterations += part.info.iterations;
        time += part.info.time;
    }
    Ok(Solved { s, y, info: SolveInfo { statuses, iterations, time, blocks: blocks.len() } })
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

fn validate(problem: &TerminalSetProblem) -> Result<(), LmiError> {
    let (m, p) = (problem.a.nrows(), problem.b.ncols());
    let shapes = problem.a.ncols() == m
        && problem.b.nrows() == m
        && problem.q.shape() == (m, m)
        && problem.r.shape() == (p, p)
        && problem.v_max.len() == p
        && problem.state_scale.len() == m
        && problem.input_scale.len() == p;
    if !shapes {
        return Err(LmiError::from(InvalidParameter::new(
            "dimensions",
            m as f64,
            "A, B, Q, R, v_max and scales do not fit",
        )));
    }
    let finite = |v: &DMatrix<f64>| v.iter().all(|x| x.is_finite());
    if !(finite(&problem.a) && finite(&problem.b) && finite(&problem.q) && finite(&problem.r)) {
        return Err(LmiError::from(InvalidParameter::new("data", f64::NAN, "must be finite")));
    }
    for (name, v) in
        [("v_max", &problem.v_max), ("state_scale", &problem.state_scale), ("input_scale", &problem.input_scale)]
    {
        if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
            return Err(LmiError::from(InvalidParameter::new(name, *x, "must be finite and > 0")));
        }
    }
    Ok(())
}

/// One solve of the SDP in the variables `δ = Ds δ̃`, `v = Dv ṽ`; returns
/// `S` and `Y` in the original variables.
pub(crate) struct Solved {
    pub(crate) s: DMatrix<f64>,
    pub(crate) y: DMatrix<f64>,
    info: SolveInfo,
}

/// What the solver reported, for the diagnostics.
struct SolveInfo {
    statuses: Vec<SolverStatus>,
    iterations: u32,
    time: f64,
    blocks: usize,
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
    let a = &ds_inv * &problem.a * &ds;
    let b = &ds_inv * &problem.b * &dv;
    let f = psd_factor(&(&ds * &problem.q * &ds));
    let g = psd_factor(&(&dv * &problem.r * &dv));
    let v_max = problem.v_max.component_mul(&input_scale.map(|x| 1.0 / x));
    let l = Layout { m, p };
    let nvar = l.count();
    let (kf, kg) = (f.nrows(), g.nrows());

    // Decrease LMI.
    let mut lmi1 = AffineSymmetric::new(2 * m + kf + kg);
    for i in 0..m {
        for j in i..m {
            lmi1.add_term(i, j, l.s(i, j), 1.0);
            lmi1.add_term(m + i, m + j, l.s(i, j), 1.0);
        }
    }
    for i in 0..m {
        for j in 0..m {
            // (AS + BY)_ij at (m + i, j).
            for c in 0..m {
                lmi1.add_term(m + i, j, l.s(c, j), a[(i, c)]);
            }
            for c in 0..p {
                lmi1.add_term(m + i, j, l.y(c, j), b[(i, c)]);
            }
        }
    }
    for i in 0..kf {
        for j in 0..m {
            for c in 0..m {
                lmi1.add_term(2 * m + i, j, l.s(c, j), f[(i, c)]);
            }
        }
        lmi1.add_constant(2 * m + i, 2 * m + i, 1.0);
    }
    for i in 0..kg {
        for j in 0..m {
            for c in 0..p {
                lmi1.add_term(2 * m + kf + i, j, l.y(c, j), g[(i, c)]);
            }
        }
        lmi1.add_constant(2 * m + kf + i, 2 * m + kf + i, 1.0);
    }
    // Input-bound LMI [X Y; Yᵀ S].
    let mut lmi2 = AffineSymmetric::new(p + m);
    for i in 0..p {
        for j in i..p {
            lmi2.add_term(i, j, l.x(i, j), 1.0);
        }
        for j in 0..m {
            lmi2.add_term(i, p + j, l.y(i, j), 1.0);
        }
    }
    for i in 0..m {
        for j in i..m {
            lmi2.add_term(p + i, p + j, l.s(i, j), 1.0);
        }
    }
    // log det: [S Z; Zᵀ diag(Z)].
    let mut lmi3 = AffineSymmetric::new(2 * m);
    for i in 0..m {
        for j in i..m {
            lmi3.add_term(i, j, l.s(i, j), 1.0);
        }
        for j in 0..=i {
            lmi3.add_term(i, m + j, l.z(i, j), 1.0);
        }
        lmi3.add_term(m + i, m + i, l.z(i, i), 1.0);
    }

    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut rhs: Vec<f64> = Vec::new();
    let mut cones = Vec::new();
    for lmi in [&lmi1, &lmi2, &lmi3] {
        lmi.append_to(&mut rows, &mut rhs, nvar);
        cones.push(SupportedConeT::PSDTriangleConeT(lmi.dim()));
    }
    // X_jj <= v_max_j².
    for j in 0..p {
        let mut row = vec![0.0; nvar];
        row[l.x(j, j)] = 1.0;
        rows.push(row);
        rhs.push(v_max[j] * v_max[j]);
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
    let a_csc = dense_to_csc(&rows, nvar);
    let p_csc = CscMatrix::new(nvar, nvar, vec![0; nvar + 1], vec![], vec![]);
    let mut q = vec![0.0; nvar];
    for i in 0..m {
        q[l.t(i)] = -1.0;
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .map_err(|e| LmiError::SolverSettings(Box::new(e)))?;
    let start = Instant::now();
    let mut solver = DefaultSolver::new(&p_csc, &q, &a_csc, &rhs, &cones, settings)
        .map_err(|e| LmiError::SolverSetup(Box::new(e)))?;
    solver.solve();
    let solve_time = start.elapsed().as_secs_f64();
    let status = solver.solution.status;
    // A stalled solve (insufficient progress, iteration or time limit) still
    // carries its last iterate: pass 1 only needs it for the scaling, and
    // [`certify`] checks any answer against the inequalities themselves.
    let usable = matches!(
        status,
        SolverStatus::Solved
            | SolverStatus::AlmostSolved
            | SolverStatus::InsufficientProgress
            | SolverStatus::MaxIterations
            | SolverStatus::MaxTime
    );
    let x = &solver.solution.x;
    if !usable || x.iter().any(|v| !v.is_finite()) {
        return Err(LmiError::Solver(status));
    }
    let s_scaled = DMatrix::from_fn(m, m, |i, j| x[l.s(i, j)]);
    let y_scaled = DMatrix::from_fn(p, m, |i, j| x[l.y(i, j)]);
    // Back to the original variables: S = Ds S̃ Ds, Y = Dv Ỹ Ds.
    Ok(Solved {
        s: &ds * s_scaled * &ds,
        y: &dv * y_scaled * &ds,
        info: SolveInfo { statuses: vec![status], iterations: solver.info.iterations, time: solve_time, blocks: 1 },
    })
}

/// Certifies given terminal ingredients `(P, H)` for `problem` (from
/// another design, e.g. a Riccati solution, or a perturbed synthesis):
/// checks the decrease inequality and the input bound over
/// `Ω = {δᵀPδ <= 1}`, backing `P` off by the smallest factor in
/// `[1, MAX_BACK_OFF]` that makes both hold, exactly as [`synthesize`] does
/// with the SDP's answer.
///
/// # Errors
/// [`LmiError::InvalidParameter`] for matrices of the wrong size or with
/// non-finite entries, [`LmiError::Uncertified`] when no back-off within
/// [`MAX_BACK_OFF`] makes both inequalities hold.
pub fn certify_terminal_set(
    problem: &TerminalSetProblem,
    p: DMatrix<f64>,
    h: DMatrix<f64>,
) -> Result<TerminalSet, LmiError> {
    validate(problem)?;
    let (m, inputs) = (problem.a.nrows(), problem.b.ncols());
    if p.shape() != (m, m) || h.shape() != (inputs, m) || p.iter().chain(h.iter()).any(|v| !v.is_finite()) {
        return Err(LmiError::from(InvalidParameter::new(
            "P, H",
            p.nrows() as f64,
            "must be finite, P m x m and H p x m for the problem's m states and p inputs",
        )));
    }
    certify(problem, p, h, SolveInfo { statuses: Vec::new(), iterations: 0, time: 0.0, blocks: 0 })
}

/// Checks the decrease inequality and the input bound, backing `P` off by
/// the smallest factor >= 1 that makes both hold.
fn certify(
    problem: &TerminalSetProblem,
    p: DMatrix<f64>,
    h: DMatrix<f64>,
    info: SolveInfo,
) -> Result<TerminalSet, LmiError> {
    let acl = &problem.a + &problem.b * &h;
    let n_mat = acl.transpose() * &p * &acl - &p;
    let w = &problem.q + h.transpose() * &problem.r * &h;
    // Scaling P by c turns the decrease matrix into c N + W (affine in c,
    // so its largest eigenvalue is convex in c). Look for the smallest c in
    // [1, MAX_BACK_OFF] that makes it negative semidefinite exactly; where the
    // solver left a null direction of N with a positive W-component that no c
    // removes, accept the residual within the tolerance.
    let tolerance = CERTIFICATE_TOLERANCE * p.clone().symmetric_eigen().eigenvalues.max();
    let worst = |c: f64| {
        let d = &n_mat * c + &w;
        ((&d + d.transpose()) * 0.5).symmetric_eigen().eigenvalues.max()
    };
    let bisect = |target: f64| {
        let (mut lo, mut hi) = (1.0, MAX_BACK_OFF);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if worst(mid) <= target { hi = mid } else { lo = mid }
        }
        hi
    };
    let c_decrease = if worst(1.0) <= 0.0 {
        1.0
    } else if worst(MAX_BACK_OFF) <= 0.0 {
        bisect(0.0)
    } else if worst(MAX_BACK_OFF) <= tolerance {
        bisect(tolerance)
    } else {
        return Err(LmiError::Uncertified {
            reason: format!(
                "the decrease inequality is violated by {:.3e} (tolerance {tolerance:.3e}) even with a back-off of {MAX_BACK_OFF}",
                worst(1.0)
            ),
        });
    };
    let s = p.clone().try_inverse().ok_or(LmiError::Uncertified { reason: "P is singular".into() })?;
    let c_input = (0..h.nrows())
        .map(|j| {
            let hj = h.row(j);
            (hj * &s * hj.transpose())[(0, 0)] / (problem.v_max[j] * problem.v_max[j])
        })
        .fold(0.0f64, f64::max);
    let back_off = c_decrease.max(c_input * (1.0 + CERTIFICATE_TOLERANCE)).max(1.0);
    if back_off.is_nan() || back_off > MAX_BACK_OFF {
        return Err(LmiError::Uncertified {
            reason: format!(
                "the solver's P needs a back-off of {back_off:.3e} (decrease {c_decrease:.3e}, input {c_input:.3e}) > {MAX_BACK_OFF}"
            ),
        });
    }
    let p = p * back_off;
    let s = s / back_off;
    let decrease = acl.transpose() * &p * &acl - &p + &w;
    let decrease_eigenvalues = decrease.symmetric_eigen().eigenvalues.iter().copied().collect();
    let spectral_radius = acl.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
    let semi_axes = s.clone().symmetric_eigen().eigenvalues.iter().map(|e| e.max(0.0).sqrt()).collect();
    let half_widths = (0..s.nrows()).map(|i| s[(i, i)].sqrt()).collect();
    let max_input = (0..h.nrows())
        .map(|j| {
            let hj = h.row(j);
            (hj * &s * hj.transpose())[(0, 0)].sqrt()
        })
        .collect();
    Ok(TerminalSet {
        p,
        h,
        s,
        diagnostics: Diagnostics {
            solver_statuses: info.statuses,
            iterations: info.iterations,
            solve_time: info.time,
            blocks: info.blocks,
            decrease_eigenvalues,
            spectral_radius,
            semi_axes,
            half_widths,
            max_input,
            back_off,
        },
    })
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

#[cfg(test)]
mod tests {
    use super::*;

    fn log_det(s: &DMatrix<f64>) -> f64 {
        s.clone().cholesky().expect("S > 0").l().diagonal().iter().map(|d| 2.0 * d.ln()).sum()
    }

    /// The block-by-block solve reaches the optimum of the whole SDP: on
    /// two-joint problems with unequal joints, `log det S` agrees to solver
    /// tolerance and `S` entry by entry.
    #[test]
    fn the_blocks_have_the_optimum_of_the_whole_sdp() {
        let cases = [
            (0.002, [10.0, 10.0], [0.0, 0.0], [0.0, 0.0], [50.0, 50.0]),
            (0.002, [10.0, 40.0], [0.1, 0.0], [0.0, 1e-5], [23.0, 180.0]),
            (0.005, [3.0, 90.0], [0.5, 0.02], [1e-5, 0.0], [8.0, 60.0]),
        ];
        for (t, q1, q2, r, v_max) in cases {
            let problem = TerminalSetProblem::double_integrator(t, &q1, &q2, &r, &v_max).unwrap();
            let blocks = decoupled_blocks(&problem);
            assert_eq!(blocks, vec![(vec![0, 2], vec![0]), (vec![1, 3], vec![1])]);
            let whole = solve_two_pass(&problem).unwrap();
            let split = solve_blocks(&problem, &blocks).unwrap();
            let (a, b) = (log_det(&whole.s), log_det(&split.s));
            assert!((a - b).abs() <= 1e-6, "log det S: whole {a}, blocks {b}");
            for i in 0..4 {
                for j in 0..4 {
                    let scale = (whole.s[(i, i)] * whole.s[(j, j)]).sqrt();
                    assert!((whole.s[(i, j)] - split.s[(i, j)]).abs() <= 1e-5 * scale, "S[{i},{j}]");
                }
            }
        }
    }

    /// Any coupling entry joins the groups it touches.
    #[test]
    fn a_coupling_entry_joins_its_groups() {
        let base = TerminalSetProblem::double_integrator(0.002, &[1.0; 3], &[0.0; 3], &[0.0; 3], &[10.0; 3]).unwrap();
        assert_eq!(decoupled_blocks(&base).len(), 3);
        let mut coupled_q = base.clone();
        coupled_q.q[(0, 4)] = 0.1;
        coupled_q.q[(4, 0)] = 0.1;
        assert_eq!(decoupled_blocks(&coupled_q), vec![(vec![0, 1, 3, 4], vec![0, 1]), (vec![2, 5], vec![2])]);
        let mut coupled_r = base.clone();
        coupled_r.r[(2, 0)] = 1e-6;
        assert_eq!(decoupled_blocks(&coupled_r), vec![(vec![0, 2, 3, 5], vec![0, 2]), (vec![1, 4], vec![1])]);
        let mut coupled_a = base.clone();
        coupled_a.a[(1, 5)] = 1e-3;
        assert_eq!(decoupled_blocks(&coupled_a).len(), 2);
        let mut coupled_b = base;
        coupled_b.b[(3, 2)] = 1e-3;
        assert_eq!(decoupled_blocks(&coupled_b), vec![(vec![0, 2, 3, 5], vec![0, 2]), (vec![1, 4], vec![1])]);
    }
}
