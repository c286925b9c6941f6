use crate::box_qp::{BoxQp, BoxQpSolver, QpInfo, SolveStatus};
use crate::budget::Budget;
use crate::free_rows::{FreeRows, Variables};
use crate::inverse_factor::InverseFactor;
use crate::kernels::{SpdInverse, axpy, dot};

/// `H⁻¹` of a box QP as an operator, for [`DualActiveSet::solve_operator`]:
/// for Hessians whose inverse is cheap to apply but costly to form.
pub trait InverseHessian {
    /// `out = H⁻¹ x`.
    fn apply(&mut self, x: &[f64], out: &mut [f64]);
    /// `out = H⁻¹ e_i`, column `i` of `H⁻¹`.
    fn column(&mut self, i: usize, out: &mut [f64]);
}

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
/// Per solve: the explicit inverse `S` by Gauss–Jordan sweeps (O(m³), about
/// m³ flops, [`SpdInverse`]); per working-set change O(k²), with the
/// inverse `T = L⁻¹` of the Cholesky factor `L Lᵀ = S_WW` kept up to date (a
/// join appends a row, a leave rotates the rows), so that `S_WW⁻¹ S_Wp =
/// Tᵀ T S_Wp` takes two matrix-vector products instead of two triangular
/// substitutions, and only `x_p` followed along a step; `x` outside the
/// working set is recomputed from the multipliers (O((m - k) k), on rows
/// kept contiguous) when a bound joins. The ratio test runs without a branch
/// on the members' sides. The
/// iterations run in the widest instruction set the CPU offers (`pulp`).
/// The iterations read `S` only through
/// its columns of the working set and of the joining bound, and `x*`: with
/// [`DualActiveSet::solve_operator`] those come from an [`InverseHessian`]
/// on demand, and `S` is never formed. A warm start proposes as `W` the bounds
/// on which the projected warm start lies; proposed bounds whose multiplier
/// has the wrong sign are dropped one at a time (the most wrong first). All
/// buffers are allocated at construction.
pub struct DualActiveSet {
    m: usize,
    /// The inversion of `H` and its buffers.
    inverse: SpdInverse,
    /// `S = H⁻¹`, column-major, both triangles; only the columns flagged in
    /// `cached` are valid.
    s: Vec<f64>,
    cached: Vec<bool>,
    /// The inverse of the Cholesky factor of `S_WW`; its indices are the
    /// working set.
    factor: InverseFactor,
    /// Side of each bound the warm start proposes, by variable (`true`:
    /// upper bound); the working set's sides are `side`.
    at_upper: Vec<bool>,
    in_set: Vec<bool>,
    /// Weights of the violations in the choice of the joining bound.
    priority: Vec<f64>,
    /// Unconstrained minimiser `x*`.
    x_star: Vec<f64>,
    /// `ν_W`, in factor order.
    nu: Vec<f64>,
    /// `S_Wp` of a joining bound `p`, in factor order.
    g: Vec<f64>,
    /// `L⁻¹ S_Wp`, in factor order.
    v: Vec<f64>,
    /// `S_WW⁻¹ S_Wp`, in factor order.
    r: Vec<f64>,
    /// The side of each working-set member, `1` (upper bound) or `-1`, in
    /// factor order.
    side: Vec<f64>,
    /// The step at which each `ν_W` reaches zero (`∞` if it grows), in
    /// factor order.
    blocking: Vec<f64>,
    /// `x` outside the working set, with the rows of `S` it is computed from.
    free: FreeRows,
    max_iterations: usize,
    budget: Budget,
    /// The last solve ran out of time while setting up its warm start.
    cold: bool,
}

#[allow(clippy::needless_range_loop, reason = "x, the bounds and the working-set flags share the index")]
impl DualActiveSet {
    /// A solver for QPs of dimension `m`; `max_iterations` caps the
    /// working-set changes (e.g. `10 m`).
    pub fn new(m: usize, max_iterations: usize) -> Self {
        Self {
            m,
            inverse: SpdInverse::new(m),
            s: vec![0.0; m * m],
            cached: vec![false; m],
            factor: InverseFactor::new(m),
            at_upper: vec![false; m],
            in_set: vec![false; m],
            priority: vec![1.0; m],
            x_star: vec![0.0; m],
            nu: vec![0.0; m],
            g: vec![0.0; m],
            v: vec![0.0; m],
            r: vec![0.0; m],
            side: vec![0.0; m],
            blocking: vec![0.0; m],
            free: FreeRows::new(m),
            max_iterations,
            budget: Budget::unlimited(),
            cold: false,
        }
    }

    /// `S = H⁻¹` ([`SpdInverse`]); `false` if `H` is not (numerically)
    /// positive definite, or the budget's deadline passed during the
    /// inversion.
    fn invert(&mut self, qp: &BoxQp) -> bool {
        self.cached.fill(true);
        self.priority.fill(1.0);
        let budget = &self.budget;
        self.inverse.invert_until(&qp.h, &mut self.s, || budget.past_deadline())
    }

    /// `x* = -S f` from the whole of `S`.
    fn unconstrained_minimiser(&mut self, qp: &BoxQp) {
        let m = self.m;
        self.x_star.fill(0.0);
        for j in 0..m {
            axpy(&mut self.x_star, -qp.f[j], &self.s[j * m..(j + 1) * m]);
        }
    }

    /// Solves `qp` with `H⁻¹` supplied by the caller instead of computed:
    /// `inverse` writes `S = H⁻¹` (column-major, both triangles) into the
    /// buffer it receives. For Hessians whose inverse has a cheap closed
    /// form (the condensed QP with R = 0: `H⁻¹ = (I ⊗ M) K⁻¹ (I ⊗ M)` with a
    /// constant `K`); otherwise as [`BoxQpSolver::solve`].
    pub fn solve_with_inverse(&mut self, qp: &BoxQp, inverse: impl FnOnce(&mut [f64]), x: &mut [f64]) -> QpInfo {
        if let Some(spent) = self.spent(Bounds::of(qp), x) {
            return spent;
        }
        inverse(&mut self.s);
        self.cached.fill(true);
        self.priority.fill(1.0);
        self.unconstrained_minimiser(qp);
        self.iterate(Bounds::of(qp), x, &mut |_, _| {})
    }

    /// Solves `min 1/2 xᵀHx + fᵀx` over `lower <= x <= upper` with `H⁻¹`
    /// given as an operator: `x* = -H⁻¹ f` and the columns of `H⁻¹` for the
    /// bounds that join the working set, one [`InverseHessian::column`]
    /// each, per solve. `x` holds a warm start on entry (its bounds are
    /// proposed as the working set, each costing a column) and the solution
    /// on exit, within the box. The joining bound is the one whose
    /// violation times `priority_i` is largest: `sqrt(H_ii)` compares the
    /// violations as the Jacobi-equilibrated problem would (the dense
    /// solves run equilibrated), ones as given. Allocation-free if `inverse`
    /// is.
    pub fn solve_operator(
        &mut self,
        inverse: &mut impl InverseHessian,
        (f, priority): (&[f64], &[f64]),
        lower: &[f64],
        upper: &[f64],
        x: &mut [f64],
    ) -> QpInfo {
        let m = self.m;
        if let Some(spent) = self.spent(Bounds { lower: &lower[..m], upper: &upper[..m] }, x) {
            return spent;
        }
        self.cached.fill(false);
        self.priority.copy_from_slice(&priority[..m]);
        inverse.apply(&f[..m], &mut self.x_star);
        for v in self.x_star.iter_mut() {
            *v = -*v;
        }
        let bounds = Bounds { lower: &lower[..m], upper: &upper[..m] };
        self.iterate(bounds, x, &mut |i, column| inverse.column(i, column))
    }

    /// The budget exhausted ([`Budget::exhausted`]) before the solve starts
    /// or during its inversion: `x` projected onto the box, status
    /// `MaxIterations`.
    fn spent(&self, b: Bounds<'_>, x: &mut [f64]) -> Option<QpInfo> {
        if !self.budget.exhausted() {
            return None;
        }
        clamp_into(b, x);
        Some(QpInfo { status: SolveStatus::MaxIterations, iterations: 0 })
    }

    /// Makes column `j` of `S` valid, from `source` if it is not cached.
    #[inline(always)]
    fn ensure(&mut self, j: usize, source: &mut dyn FnMut(usize, &mut [f64])) {
        if !self.cached[j] {
            let m = self.m;
            source(j, &mut self.s[j * m..(j + 1) * m]);
            self.cached[j] = true;
        }
    }

    /// Bound value of the working-set member at factor position `a`.
    #[inline(always)]
    fn bound(&self, b: Bounds<'_>, a: usize) -> f64 {
        let i = self.factor.indices()[a];
        if self.side[a] > 0.0 { b.upper[i] } else { b.lower[i] }
    }

    /// `ν_W = S_WW⁻¹ (x*_W - b_W)`.
    #[inline(always)]
    fn solve_multipliers(&mut self, b: Bounds<'_>) {
        let k = self.factor.indices().len();
        for a in 0..k {
            let i = self.factor.indices()[a];
            self.nu[a] = self.x_star[i] - self.bound(b, a);
        }
        self.factor.solve_in_place(&mut self.nu[..k]);
    }

    /// `x = x* - S_{:,W} ν_W`.
    #[inline(always)]
    fn primal_from_multipliers(&self, x: &mut [f64]) {
        let m = self.m;
        x[..m].copy_from_slice(&self.x_star);
        for (a, &j) in self.factor.indices().iter().enumerate() {
            axpy(&mut x[..m], -self.nu[a], &self.s[j * m..j * m + m]);
        }
    }

    /// Removes working-set position `a` (its multiplier is dropped).
    #[inline(always)]
    fn drop_member(&mut self, a: usize) {
        let i = self.factor.indices()[a];
        self.in_set[i] = false;
        let k = self.factor.indices().len();
        self.nu.copy_within(a + 1..k, a);
        self.side.copy_within(a + 1..k, a);
        self.factor.remove(a);
    }

    /// Drops proposed members with a multiplier of the wrong sign, the most
    /// wrong first, until the working set is dual feasible (`true`) or the
    /// budget runs out (`false`); returns the drops too.
    #[inline(always)]
    fn make_dual_feasible(&mut self, b: Bounds<'_>) -> (usize, bool) {
        let mut drops = 0;
        loop {
            self.solve_multipliers(b);
            let mut worst = (0.0, None);
            for (a, (&side, &nu)) in self.side.iter().zip(&self.nu).take(self.factor.indices().len()).enumerate() {
                let wrong = -side * nu;
                if wrong > worst.0 {
                    worst = (wrong, Some(a));
                }
            }
            match worst.1 {
                Some(_) if !self.budget.take() => return (drops, false),
                Some(a) => {
                    self.drop_member(a);
                    drops += 1;
                }
                None => return (drops, true),
            }
        }
    }
}

#[allow(clippy::needless_range_loop, reason = "x, the bounds and the working-set flags share the index")]
impl BoxQpSolver for DualActiveSet {
    fn name(&self) -> &'static str {
        "dual-active-set"
    }

    /// Each working-set change takes one iteration of `budget`: the main
    /// loop's, the proposals of a warm start's bounds and the drops that
    /// make it dual feasible; a solve past the budget's deadline stops
    /// before its inversion, or during it.
    fn set_budget(&mut self, budget: Budget) -> bool {
        self.budget = budget;
        true
    }

    fn solve(&mut self, qp: &BoxQp, x: &mut [f64]) -> QpInfo {
        if let Some(spent) = self.spent(Bounds::of(qp), x) {
            return spent;
        }
        if !self.invert(qp) {
            return self.spent(Bounds::of(qp), x).unwrap_or_else(|| {
                clamp_into(Bounds::of(qp), x);
                QpInfo { status: SolveStatus::Failed, iterations: 0 }
            });
        }
        self.unconstrained_minimiser(qp);
        self.iterate(Bounds::of(qp), x, &mut |_, _| {})
    }
}

/// The box `lower <= x <= upper`.
#[derive(Clone, Copy)]
struct Bounds<'a> {
    lower: &'a [f64],
    upper: &'a [f64],
}

impl<'a> Bounds<'a> {
    fn of(qp: &'a BoxQp) -> Self {
        let slice =
            |c: &'a faer::Col<f64>| c.as_ref().try_as_col_major().expect("an owned column is contiguous").as_slice();
        Self { lower: slice(&qp.lower), upper: slice(&qp.upper) }
    }
}

/// Projects `x` onto the box (non-finite entries to the projection of 0).
fn clamp_into(b: Bounds<'_>, x: &mut [f64]) {
    for (i, xi) in x.iter_mut().enumerate().take(b.lower.len()) {
        *xi = if xi.is_finite() { *xi } else { 0.0 }.clamp(b.lower[i], b.upper[i]);
    }
}

#[allow(clippy::needless_range_loop, reason = "x, the bounds and the working-set flags share the index")]
impl DualActiveSet {
    /// The iterations from `x*` and the columns of `S` (those not cached
    /// from `source`), warm-started from `x`, compiled for the widest
    /// instruction set the CPU offers (`pulp`, chosen at run time).
    fn iterate(&mut self, b: Bounds<'_>, x: &mut [f64], source: &mut dyn FnMut(usize, &mut [f64])) -> QpInfo {
        pulp::Arch::new().dispatch(Iterations { solver: self, bounds: b, x, source })
    }

    /// The body of [`DualActiveSet::iterate`].
    #[inline(always)]
    fn iterate_body(&mut self, b: Bounds<'_>, x: &mut [f64], source: &mut dyn FnMut(usize, &mut [f64])) -> QpInfo {
        let m = self.m;
        let fallback = |x: &mut [f64]| clamp_into(b, x);
        if !self.x_star.iter().all(|v| v.is_finite()) {
            fallback(x);
            return QpInfo { status: SolveStatus::Failed, iterations: 0 };
        }
        // Proposed working set: the bounds the projected warm start lies on.
        // Their columns of S and their factor are the set-up's work: out of
        // budget (each member proposed takes an iteration; the deadline is
        // also checked between two members of the factor), the solve stops
        // at the projected warm start. A warm start whose set-up ran out is
        // not tried again: the next solve proposes none (else a tight bound
        // could stop every step there, at the same warm start).
        let out_of_time = |x: &mut [f64], cold: &mut bool| {
            *cold = true;
            fallback(x);
            QpInfo { status: SolveStatus::MaxIterations, iterations: 0 }
        };
        let warm = !std::mem::take(&mut self.cold);
        for i in 0..m {
            let (l, u) = (b.lower[i], b.upper[i]);
            let xi = if x[i].is_finite() { x[i].clamp(l, u) } else { f64::NAN };
            self.in_set[i] = warm && (xi <= l || xi >= u);
            self.at_upper[i] = xi >= u;
            if self.in_set[i] {
                // A proposed member is a working-set change: one iteration.
                if !self.budget.take() {
                    return out_of_time(x, &mut self.cold);
                }
                self.ensure(i, source);
            }
        }
        let (in_set, budget) = (&self.in_set, &self.budget);
        let members = (0..m).filter(|&i| in_set[i]).take_while(|_| !budget.past_deadline());
        if !self.factor.factorise(&self.s, members) {
            for flag in self.in_set.iter_mut() {
                *flag = false;
            }
            self.factor.factorise(&self.s, std::iter::empty());
        }
        if self.budget.past_deadline() {
            return out_of_time(x, &mut self.cold);
        }
        for (side, &i) in self.side.iter_mut().zip(self.factor.indices()) {
            *side = if self.at_upper[i] { 1.0 } else { -1.0 };
        }
        let (mut iterations, dual_feasible) = self.make_dual_feasible(b);
        if !dual_feasible {
            // Out of budget while dropping: the iterate of the current set.
            self.primal_from_multipliers(x);
            fallback(x);
            return QpInfo { status: SolveStatus::MaxIterations, iterations };
        }
        let data = Variables { x_star: &self.x_star, lower: b.lower, upper: b.upper, priority: &self.priority };
        let k = self.factor.indices().len();
        self.free.reset(&self.s, self.factor.indices(), &self.in_set, &data, &self.nu[..k]);
        while let Some((p, upper)) = self.free.most_violated() {
            let sign = if upper { 1.0 } else { -1.0 };
            let target = if upper { b.upper[p] } else { b.lower[p] };
            self.ensure(p, source);
            let mut nu_p = 0.0;
            loop {
                if iterations >= self.max_iterations || !self.budget.take() {
                    // The current iterate: x* - S_{:,W} ν_W - S_{:,p} ν_p.
                    self.primal_from_multipliers(x);
                    axpy(&mut x[..m], -nu_p, &self.s[p * m..p * m + m]);
                    fallback(x);
                    return QpInfo { status: SolveStatus::MaxIterations, iterations };
                }
                iterations += 1;
                // v = L⁻¹ S_Wp (the factor row p would get), r = L⁻ᵀ v =
                // S_WW⁻¹ S_Wp, θ = S_pp - |v|² > 0 (Schur complement): raising
                // |ν_p| by t moves x by -sign t z, z = S_{:,p} - S_{:,W} r,
                // whose entry p is θ; only x_p is followed here, and x_F is
                // recomputed from the multipliers when p joins.
                let k = self.factor.indices().len();
                for (a, &j) in self.factor.indices().iter().enumerate() {
                    self.g[a] = self.s[p * m + j];
                }
                self.factor.times(&self.g[..k], &mut self.v[..k]);
                let s_pp = self.s[p * m + p];
                let theta = s_pp - dot(&self.v[..k], &self.v[..k]);
                self.factor.transposed_times(&self.v[..k], &mut self.r[..k]);
                if theta.is_nan() || theta <= 0.0 {
                    fallback(x);
                    return QpInfo { status: SolveStatus::Failed, iterations };
                }
                // Raising |ν_p| by t moves x_p by -sign t θ and ν_W by -sign t r.
                let full = (*self.free.value(p) - target).abs() / theta;
                // The steps at which the members' multipliers reach zero,
                // without a branch on their sides (which the CPU cannot
                // predict), then the first smallest.
                let members = self.blocking[..k].iter_mut().zip(&self.r[..k]).zip(&self.nu[..k]).zip(&self.side[..k]);
                for (((blocking, &r), &nu), &side) in members {
                    let rate = sign * r;
                    let t = (nu / rate).max(0.0);
                    *blocking = if side * rate > 0.0 { t } else { f64::INFINITY };
                }
                let mut step = (full, None);
                for (a, &t) in self.blocking[..k].iter().enumerate() {
                    if t < step.0 {
                        step = (t, Some(a));
                    }
                }
                let t = step.0;
                *self.free.value(p) -= sign * t * theta;
                for a in 0..k {
                    self.nu[a] -= sign * t * self.r[a];
                }
                nu_p += sign * t;
                match step.1 {
                    Some(a) => {
                        let i = self.factor.indices()[a];
                        self.drop_member(a);
                        self.free.leave(a, i, &self.s, self.factor.indices());
                    }
                    None => {
                        self.in_set[p] = true;
                        if !self.factor.append(p, &self.r[..k], theta, s_pp) && !self.factor.refactorise(&self.s) {
                            fallback(x);
                            return QpInfo { status: SolveStatus::Failed, iterations };
                        }
                        self.nu[k] = nu_p;
                        self.side[k] = sign;
                        self.free.join(p, &self.s, self.factor.indices());
                        self.free.recompute(&self.nu[..k + 1]);
                        break;
                    }
                }
            }
        }
        self.free.write(x);
        for (a, &i) in self.factor.indices().iter().enumerate() {
            x[i] = self.bound(b, a);
        }
        fallback(x);
        QpInfo { status: SolveStatus::Optimal, iterations }
    }
}

/// [`DualActiveSet::iterate`] as a `pulp` operation.
struct Iterations<'a, 'b> {
    solver: &'a mut DualActiveSet,
    bounds: Bounds<'b>,
    x: &'a mut [f64],
    source: &'a mut dyn FnMut(usize, &mut [f64]),
}

impl pulp::WithSimd for Iterations<'_, '_> {
    type Output = QpInfo;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> QpInfo {
        self.solver.iterate_body(self.bounds, self.x, self.source)
    }
}
