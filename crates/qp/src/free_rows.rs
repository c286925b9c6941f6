use crate::kernels::axpy;

/// The dual active set's primal iterate on the variables outside the
/// working set `W` (the free set `F`), kept in contiguous rows so that
/// recomputing it costs `O(|F| k)` instead of `O(m k)`.
///
/// Positions `..count` hold the free variables, in an order that changes
/// by one swap per join or leave; `columns` holds `S_{F,W}` by factor
/// position, its rows in that order, and the per-variable data (`x*`, the
/// widened box, the priorities, `x_F`) are kept in the same order. `x_F =
/// x*_F - S_{F,W} ν_W` is then a sum of contiguous columns, four at a
/// time in factor order. Allocation-free after construction.
pub(crate) struct FreeRows {
    m: usize,
    /// The variable at each position.
    order: Vec<usize>,
    /// The position of each variable.
    position: Vec<usize>,
    /// `|F|`.
    count: usize,
    /// `S_{F,W}`: column `a` (factor position) at `a m`, rows by position.
    columns: Vec<f64>,
    /// `x*`, by position.
    x_star: Vec<f64>,
    /// The box widened by the stopping tolerance ([`widened`]) and the
    /// violations' weights, by position.
    lower: Vec<f64>,
    upper: Vec<f64>,
    priority: Vec<f64>,
    /// `x_F`, by position (positions `count..` are stale).
    x: Vec<f64>,
}

/// The data of a variable, by natural index, that [`FreeRows`] permutes
/// (the box as given: [`FreeRows::reset`] widens it).
pub(crate) struct Variables<'a> {
    pub(crate) x_star: &'a [f64],
    pub(crate) lower: &'a [f64],
    pub(crate) upper: &'a [f64],
    pub(crate) priority: &'a [f64],
}

impl FreeRows {
    /// Buffers for `m` variables.
    pub(crate) fn new(m: usize) -> Self {
        Self {
            m,
            order: (0..m).collect(),
            position: (0..m).collect(),
            count: m,
            columns: vec![0.0; m * m],
            x_star: vec![0.0; m],
            lower: vec![0.0; m],
            upper: vec![0.0; m],
            priority: vec![0.0; m],
            x: vec![0.0; m],
        }
    }

    /// Starts from the working set `working` (factor order; `in_set` flags
    /// it by variable) with its multipliers `nu`: the free variables first,
    /// in natural order, and `x_F` computed. `s` holds the columns of `S`
    /// of the working set (column-major, stride `m`).
    #[inline(always)]
    pub(crate) fn reset(&mut self, s: &[f64], working: &[usize], in_set: &[bool], data: &Variables<'_>, nu: &[f64]) {
        let m = self.m;
        if working.is_empty() {
            // Every variable free, in natural order (a cold start, and most
            // warm-started steps): plain copies.
            for (i, (order, position)) in self.order.iter_mut().zip(&mut self.position).enumerate() {
                (*order, *position) = (i, i);
            }
            self.count = m;
            self.x_star.copy_from_slice(&data.x_star[..m]);
            for (i, (lower, upper)) in self.lower.iter_mut().zip(&mut self.upper).enumerate() {
                (*lower, *upper) = widened(data.lower[i], data.upper[i]);
            }
            self.priority.copy_from_slice(&data.priority[..m]);
            self.x.copy_from_slice(&data.x_star[..m]);
            return;
        }
        let mut next = 0;
        for free in [true, false] {
            for i in (0..m).filter(|&i| in_set[i] != free) {
                self.order[next] = i;
                self.position[i] = next;
                next += 1;
            }
        }
        self.count = m - working.len();
        for pos in 0..m {
            let i = self.order[pos];
            self.x_star[pos] = data.x_star[i];
            (self.lower[pos], self.upper[pos]) = widened(data.lower[i], data.upper[i]);
            self.priority[pos] = data.priority[i];
        }
        for (a, &j) in working.iter().enumerate() {
            self.gather_column(a, &s[j * m..(j + 1) * m]);
        }
        self.recompute(nu);
    }

    /// Column `a` of `columns` from a column of `S` in natural order.
    #[inline(always)]
    fn gather_column(&mut self, a: usize, column: &[f64]) {
        let m = self.m;
        for (value, &i) in self.columns[a * m..a * m + self.count].iter_mut().zip(&self.order) {
            *value = column[i];
        }
    }

    /// `x_F = x*_F - S_{F,W} ν_W`, `nu` in factor order.
    #[inline(always)]
    pub(crate) fn recompute(&mut self, nu: &[f64]) {
        let (m, count) = (self.m, self.count);
        self.x[..count].copy_from_slice(&self.x_star[..count]);
        let blocks = nu.len() / 4 * 4;
        for a in (0..blocks).step_by(4) {
            let (n0, n1, n2, n3) = (nu[a], nu[a + 1], nu[a + 2], nu[a + 3]);
            let c0 = &self.columns[a * m..a * m + count];
            let c1 = &self.columns[(a + 1) * m..(a + 1) * m + count];
            let c2 = &self.columns[(a + 2) * m..(a + 2) * m + count];
            let c3 = &self.columns[(a + 3) * m..(a + 3) * m + count];
            for ((((x, s0), s1), s2), s3) in self.x[..count].iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
                *x -= (s0 * n0 + s1 * n1) + (s2 * n2 + s3 * n3);
            }
        }
        for (a, &nu_a) in nu.iter().enumerate().skip(blocks) {
            axpy(&mut self.x[..count], -nu_a, &self.columns[a * m..a * m + count]);
        }
    }

    /// Swaps the data of positions `a` and `b`, leaving `columns` alone.
    #[inline(always)]
    fn swap(&mut self, a: usize, b: usize) {
        self.order.swap(a, b);
        self.position[self.order[a]] = a;
        self.position[self.order[b]] = b;
        self.x_star.swap(a, b);
        self.lower.swap(a, b);
        self.upper.swap(a, b);
        self.priority.swap(a, b);
        self.x.swap(a, b);
    }

    /// Variable `p` has joined the working set `working` (factor order, `p`
    /// last) and left `F`; `s` holds its column of `S`.
    #[inline(always)]
    pub(crate) fn join(&mut self, p: usize, s: &[f64], working: &[usize]) {
        let m = self.m;
        let (at, last) = (self.position[p], self.count - 1);
        for a in 0..working.len() - 1 {
            self.columns[a * m + at] = self.columns[a * m + last];
        }
        self.swap(at, last);
        self.count = last;
        self.gather_column(working.len() - 1, &s[p * m..(p + 1) * m]);
    }

    /// Variable `i`, at factor position `a`, has left the working set,
    /// whose remaining members are `working` (factor order), and rejoined
    /// `F`; `s` holds their columns of `S`. Its `x_i` is stale until the
    /// next [`FreeRows::recompute`].
    #[inline(always)]
    pub(crate) fn leave(&mut self, a: usize, i: usize, s: &[f64], working: &[usize]) {
        let (m, count) = (self.m, self.count);
        for c in a..working.len() {
            self.columns.copy_within((c + 1) * m..(c + 1) * m + count, c * m);
        }
        self.swap(self.position[i], count);
        self.count = count + 1;
        for (c, &j) in working.iter().enumerate() {
            self.columns[c * m + count] = s[j * m + i];
        }
    }

    /// `x_p` of a free variable `p`.
    #[inline(always)]
    pub(crate) fn value(&mut self, p: usize) -> &mut f64 {
        &mut self.x[self.position[p]]
    }

    /// The free variable whose violation of the widened box, times its
    /// priority, is largest: `(i, upper?)`.
    #[inline(always)]
    pub(crate) fn most_violated(&self) -> Option<(usize, bool)> {
        let count = self.count;
        let (x, lower, upper) = (&self.x[..count], &self.lower[..count], &self.upper[..count]);
        let mut worst = (0.0, usize::MAX);
        for pos in 0..count {
            let violation = (x[pos] - upper[pos]).max(lower[pos] - x[pos]) * self.priority[pos];
            if violation > worst.0 {
                worst = (violation, pos);
            }
        }
        let pos = worst.1;
        (pos < count).then(|| (self.order[pos], x[pos] > upper[pos]))
    }

    /// Writes `x_F` into `x` (natural order).
    #[inline(always)]
    pub(crate) fn write(&self, x: &mut [f64]) {
        for pos in 0..self.count {
            x[self.order[pos]] = self.x[pos];
        }
    }
}

/// The box `[l, u]` widened by the dual active set's stopping tolerance: a
/// bound counts as violated beyond `1e-12 (1 + |b|)` only.
#[inline(always)]
fn widened(l: f64, u: f64) -> (f64, f64) {
    (l - 1e-12 * (1.0 + l.abs()), u + 1e-12 * (1.0 + u.abs()))
}
