use faer::{Col, Mat};

use crate::box_qp::{QpInfo, SolveStatus};
use crate::budget::Budget;
use crate::inverse_factor::InverseFactor;
use crate::kernels::{SpdInverse, axpy, dot};
use std::time::Instant;

/// The exact penalty of [`RowQp`]'s soft rows: a group's slack `s >= 0`
/// costs `linear s + quadratic / 2 s²`.
///
/// The penalty is exact: whenever the rows can be met, the solution is the
/// one with the rows as hard constraints, as long as `linear` exceeds the
/// sum of the hard problem's row multipliers in each group (`s = 0` is
/// optimal exactly when the slack's reduced cost `linear - Σ λ_i` is not
/// negative). `quadratic > 0` keeps the problem strictly convex in the
/// slacks, and shares a violation that cannot be avoided smoothly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowPenalty {
    /// Cost per unit of slack (the exact-penalty weight).
    pub linear: f64,
    /// Quadratic cost of the slack.
    pub quadratic: f64,
}

/// A dense convex QP with hard box bounds and soft two-sided rows:
///
/// $$ \min_{x, s} \tfrac12 x^\top H x + f^\top x + \sum_g \big(\rho s_g + \tfrac{\sigma}{2} s_g^2\big)
///    \quad\text{s.t.}\quad l \le x \le u,\quad
///    l^g_i - s_{g(i)} \le c_i^\top x \le u^g_i + s_{g(i)},\quad s \ge 0, $$
///
/// with `H` symmetric positive definite (both triangles stored), the rows
/// `c_i` of `C` (`k x m`, stored as `Cᵀ`) grouped (`group[i] = g`): the
/// rows of a group share one slack `s_g`, so the penalty weighs the
/// group's largest violation. Infinite row bounds are rows that never bind. Never
/// infeasible while `l <= u`.
#[derive(Debug, Clone, PartialEq)]
pub struct RowQp {
    /// Hessian `H` (`m x m`, symmetric).
    pub h: Mat<f64>,
    /// Linear term `f`.
    pub f: Col<f64>,
    /// Lower bounds `l` of `x` (hard).
    pub lower: Col<f64>,
    /// Upper bounds `u` of `x` (hard).
    pub upper: Col<f64>,
    /// The rows as the columns of `Cᵀ` (`m x k`: column `i` is `c_i`, so
    /// that each row is contiguous).
    pub rows_t: Mat<f64>,
    /// Lower row bounds `l^g` (soft).
    pub row_lower: Col<f64>,
    /// Upper row bounds `u^g` (soft).
    pub row_upper: Col<f64>,
    /// The slack group of each row, `< groups`.
    pub group: Vec<usize>,
    /// The number of slack groups.
    pub groups: usize,
    /// The slacks' cost.
    pub penalty: RowPenalty,
}

impl RowQp {
    /// A problem of `m` variables and `k` rows in `groups` groups (`group`
    /// of length `k`), with zero data, an unbounded box, unbounded rows and
    /// the penalty `penalty`.
    pub fn zeros(m: usize, group: Vec<usize>, groups: usize, penalty: RowPenalty) -> Self {
        let k = group.len();
        Self {
            h: Mat::zeros(m, m),
            f: Col::zeros(m),
            lower: Col::full(m, f64::NEG_INFINITY),
            upper: Col::full(m, f64::INFINITY),
            rows_t: Mat::zeros(m, k),
            row_lower: Col::full(k, f64::NEG_INFINITY),
            row_upper: Col::full(k, f64::INFINITY),
            group,
            groups,
            penalty,
        }
    }

    /// Number of variables `m`.
    pub fn dim(&self) -> usize {
        self.f.nrows()
    }

    /// Number of rows `k`.
    pub fn row_count(&self) -> usize {
        self.group.len()
    }

    /// Whether the sizes agree, every group index is in range, the data are
    /// not NaN, `l <= u` and the penalty is finite with `linear >= 0` and
    /// `quadratic > 0`.
    fn is_well_formed(&self) -> bool {
        let (m, k) = (self.dim(), self.row_count());
        let sizes = self.h.nrows() == m
            && self.h.ncols() == m
            && self.lower.nrows() == m
            && self.upper.nrows() == m
            && self.rows_t.nrows() == m
            && self.rows_t.ncols() == k
            && self.row_lower.nrows() == k
            && self.row_upper.nrows() == k;
        let p = self.penalty;
        sizes
            && self.group.iter().all(|&g| g < self.groups)
            && p.linear.is_finite()
            && p.linear >= 0.0
            && p.quadratic.is_finite()
            && p.quadratic > 0.0
            && (0..m).all(|j| self.f[j].is_finite() && self.lower[j] <= self.upper[j])
            && (0..k).all(|i| !self.row_lower[i].is_nan() && !self.row_upper[i].is_nan())
    }
}

/// One one-sided constraint `nᵀ(x, s) <= b` of a [`RowQp`], as the solver
/// keeps it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowConstraint {
    /// `x_j <= u_j`.
    Upper(usize),
    /// `x_j >= l_j`.
    Lower(usize),
    /// `c_iᵀx - s_g <= u^g_i`.
    RowUpper(usize),
    /// `c_iᵀx + s_g >= l^g_i`.
    RowLower(usize),
    /// `s_g >= 0`.
    Slack(usize),
}

/// Dual active-set method (Goldfarb–Idnani) for [`RowQp`], on the QP in
/// `(x, s)` with the slacks as variables.
///
/// With `S = H⁻¹` extended by `1/σ` on the slacks, `y_i = S n_i` for each
/// one-sided constraint `n_iᵀ(x, s) <= b_i` and the Gram matrix
/// `G_WW = N_Wᵀ S N_W` of the working set `W` (factored as
/// `T = L⁻¹`, kept up to date as constraints join and leave), each
/// iteration takes the most violated constraint `p` and raises its
/// multiplier `λ_p` by `t`: `(x, s)` moves by `-t z`,
/// `z = y_p - Y_W r`, `r = G_WW⁻¹ N_Wᵀ y_p`, the members' multipliers by
/// `-t r`, and `p`'s violation falls by `t θ`, `θ = n_pᵀ z`. The step is
/// the smaller of the one that meets `p` (it joins) and the first at
/// which a member's multiplier reaches zero (it leaves, and the step goes
/// on). The dual objective rises strictly, so no working set repeats; it
/// stops when no constraint is violated by more than `1e-10 (1 + |b|)`.
/// The solve is warm-started: the slacks' bounds, the box bounds on which
/// the projected warm start lies and the rows it meets or violates are
/// proposed as the working set, and
/// members whose multiplier has the wrong sign dropped one at a time (the
/// most negative first); a warm start from the box QP's solution without
/// the rows thus starts from that solution, and only the rows it violates
/// join. The joining constraint is the one of largest violation over
/// `sqrt(n_iᵀ S n_i)` estimated from the diagonal of `S`, which compares
/// rows and bounds of different units.
///
/// Per solve: the explicit `S` by Gauss–Jordan sweeps (O(m³),
/// [`SpdInverse`]) and `C x` per iteration (O(k m)); per join O(m² + n k)
/// for `y_p` and `z`. All buffers are allocated at construction.
pub struct RowDualActiveSet {
    m: usize,
    k: usize,
    groups: usize,
    inverse: SpdInverse,
    /// `H⁻¹`, column-major.
    s: Vec<f64>,
    /// `(x, s)`.
    point: Vec<f64>,
    /// `C x`.
    cx: Vec<f64>,
    /// The length of each row of `C` up to its last non-zero.
    row_len: Vec<usize>,
    factor: InverseFactor,
    /// `y_w = S n_w` of the working set in factor order, stride `m + groups`.
    y: Vec<f64>,
    /// `λ_W`, in factor order.
    lambda: Vec<f64>,
    /// Whether each constraint (by [`RowDualActiveSet::id`]) is in `W`.
    member: Vec<bool>,
    /// `1 / sqrt(n_iᵀ S n_i)` estimated from the diagonal of `S`, by id.
    weight: Vec<f64>,
    yp: Vec<f64>,
    z: Vec<f64>,
    g: Vec<f64>,
    v: Vec<f64>,
    r: Vec<f64>,
    max_iterations: usize,
    budget: Budget,
    /// When the last solve had written `H⁻¹` (`None`: it stopped before).
    inverted: Option<Instant>,
    /// The last solve ran out of time while proposing its warm start's
    /// bounds and rows.
    cold: bool,
}

impl RowDualActiveSet {
    /// A solver for `m` variables, `k` rows in `groups` groups; at most
    /// `max_iterations` working-set changes per solve.
    pub fn new(m: usize, k: usize, groups: usize, max_iterations: usize) -> Self {
        let n = m + groups;
        let ids = 2 * m + 2 * k + groups;
        Self {
            m,
            k,
            groups,
            inverse: SpdInverse::new(m),
            s: vec![0.0; m * m],
            point: vec![0.0; n],
            cx: vec![0.0; k],
            row_len: vec![m; k],
            factor: InverseFactor::new(n),
            y: vec![0.0; n * n],
            lambda: vec![0.0; n],
            member: vec![false; ids],
            weight: vec![1.0; ids],
            yp: vec![0.0; n],
            z: vec![0.0; n],
            g: vec![0.0; n],
            v: vec![0.0; n],
            r: vec![0.0; n],
            max_iterations,
            budget: Budget::unlimited(),
            inverted: None,
            cold: false,
        }
    }

    /// Shares `budget` (see [`Budget`]): each working-set change (each
    /// proposal of a warm start's bound or row, each drop, each iteration)
    /// takes one of its iterations, and a solve stops when none is left
    /// (its iterate projected onto the box). Past the budget's deadline it
    /// also stops before its inversion or during it (between sweeps, or
    /// where a supplied inverse stops).
    pub fn set_budget(&mut self, budget: Budget) {
        self.budget = budget;
    }

    /// When the last solve had written `H⁻¹`, before its first proposal or
    /// iteration; `None` when it stopped before. With the time its caller
    /// began building the QP, the time of the set-up, the work before the
    /// first iteration whose length a caller with a deadline must know
    /// beforehand.
    pub fn inverted_at(&self) -> Option<Instant> {
        self.inverted
    }

    /// The constraint of an id: `0..m` upper bounds, `m..2m` lower bounds,
    /// then the rows' upper and lower sides, then the slacks.
    #[inline(always)]
    fn constraint(&self, id: usize) -> RowConstraint {
        let (m, k) = (self.m, self.k);
        match id {
            _ if id < m => RowConstraint::Upper(id),
            _ if id < 2 * m => RowConstraint::Lower(id - m),
            _ if id < 2 * m + k => RowConstraint::RowUpper(id - 2 * m),
            _ if id < 2 * m + 2 * k => RowConstraint::RowLower(id - 2 * m - k),
            _ => RowConstraint::Slack(id - 2 * m - 2 * k),
        }
    }

    /// The working set after the last solve with each multiplier (`λ > 0`
    /// for a constraint that binds; box multipliers in the units of `f`).
    pub fn working_set(&self) -> impl Iterator<Item = (RowConstraint, f64)> + '_ {
        self.factor.indices().iter().zip(&self.lambda).map(|(&id, &l)| (self.constraint(id), l))
    }

    /// The slacks `s` of the last solve.
    pub fn slacks(&self) -> &[f64] {
        &self.point[self.m..]
    }

    /// `b` of constraint `id`.
    #[inline(always)]
    fn bound(&self, qp: &RowQp, id: usize) -> f64 {
        match self.constraint(id) {
            RowConstraint::Upper(j) => qp.upper[j],
            RowConstraint::Lower(j) => -qp.lower[j],
            RowConstraint::RowUpper(i) => qp.row_upper[i],
            RowConstraint::RowLower(i) => -qp.row_lower[i],
            RowConstraint::Slack(_) => 0.0,
        }
    }

    /// `nᵀ(x, s)` of constraint `id` at the current point (`C x` kept).
    #[inline(always)]
    fn value(&self, qp: &RowQp, id: usize) -> f64 {
        let (m, p) = (self.m, &self.point);
        match self.constraint(id) {
            RowConstraint::Upper(j) => p[j],
            RowConstraint::Lower(j) => -p[j],
            RowConstraint::RowUpper(i) => self.cx[i] - p[m + qp.group[i]],
            RowConstraint::RowLower(i) => -self.cx[i] - p[m + qp.group[i]],
            RowConstraint::Slack(g) => -p[m + g],
        }
    }

    /// `n_idᵀ w` for an `(x, s)`-vector `w`.
    #[inline(always)]
    fn normal_dot(&self, qp: &RowQp, id: usize, w: &[f64]) -> f64 {
        let m = self.m;
        let row = |i: usize| dot(&qp.rows_t.col_as_slice(i)[..self.row_len[i]], &w[..m]);
        match self.constraint(id) {
            RowConstraint::Upper(j) => w[j],
            RowConstraint::Lower(j) => -w[j],
            RowConstraint::RowUpper(i) => row(i) - w[m + qp.group[i]],
            RowConstraint::RowLower(i) => -row(i) - w[m + qp.group[i]],
            RowConstraint::Slack(g) => -w[m + g],
        }
    }

    /// `yp = S n_id`.
    #[inline(always)]
    fn apply_inverse(&mut self, qp: &RowQp, id: usize) {
        let m = self.m;
        let sigma = qp.penalty.quadratic;
        let constraint = self.constraint(id);
        self.yp.fill(0.0);
        let (s, yp) = (&self.s, &mut self.yp);
        match constraint {
            RowConstraint::Upper(j) => yp[..m].copy_from_slice(&s[j * m..(j + 1) * m]),
            RowConstraint::Lower(j) => axpy(&mut yp[..m], -1.0, &s[j * m..(j + 1) * m]),
            RowConstraint::RowUpper(i) | RowConstraint::RowLower(i) => {
                let sign = if matches!(constraint, RowConstraint::RowUpper(_)) { 1.0 } else { -1.0 };
                for (j, &cij) in qp.rows_t.col_as_slice(i)[..self.row_len[i]].iter().enumerate() {
                    if cij != 0.0 {
                        axpy(&mut yp[..m], sign * cij, &s[j * m..(j + 1) * m]);
                    }
                }
                yp[m + qp.group[i]] = -1.0 / sigma;
            }
            RowConstraint::Slack(g) => yp[m + g] = -1.0 / sigma,
        }
    }

    /// The choice weights `1 / sqrt(n_iᵀ S n_i)`, from the diagonal of `S`.
    #[inline(always)]
    fn set_weights(&mut self, qp: &RowQp) {
        let (m, k) = (self.m, self.k);
        let inv_sigma = 1.0 / qp.penalty.quadratic;
        for j in 0..m {
            let w = 1.0 / self.s[j * m + j].max(f64::MIN_POSITIVE).sqrt();
            self.weight[j] = w;
            self.weight[m + j] = w;
        }
        for i in 0..k {
            let row = &qp.rows_t.col_as_slice(i)[..self.row_len[i]];
            let d: f64 = row.iter().enumerate().map(|(j, c)| c * c * self.s[j * m + j]).sum::<f64>() + inv_sigma;
            let w = 1.0 / d.sqrt();
            self.weight[2 * m + i] = w;
            self.weight[2 * m + k + i] = w;
        }
        for g in 0..self.groups {
            self.weight[2 * m + 2 * k + g] = inv_sigma.sqrt().recip();
        }
    }

    /// `C x` at the current point.
    #[inline(always)]
    fn update_rows(&mut self, qp: &RowQp) {
        let m = self.m;
        for i in 0..self.k {
            self.cx[i] = dot(&qp.rows_t.col_as_slice(i)[..self.row_len[i]], &self.point[..m]);
        }
    }

    /// For `yp = S n_p` (and `npp = n_pᵀ S n_p`) against the working set:
    /// `g = N_Wᵀ yp`, `v = T g`, `r = Tᵀ v = G_WW⁻¹ g`; returns the Schur
    /// complement `θ = npp - |v|²`, which is `n_pᵀ z` for the direction
    /// `z = yp - Y_W r`.
    #[inline(always)]
    fn schur_complement(&mut self, qp: &RowQp, npp: f64) -> f64 {
        let k = self.factor.indices().len();
        for a in 0..k {
            self.g[a] = self.normal_dot(qp, self.factor.indices()[a], &self.yp);
        }
        self.factor.times(&self.g[..k], &mut self.v[..k]);
        let theta = npp - dot(&self.v[..k], &self.v[..k]);
        self.factor.transposed_times(&self.v[..k], &mut self.r[..k]);
        theta
    }

    /// Appends constraint `id` to the working set as a proposed member (its
    /// multiplier set later); `false` (and nothing appended) when it depends
    /// on the members.
    #[inline(always)]
    fn propose(&mut self, qp: &RowQp, id: usize) -> bool {
        let n = self.m + self.groups;
        self.apply_inverse(qp, id);
        let npp = self.normal_dot(qp, id, &self.yp);
        let k = self.factor.indices().len();
        if k == n {
            return false;
        }
        let theta = self.schur_complement(qp, npp);
        if !self.factor.append(id, &self.r[..k], theta, npp) {
            self.factor.remove(k);
            return false;
        }
        self.member[id] = true;
        self.y[k * n..(k + 1) * n].copy_from_slice(&self.yp);
        true
    }

    /// Sets the proposed members' multipliers from `G_WW λ = N_Wᵀ x* - b_W`
    /// (the members hold with equality), dropping the most negative one at
    /// a time until none is (`true`) or the budget runs out (`false`); then
    /// the point `x* - Y_W λ_W`. Returns the drops too.
    #[inline(always)]
    fn make_dual_feasible(&mut self, qp: &RowQp, x_star: &[f64]) -> (usize, bool) {
        let n = self.m + self.groups;
        let (mut drops, mut complete) = (0, true);
        loop {
            let k = self.factor.indices().len();
            for a in 0..k {
                let id = self.factor.indices()[a];
                self.lambda[a] = self.normal_dot(qp, id, x_star) - self.bound(qp, id);
            }
            self.factor.solve_in_place(&mut self.lambda[..k]);
            let worst =
                (0..k).filter(|&a| self.lambda[a] < 0.0).min_by(|&a, &b| self.lambda[a].total_cmp(&self.lambda[b]));
            match worst {
                Some(_) if !self.budget.take() => {
                    complete = false;
                    break;
                }
                Some(a) => {
                    self.drop_member(a);
                    drops += 1;
                }
                None => break,
            }
        }
        self.point[..n].copy_from_slice(&x_star[..n]);
        let k = self.factor.indices().len();
        for a in 0..k {
            axpy(&mut self.point, -self.lambda[a], &self.y[a * n..(a + 1) * n]);
        }
        (drops, complete)
    }

    /// The most violated constraint outside `W` (weighted), if any beyond
    /// the tolerance.
    #[inline(always)]
    fn most_violated(&self, qp: &RowQp) -> Option<usize> {
        let mut best = (0.0, None);
        for id in 0..self.member.len() {
            if self.member[id] {
                continue;
            }
            let b = self.bound(qp, id);
            if b == f64::INFINITY {
                continue;
            }
            let violation = self.value(qp, id) - b;
            if violation > 1e-10 * (1.0 + b.abs()) {
                let score = violation * self.weight[id];
                if score > best.0 {
                    best = (score, Some(id));
                }
            }
        }
        best.1
    }

    /// Puts the point exactly on the members that are bounds of one
    /// variable (box bounds and slacks), which it meets to rounding.
    #[inline(always)]
    fn snap_to_members(&mut self, qp: &RowQp) {
        let m = self.m;
        for &id in self.factor.indices() {
            match self.constraint(id) {
                RowConstraint::Upper(j) => self.point[j] = qp.upper[j],
                RowConstraint::Lower(j) => self.point[j] = qp.lower[j],
                RowConstraint::Slack(g) => self.point[m + g] = 0.0,
                RowConstraint::RowUpper(_) | RowConstraint::RowLower(_) => {}
            }
        }
    }

    /// Removes working-set position `a`.
    #[inline(always)]
    fn drop_member(&mut self, a: usize) {
        let n = self.m + self.groups;
        let k = self.factor.indices().len();
        self.member[self.factor.indices()[a]] = false;
        self.lambda.copy_within(a + 1..k, a);
        self.y.copy_within((a + 1) * n..k * n, a * n);
        self.factor.remove(a);
    }

    /// Solves `qp` warm-started from `x` (any point: its bounds are
    /// proposed as the working set); `x` receives the minimiser (within the box), the slacks
    /// are [`RowDualActiveSet::slacks`]. A capped solve returns its iterate,
    /// projected onto the box (rows may be violated beyond their slacks);
    /// a failed one (`H` not positive definite, malformed data, a breakdown)
    /// the projection of 0 onto the box.
    pub fn solve(&mut self, qp: &RowQp, x: &mut [f64]) -> QpInfo {
        let finite = |j: usize| qp.h.col_as_slice(j).iter().all(|v| v.is_finite());
        self.solve_inverted(qp, x, |inverse, s, budget| {
            (0..qp.h.ncols()).all(finite) && inverse.invert_until(&qp.h, s, || budget.past_deadline())
        })
    }

    /// Solves `qp` as [`RowDualActiveSet::solve`], with `H⁻¹` supplied by
    /// the caller instead of computed: `inverse` writes `S = H⁻¹`
    /// (column-major, both triangles, `m x m`) into the buffer it receives
    /// and returns `false` when it has none (the solve then fails). For
    /// Hessians whose inverse the caller knows from their structure at less
    /// than the `O(m³)` of an inversion; `qp.h` is not read. It also
    /// receives the solver's [`Budget`]: a long write may stop when
    /// [`Budget::past_deadline`] and return `false`, and the solve then
    /// ends with status `MaxIterations` and its warm start projected onto
    /// the box.
    pub fn solve_with_inverse(
        &mut self,
        qp: &RowQp,
        inverse: impl FnOnce(&mut [f64], &Budget) -> bool,
        x: &mut [f64],
    ) -> QpInfo {
        self.solve_inverted(qp, x, |_, s, budget| inverse(s, budget))
    }

    /// The solve, with `S = H⁻¹` written by `invert` (which may stop at the
    /// budget's deadline).
    fn solve_inverted(
        &mut self,
        qp: &RowQp,
        x: &mut [f64],
        invert: impl FnOnce(&mut SpdInverse, &mut [f64], &Budget) -> bool,
    ) -> QpInfo {
        let m = self.m;
        self.inverted = None;
        let dims_ok = qp.dim() == m && qp.row_count() == self.k && qp.groups == self.groups && x.len() >= m;
        if dims_ok && self.budget.exhausted() {
            return out_of_time(qp, x, m);
        }
        if !dims_ok || !qp.is_well_formed() || !self.scan_rows(qp) {
            return failed(dims_ok.then_some(qp), x, m, 0);
        }
        if !invert(&mut self.inverse, &mut self.s, &self.budget) {
            if self.budget.past_deadline() {
                return out_of_time(qp, x, m);
            }
            return failed(Some(qp), x, m, 0);
        }
        self.inverted = Some(Instant::now());
        pulp::Arch::new().dispatch(RowIterations { solver: self, qp, x })
    }

    /// Finds each row's length (up to its last non-zero: the rows of a
    /// condensed MPC's limits are lower block-triangular in the horizon, so
    /// about half of `C` is a zero tail that the products skip); `false`
    /// when a value is not finite.
    fn scan_rows(&mut self, qp: &RowQp) -> bool {
        for i in 0..self.k {
            let row = qp.rows_t.col_as_slice(i);
            if !row.iter().all(|v| v.is_finite()) {
                return false;
            }
            self.row_len[i] = row.iter().rposition(|v| *v != 0.0).map_or(0, |j| j + 1);
        }
        true
    }

    /// The iterations of a solve after the inversion, compiled for the
    /// widest instruction set the CPU offers (`pulp`, chosen at run time).
    #[inline(always)]
    fn iterate(&mut self, qp: &RowQp, x: &mut [f64]) -> QpInfo {
        let (m, n) = (self.m, self.m + self.groups);
        let project = |x: &mut [f64], from: &[f64]| {
            for j in 0..m {
                let v = if from[j].is_finite() { from[j] } else { 0.0 };
                x[j] = v.clamp(qp.lower[j], qp.upper[j]);
            }
        };
        let failed = |x: &mut [f64], iterations| failed(Some(qp), x, m, iterations);
        // The unconstrained minimiser: x* = -H⁻¹ f, s* = -ρ/σ (kept in z).
        self.z.fill(0.0);
        for j in 0..m {
            axpy(&mut self.z[..m], -qp.f[j], &self.s[j * m..(j + 1) * m]);
        }
        for g in 0..self.groups {
            self.z[m + g] = -qp.penalty.linear / qp.penalty.quadratic;
        }
        self.factor.factorise(&[], std::iter::empty());
        self.member.fill(false);
        self.set_weights(qp);
        // Proposed working set: the slacks' bounds and the box bounds on
        // which the projected warm start lies.
        // Each proposal is a working-set change (one of the budget's
        // iterations) and costs a product with S (O(m²) for a row): out of
        // budget the solve stops at the projected warm start, and the next
        // solve proposes none of its bounds or rows (else a tight bound
        // could stop every step there, at the same warm start).
        let warm = !std::mem::take(&mut self.cold);
        for g in 0..self.groups {
            self.propose(qp, 2 * m + 2 * self.k + g);
        }
        for j in 0..m {
            let xj = if x[j].is_finite() { x[j].clamp(qp.lower[j], qp.upper[j]) } else { f64::NAN };
            self.point[j] = if xj.is_nan() { 0.0 } else { xj };
            let bound = if !warm {
                continue;
            } else if xj >= qp.upper[j] {
                j
            } else if xj <= qp.lower[j] {
                m + j
            } else {
                continue;
            };
            if !self.budget.take() {
                self.cold = true;
                return out_of_time(qp, x, m);
            }
            self.propose(qp, bound);
        }
        // And the rows the projected warm start meets or violates (a solve
        // warm-started from a neighbouring problem's solution, as in a
        // multiplier search, starts from its active rows).
        self.update_rows(qp);
        for i in (0..self.k).filter(|_| warm) {
            let (v, l, u) = (self.cx[i], qp.row_lower[i], qp.row_upper[i]);
            let row = if u.is_finite() && v >= u - 1e-9 * (1.0 + u.abs()) {
                2 * m + i
            } else if l.is_finite() && v <= l + 1e-9 * (1.0 + l.abs()) {
                2 * m + self.k + i
            } else {
                continue;
            };
            if !self.budget.take() {
                self.cold = true;
                return out_of_time(qp, x, m);
            }
            self.propose(qp, row);
        }
        let x_star = std::mem::take(&mut self.z);
        let (mut iterations, dual_feasible) = self.make_dual_feasible(qp, &x_star);
        self.z = x_star;
        if !dual_feasible {
            // Out of budget while dropping: the point of the current set.
            let point = std::mem::take(&mut self.point);
            project(x, &point);
            self.point = point;
            return QpInfo { status: SolveStatus::MaxIterations, iterations };
        }
        self.snap_to_members(qp);
        self.update_rows(qp);
        while let Some(p) = self.most_violated(qp) {
            self.apply_inverse(qp, p);
            let npp = self.normal_dot(qp, p, &self.yp);
            let mut lambda_p = 0.0;
            loop {
                if iterations >= self.max_iterations || !self.budget.take() {
                    let point = std::mem::take(&mut self.point);
                    project(x, &point);
                    self.point = point;
                    return QpInfo { status: SolveStatus::MaxIterations, iterations };
                }
                iterations += 1;
                let k = self.factor.indices().len();
                let theta = self.schur_complement(qp, npp);
                self.z.copy_from_slice(&self.yp);
                for a in 0..k {
                    axpy(&mut self.z, -self.r[a], &self.y[a * n..(a + 1) * n]);
                }
                // θ at rounding level: n_p depends (numerically) on the
                // working set. A primal step still exists where θ > 0, but p
                // cannot join the factor: it is met by the step and left out.
                let dependent = k == n || theta.is_nan() || theta <= 1e-12 * npp.abs();
                let violation = self.value(qp, p) - self.bound(qp, p);
                let full = if k < n && theta > 0.0 { violation.max(0.0) / theta } else { f64::INFINITY };
                let mut step = (full, None);
                for a in 0..k {
                    if self.r[a] > 0.0 {
                        let t = (self.lambda[a] / self.r[a]).max(0.0);
                        if t < step.0 {
                            step = (t, Some(a));
                        }
                    }
                }
                let t = step.0;
                if !t.is_finite() {
                    return failed(x, iterations);
                }
                axpy(&mut self.point, -t, &self.z);
                for a in 0..k {
                    self.lambda[a] -= t * self.r[a];
                }
                lambda_p += t;
                self.update_rows(qp);
                match step.1 {
                    Some(a) => self.drop_member(a),
                    None if dependent => break,
                    None => {
                        if !self.factor.append(p, &self.r[..k], theta, npp) {
                            return failed(x, iterations);
                        }
                        self.member[p] = true;
                        self.lambda[k] = lambda_p;
                        self.y[k * n..(k + 1) * n].copy_from_slice(&self.yp);
                        break;
                    }
                }
            }
        }
        self.snap_to_members(qp);
        let point = std::mem::take(&mut self.point);
        project(x, &point);
        self.point = point;
        QpInfo { status: SolveStatus::Optimal, iterations }
    }
}

/// A failed solve's info, with the first `m` values of `x` the projection
/// of 0 onto the box of `qp` (0 where `qp`'s sizes do not fit the solver).
fn failed(qp: Option<&RowQp>, x: &mut [f64], m: usize, iterations: usize) -> QpInfo {
    for (j, xj) in x.iter_mut().enumerate().take(m) {
        *xj = qp.map_or(0.0, |qp| 0.0_f64.clamp(qp.lower[j], qp.upper[j]));
    }
    QpInfo { status: SolveStatus::Failed, iterations }
}

/// The answer of a solve stopped at the budget's deadline before its first
/// iteration: the warm start `x` projected onto the box (a value that is
/// not finite becomes 0 first).
fn out_of_time(qp: &RowQp, x: &mut [f64], m: usize) -> QpInfo {
    for (j, v) in x[..m].iter_mut().enumerate() {
        *v = if v.is_finite() { *v } else { 0.0 }.clamp(qp.lower[j], qp.upper[j]);
    }
    QpInfo { status: SolveStatus::MaxIterations, iterations: 0 }
}

/// [`RowDualActiveSet::iterate`] as a `pulp` operation.
struct RowIterations<'a> {
    solver: &'a mut RowDualActiveSet,
    qp: &'a RowQp,
    x: &'a mut [f64],
}

impl pulp::WithSimd for RowIterations<'_> {
    type Output = QpInfo;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> QpInfo {
        self.solver.iterate(self.qp, self.x)
    }
}
