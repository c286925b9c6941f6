use nalgebra::SVector;

use crate::path::Path;

/// The exact contour error: the distance from a point to the nearest point
/// of the whole desired path (ERRATA 6), not the tangent estimate of eq. (9).
///
/// The path is sampled densely once; a query takes the best few local minima
/// of the sampled distance and refines each by golden-section search on the
/// bracket between its grid neighbours, where the distance is unimodal for a
/// fine enough grid.
pub struct ContourDistance<'a, P, const D: usize> {
    path: &'a P,
    grid: Vec<SVector<f64, D>>,
    closed: bool,
}

/// Local minima refined per query.
const CANDIDATES: usize = 3;
/// Golden-section iterations: the bracket shrinks by 0.618^60 ≈ 3e-13.
const GOLDEN_ITERATIONS: usize = 60;

impl<'a, P: Path<D>, const D: usize> ContourDistance<'a, P, D> {
    /// Samples `path` at `resolution` points (at least 16).
    pub fn new(path: &'a P, resolution: usize) -> Self {
        let closed = path.is_closed();
        let n = resolution.max(16);
        let denom = if closed { n as f64 } else { (n - 1) as f64 };
        let grid = (0..n).map(|i| path.point(i as f64 / denom)).collect();
        Self { path, grid, closed }
    }

    fn param(&self, i: usize) -> f64 {
        let n = self.grid.len();
        if self.closed { i as f64 / n as f64 } else { i as f64 / (n - 1) as f64 }
    }

    /// Nearest path parameter and the distance to it, m.
    pub fn nearest(&self, p: &SVector<f64, D>) -> (f64, f64) {
        let n = self.grid.len();
        let d2: Vec<f64> = self.grid.iter().map(|g| (g - p).norm_squared()).collect();
        let neighbour = |i: usize, forward: bool| -> Option<usize> {
            match (forward, self.closed) {
                (true, true) => Some((i + 1) % n),
                (false, true) => Some((i + n - 1) % n),
                (true, false) => (i + 1 < n).then_some(i + 1),
                (false, false) => i.checked_sub(1),
            }
        };
        let mut minima: Vec<usize> = (0..n)
            .filter(|&i| [neighbour(i, false), neighbour(i, true)].iter().flatten().all(|&j| d2[i] <= d2[j]))
            .collect();
        minima.sort_by(|&a, &b| d2[a].total_cmp(&d2[b]));
        let step = self.param(1) - self.param(0);
        let mut best = (self.param(minima[0]), d2[minima[0]]);
        for &i in minima.iter().take(CANDIDATES) {
            let s = self.param(i);
            let (mut lo, mut hi) = (s - step, s + step);
            if !self.closed {
                lo = lo.max(0.0);
                hi = hi.min(1.0);
            }
            let (s_min, d_min) = self.golden(p, lo, hi);
            if d_min < best.1 {
                best = (s_min, d_min);
            }
        }
        let s = if self.closed { best.0.rem_euclid(1.0) } else { best.0 };
        (s, best.1.sqrt())
    }

    /// Distance from `p` to the path, m.
    pub fn distance(&self, p: &SVector<f64, D>) -> f64 {
        self.nearest(p).1
    }

    fn golden(&self, p: &SVector<f64, D>, mut a: f64, mut b: f64) -> (f64, f64) {
        let r = 0.5 * (5f64.sqrt() - 1.0);
        let f = |s: f64| (self.path.point(s) - p).norm_squared();
        let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
        let (mut fc, mut fd) = (f(c), f(d));
        for _ in 0..GOLDEN_ITERATIONS {
            if fc < fd {
                b = d;
                d = c;
                fd = fc;
                c = b - r * (b - a);
                fc = f(c);
            } else {
                a = c;
                c = d;
                fc = fd;
                d = a + r * (b - a);
                fd = f(d);
            }
        }
        let s = 0.5 * (a + b);
        (s, f(s))
    }
}
